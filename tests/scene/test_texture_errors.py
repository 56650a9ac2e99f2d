"""A texture name or cache folder a user can get wrong is a SkytwinError naming the value and its source."""

from __future__ import annotations

import pytest

from skytwin.core.errors import SkytwinError
from skytwin.scene import textures


def test_an_unknown_texture_names_the_value():
    with pytest.raises(SkytwinError, match=r"texture 'marble' \(asked of load_texture\): unknown; known: \[") as caught:
        textures.load_texture("marble", 0)
    assert isinstance(caught.value, KeyError)  # callers that caught KeyError still do
    assert "\n" not in str(caught.value) and not str(caught.value).startswith('"')


def test_an_unwritable_cache_names_the_folder_and_its_source(tmp_path, monkeypatch):
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the cache folder should be\n")
    monkeypatch.setenv("SKYTWIN_CACHE", str(blocker))
    with pytest.raises(SkytwinError, match=r"texture cache .*cache/textures.* \(from \$SKYTWIN_CACHE"):
        textures.load_texture("asphalt", 0)
