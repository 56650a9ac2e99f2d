"""`manifest.json` of a batch folder: what was asked (the spec), what finished (with checksums), what failed,
and the timing of each run. Written atomically (temp file + fsync + rename) after every sequence, so a
crash loses at most the sequence in flight. One batch run at a time per folder (`BatchLock`).

    {"format": "skytwin-batch/1", "spec": {...}, "base_scenario": "default",
     "sequences": {"seq_00000": {"status": "finished", "index": 0, "seed": 1000, "duration_s": 3.0,
                                 "checksum": "sha256:…", "files": 137, "bytes": 31457280,
                                 "plan": {scenario, scene, effect_params, knobs, …},
                                 "timing": {"wall_s": …, "attempts": 1, "worker": "host:pid", …}},
                   "seq_00003": {"status": "failed", "attempts": 2, "error": "…", …}},
     "runs": [{"started_utc": …, "executor": "ray", "workers": 2, "generated": 3, "skipped": 1, …}]}

Everything but `timing` and `runs` is deterministic for a given spec.
"""

from __future__ import annotations

import fcntl
import json
from pathlib import Path
from typing import Any

from skytwin.core.errors import BatchError
from skytwin.io.atomic import write_text_atomic

MANIFEST_NAME = "manifest.json"
LOCK_NAME = ".batch.lock"
FORMAT = "skytwin-batch/1"


class Manifest:
    """The manifest's JSON document, loaded from and saved to `folder/manifest.json`."""

    def __init__(self, folder: Path, data: dict[str, Any]) -> None:
        self.folder = Path(folder)
        self.data = data

    @property
    def path(self) -> Path:
        return self.folder / MANIFEST_NAME

    @property
    def sequences(self) -> dict[str, dict[str, Any]]:
        return self.data["sequences"]

    @classmethod
    def load(cls, folder: str | Path) -> Manifest | None:
        """The folder's manifest, or None when there is none yet; BatchError when it is unreadable."""
        path = Path(folder) / MANIFEST_NAME
        if not path.exists():
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as error:
            raise BatchError(f"{path}: cannot read the manifest ({error})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(data.get("sequences"), dict):
            raise BatchError(f"{path}: not a {FORMAT} manifest")
        return cls(Path(folder), data)

    @classmethod
    def new(cls, folder: str | Path, spec: dict[str, Any], base_scenario: str) -> Manifest:
        return cls(Path(folder), {"format": FORMAT, "spec": spec, "base_scenario": base_scenario, "sequences": {},
                                  "runs": []})

    def finished(self, name: str) -> dict[str, Any] | None:
        record = self.sequences.get(name)
        return record if record is not None and record.get("status") == "finished" else None

    def save(self) -> None:
        """Write atomically: a temp file beside it, fsync, rename over the old one."""
        text = json.dumps(self.data, indent=1, sort_keys=False, allow_nan=False) + "\n"
        write_text_atomic(self.path, text, BatchError)


class BatchLock:
    """An exclusive advisory lock on `folder/.batch.lock` for the length of a run (BatchError if taken)."""

    def __init__(self, folder: str | Path) -> None:
        self.path = Path(folder) / LOCK_NAME
        self._handle = None

    def __enter__(self) -> BatchLock:
        try:
            self._handle = open(self.path, "a")
            fcntl.flock(self._handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._handle.close()
            raise BatchError(f"{self.path.parent}: another generate-batch run holds {self.path}") from None
        except OSError as error:
            raise BatchError(f"{self.path}: cannot lock ({error.strerror})") from None
        return self

    def __exit__(self, *exc) -> None:
        if self._handle is not None:
            fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()
            self._handle = None
