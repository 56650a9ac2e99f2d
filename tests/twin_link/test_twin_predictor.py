"""The MuJoCo twin predictor: honest (nominal parameters, still air, no truth), trusted re-sync only,
covariance that grows, better than the setpoint baseline where the vehicle departs from its setpoints,
and through the signed link in lock-step (deterministic, re-sync count in ODOMETRY reset_counter)."""

from __future__ import annotations

import ast
import threading
from pathlib import Path

import numpy as np
import pytest
from twin_link_helpers import free_port, make_estimates, make_imu, make_setpoints

from skytwin.core.measurements import PoseEstimate, Setpoint
from skytwin.core.scenario import load_scenario
from skytwin.twin.predictor import MujocoTwinPredictor, SetpointPredictor, TwinPredictorOptions
from skytwin.twin_link import codec
from skytwin.twin_link.options import TwinServerOptions, VehicleLinkOptions
from skytwin.twin_link.twin import TwinServer
from skytwin.twin_link.vehicle import VehicleLink, merge_streams

SEED = 3  # a tuning seed (0–99)


def _hover_estimate(t: float, p=(0.0, 0.0, 3.0), cov=0.01, v=(0.0, 0.0, 0.0), status: str = "ok") -> PoseEstimate:
    return PoseEstimate(t, np.array(p, dtype=float), np.array([1.0, 0.0, 0.0, 0.0]),
                        np.diag([cov] * 3 + [1e-4] * 3), np.array(v, dtype=float), status=status)


def _hover_setpoints(predictor, t_end: float, p=(0.0, 0.0, 3.0)) -> None:
    for k in range(int(t_end * 50) + 1):
        predictor.update_setpoint(Setpoint(k * 0.02, np.array(p), np.zeros(3), 0.0))


def test_twin_is_nominal_and_in_still_air() -> None:
    from skytwin.vehicle.scenario import truth_from_scenario
    from skytwin.vehicle.truth import truth_params_dict

    for name in ("paper", "default"):
        truth = truth_from_scenario(load_scenario(name).with_overrides(seed=1000))
        twin = MujocoTwinPredictor()
        true_params = truth_params_dict(truth)["true"]
        assert twin.params.to_dict() == truth_params_dict(truth)["nominal"]
        assert twin.params.to_dict() != true_params
        for section, key in (("body", "mass_kg"), ("body", "inertia_kg_m2")):
            assert twin.params.to_dict()[section][key] != true_params[section][key]
        assert np.linalg.norm(truth.wind_mean_world) > 0.5  # the real vehicle flies in wind ...
        twin.sim.step()
        assert np.array_equal(twin.sim.wind_velocity_world, np.zeros(3))  # ... the twin does not know it


