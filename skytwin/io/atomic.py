"""Atomic single-file writes: a reader sees the old file or the whole new one, never half of it."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from skytwin.core.errors import DatasetError, SkytwinError


def write_text_atomic(path: str | Path, text: str, error: type[SkytwinError] = DatasetError) -> None:
    """Write `text` (UTF-8) to a temp file beside `path`, fsync it and rename it over `path`.

    A failure leaves `path` as it was and raises `error` naming the file and the OS's reason."""
    write_bytes_atomic(path, text.encode("utf-8"), error)


def write_bytes_atomic(path: str | Path, data: bytes, error: type[SkytwinError] = DatasetError) -> None:
    """`write_text_atomic` for bytes."""
    path = Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as reason:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise error(f"{path}: cannot write ({reason.strerror})") from None
