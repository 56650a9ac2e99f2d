"""The output-folder marker `skytwin-output.json`: proof that skytwin made a folder, so it may replace it.

Every folder skytwin creates (datasets, `run` outputs, fusion/VIO/eval output folders) gets this file
first, before any other. `--force` and `run` replace only folders that carry it (or are empty), so a
mistyped `--out` never deletes a user's own data. The file holds {kind, version, command}; it is left
out of checksums, so a dataset's digest does not depend on the command line that made it.
"""

from __future__ import annotations

import json
import os
import shlex
import sys
from pathlib import Path

from skytwin.core.errors import DatasetError

MARKER_NAME = "skytwin-output.json"

_command: list[str] | None = None


def set_command(argv: list[str]) -> None:
    """Record the command line the marker reports (the CLI calls this once; tests may too)."""
    global _command
    _command = ["skytwin", *argv]


def current_command() -> str:
    """The recorded command line, or this process's argv when none was recorded (in-process use)."""
    argv = _command if _command is not None else [Path(sys.argv[0]).name, *sys.argv[1:]]
    return shlex.join(argv)


def marker_text(kind: str) -> str:
    """The marker's JSON text: what made the folder (`kind`, e.g. "dataset", "run"), version and command."""
    from skytwin import __version__

    return json.dumps({"kind": kind, "version": __version__, "command": current_command()}, indent=2) + "\n"


def write_marker(folder: str | Path, kind: str) -> Path:
    """Write the marker into `folder` (which must exist); DatasetError if it cannot be written."""
    path = Path(folder) / MARKER_NAME
    try:
        path.write_text(marker_text(kind), encoding="utf-8")
    except OSError as error:
        raise DatasetError(f"{path}: cannot write the output marker ({error.strerror})") from None
    return path


def has_marker(folder: str | Path) -> bool:
    """True if `folder` is a folder skytwin made (it carries a readable marker)."""
    path = Path(folder) / MARKER_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and "kind" in data


def check_replaceable(folder: str | Path, option: str = "--out") -> None:
    """Refuse to replace `folder` unless it is absent, empty, or carries the marker.

    Raises DatasetError naming the folder; call this before deleting or renaming over anything.
    """
    folder = Path(folder)
    if not (folder.exists() or folder.is_symlink()):
        return
    if folder.is_symlink() or not folder.is_dir():
        raise DatasetError(f"{option} {folder}: exists and is not a folder; refusing to replace it")
    try:
        empty = not any(folder.iterdir())
    except OSError as error:
        raise DatasetError(f"{option} {folder}: cannot list it ({error.strerror})") from None
    if not empty and not has_marker(folder):
        raise DatasetError(f"{option} {folder}: a non-empty folder without {MARKER_NAME}, so not a skytwin "
                           "output; refusing to replace it (move it away or pick another folder)")


def umask_mode(mode: int = 0o777) -> int:
    """`mode` filtered by the process umask (what a plain mkdir would give) — for folders made by mkdtemp."""
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


def make_output_dir(folder: str | Path, kind: str) -> Path:
    """mkdir -p `folder`; if this call created it, write the marker into it (a folder that existed is left
    as it was). Returns the folder; DatasetError if it cannot be made."""
    folder = Path(folder)
    existed = folder.is_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise DatasetError(f"{folder}: cannot create the folder ({error.strerror or error})") from None
    if not existed:
        write_marker(folder, kind)
    return folder
