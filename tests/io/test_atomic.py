import pytest

from skytwin.core.errors import DatasetError, EvalError
from skytwin.io.atomic import write_text_atomic


def test_replaces_the_file_whole_and_leaves_no_temp_file(tmp_path):
    path = tmp_path / "metrics.json"
    path.write_text("old\n")
    write_text_atomic(path, "new\n")
    assert path.read_text() == "new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_a_failed_write_names_the_file_in_the_callers_error_and_keeps_the_old_one(tmp_path):
    with pytest.raises(EvalError, match="missing/metrics.json: cannot write"):
        write_text_atomic(tmp_path / "missing" / "metrics.json", "x", EvalError)
    target = tmp_path / "dir_in_the_way"
    target.mkdir()
    with pytest.raises(DatasetError, match="dir_in_the_way: cannot write"):
        write_text_atomic(target, "x")
    assert target.is_dir() and list(target.iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir_in_the_way"]
