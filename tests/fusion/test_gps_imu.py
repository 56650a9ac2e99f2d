"""gps_imu through the CLI on logs holding only imu0 + gps0, as recorded elsewhere would."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from skytwin.eval.evaluate import evaluate
from skytwin.io.trajectory import covariance_path, read_tum
from skytwin.io.truth import TruthReader


def _imu_gps_only(src: Path, dst: Path) -> Path:
    (dst / "mav0").mkdir(parents=True)
    for sensor in ("imu0", "gps0"):
        shutil.copytree(src / "mav0" / sensor, dst / "mav0" / sensor)
    (dst / "mav0" / "gps0" / "faults.csv").unlink(missing_ok=True)
    return dst


def _gps_rmse(dataset: Path) -> float:
    from skytwin.fusion.gps import load_gps
    from skytwin.io.euroc import EurocReader

    gps, _ = load_gps(EurocReader(dataset))
    truth = TruthReader(dataset).groundtruth()
    idx = np.searchsorted(truth.t, gps.t - 1e-9)
    return float(np.sqrt(np.mean(np.sum((gps.enu - truth.position_world[idx]) ** 2, axis=1))))


def test_gps_imu_runs_on_imu_and_gps_only_at_10_hz(nocam_dataset, tmp_path, cli):
    log = _imu_gps_only(nocam_dataset, tmp_path / "log")
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(out), "--smoothed-out",
                     str(tmp_path / "gps_imu_smoothed.txt"))
    assert result.returncode == 0, result.stderr
    traj = read_tum(out)
    assert np.diff(traj.t).max() <= 0.1 + 1e-9
    assert traj.t[0] <= 0.5 and traj.t[-1] >= 39.9
    assert covariance_path(out).is_file()
    document, _ = evaluate(nocam_dataset, [out])
    m = document["methods"]["gps_imu"]
    assert m["ate_m"] < 1.5 * _gps_rmse(nocam_dataset)
    assert m["nees_mean"] is not None and m["fault_windows"] is not None


def test_heading_is_found_from_motion_whatever_the_mounting(nocam_dataset, tmp_path, cli):
    """An IMU mounted yawed by 120° (its samples rotated): positions are as good, and yaw is off by 120°."""
    log = _imu_gps_only(nocam_dataset, tmp_path / "log")
    path = log / "mav0" / "imu0" / "data.csv"
    lines = path.read_text().splitlines()
    R = Rotation.from_euler("z", 120, degrees=True).as_matrix()  # body ← imu
    rows = [lines[0]]
    for line in lines[1:]:
        v = line.split(",")
        g, a = R.T @ np.array(v[1:4], float), R.T @ np.array(v[4:7], float)
        rows.append(",".join([v[0], *(repr(float(x)) for x in (*g, *a))]))
    path.write_text("\n".join(rows) + "\n")
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(out))
    assert result.returncode == 0, result.stderr
    document, _ = evaluate(nocam_dataset, [out])
    assert document["methods"]["gps_imu"]["ate_m"] < 1.5 * _gps_rmse(nocam_dataset)
    traj = read_tum(out)
    truth = TruthReader(nocam_dataset).groundtruth()
    late = traj.t > 30.0
    idx = np.searchsorted(truth.t, traj.t[late] - 1e-9)
    yaw_est = Rotation.from_quat(traj.quat_wxyz[late][:, [1, 2, 3, 0]]).as_euler("zyx")[:, 0]
    yaw_true = Rotation.from_quat(truth.quat_wxyz[idx][:, [1, 2, 3, 0]]).as_euler("zyx")[:, 0]
    offset = np.degrees(np.angle(np.mean(np.exp(1j * (yaw_est - yaw_true)))))
    assert abs(((offset - 120.0) + 180.0) % 360.0 - 180.0) < 10.0


def test_output_is_byte_identical_with_the_truth_deleted(nocam_dataset, tmp_path, cli):
    blind = tmp_path / "blind"
    shutil.copytree(nocam_dataset, blind)
    shutil.rmtree(blind / "mav0" / "state_groundtruth_estimate0")
    shutil.rmtree(blind / "truth")
    (blind / "mav0" / "gps0" / "faults.csv").unlink()
    outputs = []
    for name, ds in (("full", nocam_dataset), ("blind", blind)):
        out = tmp_path / f"out_{name}" / "gps_imu.txt"
        out.parent.mkdir()
        result = cli("fuse", str(ds), "--mode", "gps_imu", "--out", str(out))
        assert result.returncode == 0, result.stderr
        outputs.append((out.read_bytes(), covariance_path(out).read_bytes()))
    assert outputs[0] == outputs[1]


def test_a_log_without_usable_gps_fails_clearly(nocam_dataset, tmp_path, cli):
    log = _imu_gps_only(nocam_dataset, tmp_path / "log")
    data = log / "mav0" / "gps0" / "data.csv"
    header = data.read_text().splitlines()[0]
    data.write_text(header + "\n0,47.3769,8.5417,408.0,2.12,3.6,0.8,3,0\n")
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(tmp_path / "x.txt"))
    assert result.returncode == 2
    assert "no usable GPS fix left" in result.stderr and "fix_type below 2" in result.stderr
    assert not (tmp_path / "x.txt").exists()
    assert yaml.safe_load((log / "mav0" / "gps0" / "sensor.yaml").read_text())["rate_hz"] == 1.0


def test_gps_imu_coasts_through_a_gps_outage(nocam_dataset, tmp_path, cli):
    """15 s without fixes: the IMU bridges it (keyframes without a fix) and the run still succeeds."""
    log = _imu_gps_only(nocam_dataset, tmp_path / "log")
    data = log / "mav0" / "gps0" / "data.csv"
    lines = data.read_text().splitlines()
    kept = [lines[0]] + [ln for ln in lines[1:] if not 20e9 <= int(ln.split(",")[0]) < 35e9]
    data.write_text("\n".join(kept) + "\n")
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "keyframes_without_fix=" in result.stdout and "keyframes_without_fix=0" not in result.stdout
    traj = read_tum(out)
    assert np.diff(traj.t).max() <= 0.1 + 1e-9
    errors = evaluate(nocam_dataset, [out])[0]["methods"]["gps_imu"]
    assert errors["ate_m"] < 3.0 * _gps_rmse(nocam_dataset)


def test_nonholonomic_factor_residual_and_jacobians():
    """The car constraint's residual is the body-frame sideways and vertical velocity; its Jacobians match
    numerical derivatives (right perturbation of the pose, world velocity)."""
    import gtsam
    from gtsam.symbol_shorthand import V, X

    from skytwin.fusion.gps_imu import _nonholonomic_error

    pose = gtsam.Pose3(gtsam.Rot3.Ypr(0.7, 0.05, -0.03), np.array([1.0, 2.0, 0.5]))
    v = np.array([3.0, 1.0, 0.2])
    factor = gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(2, 0.2), [X(0), V(0)], _nonholonomic_error)

    def residual(p, vel):
        values = gtsam.Values()
        values.insert(X(0), p)
        values.insert(V(0), vel)
        return factor.unwhitenedError(values)

    np.testing.assert_allclose(residual(pose, v), (pose.rotation().matrix().T @ v)[1:], atol=1e-12)
    forward = pose.rotation().matrix() @ np.array([4.0, 0.0, 0.0])
    np.testing.assert_allclose(residual(pose, forward), 0.0, atol=1e-12)  # driving straight ahead costs nothing
    values = gtsam.Values()
    values.insert(X(0), pose)
    values.insert(V(0), v)
    H = factor.linearize(values).jacobian()[0] * 0.2  # whitened by σ 0.2: undo it
    numeric = np.zeros((2, 9))
    for i in range(9):
        step = np.zeros(9)
        step[i] = 1e-6
        p2 = pose.retract(step[:6]) if i < 6 else pose
        v2 = v + step[6:]
        numeric[:, i] = (residual(p2, v2) - residual(pose, v)) / 1e-6
    np.testing.assert_allclose(H, numeric, atol=1e-5)


def _level_imu(duration_s: float, rate_hz: float = 100.0):
    """A level, non-rotating IMU at rest: accelerometer +g on body z, gyro 0."""
    from skytwin.fusion.imu import GRAVITY_M_S2, ImuArrays

    t = np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz)
    accel = np.tile([0.0, 0.0, GRAVITY_M_S2], (len(t), 1))
    return ImuArrays(t, np.zeros((len(t), 3)), accel)


def test_prediction_jacobian_matches_the_closed_form():
    """Dead reckoning Δt = 2 s from a yawed keyframe with no rotation rate: ∂p/∂v = Δt·I, ∂p/∂(body
    translation) = R, ∂θ/∂(body rotation) = R, ∂p/∂(accel bias) = −½Δt²·R."""
    import gtsam

    from skytwin.fusion.gps_imu import prediction_jacobian
    from skytwin.fusion.imu import ImuNoise, integrate, preintegration_params

    imu, dt = _level_imu(2.0), 2.0
    params = preintegration_params(ImuNoise())
    bias = gtsam.imuBias.ConstantBias()
    pim = gtsam.PreintegratedCombinedMeasurements(params, bias)
    integrate(pim, imu, 0.0, dt)
    R = gtsam.Rot3.Yaw(0.8)
    nav = gtsam.NavState(gtsam.Pose3(R, np.array([5.0, -3.0, 1.0])), np.array([4.0, 1.0, 0.0]))
    J = prediction_jacobian(pim, nav, bias)
    Rm = R.matrix()
    np.testing.assert_allclose(J[0:3, 6:9], dt * np.eye(3), atol=1e-4)
    np.testing.assert_allclose(J[0:3, 3:6], Rm, atol=1e-4)
    np.testing.assert_allclose(J[3:6, 0:3], Rm, atol=1e-4)
    np.testing.assert_allclose(J[0:3, 9:12], -0.5 * dt ** 2 * Rm, atol=1e-3)


def test_causal_covariance_carries_the_keyframe_velocity_variance():
    """With the keyframe's joint marginal, a velocity σ of 2 m/s shows in the position after Δt = 3 s as
    (2·3)² m² more; the pose marginal alone leaves it out."""
    import gtsam

    from skytwin.fusion.gps_imu import _Predictor
    from skytwin.fusion.imu import ImuNoise, preintegration_params

    imu = _level_imu(3.0)
    params = preintegration_params(ImuNoise())
    nav = gtsam.NavState(gtsam.Pose3(), np.zeros(3))
    bias = gtsam.imuBias.ConstantBias()
    joint = np.diag(np.r_[[1e-6] * 3, [0.01] * 3, [4.0] * 3, [1e-8] * 6])
    cov = np.diag(np.r_[[0.01] * 3, [1e-6] * 3])  # world (x y z roll pitch yaw)
    with_joint = _Predictor(params, imu, 0.0, nav, bias, cov, joint=joint).at(3.0)
    pose_only = _Predictor(params, imu, 0.0, nav, bias, cov).at(3.0)
    grown = with_joint.covariance[0, 0] - pose_only.covariance[0, 0]
    np.testing.assert_allclose(grown, 4.0 * 3.0 ** 2, rtol=1e-3)


def test_heading_averaged_position_after_one_fix():
    """One fix, heading unknown: the mean is the fix horizontally (the hypothesis's height kept), and the
    horizontal covariance is ½(tr P_hh + |d|²) per axis, d the dead-reckoned displacement."""
    from skytwin.core.measurements import PoseEstimate
    from skytwin.fusion.gps_imu import _heading_averaged

    fix = np.array([10.0, 20.0, 1.0])
    cov = np.diag([4.0, 1.0, 0.5, 1e-3, 1e-3, 1e-2])
    estimate = PoseEstimate(5.0, fix + np.array([6.0, 8.0, 0.3]), np.array([1.0, 0, 0, 0]), cov, np.zeros(3))
    out = _heading_averaged(estimate, fix)
    np.testing.assert_allclose(out.position_world, [10.0, 20.0, 1.3])
    np.testing.assert_allclose(np.asarray(out.covariance)[:2, :2], np.eye(2) * 0.5 * (5.0 + 100.0))
    assert np.asarray(out.covariance)[2, 2] == 0.5
    assert out.status == "initialising"


def test_joint_state_covariance_blocks():
    """The keyframe's 15×15 joint marginal is ordered (X tangent, V, B) with each prior's variance."""
    import gtsam
    from gtsam.symbol_shorthand import B, V, X

    from skytwin.fusion.gps_imu import joint_state_covariance

    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 0.1)))
    graph.add(gtsam.PriorFactorVector(V(0), np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, 2.0)))
    graph.add(gtsam.PriorFactorConstantBias(B(0), gtsam.imuBias.ConstantBias(),
                                            gtsam.noiseModel.Isotropic.Sigma(6, 0.01)))
    values.insert(X(0), gtsam.Pose3())
    values.insert(V(0), np.zeros(3))
    values.insert(B(0), gtsam.imuBias.ConstantBias())
    isam = gtsam.ISAM2()
    isam.update(graph, values)
    joint = joint_state_covariance(isam, 0)
    np.testing.assert_allclose(np.diag(joint), np.r_[[0.01] * 6, [4.0] * 3, [1e-4] * 6], rtol=1e-9)


def test_prebuilt_perturbations_give_the_same_jacobian_bit_for_bit():
    """A predictor builds the forward differences' perturbed keyframe states once; the Jacobian is the one
    built from scratch."""
    import gtsam

    from skytwin.fusion.gps_imu import perturbed_states, prediction_jacobian
    from skytwin.fusion.imu import ImuNoise, integrate, preintegration_params

    imu = _level_imu(2.0)
    bias = gtsam.imuBias.ConstantBias(np.array([0.01, -0.02, 0.03]), np.array([1e-3, 0.0, -2e-3]))
    pim = gtsam.PreintegratedCombinedMeasurements(preintegration_params(ImuNoise()), bias)
    integrate(pim, imu, 0.0, 2.0)
    nav = gtsam.NavState(gtsam.Pose3(gtsam.Rot3.Ypr(0.8, 0.1, -0.2), np.array([5.0, -3.0, 1.0])),
                         np.array([4.0, 1.0, 0.0]))
    J = prediction_jacobian(pim, nav, bias, perturbed=perturbed_states(nav, bias))
    assert J.tobytes() == prediction_jacobian(pim, nav, bias).tobytes()


def test_the_window_fit_builds_the_graph_of_a_full_run():
    """`fit` (the GPS bias share's window) leaves the smoothed fix residuals and keyframes of `run`, bit for
    bit, without writing the outputs."""
    from skytwin.fusion.gps import GpsTrack
    from skytwin.fusion.gps_imu import GpsImuFuser
    from skytwin.fusion.imu import ImuNoise
    from skytwin.fusion.options import GpsImuOptions

    imu = _level_imu(12.0)
    t = np.arange(0.5, 12.0, 1.0)
    enu = np.random.default_rng(3).normal(0.0, 0.5, (len(t), 3))
    gps = GpsTrack(t, enu, np.ones((len(t), 3)), {"latitude": 0.0, "longitude": 0.0, "altitude": 0.0})
    options = GpsImuOptions(gps_bias_model=False)
    full = GpsImuFuser(imu, gps, ImuNoise(), options)
    full.run()
    window = GpsImuFuser(imu, gps, ImuNoise(), options)
    residuals = window.fit()
    assert residuals.tobytes() == full.smoothed_fix_residuals.tobytes()
    assert [(k.t, k.fix) for k in window.keyframes] == [(k.t, k.fix) for k in full.keyframes]
