"""The closed loop with every estimator online (`skytwin.flight.closed_loop.fly`), short and in-process twin.

What it must show: the vehicle flies on the twin EKF's output (never on truth) and stays near the truth; the
online VIO is the same VIO as offline (replaying the recorded dataset gives the same keyframes); the
twin's parameters differ from the truth's and the wind is not zero; nothing flies before the estimator is ready.
"""

from __future__ import annotations

import numpy as np
import pytest

from skytwin.flight.closed_loop import LoopOptions, fly
from skytwin.flight.run import load_run_scenario

DURATION_S = 14.0  # past the GPS alignment (~9-10 s on `default`)


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    work = tmp_path_factory.mktemp("loop")
    scenario = load_run_scenario("default", DURATION_S, 3)
    return fly(scenario, work / "dataset", work, LoopOptions(twin="in_process"), progress=False)


def test_flies_on_the_twin_ekf_near_the_truth(flight) -> None:
    assert 0.2 <= flight.armed_at_s < 1.0  # waited, disarmed, for the estimator's first ENU estimate
    assert flight.ekf_status[0] == "not_ready" and np.isnan(flight.control[0]).all()
    flying = flight.t >= 2.0
    err = np.linalg.norm(flight.control[flying] - flight.truth[flying], axis=1)
    assert np.isfinite(err).all() and err.max() < 6.0, err.max()  # GPS-grade: metres, not tens of metres
    assert flight.truth[:, 2].max() > 2.5  # it did take off and climb
    assert flight.truth_params_differ and flight.wind_mean_m_s > 0.0
    # the controller's input is the EKF output: pushed at every estimate time after arming
    assert len(flight.twin_estimates) == int(np.sum(flight.t >= flight.armed_at_s - 1e-9))


def test_the_twin_ekf_fuses_the_barometer(flight) -> None:
    """The barometer's samples reach the twin EKF at every step after the first (its height reference)."""
    nis = np.array([r.nis_baro for r in flight.ekf_records[2:]])
    assert nis.size > 50 and np.isfinite(nis).all() and np.median(nis) < 3.0


def test_online_vio_equals_offline_replay(flight) -> None:
    from skytwin.vio.runner import run_dataset

    offline = run_dataset(flight.dataset).estimates
    online = flight.online.vio_keyframes
    assert len(offline) == len(online) > 20
    for a, b in zip(online, offline, strict=True):
        assert abs(a.t - b.t) < 1e-6
        # the same frames; the IMU times differ by the dataset's ns rounding (≤ 1 ns), which the smoother's
        # nonlinear steps carry to about a millimetre
        assert np.linalg.norm(a.position_world - b.position_world) < 1e-2, a.t


def test_both_pose_graphs_ran_online(flight) -> None:
    for name in ("gps_vo_imu", "gps_vo_imu_naive"):
        causal = flight.online.causal[name]
        assert causal[0].t < 1.0 and causal[-1].t > DURATION_S - 1.0
        assert any(e.status == "ok" for e in causal)  # aligned to ENU by the GPS
        assert len(flight.online.smoothed[name]) == len(flight.online.vio_keyframes)


def test_online_estimator_never_imports_the_simulator() -> None:
    """vio/ and fusion/ never import scene/, vehicle/, render/ or twin/ (docs/DESIGN.md), the online one included."""
    import ast
    from pathlib import Path

    root = Path(__file__).parents[2]
    for path in [root / "fusion" / "online.py", *sorted((root / "vio").glob("*.py"))]:
        tree = ast.parse(path.read_text())
        modules = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module] + \
            [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        forbidden = ("vehicle", "scene", "render", "twin_link", "io.truth")
        bad = [m for m in modules if any(f"skytwin.{p}" in m for p in forbidden)]
        assert not bad, (path.name, bad)
