"""SIGTERM is handled like Ctrl-C: no hidden `.NAME.partial-*` folder is left behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from skytwin.app.signals import Terminated, install_sigterm_handler


def test_sigterm_raises_terminated_in_the_main_thread():
    previous = signal.getsignal(signal.SIGTERM)
    try:
        assert install_sigterm_handler()
        with pytest.raises(KeyboardInterrupt) as caught:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)
        assert isinstance(caught.value, Terminated)
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_generate_killed_by_sigterm_leaves_no_partial_folder(tmp_path):
    out = tmp_path / "d"
    proc = subprocess.Popen([sys.executable, "-m", "skytwin.app.cli", "generate", "--scenario", "default", "--out",
                             str(out), "--duration", "120", "--no-camera", "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".d.partial-*")):
        assert proc.poll() is None and time.monotonic() < deadline, "generate never started writing"
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated (SIGTERM)" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == [], "a partial folder or output was left behind"
