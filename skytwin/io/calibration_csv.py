"""`NAME.calibration.csv`: the online camera–IMU calibration beside a trajectory, one row per solve.

Columns: `#timestamp [ns]` (IMU clock), `timeshift_s` (Kalibr's timeshift_cam_imu, t_imu = t_cam + shift,
the written value plus the estimated residual), `rx ry rz` (R_body_camera as a rotation vector [rad], optical →
body FLU), `tx ty tz` (the camera's position in the body [m]), then the 1-σ of each under `sigma_` names. A
rotation σ is of a small body-frame rotation applied to the estimate [rad]. Estimated as `skytwin vio` runs,
so each row uses only what came before its timestamp.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skytwin.core.errors import DatasetError
from skytwin.io.atomic import write_text_atomic
from skytwin.io.csvio import fmt, parse_numeric_rows, seconds_to_ns

FIELDS = ("timeshift_s", "rx", "ry", "rz", "tx", "ty", "tz")
CALIBRATION_HEADER = "#timestamp [ns]," + ",".join(FIELDS) + "," + ",".join(f"sigma_{f}" for f in FIELDS)


def calibration_path(trajectory_path: str | Path) -> Path:
    """`NAME.txt` → `NAME.calibration.csv`."""
    p = Path(trajectory_path)
    return p.with_name(p.stem + ".calibration.csv")


def write_calibration_csv(path: str | Path, t: np.ndarray, values: np.ndarray, sigmas: np.ndarray) -> None:
    """N rows: t [s], values (N×7, `FIELDS` order) and their 1-σ (N×7); atomic."""
    t = np.asarray(t, float).reshape(-1)
    values = np.asarray(values, float).reshape(-1, len(FIELDS))
    sigmas = np.asarray(sigmas, float).reshape(-1, len(FIELDS))
    if not len(t) == len(values) == len(sigmas):
        raise DatasetError(f"write_calibration_csv {path}: {len(t)} times, {len(values)} rows, {len(sigmas)} σ rows")
    lines = [CALIBRATION_HEADER + "\n"]
    for ti, v, s in zip(t, values, sigmas, strict=True):
        lines.append(",".join([str(seconds_to_ns(ti)), *(fmt(x) for x in v), *(fmt(x) for x in s)]) + "\n")
    write_text_atomic(path, "".join(lines))


def read_calibration_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t [s] (N), values (N×7), σ (N×7)) from a `.calibration.csv`."""
    rows = [v for _n, v in parse_numeric_rows(Path(path), 1 + 2 * len(FIELDS))]
    if not rows:
        return np.zeros(0), np.zeros((0, len(FIELDS))), np.zeros((0, len(FIELDS)))
    t = np.array([r[0] for r in rows], dtype=np.int64) / 1e9
    table = np.array([r[1:1 + 2 * len(FIELDS)] for r in rows], dtype=float)
    return t, table[:, :len(FIELDS)], table[:, len(FIELDS):]
