"""Position error over time across seeds (Fig. 16 style): each cell's trajectories/NAME.txt against its
trajectories/groundtruth.txt — the `ate_m` error of `skytwin eval` (unaligned ENU for GPS methods,
SE(3)-aligned otherwise) — interpolated onto a common time grid, then the median and the 10–90 % band.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np

from skytwin.core.errors import SkytwinError
from skytwin.study.aggregate import FinishedCell

log = logging.getLogger(__name__)

GRID_STEP_S = 0.5


@dataclass
class Band:
    """One method's error band [m] on the grid `t` [s]: median and 10/90 % percentiles, and the seeds used."""

    t: np.ndarray
    median: np.ndarray
    p10: np.ndarray
    p90: np.ndarray
    n: int


def cell_errors(cell: FinishedCell) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """method → (t [s], |position error| [m]) for every trajectory of one cell (unreadable ones skipped)."""
    from skytwin.eval.evaluate import score_trajectory
    from skytwin.io.trajectory import read_tum

    folder = cell.run / "trajectories"
    truth = read_tum(folder / "groundtruth.txt")
    out = {}
    for path in sorted(folder.glob("*.txt")):
        if path.name == "groundtruth.txt":
            continue
        try:
            result = score_trajectory(path, truth, [])
        except SkytwinError as error:
            log.warning("%s: not in the error bands (%s)", path, error)
            continue
        out[result.name] = (result.t, np.linalg.norm(result.error, axis=1))
    return out


def error_bands(cells: list[FinishedCell], step_s: float = GRID_STEP_S) -> dict[str, Band]:
    """method → Band over the cells (one scenario's), NaN where no seed has data."""
    per_method: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    t_end = 0.0
    for cell in sorted(cells, key=lambda c: c.seed):
        try:
            errors = cell_errors(cell)
        except SkytwinError as error:
            log.warning("%s: no error bands (%s)", cell.folder, error)
            continue
        for method, (t, e) in errors.items():
            per_method.setdefault(method, []).append((t, e))
            t_end = max(t_end, float(t[-1]))
    grid = np.arange(0.0, t_end + step_s / 2, step_s)
    bands = {}
    for method in sorted(per_method):
        rows = np.full((len(per_method[method]), len(grid)), np.nan)
        for k, (t, e) in enumerate(per_method[method]):
            inside = (grid >= t[0]) & (grid <= t[-1])
            rows[k, inside] = np.interp(grid[inside], t, e)
        with warnings.catch_warnings():  # columns where no seed has an estimate yet are all NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            p10, median, p90 = np.nanpercentile(rows, [10, 50, 90], axis=0)
        bands[method] = Band(grid, median, p10, p90, len(rows))
    return bands

