"""Fake cells in the real output format (metrics.json as `skytwin eval` writes it, TUM trajectories) and an
in-process executor, so the study machinery is tested without flying."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

METHODS = ("vo_imu", "gps_imu", "gps_vo_imu", "gps_vo_imu_naive", "gps_vo_imu_twin")


def method_metrics(ate: float, faults: bool = True) -> dict:
    return {"ate_m": ate, "ate_aligned_m": ate * 0.8, "rpe_1m": ate / 10, "rpe_10m": ate / 2, "nees_mean": ate * 3,
            "fault_windows": {"max_m": ate * 2, "rmse_m": ate * 1.5} if faults else None,
            "outside_faults_rmse_m": ate * 0.9}


def write_tum(path: Path, t: np.ndarray, p: np.ndarray) -> None:
    rows = ["# timestamp tx ty tz qx qy qz qw"]
    rows += [f"{ti:.9f} {x:.6f} {y:.6f} {z:.6f} 0 0 0 1" for ti, (x, y, z) in zip(t, p, strict=True)]
    path.write_text("\n".join(rows) + "\n")


def write_fake_run(run: Path, seed: int, scale: float = 1.0) -> None:
    """A `skytwin run` output folder with metrics.json and trajectories/ whose errors grow with `scale`."""
    (run / "trajectories").mkdir(parents=True)
    methods = {m: method_metrics(round(scale * (k + 1) * (1 + 0.1 * (seed % 7)), 6)) for k, m in enumerate(METHODS)}
    doc = {"scenario": {"dataset": "dataset", "name": "default", "seed": seed, "duration_s": 10.0, "faults": [],
                        "nees_dof": 3, "association_max_diff_s": 0.01},
           "methods": methods, "timing": {"eval_s": 0.1, "total_s": 12.0}}
    (run / "metrics.json").write_text(json.dumps(doc, indent=2))
    t = np.arange(0.0, 10.0, 0.1)
    truth = np.stack([t, np.sin(t), np.full_like(t, 3.0)], axis=1)
    write_tum(run / "trajectories" / "groundtruth.txt", t, truth)
    for k, m in enumerate(METHODS):
        write_tum(run / "trajectories" / f"{m}.txt", t, truth + [scale * (k + 1) * 0.1, 0, 0])


class InlineExecutor:
    """The executor interface, run synchronously in this process."""

    name = "inline"
    workers = 1

    class Handle:
        def __init__(self, result, error) -> None:
            self.result, self.error = result, error

    def submit(self, fn, job):
        try:
            return self.Handle(fn(job), None)
        except Exception as error:  # noqa: BLE001 - handed to the driver like a worker's error
            return self.Handle(None, error)

    def wait_any(self, handles):
        return [(h, h.result, h.error) for h in handles]

    def describe(self) -> str:
        return "inline"

    def cancel(self, handles) -> None:
        pass

    def close(self) -> None:
        pass
