"""The rig's calibration: true ≠ written per seed, the files that say which is which, and bad input."""

import subprocess
import sys

import numpy as np
import pytest
import yaml

from skytwin.core.config import validate
from skytwin.core.errors import ConfigError
from skytwin.core.scenario import Scenario, load_scenario, scenario_from_truth
from skytwin.flight.calibration import draw_calibration
from skytwin.flight.camera import camera_intrinsics, camera_mount
from skytwin.flight.generate import generate
from skytwin.io.csvio import iter_rows
from skytwin.io.euroc import EurocReader


def _scenario(**changes) -> Scenario:
    data = load_scenario("hover").model_dump()
    data.update(changes)
    return validate(Scenario, data, "test")


def _draw(seed: int, **changes):
    s = _scenario(seed=seed, **changes)
    return draw_calibration(s, camera_intrinsics(s), camera_mount(s))


def test_written_minus_true_has_the_configured_spread():
    draws = [_draw(seed) for seed in range(300)]
    w = draws[0].intrinsics_written
    fx = np.array([(w.fx - d.intrinsics_true.fx) / w.fx for d in draws])
    cx = np.array([w.cx - d.intrinsics_true.cx for d in draws])
    rot = np.array([np.degrees(np.arccos(np.clip((np.trace(d.T_body_camera_true[:3, :3].T
                                                           @ d.T_body_camera_written[:3, :3]) - 1) / 2, -1, 1)))
                    for d in draws])
    trans = np.array([d.T_body_camera_written[:3, 3] - d.T_body_camera_true[:3, 3] for d in draws])
    scale = np.array([np.asarray(d.imu_written.gyro_scale_factor) - d.imu_true.gyro_scale_factor for d in draws])
    shift = np.array([d.timeshift_true_s for d in draws])
    assert np.std(fx) == pytest.approx(0.003, rel=0.15)
    assert np.std(cx) == pytest.approx(1.5, rel=0.15)
    # the angle of a 3-D normal rotation vector with σ 0.5° per axis has RMS 0.5°·√3
    assert np.sqrt(np.mean(rot**2)) == pytest.approx(0.5 * np.sqrt(3), rel=0.15)
    assert np.std(trans, axis=0) == pytest.approx([0.005] * 3, rel=0.2)
    assert np.std(scale, axis=0) == pytest.approx([0.005] * 3, rel=0.2)
    assert -0.008 <= shift.min() and shift.max() <= -0.003 and np.ptp(shift) > 0.004  # uniform 3–8 ms, stamps late
    assert all(d.timeshift_written_s == 0.0 for d in draws)
    again = _draw(7)
    assert again.intrinsics_true == draws[7].intrinsics_true and again.timeshift_true_s == draws[7].timeshift_true_s


def test_perfect_calibration_is_the_written_one():
    d = _draw(3, calibration="perfect")
    assert d.perfect and d.intrinsics_true == d.intrinsics_written
    np.testing.assert_array_equal(d.T_body_camera_true, d.T_body_camera_written)
    assert d.imu_true == d.imu_written and d.stamp(0.05, None) == 0.05


def test_estimated_timeshift_is_close_to_the_truth():
    d = _draw(4, calibration={"written_timeshift": "estimate", "timeshift_estimate_sigma_s": 0.0005})
    assert d.timeshift_written_s != 0.0 and abs(d.timeshift_written_s - d.timeshift_true_s) < 0.003


@pytest.mark.parametrize(("section", "field", "value", "words"), [
    ("calibration", "true_intrinsics", [0.0, 600.0, 320.0, 240.0], "focal lengths"),
    ("camera", "intrinsics", [-600.0, 600.0, 320.0, 240.0], "focal lengths"),
    ("calibration", "true_timeshift_cam_imu_s", 0.7, "±0.5 s"),
    ("calibration", "time_offset_s", [0.0, 0.6], "0.5"),
    ("calibration", "true_R_body_camera", [[1, 0, 0], [0, 1, 0], [0, 0.5, 1]], "not a rotation"),
])
def test_bad_calibration_input_names_the_field(tmp_path, section, field, value, words):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"name": "bad", section: {field: value}}))
    with pytest.raises(ConfigError) as error:
        load_scenario(path)
    text = str(error.value)
    assert "\n" not in text and f"{section}.{field}" in text and words in text


def test_bad_calibration_exits_2_with_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"name": "bad", "calibration": {"true_timeshift_cam_imu_s": -0.9}}))
    run = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "generate", "--scenario", str(path), "--out",
                          str(tmp_path / "x")], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "calibration.true_timeshift_cam_imu_s" in run.stderr and len(run.stderr.strip().splitlines()) == 1


def test_truth_dump_round_trips_and_leaves_older_data_alone():
    legacy = _scenario(calibration="perfect", sensor_realism="off")
    assert "calibration" not in legacy.truth_dump() and "sensor_realism" not in legacy.truth_dump()
    assert scenario_from_truth(legacy.truth_dump(), "test") == legacy
    today = _scenario()
    assert scenario_from_truth(today.truth_dump(), "test") == today
    assert validate(Scenario, {"name": "x", "sensor_realism": False}, "test").sensor_realism == "off"  # YAML `off`


