"""Output folders carry skytwin-output.json, written first; --force and `run` replace only folders that carry it;
datasets follow the umask."""

from __future__ import annotations

import json
import os
import stat

import pytest

from skytwin.app import cli
from skytwin.core.errors import DatasetError
from skytwin.core.scenario import load_scenario
from skytwin.flight.run import _check_writable
from skytwin.io.marker import MARKER_NAME, check_replaceable, has_marker
from skytwin.io.writer import DatasetMeta, DatasetWriter


def test_generate_force_keeps_a_foreign_folder_and_replaces_its_own(tmp_path, capsys):
    foreign = tmp_path / "x"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep\n")
    argv = ["generate", "--scenario", "default", "--duration", "2", "--no-camera", "--no-progress", "--force"]
    assert cli.main([*argv, "--out", str(foreign)]) == 2
    assert (foreign / "notes.txt").read_text() == "keep\n"
    assert "not a skytwin output" in capsys.readouterr().err

    own = tmp_path / "own"
    assert cli.main([*argv, "--out", str(own)]) == 0
    marker = json.loads((own / MARKER_NAME).read_text())
    assert marker["kind"] == "dataset" and marker["command"].startswith("skytwin generate") and marker["version"]
    (own / "mav0" / "extra.txt").write_text("made by skytwin's folder\n")
    assert cli.main([*argv, "--out", str(own)]) == 0  # its own output is replaced
    assert not (own / "mav0" / "extra.txt").exists() and has_marker(own)


def test_the_marker_is_the_first_file_in_a_partial_dataset(tmp_path):
    scenario = load_scenario("default").with_overrides(duration_s=1.0)
    writer = DatasetWriter(tmp_path / "d", DatasetMeta.from_scenario(scenario, {}, None, None))
    try:
        assert (writer._tmp / MARKER_NAME).is_file()
        assert json.loads((writer._tmp / MARKER_NAME).read_text())["kind"] == "dataset"
    finally:
        writer.abort()


def test_run_replaces_only_marked_folders(tmp_path, make_dataset):
    evaluated = tmp_path / "evaluated"
    evaluated.mkdir()
    (evaluated / "metrics.json").write_text("{}\n")  # e.g. `eval --out DIR/metrics.json`
    (evaluated / "notes.txt").write_text("mine\n")
    with pytest.raises(DatasetError, match="not a skytwin output"):
        _check_writable(evaluated)
    (tmp_path / "empty").mkdir()
    _check_writable(tmp_path / "empty")
    marked = make_dataset(tmp_path / "marked", duration_s=0.5)
    _check_writable(marked)
    check_replaceable(tmp_path / "absent")


def test_datasets_follow_the_umask(tmp_path, make_dataset):
    old = os.umask(0o022)
    try:
        out = make_dataset(tmp_path / "d", duration_s=0.5)
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o755
    assert stat.S_IMODE((out / "mav0" / "imu0").stat().st_mode) == 0o755
    assert stat.S_IMODE((out / "mav0" / "imu0" / "data.csv").stat().st_mode) == 0o644
