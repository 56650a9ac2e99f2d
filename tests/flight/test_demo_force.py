"""`demo --force` replaces only a folder skytwin made, like `generate --force`."""

from __future__ import annotations

import pytest

from skytwin.core.errors import SkytwinError
from skytwin.flight.demo import run_demo


def test_demo_force_keeps_a_foreign_folder(tmp_path):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep\n")
    with pytest.raises(SkytwinError, match="not a skytwin output"):
        run_demo(foreign, frames=2, force=True)
    assert (foreign / "notes.txt").read_text() == "keep\n"
