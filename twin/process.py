"""The ground twin in its own process: `skytwin twin serve --predictor mujoco --lockstep` on a local UDP port.

Started by the closed loop (`skytwin.flight.closed_loop`) with a fresh signing key shared by file; the vehicle
side talks to it through `skytwin.flight.stand_in.RemoteTwin`.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

from skytwin.core.errors import LinkError


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_twin_process(port: int, key_file: Path, log_path: Path, twin_options: Path | None = None
                       ) -> subprocess.Popen:
    """Start the twin server; returns once it says ready (LinkError naming its log otherwise)."""
    cmd = [sys.executable, "-m", "skytwin.app.cli", "twin", "serve", "--listen", f"udpin:127.0.0.1:{port}",
           "--predictor", "mujoco", "--lockstep", "--key", str(key_file), "--idle-exit", "60"]
    if twin_options is not None:
        cmd += ["--twin-options", str(twin_options)]
    err = open(log_path, "w")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, start_new_session=True)
    proc._skytwin_log = err  # type: ignore[attr-defined]
    line = proc.stdout.readline() if proc.stdout else ""
    if '"ready"' not in line:
        stop_process(proc)
        raise LinkError(f"the twin process did not start (see {log_path}): {line.strip() or 'no output'}")
    return proc


def stop_process(proc: subprocess.Popen) -> str:
    """Terminate (then kill) the process; returns what it still had on stdout."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    rest = proc.stdout.read() if proc.stdout else ""
    log_file = getattr(proc, "_skytwin_log", None)
    if log_file is not None:
        log_file.close()
    return rest


def last_json(text: str) -> dict:
    """The last line of `text` that parses as JSON (the twin server's closing summary), else {}."""
    for line in reversed(text.strip().splitlines()):
        try:
            return json.loads(line)
        except ValueError:
            continue
    return {}
