"""Shared test set-up: every test leaves the process's SIGTERM handler as it found it.

`skytwin.app.cli.main` installs its own SIGTERM handler (a terminated command exits cleanly); tests that call
the CLI in-process would otherwise leave it behind for pytest and the tests after them.
"""

from __future__ import annotations

import signal

import pytest


@pytest.fixture(autouse=True)
def _restore_sigterm_handler():
    handler = signal.getsignal(signal.SIGTERM)
    yield
    signal.signal(signal.SIGTERM, handler)
