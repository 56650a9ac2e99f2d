"""Checksums of a finished sequence folder: a `SHA256SUMS` file inside it (`sha256sum -c` format) and one
tree digest for the manifest.

The tree digest is the SHA-256 of the `SHA256SUMS` text, which lists every other file (sorted relative
POSIX paths), so it changes when any file's bytes, name, presence or absence change.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from skytwin.core.errors import BatchError
from skytwin.io.marker import MARKER_NAME

SUMS_NAME = "SHA256SUMS"
_CHUNK = 1 << 20  # bytes read at a time


@dataclass(frozen=True)
class TreeChecksum:
    """`digest` ("sha256:<hex>" of SHA256SUMS), the number of files it lists and their total size [bytes]."""

    digest: str
    files: int
    bytes: int


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def _listing(folder: Path) -> tuple[str, int, int]:
    skip = (SUMS_NAME, MARKER_NAME)  # the marker names the command line, which is not the data
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.relative_to(folder).as_posix() not in skip)
    lines, total = [], 0
    for path in files:
        lines.append(f"{file_sha256(path)}  {path.relative_to(folder).as_posix()}\n")
        total += path.stat().st_size
    return "".join(lines), len(files), total


def write_checksums(folder: str | Path) -> TreeChecksum:
    """Hash every file under `folder` into `folder/SHA256SUMS`; return the tree checksum."""
    folder = Path(folder)
    text, count, total = _listing(folder)
    (folder / SUMS_NAME).write_text(text, encoding="utf-8")
    return TreeChecksum("sha256:" + hashlib.sha256(text.encode()).hexdigest(), count, total)


def verify_checksums(folder: str | Path, expected_digest: str, full: bool = True) -> None:
    """Raise BatchError unless `folder` still matches `expected_digest`, naming the first differing file.

    `full` re-hashes every file; otherwise only SHA256SUMS itself and the listed files' presence are checked.
    """
    folder = Path(folder)
    sums = folder / SUMS_NAME
    if not sums.is_file():
        raise BatchError(f"{folder}: {SUMS_NAME} is missing; the folder is not a finished sequence")
    recorded = sums.read_text(encoding="utf-8")
    if "sha256:" + hashlib.sha256(recorded.encode()).hexdigest() != expected_digest:
        raise BatchError(f"{folder}: {SUMS_NAME} differs from the manifest's checksum {expected_digest}")
    if not full:
        names = [line.split("  ", 1)[1] for line in recorded.splitlines()]
        missing = [name for name in names if not (folder / name).is_file()]
        if missing:
            raise BatchError(f"{folder}: {len(missing)} file(s) missing, e.g. {missing[0]}")
        return
    actual, _, _ = _listing(folder)
    if actual != recorded:
        want = dict(reversed(line.split("  ", 1)) for line in recorded.splitlines())
        have = dict(reversed(line.split("  ", 1)) for line in actual.splitlines())
        bad = sorted(k for k in want.keys() | have.keys() if want.get(k) != have.get(k))
        raise BatchError(f"{folder}: {len(bad)} file(s) changed since the sequence was generated, e.g. {bad[0]}")