def test_twin_module_never_touches_truth() -> None:
    tree = ast.parse((Path(__file__).parents[2] / "twin" / "predictor.py").read_text())
    modules = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module] + \
        [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    bad = ("vehicle.truth", "vehicle.scenario", "vehicle.sensors", "vehicle.wind", "io.truth", "scene", "render")
    assert not [m for m in modules if any(b in m for b in bad)]


def test_covariance_grows_and_resets() -> None:
    twin = MujocoTwinPredictor(TwinPredictorOptions(rollout=True))
    _hover_setpoints(twin, 12.0)
    twin.update_estimate(_hover_estimate(0.0))
    var = [np.trace(twin.predict(t).covariance[:3, :3]) for t in (0.1, 0.5, 1.0, 2.0, 5.0)]
    assert all(a < b for a, b in zip(var, var[1:], strict=False))
    assert twin.sim.t == 0.0  # rollout: predictions did not move the twin
    assert var[-1] / var[0] > 100
    twin.update_estimate(_hover_estimate(5.0))
    assert twin.reset_counter == 2
    assert np.trace(twin.predict(5.1).covariance[:3, :3]) < var[-1]


def test_untrusted_estimates_do_not_resync() -> None:
    twin = MujocoTwinPredictor()
    _hover_setpoints(twin, 3.0)
    twin.update_estimate(_hover_estimate(0.0))
    twin.predict(0.2)
    twin.update_estimate(_hover_estimate(0.2, p=(10.0, 0.0, 3.0)))  # a 10 m jump: NIS far outside the gate
    assert twin.reset_counter == 1 and twin.stats["untrusted_nis"] == 1
    nan = PoseEstimate(0.4, np.array([0.0, 0.0, 3.0]), np.array([1.0, 0.0, 0.0, 0.0]))  # unknown covariance
    twin.predict(0.4)
    twin.update_estimate(nan)
    assert twin.reset_counter == 1 and twin.stats["untrusted_nan"] == 1
    twin.predict(0.6)
    twin.update_estimate(_hover_estimate(0.6, status="gps_fault"))
    assert twin.reset_counter == 1 and twin.stats["untrusted_status"] == 1
    twin.predict(0.8)
    twin.update_estimate(_hover_estimate(0.8, p=(0.05, 0.0, 3.0)))
    assert twin.reset_counter == 2
    assert np.linalg.norm(twin.predict(1.0).position_world - [0.0, 0.0, 3.0]) < 0.2  # the jump never got in


def test_twin_flies_the_setpoints_it_is_sent() -> None:
    twin = MujocoTwinPredictor(TwinPredictorOptions(rollout=False))
    for k in range(301):  # a 1 m/s eastward line
        t = k * 0.02
        twin.update_setpoint(Setpoint(t, np.array([1.0 * t, 0.0, 3.0]), np.array([1.0, 0.0, 0.0]), 0.0))
    twin.update_estimate(_hover_estimate(0.0, v=(1.0, 0.0, 0.0)))
    p = twin.predict(5.0)
    assert np.linalg.norm(p.position_world - [5.0, 0.0, 3.0]) < 0.3
    assert np.linalg.norm(p.velocity_world - [1.0, 0.0, 0.0]) < 0.2
    assert SetpointPredictor().predict(0.0) is None


@pytest.fixture(scope="module")
def aggressive_flight():
    from skytwin.flight.stand_in import TwinFlightOptions, fly_twin

    return fly_twin("aggressive", TwinFlightOptions(seed=SEED, duration_s=40.0, faults=False))


def test_beats_the_setpoint_predictor_on_a_short_flight(aggressive_flight) -> None:
    """Real vehicle (true parameters, wind) flown on an estimate stand-in (truth + 5 cm white), 40 s of the
    aggressive scenario: against truth at the 0.1 s estimate horizon, the twin beats "at its setpoint" 2×."""
    r = aggressive_flight
    assert r.truth_params_differ and r.wind_mean_m_s > 0.5
    twin, setpoint = r.scores["twin"]["truth_rmse_m"], r.scores["setpoint"]["truth_rmse_m"]
    assert twin * 2.0 <= setpoint, r.scores
    assert twin < r.scores["constant_velocity"]["truth_rmse_m"]
    assert twin < r.scores["estimate"]["truth_rmse_m"]  # better than the estimate it re-syncs to


class _ThreadTwin:
    def __init__(self, port: int, key) -> None:
        self.predictor = MujocoTwinPredictor()
        self.server = TwinServer(TwinServerOptions(url=f"udpin:127.0.0.1:{port}", lockstep=True), key,
                                 self.predictor)
        self.stop = threading.Event()

    def __enter__(self):
        self.server.endpoint.open()
        self.thread = threading.Thread(target=self.server.serve, kwargs={"stop": self.stop, "max_wall_s": 60})
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(10)
        self.server.endpoint.close()


def _link_run(key):
    port = free_port()
    with _ThreadTwin(port, key) as twin:
        link = VehicleLink(VehicleLinkOptions(url=f"udpout:127.0.0.1:{port}", lockstep=True), key)
        with link:
            link.run_lockstep(merge_streams(make_estimates(40), make_setpoints(20), make_imu(200)))
    return link, twin


def test_mujoco_twin_through_the_signed_link_in_lockstep(key) -> None:
    a, twin = _link_run(key)
    b, _ = _link_run(key)
    assert len(a.predictions) == 39 and a.no_prediction == 1
    pa = np.array([np.r_[p.t, p.position_world, p.quat_wxyz, p.covariance.ravel()] for p in a.predictions])
    pb = np.array([np.r_[p.t, p.position_world, p.quat_wxyz, p.covariance.ravel()] for p in b.predictions])
    assert np.array_equal(pa, pb)  # deterministic through the link
    # the answer to estimate k is sent after the twin took estimate k in: its counter includes k's re-sync
    # (every estimate was trusted here; the first one initialises the twin and gets no prediction)
    answered = [a.reset_counters[codec.t_to_usec(p.t)] for p in a.predictions]
    assert answered == list(range(2, 41))
    assert twin.predictor.stats["estimates"] == 40 and twin.server.stats["setpoints"] == 20
    est = make_estimates(40)
    err = np.linalg.norm(pa[:, 1:4] - [e.position_world for e in est[1:]], axis=1)
    assert err.max() < 0.1  # 0.05 s ahead of a slow, steady flight


FLIGHT = {"seed": SEED, "duration_s": 20.0, "control": "twin_ekf", "bias_sigma_m": 0.6, "white_sigma_m": 0.1}


def _flight_over_link(twin_process, key_file: Path, key: bytes, tmp_path: Path, mode: str):
    from skytwin.flight.stand_in import TwinFlightOptions, fly_twin
    from skytwin.twin.remote import RemoteTwin

    options = tmp_path / f"{mode}.yaml"
    options.write_text(f"resync_mode: {mode}\n")
    port = free_port()
    proc = twin_process("--listen", f"udpin:127.0.0.1:{port}", "--predictor", "mujoco", "--lockstep",
                        "--key", str(key_file), "--twin-options", str(options))
    remote = RemoteTwin(f"udpout:127.0.0.1:{port}", key, options=TwinPredictorOptions(resync_mode=mode))
    result = fly_twin("paper", TwinFlightOptions(**FLIGHT), predictors={"twin": remote})
    summary = proc.stop()
    return result, remote, summary


def _in_process(mode: str):
    from skytwin.flight.stand_in import TwinFlightOptions, fly_twin

    return fly_twin("paper", TwinFlightOptions(**FLIGHT, no_twin_ablation=False),
                    predictors={"twin": MujocoTwinPredictor(TwinPredictorOptions(resync_mode=mode))})


def test_closed_loop_flight_with_the_twin_in_its_own_process(twin_process, key_file, key, tmp_path) -> None:
    """The vehicle flies on the twin EKF; the twin runs in a `skytwin twin serve` process over the signed
    link, lock-step on simulation time: every estimate answered, deterministic, and the same flight as with
    the twin in-process up to the link's float32 (the vehicle rebuilds the twin's Kalman re-sync state)."""
    a, remote, summary = _flight_over_link(twin_process, key_file, key, tmp_path, "kalman")
    b, _, _ = _flight_over_link(twin_process, key_file, key, tmp_path, "kalman")
    n = len(a.t)
    assert remote.stats["exchanges"] == n and summary["stats"]["estimates"] == n
    assert summary["stats"]["predictions"] == n - 1 and summary["counters"]["rejected"] == 0
    assert np.array_equal(a.ekf, b.ekf) and a.ekf_status == b.ekf_status  # bit-identical runs
    c = _in_process("kalman")
    assert np.abs(a.ekf - c.ekf).max() < 0.05 and np.abs(a.truth - c.truth).max() < 0.05
    assert a.scores["twin_ekf"]["truth_rmse_m"] < a.scores["estimate"]["truth_rmse_m"]
    assert sum(s == "twin_stale" for s in a.ekf_status) <= 2  # the twin drove the filter


def test_hard_resync_over_the_link(twin_process, key_file, key, tmp_path) -> None:
    a, _, _ = _flight_over_link(twin_process, key_file, key, tmp_path, "hard")
    c = _in_process("hard")
    assert np.abs(a.ekf - c.ekf).max() < 0.05
