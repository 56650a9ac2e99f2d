"""YAML that is not UTF-8, and options from flags, are one-line errors naming the file or flag."""

from __future__ import annotations

import pytest

from skytwin.app import cli
from skytwin.core.config import load_yaml, validate_flags
from skytwin.core.errors import ConfigError, DatasetError
from skytwin.io.sensor_yaml import read_yaml
from skytwin.twin_link.options import BridgeOptions

LATIN1 = b"name: x\ndescription: caf\xe9\n"


def test_load_yaml_refuses_non_utf8_naming_the_file(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_bytes(LATIN1)
    with pytest.raises(ConfigError, match=r"s\.yaml: not UTF-8 text \(byte 0xe9 at offset 24\)"):
        load_yaml(path)


def test_read_yaml_refuses_non_utf8_naming_the_file(tmp_path):
    path = tmp_path / "sensor.yaml"
    path.write_bytes(b"rate_hz: 200\ncomment: \xff\n")
    with pytest.raises(DatasetError, match=r"sensor\.yaml: not UTF-8 text"):
        read_yaml(path)


def test_a_yaml_syntax_error_is_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("a: [1, 2\nb: 3\n")
    with pytest.raises(ConfigError) as caught:
        load_yaml(path)
    assert "\n" not in str(caught.value) and "line" in str(caught.value)


def test_generate_with_a_latin1_scenario_exits_2(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_bytes(LATIN1)
    rc = cli.main(["generate", "--scenario", str(path), "--out", str(tmp_path / "o"), "--no-camera"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "s.yaml: not UTF-8" in err and len(err.splitlines()) == 1


def test_a_bad_flag_value_names_the_flag_on_one_line():
    with pytest.raises(ConfigError) as caught:
        validate_flags(BridgeOptions, {"url": "udpout:127.0.0.1:1", "rate_hz": 500.0}, {"rate_hz": "--rate"})
    text = str(caught.value)
    assert text.startswith("--rate 500.0: ") and "50" in text and "\n" not in text and "pydantic" not in text
