"""Study specs: overrides validated by the scenario's model, errors naming the field path and the value."""

from __future__ import annotations

from pathlib import Path

import pytest

from skytwin.core.errors import ConfigError
from skytwin.study.spec import load_study_spec, plan_cells, study_spec_names


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    return path


def _plan(path: Path):
    spec, base, _ = load_study_spec(path)
    return plan_cells(spec, base)


def test_shipped_specs_plan() -> None:
    assert {"smoke", "paper-quick", "paper", "mismatch", "ground-range", "camera-faults"} <= set(study_spec_names())
    counts = {}
    for name in ("smoke", "paper-quick", "paper", "mismatch", "ground-range", "camera-faults"):
        spec, base, _ = load_study_spec(name)
        counts[name] = len(plan_cells(spec, base))
    assert counts == {"smoke": 2, "paper-quick": 10, "paper": 20, "mismatch": 21, "ground-range": 10,
                      "camera-faults": 10}
    mismatch = {c.label: c.scenario["gps"] for c in plan_cells(*load_study_spec("mismatch")[:2])}
    assert mismatch["tau10"]["bias_tau_s"] == 10 and mismatch["sigma-x2"]["reported_sigma_scale"] == 0.5
    smoke = plan_cells(*load_study_spec("smoke")[:2])
    assert [c.name for c in smoke] == ["default/seed_1000", "default/seed_1001"]
    assert smoke[0].flags.argv() == ["--duration", "10", "--dataset", "none"] and smoke[0].scenario["seed"] == 1000
    quick = plan_cells(*load_study_spec("paper-quick")[:2])
    assert quick[0].flags.dataset == "none"


def test_overrides_apply(tmp_path) -> None:
    cells = _plan(_spec(tmp_path, "name: t\nscenarios: [default]\nseeds: [1000]\noptions:\n"
                         "  twin_ekf.gate_p: 0.99\n  gps.bias_tau_s: 10\n  measurement: gps_vo_imu\n"))
    assert cells[0].scenario["twin_ekf"]["gate_p"] == 0.99
    assert cells[0].scenario["gps"]["bias_tau_s"] == 10
    assert cells[0].flags.measurement == "gps_vo_imu"


@pytest.mark.parametrize(("option", "names"), [
    ("gps.bias_tau_s: -1", ["gps.bias_tau_s", "-1"]),
    ("twin_ekf.gate_p: 2", ["twin_ekf.gate_p", "2"]),
    ("twin_ekf.nope: 1", ["twin_ekf.nope"]),
    ("gps.nope_m: 3", ["gps.nope_m", "3"]),
    ("pose_graph.gps_bias_tau_s: -2", ["pose_graph", "gps_bias_tau_s", "-2"]),
    ("vio.calibration.time_offset: perhaps", ["vio", "time_offset", "perhaps"]),
    ("gps_imu.nope: 1", ["gps_imu", "nope"]),
    ("seed.x: 1", ["seed.x", "seed"]),
    ("dataset: jpeg", ["dataset", "jpeg"]),
    ("duration: -5", ["duration", "-5"]),
])
def test_bad_override_names_the_field_and_value(tmp_path, option, names) -> None:
    path = _spec(tmp_path, f"name: t\nscenarios: [default]\nseeds: [1000]\noptions:\n  {option}\n")
    with pytest.raises(ConfigError) as info:
        _plan(path)
    for name in names:
        assert name in str(info.value), str(info.value)


def test_bad_spec_fields(tmp_path) -> None:
    with pytest.raises(ConfigError, match="max_attempts"):
        _plan(_spec(tmp_path, "name: t\nscenarios: [default]\nseeds: [1000]\nmax_attempts: 0\n"))
    with pytest.raises(ConfigError, match="colour"):
        _plan(_spec(tmp_path, "name: t\nscenarios: [default]\nseeds: [1000]\ncolour: red\n"))
    with pytest.raises(ConfigError, match="appears twice"):
        _plan(_spec(tmp_path, "name: t\nscenarios: [default, default]\nseeds: [1000]\n"))
    with pytest.raises(ConfigError, match="nosuch"):
        _plan(_spec(tmp_path, "name: t\nscenarios: [nosuch]\nseeds: [1000]\n"))
    with pytest.raises(ConfigError, match="no such study spec"):
        load_study_spec("nosuch-spec")


def test_labelled_entries_with_their_own_options(tmp_path) -> None:
    cells = _plan(_spec(tmp_path, "name: t\nseeds: [1000, 1001]\noptions: {twin_ekf.gate_p: 0.99}\nscenarios:\n"
                         "  - default\n  - {label: tight, scenario: default, options: {twin_ekf.gate_p: 0.9}}\n"))
    assert [c.name for c in cells] == ["default/seed_1000", "default/seed_1001", "tight/seed_1000",
                                       "tight/seed_1001"]
    assert cells[0].scenario["twin_ekf"]["gate_p"] == 0.99 and cells[2].scenario["twin_ekf"]["gate_p"] == 0.9
    assert cells[0].digest() != cells[2].digest() and cells[0].digest() == cells[0].model_copy().digest()
