"""Single-file outputs (`vio`, `fuse`, `twin-fuse`, `eval`) are checked before the work starts."""

from __future__ import annotations

import pytest

from skytwin.app import cli
from skytwin.core.errors import DatasetError
from skytwin.io.output_files import claim_output_files, sidecars


def test_missing_folders_are_made_and_existing_files_kept(tmp_path):
    target = tmp_path / "a" / "b" / "vio.txt"
    assert claim_output_files([target, None], force=False) == [target]
    assert target.parent.is_dir() and not target.exists()
    target.write_text("earlier result\n")
    with pytest.raises(DatasetError, match=r"vio\.txt: already exists; pass --force"):
        claim_output_files([target], force=False)
    assert claim_output_files([target], force=True) == [target]
    assert target.read_text() == "earlier result\n"  # claiming never writes


def test_a_folder_in_place_of_a_file_is_refused(tmp_path):
    with pytest.raises(DatasetError, match="is a folder"):
        claim_output_files([tmp_path], force=True)


def test_sidecars_follow_the_stem(tmp_path):
    assert [p.name for p in sidecars(tmp_path / "x.txt", ".cov.csv")] == ["x.txt", "x.cov.csv"]
    assert sidecars(None, ".cov.csv") == []


@pytest.mark.parametrize("verb", ["vio", "fuse", "twin-fuse", "eval"])
def test_the_cli_refuses_to_replace_an_earlier_output_before_reading_anything(verb, tmp_path, capsys):
    out = tmp_path / "out.txt"
    cov = tmp_path / "out.cov.csv"
    cov.write_text("earlier\n")  # a sidecar counts: it belongs to the earlier result
    missing = str(tmp_path / "no_such_dataset")
    argv = {"vio": ["vio", missing, "--out", str(out), "--no-progress"],
            "fuse": ["fuse", missing, "--mode", "gps_imu", "--out", str(out)],
            "twin-fuse": ["twin-fuse", "--dataset", missing, "--measurement", missing, "--out", str(out)],
            "eval": ["eval", missing, missing, "--out", str(cov)]}[verb]
    rc = cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "out.cov.csv: already exists; pass --force" in err  # named before the missing dataset is noticed
    assert cov.read_text() == "earlier\n"
