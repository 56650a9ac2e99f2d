"""Batch spec validation and per-sequence variation plans (no simulation: fast)."""

import pytest
import yaml

from skytwin.batch.spec import BatchSpec, batch_spec_names, load_batch_spec
from skytwin.batch.sun import lighting_for_elevation, sun_position
from skytwin.batch.variation import IMU_GRADES, plan_sequence
from skytwin.core.errors import ConfigError
from skytwin.core.scenario import load_scenario
from skytwin.scene.lighting import Lighting

ALL_KNOBS = {k: {} for k in ("time_of_day", "appearance", "layout", "wind", "vehicle", "gps", "imu", "camera",
                             "trajectory")}


def _spec(**overrides) -> BatchSpec:
    data = {"name": "t", "count": 4, "base_seed": 1000, "duration_s": 3.0, "variation": ALL_KNOBS} | overrides
    return BatchSpec.model_validate(data)


def _write(tmp_path, data) -> str:
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_example_spec_is_shipped_and_plans():
    assert "example" in batch_spec_names()
    spec, _ = load_batch_spec("example")
    base = load_scenario(spec.base_scenario)
    plans = [plan_sequence(spec, base, i) for i in range(spec.count)]
    assert [p.seed for p in plans] == list(range(1000, 1000 + spec.count))
    assert len({p.scene.layout_seed for p in plans}) == spec.count  # placement differs per sequence
    assert {p.scenario.wind.enabled for p in plans} == {True}  # honesty rules: wind stays on


@pytest.mark.parametrize(("patch", "path", "value"), [
    ({"variation": {"wind": {"mean_speed_m_s": [5.0, 1.0]}}}, "variation.wind.mean_speed_m_s", "5.0, 1.0"),
    ({"variation": {"imu": {"grades": ["navigation"]}}}, "variation.imu.grades.0", "navigation"),
    ({"variation": {"wnd": {}}}, "variation.wnd", "{}"),
    ({"count": 0}, "count", "0"),
    ({"variation": {"time_of_day": {"hour": [5.0, 25.0]}}}, "variation.time_of_day.hour", "25.0"),
    ({"variation": {"trajectory": {"speed_m_s": [1.0, 40.0]}}}, "variation.trajectory.speed_m_s", "40.0"),
])
def test_bad_spec_names_field_path_and_value(tmp_path, patch, path, value):
    data = {"name": "bad", "count": 2} | patch
    with pytest.raises(ConfigError) as info:
        load_batch_spec(_write(tmp_path, data))
    message = str(info.value)
    assert path in message and value in message, message


def test_unknown_base_scenario_is_a_clear_error(tmp_path):
    from skytwin.batch.runner import generate_batch

    with pytest.raises(ConfigError, match="no-such-scenario"):
        generate_batch(_write(tmp_path, {"name": "x", "count": 1, "base_scenario": "no-such-scenario"}),
                       tmp_path / "out", progress=False)


def test_same_spec_same_plans_and_count_independent():
    base = load_scenario("default")
    a = [plan_sequence(_spec(), base, i).model_dump(mode="json") for i in range(4)]
    b = [plan_sequence(_spec(count=9), base, i).model_dump(mode="json") for i in range(4)]
    assert a == b  # growing `count` does not change existing sequences
    assert len({str(p["scenario"]) for p in a}) == 4


def test_knobs_draw_from_their_own_streams():
    base = load_scenario("default")
    full = plan_sequence(_spec(), base, 2)
    wind_only = plan_sequence(_spec(variation={"wind": {}}), base, 2)
    assert wind_only.scenario.wind == full.scenario.wind  # other knobs on or off: same wind draw
    assert wind_only.scenario.imu == base.imu and wind_only.scenario.gps == base.gps
    assert wind_only.scene.sun_elevation_deg == 48.0 and wind_only.effect_params == {}


def test_no_variation_keeps_the_base_scenario():
    base = load_scenario("default")
    plan = plan_sequence(_spec(variation={}), base, 0)
    expected = base.model_dump() | {"name": "t-00000", "seed": 1000, "duration_s": 3.0}
    assert plan.scenario.model_dump() == expected
    assert plan.scene.layout_seed == plan.scene.texture_seed == base.scene.seed and plan.scene.tint is None


def test_drawn_values_respect_the_ranges():
    base = load_scenario("default")
    spec = _spec(count=40, variation={"gps": {"faults": ["ramp_step", "outage"]}, "imu": {}, "trajectory": {}})
    grades, patterns = set(), set()
    for i in range(spec.count):
        p = plan_sequence(spec, base, i)
        gps = p.scenario.gps
        assert 1.0 <= gps.horizontal_sigma_m <= 4.0 and 8 <= gps.num_satellites <= 20
        for window in [*gps.faults, *gps.outages]:
            assert 0.0 <= window.t_start_s < window.t_end_s <= 3.0 + 1e-6
        low, high = p.scenario.trajectory.altitude_m
        assert 3.0 <= low <= 5.0 and low <= high <= low + 3.0
        grades.add(p.knobs["imu"]["grade"])
        patterns.add(p.knobs["gps"]["faults"])
        if p.knobs["imu"]["grade"] == "tactical":
            assert p.scenario.imu.gyro_noise_density == IMU_GRADES["tactical"]["gyro_noise_density"]
    assert grades == {"consumer", "tactical"} and patterns == {"ramp_step", "outage"}


def test_sun_position_and_colour():
    az, el = sun_position(47.38, 172, 12.0)  # Zürich, summer solstice, solar noon
    assert az == pytest.approx(180.0, abs=0.5) and el == pytest.approx(90 - 47.38 + 23.44, abs=0.5)
    az, _ = sun_position(47.38, 172, 8.0)
    assert 60 < az < 120  # morning sun in the east
    default, low = lighting_for_elevation(48.0), lighting_for_elevation(8.0)
    assert default.sun_rgb == pytest.approx(Lighting().sun_rgb) and default.sun_weight == pytest.approx(0.55)
    assert low.sun_rgb[2] < default.sun_rgb[2] and low.sun_weight < default.sun_weight  # redder and dimmer
