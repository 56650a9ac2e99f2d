"""End-to-end VIO on a short generated `default` flight: accuracy, covariance, outputs, honesty."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skytwin.io.trajectory import read_covariance_csv, read_tum
from skytwin.io.truth import TruthReader

#: stated bound for the 14 s sequence (~25 m of path): SE(3)-aligned ATE below 10 cm (0.4 %)
ATE_BOUND_M = 0.10


def test_tracks_truth(sequence, sequence_run, ate):
    run = sequence_run
    est = run.estimates
    t = np.array([e.t for e in est])
    rmse, errors = ate(sequence, t, [e.position_world for e in est], [e.quat_wxyz for e in est])
    assert rmse < ATE_BOUND_M, f"ATE {rmse:.3f} m"
    assert errors.max() < 3 * ATE_BOUND_M
    statuses = [e.status for e in est]
    assert statuses.count("ok") >= 0.9 * len(statuses)
    assert run.stats.reinits == 0
    # keyframes at 4-7 Hz, covering the run to its last frame
    assert 4.0 <= len(est) / (t[-1] - t[0]) <= 7.0
    assert abs(t[-1] - (run.duration_s)) < 0.06


@pytest.mark.heavy
def test_runs_on_the_realistic_rig(tmp_path, ate):
    """The same flight with the default calibration errors, rolling shutter, lens and vibration: today's VIO
    (no online calibration) still covers the run without re-initialising; it is less accurate (BENCHMARKS.md)."""
    from skytwin.flight.generate import generate
    from skytwin.vio.runner import run_dataset

    out = generate("default", tmp_path / "real", duration_s=14.0, seed=7, progress=False).out  # as `sequence`
    run = run_dataset(out)
    est = run.estimates
    rmse, _ = ate(out, np.array([e.t for e in est]), [e.position_world for e in est], [e.quat_wxyz for e in est])
    assert run.stats.reinits == 0 and abs(est[-1].t - run.duration_s) < 0.06
    assert rmse < 5 * ATE_BOUND_M, f"ATE {rmse:.3f} m"


def test_covariance_is_sane(sequence_run):
    """Symmetric positive-definite world covariances; after take-off the position σ grows (odometry)."""
    est = sequence_run.estimates
    for e in est:
        assert np.allclose(e.covariance, e.covariance.T)
        assert np.linalg.eigvalsh(e.covariance).min() > 0
    flying = [e for e in est if e.t > 2.0]
    sig = np.array([np.sqrt(np.trace(e.covariance[:3, :3])) for e in flying])
    assert sig[-1] > sig[0]
    assert np.all(sig < 1.0)


def test_yaw_drift_small(sequence, sequence_run):
    """Heading error at the end minus heading error at the first keyframe (yaw is unobservable in VIO)."""
    from scipy.spatial.transform import Rotation

    est = sequence_run.estimates
    gt = TruthReader(sequence).groundtruth()

    def yaw_error(e):
        j = int(np.argmin(np.abs(gt.t - e.t)))
        y_est = Rotation.from_quat(np.asarray(e.quat_wxyz)[[1, 2, 3, 0]]).as_euler("ZYX")[0]
        y_gt = Rotation.from_quat(gt.quat_wxyz[j][[1, 2, 3, 0]]).as_euler("ZYX")[0]
        return y_est - y_gt

    drift = np.angle(np.exp(1j * (yaw_error(est[-1]) - yaw_error(est[0]))))
    assert np.degrees(abs(drift)) < 1.0


def _run_cli(dataset: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "skytwin.app.cli", "vio", str(dataset), "--out", str(out),
                           "--no-progress", *extra], capture_output=True, text=True, timeout=600)


def test_cli_outputs_byte_identical_without_truth(sequence, tmp_path):
    """`skytwin vio` writes TUM + .cov.csv; deleting the dataset's truth changes nothing."""
    copy = tmp_path / "no_truth"
    shutil.copytree(sequence, copy, symlinks=True)
    shutil.rmtree(copy / "mav0" / "state_groundtruth_estimate0")
    shutil.rmtree(copy / "truth")
    (copy / "mav0" / "gps0" / "faults.csv").unlink(missing_ok=True)
    (copy / "mav0" / "cam0" / "faults.csv").unlink(missing_ok=True)
    (copy / "tum" / "groundtruth.txt").unlink(missing_ok=True)
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    r1 = _run_cli(sequence, a, "--smoothed-out", str(tmp_path / "a_smoothed.txt"))
    assert r1.returncode == 0, r1.stderr
    r2 = _run_cli(copy, b)
    assert r2.returncode == 0, r2.stderr
    assert a.read_bytes() == b.read_bytes()
    assert (tmp_path / "a.cov.csv").read_bytes() == (tmp_path / "b.cov.csv").read_bytes()
    traj = read_tum(a)
    t_cov, cov = read_covariance_csv(tmp_path / "a.cov.csv")
    assert len(traj.t) == len(t_cov) > 20
    assert np.allclose(traj.t, t_cov, atol=1e-9)
    assert np.isfinite(cov).all()
    smoothed = read_tum(tmp_path / "a_smoothed.txt")
    assert len(smoothed.t) == len(traj.t)
    assert re.search(r"keyframes over", r1.stdout)


