"""Wind tables: a run's estimate `trajectories/wind.csv` and a dataset's truth `truth/wind.csv`.

Both are world ENU [m/s] at integer-nanosecond stamps. The estimate adds the per-axis variance [m²/s²]:
`#timestamp [ns],w_x [m s^-1],w_y [m s^-1],w_z [m s^-1],var_x,var_y,var_z`. The truth's header is the dataset
writer's `WIND_HEADER` (the same first four columns).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skytwin.core.errors import DatasetError
from skytwin.core.measurements import WindEstimate
from skytwin.io.atomic import write_text_atomic
from skytwin.io.csvio import fmt, parse_numeric_rows, seconds_to_ns
from skytwin.io.rowcheck import checked_rows

WIND_ESTIMATE_HEADER = "#timestamp [ns],w_x [m s^-1],w_y [m s^-1],w_z [m s^-1],var_x,var_y,var_z"


@dataclass(frozen=True)
class WindTable:
    """N rows: t [s], wind (N×3, ENU) [m/s] and, for an estimate, the per-axis variance (N×3) [m²/s²]."""

    t: np.ndarray
    wind_world: np.ndarray
    variance: np.ndarray | None = None


def wind_csv_text(estimates: Iterable[WindEstimate]) -> str:
    """The estimate table's text (one row per estimate, shortest exact floats)."""
    lines = [WIND_ESTIMATE_HEADER + "\n"]
    for e in estimates:
        values = [*np.asarray(e.wind_world, dtype=float), *e.variance]
        if not np.isfinite(values).all():
            raise DatasetError(f"wind.csv: non-finite wind estimate at t={e.t!r} s: {values}")
        lines.append(",".join([str(seconds_to_ns(e.t)), *(fmt(v) for v in values)]) + "\n")
    return "".join(lines)


def write_wind_csv(path: str | Path, estimates: Iterable[WindEstimate]) -> None:
    """Write the estimate table atomically (a reader sees the old file or the whole new one)."""
    write_text_atomic(path, wind_csv_text(estimates))


def read_wind_csv(path: str | Path, with_variance: bool = True) -> WindTable:
    """Read an estimate table (`with_variance`) or a truth one; DatasetError naming the file and line of a bad row,
    time in strict order (exact duplicates dropped with a count)."""
    path = Path(path)
    columns = 7 if with_variance else 4
    rows = [v for _n, v in checked_rows(path, parse_numeric_rows(path, columns))]
    if not rows:
        return WindTable(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)) if with_variance else None)
    a = np.array([r[1:columns] for r in rows], dtype=float)
    t = np.array([r[0] for r in rows], dtype=np.int64) / 1e9
    return WindTable(t, a[:, :3], a[:, 3:6] if with_variance else None)


def wind_estimates(table: WindTable) -> list[WindEstimate]:
    """An estimate table's rows as `WindEstimate`s (diagonal covariance from the per-axis variance)."""
    if table.variance is None:
        raise DatasetError("wind_estimates: a truth table has no variance")
    return [WindEstimate(float(t), w, np.diag(v)) for t, w, v in zip(table.t, table.wind_world, table.variance,
                                                                      strict=True)]
