"""One scenario schema for every verb (twin_ekf included); fault windows outside the flight and an over-long
--duration are warned about, and refused with --strict."""

from __future__ import annotations

import logging

import pytest

from skytwin.app import cli
from skytwin.core.errors import ConfigError
from skytwin.core.mission_checks import check_mission, mission_problems
from skytwin.core.scenario import load_scenario


def test_an_unknown_twin_ekf_key_is_refused_when_loading(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: s\ntwin_ekf:\n  q_bogus_sigma: 1.0\n")
    with pytest.raises(ConfigError, match=r"s\.yaml: .*twin_ekf.*q_bogus_sigma"):
        load_scenario(path)
    path.write_text("name: s\ntwin_ekf:\n  q_position_sigma_m: -1.0\n")
    with pytest.raises(ConfigError, match="q_position_sigma_m"):
        load_scenario(path)
    path.write_text("name: s\ntwin_ekf:\n  q_position_sigma_m: 0.05\n")
    assert load_scenario(path).twin_ekf == {"q_position_sigma_m": 0.05}


def test_generate_refuses_an_unknown_twin_ekf_key(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text("name: s\ntwin_ekf:\n  q_bogus_sigma: 1.0\n")
    rc = cli.main(["generate", "--scenario", str(path), "--out", str(tmp_path / "o"), "--no-camera", "--duration", "1"])
    assert rc == 2 and "q_bogus_sigma" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_windows_outside_the_flight_and_a_long_duration_are_named():
    scenario = load_scenario("default")  # faults at 15-45 s and 75-105 s, 125 s
    assert mission_problems(scenario, None, "default") == []
    short = mission_problems(scenario, 30.0, "default")
    assert len(short) == 2 and "partly outside" in short[0] and "[15, 45]" in short[0] and "outside" in short[1]
    long = mission_problems(scenario, 200.0, "default")
    assert len(long) == 1 and "--duration 200 s is longer than default's mission of 125 s" in long[0]


def test_check_mission_warns_or_refuses(caplog):
    scenario = load_scenario("default")
    with caplog.at_level(logging.WARNING):
        assert len(check_mission(scenario, 30.0, "scenario 'default'")) == 2
    assert sum("lies" in r.getMessage() for r in caplog.records) == 2
    with pytest.raises(ConfigError, match=r"gps.faults\[0\].*\(--strict\); and 1 more"):
        check_mission(scenario, 30.0, "scenario 'default'", strict=True)


def test_generate_strict_refuses_a_fault_outside_the_flight(tmp_path, capsys):
    rc = cli.main(["generate", "--scenario", "default", "--out", str(tmp_path / "o"), "--no-camera", "--duration", "10",
                   "--strict", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "gps.faults[0] [15, 45] s lies outside the flight [0, 10] s" in err
    assert not (tmp_path / "o").exists()


def test_run_strict_refuses_a_duration_longer_than_the_mission(tmp_path, capsys):
    rc = cli.main(["run", "--scenario", "default", "--out", str(tmp_path / "o"), "--duration", "500", "--strict",
                   "--no-progress"])
    assert rc == 2 and "--duration 500 s is longer than" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
