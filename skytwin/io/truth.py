"""Evaluation-only reader of a dataset's truth: ground truth, true IMU biases, faults, true parameters.

Estimators must not import this (the honesty rules); evaluation and tests do.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.core.config import validate
from skytwin.core.errors import DatasetError
from skytwin.core.scenario import CameraFaultConfig, GpsFaultConfig
from skytwin.io.csvio import iter_rows, parse_numeric_rows
from skytwin.io.rowcheck import checked_rows
from skytwin.io.sensor_yaml import read_yaml

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GroundTruth:
    """Arrays over N truth samples: t [s], p world ENU [m], q wxyz body→world, v [m/s], IMU biases."""

    t: np.ndarray
    position_world: np.ndarray
    quat_wxyz: np.ndarray
    velocity_world: np.ndarray
    bias_gyro: np.ndarray
    bias_accel: np.ndarray


class TruthReader:
    """Reads `mav0/state_groundtruth_estimate0/`, `mav0/gps0/faults.csv`, `mav0/cam0/faults.csv`,
    `truth/params.yaml`,
    `truth/scenario.yaml` and `truth/calibration.yaml` of a dataset folder. Times are t = (ns − t0) / 1e9
    (our datasets: t0 = 0)."""

    def __init__(self, path: str | Path, t0_ns: int = 0) -> None:
        self.root = Path(path)
        if self.root.name == "mav0":
            self.root = self.root.parent
        self.t0_ns = int(t0_ns)

    def groundtruth(self) -> GroundTruth:
        path = self.root / "mav0" / "state_groundtruth_estimate0" / "data.csv"
        rows = [v for _n, v in checked_rows(path, parse_numeric_rows(path, 8))]
        if not rows:
            raise DatasetError(f"{path}: no ground-truth rows")
        width = min(len(r) for r in rows)
        a = np.array([r[:width] for r in rows], dtype=float)
        ns = np.array([r[0] for r in rows], dtype=np.int64)
        zeros = np.zeros((len(a), 3))
        return GroundTruth(
            t=(ns - self.t0_ns) / 1e9, position_world=a[:, 1:4], quat_wxyz=a[:, 4:8],
            velocity_world=a[:, 8:11] if width >= 11 else zeros,
            bias_gyro=a[:, 11:14] if width >= 14 else zeros, bias_accel=a[:, 14:17] if width >= 17 else zeros,
        )

    def faults(self) -> list[GpsFaultConfig]:
        """gps0/faults.csv (`#t_start [s],t_end [s],kind,axis,magnitude`); [] if the file is absent."""
        path = self.root / "mav0" / "gps0" / "faults.csv"
        if not path.is_file():
            return []
        out, seen, duplicates = [], set(), 0
        for number, parts in iter_rows(path):
            if tuple(parts) in seen:  # the same window twice: dropped with a count, as in every table
                duplicates += 1
                continue
            seen.add(tuple(parts))
            if len(parts) != 5:
                raise DatasetError(f"{path}:{number}: expected 5 columns t_start,t_end,kind,axis,magnitude")
            try:
                data = {"t_start_s": float(parts[0]), "t_end_s": float(parts[1]), "kind": parts[2],
                        "axis": parts[3], "magnitude": float(parts[4])}
            except ValueError as error:
                raise DatasetError(f"{path}:{number}: {error}") from None
            out.append(validate(GpsFaultConfig, data, f"{path}:{number}"))
        if duplicates:
            log.warning("%s: skipped %d rows (0 malformed, %d duplicates)", path, duplicates, duplicates)
        return out

    def camera_faults(self) -> list[CameraFaultConfig]:
        """mav0/cam0/faults.csv (`#t_start [s],t_end [s],kind,magnitude`); [] if the file is absent."""
        path = self.root / "mav0" / "cam0" / "faults.csv"
        if not path.is_file():
            return []
        out = []
        for number, parts in iter_rows(path):
            if len(parts) != 4:
                raise DatasetError(f"{path}:{number}: expected 4 columns t_start,t_end,kind,magnitude")
            try:
                data = {"t_start_s": float(parts[0]), "t_end_s": float(parts[1]), "kind": parts[2],
                        "magnitude": float(parts[3])}
            except ValueError as error:
                raise DatasetError(f"{path}:{number}: {error}") from None
            out.append(validate(CameraFaultConfig, data, f"{path}:{number}"))
        return out

    def params(self) -> dict[str, Any]:
        return read_yaml(self.root / "truth" / "params.yaml")

    def scenario(self) -> dict[str, Any]:
        return read_yaml(self.root / "truth" / "scenario.yaml")

    def calibration(self) -> dict[str, Any] | None:
        """truth/calibration.yaml (the rig's true calibration), or None where there is none (older data)."""
        path = self.root / "truth" / "calibration.yaml"
        return read_yaml(path) if path.is_file() else None

    def wind(self):
        """truth/wind.csv (the wind the vehicle met, ENU [m/s], at the IMU instants) as a `WindTable`, or None
        where there is none (`calibration: perfect` with `sensor_realism: off`)."""
        from skytwin.io.wind_csv import read_wind_csv

        path = self.root / "truth" / "wind.csv"
        if not path.is_file():
            return None
        table = read_wind_csv(path, with_variance=False)
        return replace(table, t=table.t - self.t0_ns / 1e9) if self.t0_ns else table