def test_cli_rejects_a_folder_without_camera(tmp_path):
    r = _run_cli(tmp_path, tmp_path / "x.txt")
    assert r.returncode == 2
    assert "error" in r.stderr


def test_vio_never_imports_scene_vehicle_or_truth():
    root = Path(__file__).resolve().parents[2] / "vio"
    for path in root.glob("*.py"):
        text = path.read_text()
        for forbidden in ("skytwin.scene", "skytwin.vehicle", "skytwin.io.truth", "TruthReader",
                          "state_groundtruth", "truth/"):
            assert forbidden not in text, f"{path.name} mentions {forbidden}"


@pytest.fixture(scope="module")
def realistic_short(tmp_path_factory) -> Path:
    """9 s of `default` (seed 7) on the realistic rig: its written mount is 1.07° and 13 mm off the rig's."""
    from skytwin.flight.generate import generate

    return generate("default", tmp_path_factory.mktemp("real") / "real", duration_s=9.0, seed=7, progress=False).out


def test_online_calibration_outputs_byte_identical_without_truth(realistic_short, tmp_path):
    """On the realistic rig with the online calibration switched on, `skytwin vio` also writes
    OUT.calibration.csv; its solves are deterministic and deleting the dataset's truth changes no byte."""
    from skytwin.io.calibration_csv import read_calibration_csv

    data = realistic_short
    copy = tmp_path / "no_truth"
    shutil.copytree(data, copy, symlinks=True)
    shutil.rmtree(copy / "mav0" / "state_groundtruth_estimate0")
    shutil.rmtree(copy / "truth")
    config = tmp_path / "calibrate.yaml"
    config.write_text("calibration: {time_offset: true, extrinsic_rotation: true, solve_every: 10}\n")
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    for dataset, out in ((data, a), (copy, b)):
        r = _run_cli(dataset, out, "--config", str(config))
        assert r.returncode == 0, r.stderr
    for name in ("a.txt", "a.cov.csv", "a.calibration.csv"):
        assert (tmp_path / name).read_bytes() == (tmp_path / name.replace("a", "b", 1)).read_bytes(), name
    t, values, sigmas = read_calibration_csv(tmp_path / "a.calibration.csv")
    assert len(t) >= 2 and (np.diff(t) > 0).all()
    assert np.isfinite(values).all() and (sigmas > 0).all()
    # the written timeshift is 0 and the prior σ 10 ms: a solve stays inside its 4-σ gate
    assert np.abs(values[:, 0]).max() <= 0.04


