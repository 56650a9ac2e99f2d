"""Fixtures: short datasets made by the real generator (rendered camera + MuJoCo flight), once per session.

The VIO itself never reads truth; these tests use `TruthReader` only to score it.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from skytwin.io.truth import TruthReader

#: default scenario, tuning seed (0–99), truncated: take-off then the first lap
SEQUENCE_SEED = 7
SEQUENCE_S = 14.0


@pytest.fixture(scope="session")
def sequence(tmp_path_factory) -> Path:
    """A 14 s `default` flight (seed 7) with camera on the idealised rig, written by `skytwin.flight.generate`."""
    from skytwin.flight.generate import generate

    out = tmp_path_factory.mktemp("vio") / "default_s7"
    generate(idealised("default"), out, duration_s=SEQUENCE_S, seed=SEQUENCE_SEED, progress=False)
    return out


def idealised(name: str):
    """The shipped scenario on the idealised rig (`calibration: perfect`, `sensor_realism: off`): the data the
    VIO's stated bounds were set on. The realistic default rig makes today's VIO worse, on purpose; its
    figures are in BENCHMARKS.md and `test_vio_sequence.py::test_runs_on_the_realistic_rig`."""
    from skytwin.core.scenario import CalibrationConfig, load_scenario

    return load_scenario(name).model_copy(update={"calibration": CalibrationConfig(perfect=True),
                                                  "sensor_realism": "off"})


@pytest.fixture(scope="session")
def sequence_run(sequence):
    """The VIO run over `sequence` (offline driver, streaming API underneath)."""
    from skytwin.vio.runner import run_dataset

    return run_dataset(sequence)


def aligned_ate(dataset: Path, t: np.ndarray, p: np.ndarray, q_wxyz: np.ndarray) -> tuple[float, np.ndarray]:
    """(evo APE translation RMSE after SE(3) alignment [m], per-pose errors [m]) against the dataset's truth."""
    from evo.core import metrics, sync
    from evo.core.trajectory import PoseTrajectory3D

    gt = TruthReader(dataset).groundtruth()
    ref = PoseTrajectory3D(gt.position_world, gt.quat_wxyz, gt.t)
    est = PoseTrajectory3D(np.asarray(p, float), np.asarray(q_wxyz, float), np.asarray(t, float))
    ref, est = sync.associate_trajectories(ref, est, max_diff=0.006)
    est = copy.deepcopy(est)
    est.align(ref, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    return float(ape.get_statistic(metrics.StatisticsType.rmse)), np.asarray(ape.error)


@pytest.fixture(scope="session")
def ate():
    """The `aligned_ate(dataset, t, p, q_wxyz)` scorer."""
    return aligned_ate
