"""A scenario's estimator sections (`vio`, `pose_graph`, `gps_imu`, `twin`): checked before anything flies, merged
over the closed loop's own settings, and carried in truth/scenario.yaml only when set."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from skytwin.core.config import validate
from skytwin.core.errors import ConfigError
from skytwin.core.scenario import Scenario, load_scenario, scenario_from_truth
from skytwin.flight.closed_loop import check_estimator_options, gps_imu_options, pose_graph_options, vio_config
from skytwin.flight.rig import Rig


def _scenario(**sections) -> Scenario:
    data = load_scenario("default").model_dump()
    data.update(sections)
    return validate(Scenario, data, "test")


@pytest.mark.parametrize("sections, names", [
    ({"pose_graph": {"gps_bias_tau_s": -1}}, ("pose_graph", "gps_bias_tau_s", "-1")),
    ({"pose_graph": {"no_such_option": 1}}, ("pose_graph", "no_such_option")),
    ({"gps_imu": {"gps_bias_tau_s": "soon"}}, ("gps_imu", "gps_bias_tau_s", "soon")),
    ({"vio": {"calibration": {"time_offset": "maybe"}}}, ("vio", "calibration", "time_offset", "maybe")),
    ({"twin": {"trim_to_attitude": "sometimes"}}, ("twin", "trim_to_attitude", "sometimes")),
])
def test_a_bad_estimator_option_names_its_section_field_and_value(sections, names):
    with pytest.raises(ConfigError) as error:
        check_estimator_options(_scenario(**sections))
    message = str(error.value)
    assert "\n" not in message
    for name in names:
        assert name in message


def test_the_sections_reach_the_estimators_over_the_loops_own_settings():
    scenario = _scenario(pose_graph={"gps_bias_tau_s": 10.0}, gps_imu={"gps_bias_tau_s": 30.0},
                         vio={"calibration": {"time_offset": True}})
    check_estimator_options(scenario)
    graph = pose_graph_options(scenario)
    assert graph.gps_bias_tau_s == 10.0 and graph.takeoff_height_m is not None  # the launch pad stays
    assert gps_imu_options(scenario).gps_bias_tau_s == 30.0
    rig = Rig.build(scenario, scene=False)
    config = vio_config(rig)
    assert config.calibration.time_offset and not config.calibration.extrinsic_rotation
    # what the rig's written calibration says stays (one level merged, not replaced)
    assert config.imu.accelerometer_noise_density == rig.written_imu_noise()["accelerometer_noise_density"]
    assert config.T_body_camera == rig.T_body_camera.tolist()
    assert not vio_config(Rig.build(_scenario(), scene=False)).calibration.time_offset
    assert pose_graph_options(_scenario()).gps_bias_tau_s != 10.0


def test_truth_carries_a_section_only_when_it_is_set():
    plain, tuned = _scenario(), _scenario(pose_graph={"gps_bias_tau_s": 10.0})
    assert "pose_graph" not in plain.truth_dump() and "vio" not in plain.truth_dump()
    assert tuned.truth_dump()["pose_graph"] == {"gps_bias_tau_s": 10.0}
    assert scenario_from_truth(tuned.truth_dump(), "test") == tuned
    assert scenario_from_truth(plain.truth_dump(), "test") == plain


def test_run_refuses_a_bad_section_before_flying(tmp_path):
    data = load_scenario("default").model_dump(mode="json")
    data["pose_graph"] = {"gps_bias_tau_s": 0}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    result = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "run", "--scenario", str(path), "--out",
                             str(tmp_path / "out"), "--no-progress"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "pose_graph" in result.stderr and "gps_bias_tau_s" in result.stderr
    assert not (tmp_path / "out").exists()


def test_the_twin_section_reaches_the_twin_process_and_the_vehicle_side(tmp_path):
    from skytwin.flight.closed_loop import LoopOptions, _TwinProcess, twin_options

    scenario = _scenario(twin={"trim_to_attitude": True})
    assert twin_options(scenario).trim_to_attitude and not twin_options(_scenario()).trim_to_attitude
    holder = _TwinProcess(LoopOptions(), tmp_path, 100.0, twin_options(scenario))
    try:
        assert holder.twin.options.trim_to_attitude  # the vehicle side reproduces the twin's re-syncs with them
        written = yaml.safe_load((tmp_path / "twin_options.yaml").read_text())
        assert written["trim_to_attitude"] is True and "--twin-options" in holder.proc.args
    finally:
        holder.stop({})
    plain = _TwinProcess(LoopOptions(), tmp_path / "plain", 100.0, twin_options(_scenario()))
    try:
        assert "--twin-options" not in plain.proc.args  # defaults: the process is started as before
    finally:
        plain.stop({})
