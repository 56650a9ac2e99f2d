"""`skytwin twin-fuse` (the twin EKF in replay mode): byte-identical with the dataset's truth deleted, and
the twin it runs is the nominal one."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def replay_inputs(tmp_path_factory) -> tuple[Path, Path]:
    from skytwin.flight.generate import generate
    from skytwin.fusion.run import fuse_gps_imu
    from skytwin.io.trajectory import write_tum_estimates

    root = tmp_path_factory.mktemp("twin_fuse")
    dataset = root / "ds"
    generate("default", dataset, duration_s=40.0, seed=5, camera=False, progress=False)
    measurement = root / "gps_imu.txt"  # an estimator's output as the multi-sensor estimate (no camera here)
    write_tum_estimates(measurement, fuse_gps_imu(dataset).causal)
    return dataset, measurement


def _run(dataset: Path, measurement: Path, out: Path) -> bytes:
    subprocess.run([sys.executable, "-m", "skytwin.app.cli", "twin-fuse", "--dataset", str(dataset),
                    "--measurement", str(measurement), "--out", str(out)], check=True, capture_output=True,
                   text=True, timeout=300)
    return b"".join(p.read_bytes() for p in (out, out.with_name(out.stem + ".cov.csv"),
                                             out.with_name(out.stem + ".decisions.csv")))


def test_byte_identical_without_truth(replay_inputs, tmp_path: Path) -> None:
    dataset, measurement = replay_inputs
    first = _run(dataset, measurement, tmp_path / "a" / "gps_vo_imu_twin.txt")
    stripped = tmp_path / "stripped"
    shutil.copytree(dataset, stripped)
    for truth in (stripped / "truth", stripped / "mav0" / "state_groundtruth_estimate0", stripped / "tum"):
        shutil.rmtree(truth, ignore_errors=True)
    (stripped / "mav0" / "gps0" / "faults.csv").unlink(missing_ok=True)
    second = _run(stripped, measurement, tmp_path / "b" / "gps_vo_imu_twin.txt")
    assert first == second
    lines = (tmp_path / "a" / "gps_vo_imu_twin.txt").read_text().splitlines()
    assert len(lines) > 300  # every estimate answered


def test_replay_output_is_close_to_truth(replay_inputs) -> None:
    import numpy as np

    from skytwin.io.trajectory import read_estimates
    from skytwin.io.truth import TruthReader
    from skytwin.twin.replay import twin_replay

    dataset, measurement = replay_inputs
    result = twin_replay(dataset, read_estimates(str(measurement)))
    gt = TruthReader(dataset).groundtruth()  # evaluation only
    t = np.array([e.t for e in result.causal])
    p = np.array([e.position_world for e in result.causal])
    g = np.column_stack([np.interp(t, gt.t, gt.position_world[:, i]) for i in range(3)])
    m = np.array([e.position_world for e in read_estimates(str(measurement))])
    err, err_m = np.linalg.norm(p - g, axis=1), np.linalg.norm(m - g, axis=1)
    assert np.sqrt(np.mean(err ** 2)) < 1.2 * np.sqrt(np.mean(err_m ** 2)) + 0.2
