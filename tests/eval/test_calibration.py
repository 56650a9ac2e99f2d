"""The VIO calibration's errors against the rig's truth, on a dataset the generator wrote (1 s, seed 1001)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from skytwin.core.scenario import load_scenario
from skytwin.eval.calibration import calibration_errors
from skytwin.flight.generate import generate
from skytwin.io.euroc import EurocReader


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    scenario = load_scenario("default").with_overrides(duration_s=1.0, seed=1001)
    return generate(scenario, tmp_path_factory.mktemp("cal") / "ds", progress=False).out


def _rows(shift_s: float, T) -> np.ndarray:
    T = np.asarray(T["data"], float).reshape(4, 4)
    return np.array([[shift_s, *Rotation.from_matrix(T[:3, :3]).as_rotvec(), *T[:3, 3]]])


def test_prior_errors_are_the_written_calibration_against_the_truth(dataset):
    truth = yaml.safe_load((dataset / "truth" / "calibration.yaml").read_text())["cam0"]
    written = EurocReader(dataset).sensor_yaml("cam0")
    errors = calibration_errors(dataset, np.zeros(0), np.zeros((0, 7)), np.zeros((0, 7)))
    assert set(errors) == {"prior"}
    assert errors["prior"]["time_offset_ms"] == pytest.approx(
        1e3 * (written["timeshift_cam_imu"] - truth["timeshift_cam_imu"]))
    assert 0.05 < errors["prior"]["rotation_deg"] < 5.0  # the seed's mount error is drawn, never zero


def test_an_estimate_at_the_truth_scores_zero_and_one_at_the_prior_scores_the_prior(dataset):
    truth = yaml.safe_load((dataset / "truth" / "calibration.yaml").read_text())["cam0"]
    written = EurocReader(dataset).sensor_yaml("cam0")
    t = np.array([0.0, 10.0, 40.0])
    values = np.vstack([_rows(written["timeshift_cam_imu"], written["T_BS"]),
                        _rows(written["timeshift_cam_imu"], written["T_BS"]),
                        _rows(truth["timeshift_cam_imu"], truth["T_BS"])])
    sigmas = np.full((3, 7), 1e-3)
    errors = calibration_errors(dataset, t, values, sigmas)
    assert errors["at_30s"]["t_s"] == 40.0 and errors["final"]["t_s"] == 40.0
    assert errors["final"]["time_offset_ms"] == pytest.approx(0.0, abs=1e-9)
    assert errors["final"]["rotation_deg"] == pytest.approx(0.0, abs=1e-6)
    assert errors["final"]["time_offset_sigma_ms"] == pytest.approx(1.0)
    early = calibration_errors(dataset, t[:2], values[:2], sigmas[:2])
    assert "at_30s" not in early
    assert early["final"]["rotation_deg"] == pytest.approx(errors["prior"]["rotation_deg"])
