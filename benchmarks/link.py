"""Benchmark of the MAVLink link on loopback UDP, against stock pymavlink in the same run.

    .venv/bin/python benchmarks/link.py            # full: 20 s round trips ×3, then 200 Hz for 60 s
    .venv/bin/python benchmarks/link.py --quick    # a few seconds each, for a smoke test

1. Round trip at 50 Hz: one ODOMETRY out, the answer back, timed from send to receipt.
   - skytwin: `skytwin twin serve` in a subprocess (signing on, constant-velocity predictor), the
     vehicle side is `skytwin.twin_link.endpoint.MavEndpoint` (verify-first signing, framing, id filter);
   - stock pymavlink: plain `mavutil` on both ends (`recv_match` + `odometry_send`), unsigned and
     signed (`setup_signing`), with a stock echo server in a subprocess.
2. 200 Hz for 60 s: `VehicleLink` sends ODOMETRY + LOCAL_POSITION_NED + ATTITUDE_QUATERNION per estimate
   at 200 Hz to the twin subprocess; counts sent / received by the twin / predictions back, and samples
   both processes' RSS every 5 s (memory flat = no growth after warm-up).
Only 127.0.0.1 is used.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def stats_ms(samples: list[float]) -> dict:
    a = np.array(samples) * 1e3
    if not len(a):
        return {"n": 0}
    return {"n": int(len(a)), "median_ms": round(float(np.median(a)), 3),
            "p95_ms": round(float(np.percentile(a, 95)), 3), "max_ms": round(float(a.max()), 3)}


# -- stock pymavlink echo server (run as a subprocess of this script) --------------------------------------
def stock_echo(port: int, key_hex: str | None, seconds: float) -> None:
    from skytwin.twin_link.mav import mavutil  # sets MAVLINK20=1 first

    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    if key_hex:
        conn.setup_signing(bytes.fromhex(key_hex), sign_outgoing=True)
    print("ready", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = conn.recv_match(type="ODOMETRY", blocking=True, timeout=0.1)
        if msg is not None:
            conn.mav.odometry_send(msg.time_usec, 1, 12, msg.x, msg.y, msg.z, msg.q, msg.vx, msg.vy, msg.vz, 0, 0, 0,
                                   msg.pose_covariance, msg.velocity_covariance, 0, 0, 50)


def _start(cmd: list[str], env: dict) -> subprocess.Popen:
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = proc.stdout.readline()
    if "ready" not in line:
        proc.kill()
        raise RuntimeError(f"{cmd[:4]} did not start: {line!r} {proc.stderr.read()[-2000:]}")
    return proc


def _odometry(mavlink, k: int, usec: int):
    return mavlink.MAVLink_odometry_message(usec, 1, 12, 0.01 * k, 0.0, -3.0, [1.0, 0.0, 0.0, 0.0],
                                            0.5, 0.0, 0.0, 0.0, 0.0, 0.0, [0.04] + [0.0] * 20,
                                            [float("nan")] + [0.0] * 20, 0, 3, 90)


def roundtrip_skytwin(seconds: float, rate: float, key_file: Path, env: dict) -> dict:
    from skytwin.twin_link.endpoint import MavEndpoint, PeerId
    from skytwin.twin_link.keys import read_key_file
    from skytwin.twin_link.mav import mavlink

    port = free_port()
    twin = _start([sys.executable, "-m", "skytwin.app.cli", "twin", "serve", "--listen", f"udpin:127.0.0.1:{port}",
                   "--key", str(key_file), "--lockstep"], env)
    try:
        ep = MavEndpoint(f"udpout:127.0.0.1:{port}", 1, 1, read_key_file(key_file), peers=[PeerId(255, 190)]).open()
        rtts, sent_at = [], {}
        period, start = 1.0 / rate, time.perf_counter()
        n = int(seconds * rate)
        for k in range(n):
            target = start + k * period
            while (now := time.perf_counter()) < target:
                for msg in ep.poll(min(target - now, 0.005)):
                    if msg.get_type() == "ODOMETRY" and msg.time_usec in sent_at:
                        rtts.append(time.perf_counter() - sent_at.pop(msg.time_usec))
            usec = int(round((1.0 + k * period) * 1e6))
            msg = _odometry(mavlink, k, usec)
            sent_at[usec] = time.perf_counter()
            ep.send(msg)
        end = time.perf_counter() + 0.5
        while time.perf_counter() < end and sent_at:
            for msg in ep.poll(0.01):
                if msg.get_type() == "ODOMETRY" and msg.time_usec in sent_at:
                    rtts.append(time.perf_counter() - sent_at.pop(msg.time_usec))
        ep.close()
        return {**stats_ms(rtts), "sent": n, "lost": len(sent_at), "rejected": ep.counters.rejected}
    finally:
        twin.terminate()
        twin.communicate(timeout=20)


def roundtrip_stock(seconds: float, rate: float, key: bytes | None, env: dict) -> dict:
    from skytwin.twin_link.mav import mavutil

    port = free_port()
    echo = _start([sys.executable, __file__, "--stock-echo", str(port), "--echo-seconds", str(seconds + 5),
                   *(["--echo-key", key.hex()] if key else [])], env)
    try:
        conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
        if key:
            conn.setup_signing(key, sign_outgoing=True)
        rtts, sent_at = [], {}
        period, start = 1.0 / rate, time.perf_counter()
        n = int(seconds * rate)

        def drain(timeout):
            msg = conn.recv_match(type="ODOMETRY", blocking=timeout > 0, timeout=timeout)
            while msg is not None:
                if msg.time_usec in sent_at:
                    rtts.append(time.perf_counter() - sent_at.pop(msg.time_usec))
                msg = conn.recv_match(type="ODOMETRY", blocking=False)

        for k in range(n):
            target = start + k * period
            while (now := time.perf_counter()) < target:
                drain(min(target - now, 0.005))
            usec = int(round((1.0 + k * period) * 1e6))
            msg = _odometry(mavutil.mavlink, k, usec)
            sent_at[usec] = time.perf_counter()
            conn.mav.send(msg)
        end = time.perf_counter() + 0.5
        while time.perf_counter() < end and sent_at:
            drain(0.01)
        conn.close()
        return {**stats_ms(rtts), "sent": n, "lost": len(sent_at)}
    finally:
        echo.terminate()
        echo.communicate(timeout=20)


def sustained(seconds: float, rate: float, key_file: Path, env: dict) -> dict:
    from skytwin.core.measurements import PoseEstimate
    from skytwin.twin_link.keys import read_key_file
    from skytwin.twin_link.options import VehicleLinkOptions
    from skytwin.twin_link.vehicle import VehicleLink

    port = free_port()
    twin = _start([sys.executable, "-m", "skytwin.app.cli", "twin", "serve", "--listen", f"udpin:127.0.0.1:{port}",
                   "--key", str(key_file)], env)
    n = int(seconds * rate)
    memory = []
    cov = np.diag([0.04, 0.04, 0.09, 1e-4, 1e-4, 4e-4])
    estimates = (PoseEstimate(t=k / rate, position_world=[0.5 * k / rate, 0.0, 3.0], quat_wxyz=[1.0, 0.0, 0.0, 0.0],
                              covariance=cov) for k in range(n))
    link = VehicleLink(VehicleLinkOptions(url=f"udpout:127.0.0.1:{port}", max_predictions=1000),
                       read_key_file(key_file))
    predictions = 0
    late = np.zeros(n)  # preallocated, so the vehicle's RSS measures the link, not this list

    def count(p):
        nonlocal predictions
        predictions += 1

    link.on_prediction = count
    next_sample = time.monotonic()
    wall0 = time.monotonic()
    try:
        with link:
            def paced():
                nonlocal next_sample
                for k, e in enumerate(estimates):
                    if time.monotonic() >= next_sample:
                        memory.append({"t_s": round(time.monotonic() - wall0, 1),
                                       "twin_rss_mb": round(rss_mb(twin.pid), 1),
                                       "vehicle_rss_mb": round(rss_mb(os.getpid()), 1)})
                        next_sample += 5.0
                    late[k] = (time.monotonic() - wall0) - k / rate
                    yield e
            link.run_realtime(paced(), speed=1.0, drain_s=1.0)
    finally:
        twin.terminate()
        out, err = twin.communicate(timeout=30)
    summary = json.loads(out.strip().splitlines()[-1])
    memory.append({"t_s": round(time.monotonic() - wall0, 1), "twin_rss_mb": None,
                   "vehicle_rss_mb": round(rss_mb(os.getpid()), 1)})
    return {"rate_hz": rate, "seconds": seconds, "sent_estimates": link.sent_estimates,
            "twin_received_estimates": summary["stats"]["estimates"], "predictions_back": predictions,
            "lost_to_twin": link.sent_estimates - summary["stats"]["estimates"],
            "lost_back": summary["stats"]["estimates"] - predictions - link.no_prediction,
            "twin_rejected": summary["counters"]["rejected"], "vehicle_rejected": link.endpoint.counters.rejected,
            "send_lag_p99_ms": round(float(np.percentile(late, 99)) * 1e3, 2), "memory": memory}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--stock-echo", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--echo-key", help=argparse.SUPPRESS)
    parser.add_argument("--echo-seconds", type=float, default=30, help=argparse.SUPPRESS)
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    if args.stock_echo:
        stock_echo(args.stock_echo, args.echo_key, args.echo_seconds)
        return 0
    rt_s, sus_s = (3.0, 5.0) if args.quick else (20.0, 60.0)
    with tempfile.TemporaryDirectory() as tmp:
        key = os.urandom(32)
        key_file = Path(tmp) / "link.key"
        key_file.write_bytes(key)
        key_file.chmod(0o600)
        env = dict(os.environ, HOME=tmp)
        env.pop("SKYTWIN_LINK_KEY", None)
        results = {"cores": os.cpu_count(), "loadavg_at_start": os.getloadavg()}
        results["roundtrip_50hz_skytwin_signed"] = roundtrip_skytwin(rt_s, 50.0, key_file, env)
        results["roundtrip_50hz_stock_pymavlink_unsigned"] = roundtrip_stock(rt_s, 50.0, None, env)
        results["roundtrip_50hz_stock_pymavlink_signed"] = roundtrip_stock(rt_s, 50.0, key, env)
        results["sustained_200hz"] = sustained(sus_s, 200.0, key_file, env)
        results["loadavg_at_end"] = os.getloadavg()
    print(json.dumps(results, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
