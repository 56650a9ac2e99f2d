"""Our metrics against evo's (to 1 mm), NEES and fault-window statistics with known answers, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core import sync
from evo.tools import file_interface
from scipy.spatial.transform import Rotation

from skytwin.core.measurements import PoseEstimate
from skytwin.eval.evaluate import evaluate
from skytwin.eval.metrics import associate, umeyama_se3
from skytwin.io.trajectory import write_tum_estimates
from skytwin.io.truth import TruthReader

SCHEMA = {"ate_m", "ate_aligned_m", "rpe_1m", "rpe_10m", "nees_mean", "nees_outside_faults_mean", "fault_windows",
          "outside_faults_rmse_m", "camera_fault_windows", "poses_matched", "trajectory_coverage", "truth_coverage"}


def make_estimate(dataset, path, *, yaw_deg=0.0, offset=(0.0, 0.0, 0.0), noise=0.3, seed=0, rate_hz=10.0,
                  fault_offset=None, cov_sigma=None, time_jitter=0.0):
    """An estimate file from the truth: subsampled, rotated/shifted, noisy (seeded), with a `.cov.csv`."""
    truth = TruthReader(dataset).groundtruth()
    rng = np.random.default_rng(seed)
    step = max(int(round(1.0 / (rate_hz * np.median(np.diff(truth.t))))), 1)
    idx = np.arange(0, len(truth.t), step)
    R = Rotation.from_euler("z", yaw_deg, degrees=True)
    sigma = np.asarray(cov_sigma if cov_sigma is not None else [noise] * 3, float)
    estimates = []
    for i in idx:
        t = float(truth.t[i]) + (rng.uniform(-time_jitter, time_jitter) if time_jitter else 0.0)
        p = R.apply(truth.position_world[i]) + np.asarray(offset) + rng.normal(0.0, 1.0, 3) * sigma
        if fault_offset is not None:
            p = p + fault_offset(truth.t[i])
        q = R * Rotation.from_quat(truth.quat_wxyz[i][[1, 2, 3, 0]])
        x, y, z, w = q.as_quat()
        cov = np.diag([*(sigma ** 2), 1e-4, 1e-4, 1e-3])
        estimates.append(PoseEstimate(t, p, [w, x, y, z], cov))
    write_tum_estimates(path, estimates)
    return path


def _evo_pair(dataset, path):
    ref = file_interface.read_euroc_csv_trajectory(str(dataset / "mav0" / "state_groundtruth_estimate0" / "data.csv"))
    est = file_interface.read_tum_trajectory_file(str(path))
    return sync.associate_trajectories(ref, est, max_diff=0.01)


def _evo_rmse(pair, relation=evo_metrics.PoseRelation.translation_part):
    ape = evo_metrics.APE(relation)
    ape.process_data(pair)
    return ape.get_statistic(evo_metrics.StatisticsType.rmse)


def test_unaligned_ate_matches_evo(dataset, tmp_path):
    path = make_estimate(dataset, tmp_path / "gps_thing.txt", offset=(1.0, -2.0, 0.5), time_jitter=0.004)
    document, _ = evaluate(dataset, [path], {"gps_thing": "enu"})
    ours = document["methods"]["gps_thing"]["ate_m"]
    ref, est = _evo_pair(dataset, path)
    assert ours == pytest.approx(_evo_rmse((ref, est)), abs=1e-3)


def test_aligned_ate_matches_evo_umeyama(dataset, tmp_path):
    path = make_estimate(dataset, tmp_path / "vo_thing.txt", yaw_deg=40.0, offset=(5.0, 3.0, -1.0), noise=0.1)
    document, _ = evaluate(dataset, [path], {"vo_thing": "gauge"})
    m = document["methods"]["vo_thing"]
    ref, est = _evo_pair(dataset, path)
    est.align(ref, correct_scale=False)
    assert m["ate_m"] == pytest.approx(_evo_rmse((ref, est)), abs=1e-3)
    assert m["ate_aligned_m"] == m["ate_m"]
    assert m["ate_m"] == pytest.approx(np.sqrt(3) * 0.1, rel=0.15)


@pytest.mark.parametrize("delta", [1.0, 10.0])
def test_rpe_matches_evo(dataset, tmp_path, delta):
    path = make_estimate(dataset, tmp_path / "gps_rpe.txt", noise=0.05, seed=3)
    document, _ = evaluate(dataset, [path], {"gps_rpe": "enu"})
    ref, est = _evo_pair(dataset, path)
    rpe = evo_metrics.RPE(evo_metrics.PoseRelation.translation_part, delta=delta, delta_unit=evo_metrics.Unit.meters,
                          all_pairs=False)
    rpe.process_data((ref, est))
    key = "rpe_1m" if delta == 1.0 else "rpe_10m"
    assert document["methods"]["gps_rpe"][key] == pytest.approx(rpe.get_statistic(evo_metrics.StatisticsType.rmse),
                                                                abs=1e-3)


def test_association_and_umeyama_know_the_answer():
    t_ref = np.arange(0.0, 10.0, 0.01)
    assoc = associate(np.array([0.004, 0.006, 5.0, 20.0]), t_ref, 0.01)
    np.testing.assert_array_equal(assoc.i_est, [0, 1, 2])
    np.testing.assert_array_equal(assoc.i_ref, [0, 1, 500])
    rng = np.random.default_rng(1)
    src = rng.normal(size=(50, 3))
    R = Rotation.from_euler("zyx", [30, 5, -3], degrees=True).as_matrix()
    R_fit, t_fit = umeyama_se3(src, src @ R.T + [1.0, 2.0, 3.0])
    np.testing.assert_allclose(R_fit, R, atol=1e-12)
    np.testing.assert_allclose(t_fit, [1.0, 2.0, 3.0], atol=1e-12)


def test_nees_is_about_three_for_a_consistent_covariance(dataset, tmp_path):
    path = make_estimate(dataset, tmp_path / "gps_nees.txt", cov_sigma=[0.5, 0.8, 1.2], seed=5, rate_hz=20.0)
    m = evaluate(dataset, [path], {"gps_nees": "enu"})[0]["methods"]["gps_nees"]
    assert m["nees_mean"] == pytest.approx(3.0, rel=0.1)


def test_fault_window_statistics(dataset, tmp_path):
    faults = TruthReader(dataset).faults()
    assert faults, "the default scenario has a ramp fault inside 40 s"
    windows = [(f.t_start_s, f.t_end_s) for f in faults]

    def fault_offset(t):
        inside = any(a <= t < b for a, b in windows)
        return np.array([5.0, 0.0, 0.0]) if inside else np.zeros(3)

    path = make_estimate(dataset, tmp_path / "gps_fault.txt", noise=0.0, fault_offset=fault_offset)
    m = evaluate(dataset, [path], {"gps_fault": "enu"})[0]["methods"]["gps_fault"]
    assert m["fault_windows"]["max_m"] == pytest.approx(5.0, abs=1e-6)
    assert m["fault_windows"]["rmse_m"] == pytest.approx(5.0, abs=1e-6)
    assert m["outside_faults_rmse_m"] == pytest.approx(0.0, abs=1e-6)


def test_nees_outside_the_fault_windows_leaves_the_fault_out(dataset, tmp_path):
    windows = [(f.t_start_s, f.t_end_s) for f in TruthReader(dataset).faults()]

    def fault_offset(t):  # a consistent estimate that takes a 5-m fault in, 10 σ
        return np.array([5.0, 0.0, 0.0]) if any(a <= t < b for a, b in windows) else np.zeros(3)

    path = make_estimate(dataset, tmp_path / "gps_fault.txt", cov_sigma=[0.5, 0.5, 0.5], seed=5, rate_hz=20.0,
                         fault_offset=fault_offset)
    m = evaluate(dataset, [path], {"gps_fault": "enu"})[0]["methods"]["gps_fault"]
    assert m["nees_mean"] > 10.0
    assert m["nees_outside_faults_mean"] == pytest.approx(3.0, rel=0.15)


def test_cli_writes_the_contract_schema_deterministically_with_plots(dataset, tmp_path, cli):
    a = make_estimate(dataset, tmp_path / "gps_vo_imu.txt", noise=0.2)
    b = make_estimate(dataset, tmp_path / "vo_imu.txt", yaw_deg=10.0, noise=0.05, seed=1)
    documents = []
    for k in range(2):
        out = tmp_path / f"metrics{k}.json"
        result = cli("eval", str(dataset), str(a), str(b), "--out", str(out), "--plot", str(tmp_path / "plots"))
        assert result.returncode == 0, result.stderr
        documents.append(json.loads(out.read_text()))
    d = documents[0]
    assert set(d) == {"scenario", "methods", "timing"}
    assert set(d["methods"]) == {"gps_vo_imu", "vo_imu"}
    for m in d["methods"].values():
        assert set(m) == SCHEMA | {"after_faults_rmse_m"}  # the dataset has fault windows
        assert set(m["fault_windows"]) == {"max_m", "rmse_m"}
    assert d["scenario"]["name"] == "default" and d["scenario"]["seed"] == 21
    documents[0].pop("timing"), documents[1].pop("timing")
    assert documents[0] == documents[1]
    assert (tmp_path / "plots" / "error_over_time.png").stat().st_size > 10_000
    assert (tmp_path / "plots" / "gps_vo_imu_sigma.png").is_file()


def test_cli_error_on_a_missing_trajectory(dataset, tmp_path, cli):
    result = cli("eval", str(dataset), str(tmp_path / "nope.txt"), "--out", str(tmp_path / "m.json"))
    assert result.returncode == 2 and "nope.txt" in result.stderr


def test_a_trajectory_without_a_declared_frame_is_refused(dataset, tmp_path, cli):
    path = make_estimate(dataset, tmp_path / "fused.txt", noise=0.1)
    result = cli("eval", str(dataset), str(path), "--out", str(tmp_path / "m.json"))
    assert result.returncode == 2 and "--frame fused=enu" in result.stderr and "Traceback" not in result.stderr
    result = cli("eval", str(dataset), str(path), "--out", str(tmp_path / "m.json"), "--frame", "fused=enu")
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "m.json").read_text())["methods"]["fused"]["ate_m"] is not None


def _drifting_vio(dataset, path, seed, q=0.02, yaw_deg=30.0, offset=(4.0, -2.0, 0.5)):
    """A VIO-like estimate in its own gauge: truth turned by `yaw_deg` and shifted, plus a random-walk
    drift from zero at the first pose (σ `q` per step per axis), with the covariance that drift has."""
    truth = TruthReader(dataset).groundtruth()
    rng = np.random.default_rng(seed)
    R = Rotation.from_euler("z", yaw_deg, degrees=True)
    M = R.as_matrix()
    drift = np.zeros(3)
    estimates = []
    for k, i in enumerate(range(0, len(truth.t), 10)):
        if k:
            drift = drift + rng.normal(0.0, q, 3)
        x, y, z, w = (R * Rotation.from_quat(truth.quat_wxyz[i][[1, 2, 3, 0]])).as_quat()
        cov = np.diag([max(k, 1e-6) * q ** 2] * 3 + [1e-4, 1e-4, 1e-3])
        cov[:3, :3] = M @ cov[:3, :3] @ M.T
        estimates.append(PoseEstimate(float(truth.t[i]), R.apply(truth.position_world[i] + drift) + offset,
                                      [w, x, y, z], cov))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_tum_estimates(path, estimates)
    return path


def test_vio_nees_is_scored_in_its_own_gauge(dataset, tmp_path):
    """A VIO's covariance describes its drift from its first pose: scored there, a consistent one gives
    NEES ≈ 3 (3 dof); after a whole-trajectory fit, which takes most of the drift out, it would be far less."""
    values = []
    for s in range(10):
        path = _drifting_vio(dataset, tmp_path / f"drift{s}" / "vo_imu.txt", s)
        values.append(evaluate(dataset, [path])[0]["methods"]["vo_imu"]["nees_mean"])
    assert 2.0 < np.median(values) < 4.5, values  # one random walk's mean NEES spreads widely: the median


def test_a_vio_is_plotted_against_its_covariance_in_its_own_gauge(dataset, tmp_path):
    """The sigma plot's error is the one the covariance describes: for a VIO, anchored at its first pose (zero
    there, where its covariance starts), not the SE(3)-aligned error of its ATE."""
    path = _drifting_vio(dataset, tmp_path / "drift" / "vo_imu.txt", 0)
    result = evaluate(dataset, [path])[1][0]
    assert result.aligned and result.covariance_error is not None
    np.testing.assert_allclose(result.covariance_error[0], 0.0, atol=1e-6)
    assert np.abs(result.error[0]).max() > 1e-3  # the whole-trajectory fit leaves the first pose off
    assert np.all(result.sigma[0] < 1e-4)  # the drift's covariance is zero at the first pose too
