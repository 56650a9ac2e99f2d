"""Trajectory files: TUM `t x y z qx qy qz qw` and the `NAME.cov.csv` beside them.

TUM times are seconds (t = 0 the scenario start), quaternions x-y-z-w as TUM writes them (ours are
w-first in memory; converted here). `.cov.csv`: `#timestamp [ns]` then the 21 upper-triangular
terms (row-major: c00 c01 … c05 c11 … c55) of the 6×6 pose covariance, order x y z roll pitch yaw,
world frame [m², m·rad, rad²].
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skytwin.core.errors import DatasetError
from skytwin.core.measurements import PoseEstimate
from skytwin.io.atomic import write_text_atomic
from skytwin.io.csvio import fmt, parse_numeric_rows, seconds_to_ns
from skytwin.io.rowcheck import ordered_times

_IU = np.triu_indices(6)
COV_HEADER = "#timestamp [ns]," + ",".join(f"c{i}{j}" for i, j in zip(*_IU, strict=True))
#: the one time-matching rule: a covariance row belongs to the pose nearest in time, within this [s]
#: (TUM seconds and the `.cov.csv` nanoseconds of the same estimate differ by rounding only)
COVARIANCE_MATCH_S = 5e-4


@dataclass(frozen=True)
class Trajectory:
    """N poses: t [s], position (N×3, world ENU), quat_wxyz (N×4)."""

    t: np.ndarray
    position_world: np.ndarray
    quat_wxyz: np.ndarray


def write_tum(path: str | Path, t: Sequence[float], position_world: np.ndarray, quat_wxyz: np.ndarray,
              comment: str | None = None) -> None:
    """Write a TUM trajectory (atomically). Quaternions given w-first are written x-y-z-w."""
    t = np.asarray(t, dtype=float)
    p = np.asarray(position_world, dtype=float).reshape(-1, 3)
    q = np.asarray(quat_wxyz, dtype=float).reshape(-1, 4)
    if not (len(t) == len(p) == len(q)):
        raise DatasetError(f"write_tum {path}: {len(t)} times, {len(p)} positions, {len(q)} quaternions")
    if not (np.isfinite(t).all() and np.isfinite(p).all() and np.isfinite(q).all()):
        raise DatasetError(f"write_tum {path}: non-finite pose values")
    lines = [f"# {comment}\n" if comment else "", "# timestamp tx ty tz qx qy qz qw\n"]
    for ti, pi, qi in zip(t, p, q, strict=True):
        lines.append(" ".join([f"{ti:.9f}", *(fmt(v) for v in pi), *(fmt(v) for v in qi[[1, 2, 3, 0]])]) + "\n")
    write_text_atomic(path, "".join(lines))


def write_tum_estimates(path: str | Path, estimates: Iterable[PoseEstimate], with_covariance: bool = True) -> None:
    """A list of PoseEstimates to PATH (TUM) and, if asked, PATH-stem `.cov.csv` beside it."""
    estimates = list(estimates)
    write_tum(path, [e.t for e in estimates], np.array([e.position_world for e in estimates]).reshape(-1, 3),
              np.array([e.quat_wxyz for e in estimates]).reshape(-1, 4))
    if with_covariance:
        write_covariance_csv(covariance_path(path), estimates)


def covariance_path(trajectory_path: str | Path) -> Path:
    """`NAME.txt` → `NAME.cov.csv`."""
    p = Path(trajectory_path)
    return p.with_name(p.stem + ".cov.csv")


def read_tum(path: str | Path) -> Trajectory:
    """Read a TUM trajectory (space-separated, `#` comments) into w-first quaternions."""
    rows = [v for _n, v in parse_numeric_rows(Path(path), 8, int_columns=(), delimiter=None)]
    if not rows:
        return Trajectory(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4)))
    a = np.array([r[:8] for r in rows], dtype=float)
    return Trajectory(a[:, 0], a[:, 1:4], a[:, [7, 4, 5, 6]])


@dataclass(frozen=True)
class EstimateTrack:
    """A TUM trajectory with its covariances: `covariance` N×6×6 (NaN where no row matched), `matched` N
    (which poses have a row), `covariance_file` (None when there is none beside the trajectory)."""

    trajectory: Trajectory
    covariance: np.ndarray
    matched: np.ndarray
    covariance_file: Path | None
    covariance_rows: int = 0  #: rows in the covariance file

    def estimates(self) -> list[PoseEstimate]:
        tr = self.trajectory
        return [PoseEstimate(float(t), p, q, c) for t, p, q, c in zip(tr.t, tr.position_world, tr.quat_wxyz,
                                                                     self.covariance, strict=True)]


def match_times(t: np.ndarray, t_rows: np.ndarray, tolerance_s: float = COVARIANCE_MATCH_S) -> np.ndarray:
    """For each time in `t`, the index of the nearest time in sorted `t_rows` within `tolerance_s`, else −1."""
    t, t_rows = np.asarray(t, dtype=float), np.asarray(t_rows, dtype=float)
    if not len(t_rows):
        return np.full(len(t), -1, dtype=int)
    right = np.clip(np.searchsorted(t_rows, t), 0, len(t_rows) - 1)
    left = np.clip(right - 1, 0, len(t_rows) - 1)
    nearest = np.where(np.abs(t_rows[left] - t) <= np.abs(t_rows[right] - t), left, right)
    return np.where(np.abs(t_rows[nearest] - t) <= tolerance_s, nearest, -1)


def read_estimate_track(path: str | Path, cov_path: str | Path | None = None) -> EstimateTrack:
    """A TUM file and its `.cov.csv` (default: beside it), rows matched by `match_times`. Both follow the one
    rule of every table reader (`skytwin.io.rowcheck`): exact duplicates dropped with a count, time going
    backwards refused. DatasetError on a malformed file; the caller names what the file was for."""
    traj = read_tum(path)
    keep = ordered_times(traj.t, str(path))
    if len(keep) < len(traj.t):
        traj = Trajectory(traj.t[keep], traj.position_world[keep], traj.quat_wxyz[keep])
    cov_file = covariance_path(path) if cov_path is None else Path(cov_path)
    cov = np.full((len(traj.t), 6, 6), np.nan)
    if not cov_file.is_file():
        return EstimateTrack(traj, cov, np.zeros(len(traj.t), dtype=bool), None)
    t_rows, rows = read_covariance_csv(cov_file)
    keep = ordered_times(t_rows, str(cov_file))  # one rule for every table: time never goes backwards
    t_rows, rows = t_rows[keep], rows[keep]
    index = match_times(traj.t, t_rows)
    matched = index >= 0
    cov[matched] = rows[index[matched]]
    return EstimateTrack(traj, cov, matched, cov_file, len(t_rows))


def read_estimates(path: str | Path) -> list[PoseEstimate]:
    """A TUM trajectory and its `.cov.csv` as PoseEstimates (NaN covariance where no row matched)."""
    return read_estimate_track(path).estimates()


def write_covariance_csv(path: str | Path, estimates: Iterable[PoseEstimate]) -> None:
    """The `.cov.csv` of a trajectory: ns timestamp + 21 upper-triangular covariance terms."""
    lines = [COV_HEADER + "\n"]
    for e in estimates:
        c = np.asarray(e.covariance, dtype=float)
        if c.shape != (6, 6):
            raise DatasetError(f"write_covariance_csv {path}: covariance at t={e.t} has shape {list(c.shape)}")
        lines.append(",".join([str(seconds_to_ns(e.t)), *(fmt(v) for v in c[_IU])]) + "\n")
    write_text_atomic(path, "".join(lines))


def read_covariance_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(t [s] (N), covariances (N×6×6), symmetric) from a `.cov.csv`."""
    rows = [v for _n, v in parse_numeric_rows(Path(path), 22, allow_nan=True)]
    t = np.array([r[0] for r in rows], dtype=np.int64) / 1e9
    cov = np.zeros((len(rows), 6, 6))
    for k, r in enumerate(rows):
        cov[k][_IU] = r[1:22]
        cov[k] = cov[k] + np.triu(cov[k], 1).T
    return t, cov
