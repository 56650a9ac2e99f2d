"""Output files a command is about to write: checked before the work starts, so a long run never ends on a
folder that cannot be written or on an earlier result that would be lost."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from skytwin.core.errors import DatasetError


def claim_output_files(paths: Iterable[str | Path | None], force: bool) -> list[Path]:
    """mkdir -p each file's folder; refuse (DatasetError naming the file) one that exists unless `force`, or a
    folder that cannot be written. None entries are skipped. Returns the paths checked."""
    checked = []
    for path in paths:
        if path is None:
            continue
        path = Path(path)
        if path.is_dir():
            raise DatasetError(f"{path}: is a folder, expected a file to write")
        if path.exists() and not force:
            raise DatasetError(f"{path}: already exists; pass --force to replace it")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise DatasetError(f"{path.parent}: cannot create the folder ({error.strerror or error})") from None
        if not os.access(path.parent, os.W_OK):
            raise DatasetError(f"{path.parent}: cannot write into the folder (permission denied)")
        checked.append(path)
    return checked


def sidecars(trajectory: str | Path | None, *suffixes: str) -> list[Path]:
    """`NAME.txt` → [`NAME<suffix>` …] (e.g. `.cov.csv`), the files written beside a trajectory."""
    if trajectory is None:
        return []
    p = Path(trajectory)
    return [p, *(p.with_name(p.stem + s) for s in suffixes)]