def test_dataset_says_written_and_truth_says_true(tmp_path):
    s = load_scenario("default").with_overrides(duration_s=1.0, seed=1001)
    out = generate(s, tmp_path / "ds", progress=False).out
    reader = EurocReader(out)
    cam = reader.sensor_yaml("cam0")
    truth = yaml.safe_load((out / "truth/calibration.yaml").read_text())
    written = camera_intrinsics(s)
    assert cam["intrinsics"] == pytest.approx([written.fx, written.fy, written.cx, written.cy])
    assert truth["cam0"]["intrinsics"] != pytest.approx(cam["intrinsics"], abs=1e-3)
    assert truth["cam0"]["T_BS"]["data"] != pytest.approx(cam["T_BS"]["data"], abs=1e-6)
    assert cam["timeshift_cam_imu"] == 0.0 and -0.008 <= truth["cam0"]["timeshift_cam_imu"] <= -0.003
    imu = reader.sensor_yaml("imu0")
    assert imu["accelerometer_noise_density"] == pytest.approx(3.92e-3)  # the datasheet's, not the generator's
    assert truth["imu0"]["accelerometer_noise_density"] == pytest.approx(s.imu.accel_noise_density)
    assert imu["gyroscope_scale_factor"] == [0.0, 0.0, 0.0] and truth["imu0"]["gyroscope_scale_factor"] != [0.0] * 3
    # camera stamps: late by the offset, jittered, off the IMU's 10-ms grid
    stamps = np.array([ns for ns, _ in reader.frame_index("cam0")]) / 1e9
    late = stamps - np.arange(len(stamps)) / s.camera.rate_hz
    assert np.all(late > 0.0005) and np.all(late < 0.0105)
    assert abs(np.mean(late) + truth["cam0"]["timeshift_cam_imu"]) < 0.001 and np.std(late) > 1e-4
    # truth/wind.csv: the wind met at every IMU instant, with gusts
    rows = [[float(v) for v in parts] for _n, parts in iter_rows(out / "truth/wind.csv")]
    assert (out / "truth/wind.csv").read_text().startswith("#timestamp [ns],w_x [m s^-1],w_y [m s^-1],w_z [m s^-1]")
    wind = np.array(rows)
    assert len(wind) == len(reader.imu()) and np.ptp(wind[:, 1]) > 0
    assert np.linalg.norm(wind[:, 1:3].mean(axis=0)) >= 0.5
    # a reader puts frames on the IMU's clock with the written shift (t_imu = t_cam + shift)
    before = [f.t for f in reader.frames()]
    cam["timeshift_cam_imu"] = -0.005
    (out / "mav0/cam0/sensor.yaml").write_text(yaml.safe_dump(cam))
    after = [f.t for f in EurocReader(out).frames()]
    np.testing.assert_allclose(np.array(after) - before, -0.005, atol=1e-12)


def test_older_data_has_no_new_truth_files(tmp_path):
    data = load_scenario("hover").model_dump()
    data.update(duration_s=0.5, calibration="perfect", sensor_realism="off")
    out = generate(validate(Scenario, data, "test"), tmp_path / "ds", progress=False, camera=False).out
    assert sorted(p.name for p in (out / "truth").iterdir()) == ["params.yaml", "scenario.yaml"]
    assert "timeshift_cam_imu" not in (out / "mav0/cam0/sensor.yaml").read_text() if (out / "mav0/cam0").exists() \
        else True
    assert "scale_factor" not in (out / "mav0/imu0/sensor.yaml").read_text()


def test_realism_puts_a_rolling_shutter_and_a_real_lens_on_the_camera():
    from skytwin.flight.rig import Rig

    data = load_scenario("hover").model_dump()
    rig = Rig.build(validate(Scenario, data, "test"), camera=True)
    try:
        assert {"rolling_shutter", "distortion"} <= set(rig.camera.effects)
        assert rig.camera.effect_params.line_readout_s * 480 == pytest.approx(0.025)
        meta = rig.dataset_meta()
        assert meta.camera_extra["shutter"] == "rolling"
        assert meta.camera_extra["line_delay_s"] * 480 == pytest.approx(0.025)
        true_k, written_k = rig.camera.intrinsics, meta.intrinsics
        assert true_k.distortion_model == written_k.distortion_model == "radtan"
        assert written_k.distortion_coefficients != pytest.approx(true_k.distortion_coefficients, abs=1e-5)
        assert meta.calibration_truth["cam0"]["distortion_coefficients"] == list(true_k.distortion_coefficients)
    finally:
        rig.close()
    data.update(sensor_realism="off", calibration="perfect")
    legacy = Rig.build(validate(Scenario, data, "test"), camera=True)
    try:
        assert "rolling_shutter" not in legacy.camera.effects and legacy.camera.intrinsics.distortion_model == "none"
        assert legacy.dataset_meta().camera_extra == {}
    finally:
        legacy.close()
