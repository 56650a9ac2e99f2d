"""Rotor vibration in the IMU: tones at the rotor speeds, through the mount, the same batched or not."""

import numpy as np
import pytest

from skytwin.core.config import validate
from skytwin.core.scenario import Scenario, load_scenario
from skytwin.vehicle.sensors.vibration import RotorVibration, VibrationParams, mount_gain


def test_the_mount_isolates_above_its_corner():
    p = VibrationParams()
    assert mount_gain(np.array([1.0]), p)[0] == pytest.approx(1.0, abs=0.01)
    assert mount_gain(np.array([80.0]), p)[0] < 0.1  # the 1× tone at hover speed
    assert mount_gain(np.array([160.0]), p)[0] < mount_gain(np.array([80.0]), p)[0]


def test_tones_follow_the_rotor_speed_squared_and_alias_at_100_hz():
    t = np.arange(4000) / 100.0
    slow, fast = RotorVibration(np.random.default_rng(1)), RotorVibration(np.random.default_rng(1))
    a = slow.sample(t, np.full((len(t), 4), 40.0))
    b = fast.sample(t, np.full((len(t), 4), 80.0))
    gain = mount_gain(np.array([40.0, 80.0]), VibrationParams())
    ratio = b[:, 5].std() / a[:, 5].std()
    assert ratio == pytest.approx(4.0 * gain[1] / gain[0], rel=0.25)  # (80/40)² through the mount
    # 80 rev/s sampled at 100 Hz shows up at |80 − 100| = 20 Hz
    spectrum = np.abs(np.fft.rfft(b[:, 5]))
    freqs = np.fft.rfftfreq(len(t), 0.01)
    assert freqs[np.argmax(spectrum)] == pytest.approx(20.0, abs=0.1)


def test_batched_and_single_samples_agree():
    t = np.arange(300) / 100.0
    rotors = 70.0 + 10.0 * np.sin(np.outer(t, [1.0, 1.3, 0.7, 0.9]))
    whole = RotorVibration(np.random.default_rng(5)).sample(t, rotors)
    one = RotorVibration(np.random.default_rng(5))
    single = np.vstack([one.sample(t[k:k + 1], rotors[k:k + 1]) for k in range(len(t))])
    np.testing.assert_array_equal(whole, single)


def test_realism_switches_vibration_and_rate_random_walk():
    from skytwin.flight.rig import Rig

    data = load_scenario("hover").model_dump()
    on = Rig.build(validate(Scenario, data, "test"), scene=False)
    data.update(sensor_realism="off", calibration="perfect")
    off = Rig.build(validate(Scenario, data, "test"), scene=False)
    assert on.sensors.imu.vibration is not None and off.sensors.imu.vibration is None
    assert on.calibration.imu_true.gyro_random_walk > 0 and on.calibration.imu_true.accel_random_walk > 0
    assert off.calibration.imu_true.gyro_random_walk == 0.0
    assert on.online_imu().vibration is not None  # the closed loop's IMU shakes the same way
