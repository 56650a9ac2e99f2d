"""SIGTERM handled like Ctrl-C, so `kill`, a batch scheduler or a container stop clean up as Ctrl-C does.

Python's default for SIGTERM is to die at once, skipping every `finally`: the dataset writer's hidden
`.NAME.partial-*` folder and `run`'s `OUT.partial` are then never removed or marked. Raising
`Terminated` (a KeyboardInterrupt) in the main thread runs the same clean-up paths as Ctrl-C.
"""

from __future__ import annotations

import signal
import threading


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM; cleaned up like a Ctrl-C."""


def _raise_terminated(signum: int, frame) -> None:
    raise Terminated(f"signal {signum}")


def install_sigterm_handler() -> bool:
    """Make SIGTERM raise `Terminated` in the main thread; False (nothing done) outside the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return False
    signal.signal(signal.SIGTERM, _raise_terminated)
    return True
