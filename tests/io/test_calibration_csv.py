"""The online calibration's CSV round-trips exactly, and a camera's sensor.yaml states its calibration prior."""

from __future__ import annotations

import numpy as np
import pytest

from skytwin.core.errors import ConfigError
from skytwin.io import calibration_csv
from skytwin.vio.options import camera_calibration_prior


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    t = np.array([1.05, 2.1, 3.15])
    values, sigmas = rng.normal(size=(3, 7)), rng.uniform(1e-4, 1e-2, (3, 7))
    path = calibration_csv.calibration_path(tmp_path / "vio.txt")
    assert path.name == "vio.calibration.csv"
    calibration_csv.write_calibration_csv(path, t, values, sigmas)
    assert path.read_text().splitlines()[0] == calibration_csv.CALIBRATION_HEADER
    t2, v2, s2 = calibration_csv.read_calibration_csv(path)
    assert np.allclose(t2, t, atol=1e-9) and (v2 == values).all() and (s2 == sigmas).all()


def test_no_solves_is_a_header_only_file(tmp_path):
    path = tmp_path / "x.calibration.csv"
    calibration_csv.write_calibration_csv(path, np.zeros(0), np.zeros((0, 7)), np.zeros((0, 7)))
    t, v, s = calibration_csv.read_calibration_csv(path)
    assert len(t) == 0 and v.shape == (0, 7) and s.shape == (0, 7)


def test_sensor_yaml_gives_the_shutter_and_the_time_shift():
    prior = camera_calibration_prior({"timeshift_cam_imu": -0.002, "shutter": "rolling", "line_delay_s": 3e-5}, "x")
    assert prior == {"written_timeshift_s": -0.002, "line_delay_s": 3e-5}
    assert camera_calibration_prior({"shutter": "global", "line_delay_s": 3e-5}, "x") == {}
    assert camera_calibration_prior({}, "x") == {}


@pytest.mark.parametrize("cam0, match", [
    ({"shutter": "rolling"}, "needs line_delay_s"),
    ({"shutter": "curtain"}, "shutter 'curtain'"),
    ({"timeshift_cam_imu": "soon"}, "timeshift_cam_imu 'soon'"),
])
def test_a_bad_sensor_yaml_names_its_key(cam0, match):
    with pytest.raises(ConfigError, match=match):
        camera_calibration_prior(cam0, "ds/cam0/sensor.yaml")