def test_the_mount_in_the_smoother_moves_toward_the_rigs(realistic_short, tmp_path):
    """`mount_in_smoother`: the mount is a state every landmark sees. In 9 s it ends closer to the rig's true
    rotation than the written prior, its σ below the prior's, the run whole, and the CSV written without truth
    (the truth is read here only to score it)."""
    from skytwin.eval.calibration import calibration_errors
    from skytwin.io.calibration_csv import read_calibration_csv

    config = tmp_path / "mount.yaml"
    config.write_text("calibration: {mount_in_smoother: true}\n")
    out = tmp_path / "m.txt"
    r = _run_cli(realistic_short, out, "--config", str(config))
    assert r.returncode == 0, r.stderr
    t, values, sigmas = read_calibration_csv(tmp_path / "m.calibration.csv")
    assert len(t) >= 3 and (np.diff(t) > 0).all()
    errors = calibration_errors(realistic_short, t, values, sigmas)
    prior_err, end_err = errors["prior"]["rotation_deg"], errors["final"]["rotation_deg"]
    assert prior_err > 0.8
    assert end_err < 0.75 * prior_err, f"mount {prior_err:.2f}° → {end_err:.2f}°"
    assert np.degrees(sigmas[-1, 1:4]).max() < 0.5  # the prior's σ is 1°
    assert "re-inits 0" in r.stderr + r.stdout


def test_a_mount_that_leaves_its_gate_is_put_back(realistic_short):
    """A gate of 0.25 prior σ (0.25°) against a mount 1.07° off: the state is pulled past it, is reset to
    sensor.yaml (counted) and the VIO carries on to the end of the flight."""
    from skytwin.io.euroc import EurocReader
    from skytwin.vio.options import VioConfig
    from skytwin.vio.runner import run_dataset

    config = VioConfig.from_euroc(EurocReader(realistic_short),
                                  calibration={"mount_in_smoother": True, "gate_sigmas": 0.25})
    run = run_dataset(realistic_short, config=config)
    assert run.stats.calibration.get("mount_refused", 0) >= 1
    assert abs(run.estimates[-1].t - run.duration_s) < 0.06


def test_one_mount_estimate_at_a_time():
    from skytwin.core.errors import ConfigError
    from skytwin.vio.options import VioConfig

    with pytest.raises(ConfigError, match="mount_in_smoother"):
        VioConfig.from_dict({"calibration": {"extrinsic_rotation": True, "mount_in_smoother": True}})
    with pytest.raises(ConfigError, match="intrinsics_in_smoother needs mount_in_smoother"):
        VioConfig.from_dict({"calibration": {"intrinsics_in_smoother": True}})


def test_the_intrinsics_in_the_smoother_are_recorded_with_their_sigma(realistic_short):
    """`intrinsics_in_smoother`: fx, fy, cx, cy are states beside the mount; their latest estimate and σ are kept,
    the σ below the prior's (1 % of f, 4 px), the estimate inside 4 prior σ of sensor.yaml's."""
    from skytwin.io.euroc import EurocReader
    from skytwin.vio.options import VioConfig
    from skytwin.vio.runner import run_dataset

    reader = EurocReader(realistic_short)
    config = VioConfig.from_euroc(reader, calibration={"mount_in_smoother": True, "intrinsics_in_smoother": True})
    run = run_dataset(realistic_short, config=config)
    _t, value, sigma = run.calibration.intrinsics
    written = np.asarray(reader.sensor_yaml("cam0")["intrinsics"], float)
    c = config.calibration
    prior_sigma = np.array([c.focal_prior_sigma * written[0], c.focal_prior_sigma * written[1],
                            c.principal_point_prior_sigma_px, c.principal_point_prior_sigma_px])
    assert (sigma > 0).all() and (sigma < prior_sigma).all()
    assert (np.abs(value - written) < 4 * prior_sigma).all()
    assert run.stats.reinits == 0
