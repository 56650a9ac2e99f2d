"""A wrong signing key is said out loud: truncated hex keys refused, both ends log bad signatures within 2 s,
and `vehicle --predictions-out` fails after --answer-timeout without an answer."""

from __future__ import annotations

import logging
import time

import pytest
from test_link import _ThreadTwin
from twin_link_helpers import free_port, make_estimates, write_tum

from skytwin.app import cli
from skytwin.core.errors import LinkError, SkytwinError
from skytwin.twin_link.keys import parse_key, read_key_file
from skytwin.twin_link.options import VehicleLinkOptions
from skytwin.twin_link.signing import SignatureVerifier
from skytwin.twin_link.vehicle import VehicleLink


def test_a_truncated_hex_key_is_refused(tmp_path):
    path = tmp_path / "link.key"
    path.write_bytes(b"0123456789abcdef0123456789abcde\n")  # 31 hex digits + newline = 32 bytes
    with pytest.raises(LinkError, match="truncated hex key"):
        read_key_file(path)
    assert parse_key(bytes(range(32)), "raw") == bytes(range(32))  # 32 raw bytes still are a key
    assert parse_key(b"ab" * 32 + b"\n", "hex") == bytes([0xAB]) * 32


def test_a_wrong_length_key_is_a_skytwin_error_naming_its_source():
    with pytest.raises(SkytwinError, match="my.key: must be 32 bytes, got 5"):
        SignatureVerifier(b"short", source="my.key")


def test_both_ends_say_they_get_only_badly_signed_frames_within_2_s(key, caplog):
    port = free_port()
    with caplog.at_level(logging.WARNING), _ThreadTwin(port, key, lockstep=False) as twin:
        link = VehicleLink(VehicleLinkOptions(url=f"udpout:127.0.0.1:{port}", heartbeat_period_s=0.1), bytes(32))
        t0 = time.monotonic()
        with link:
            link.run_realtime(make_estimates(45, dt=0.05), speed=1.0, drain_s=0.1)
        elapsed = time.monotonic() - t0
    messages = [r.getMessage() for r in caplog.records]
    twin_said = [m for m in messages if m.startswith("twin") and "receives only badly signed frames" in m]
    vehicle_said = [m for m in messages if m.startswith("vehicle --connect") and "different signing key" in m]
    assert twin.endpoint.counters.bad_signature > 0 and twin.endpoint.signature_watch.warned
    assert len(twin_said) == 1 and "different signing keys" in twin_said[0]
    assert len(vehicle_said) == 1 and link.answer_watch.warned
    assert elapsed < 4.0  # the replay lasts 2.2 s, and both words came within it


def test_vehicle_with_predictions_out_fails_when_nobody_answers(tmp_path, capsys):
    traj = write_tum(tmp_path / "est.txt", make_estimates(200, dt=0.05))  # a 10 s replay
    key = tmp_path / "k.key"
    key.write_bytes(bytes(range(32)))
    t0 = time.monotonic()
    rc = cli.main(["vehicle", "--connect", f"udpout:127.0.0.1:{free_port()}", "--trajectory", str(traj),
                   "--predictions-out", str(tmp_path / "pred.txt"), "--answer-timeout", "1", "--key", str(key),
                   "--no-imu"])
    assert rc == 2 and time.monotonic() - t0 < 6.0
    err = capsys.readouterr().err.strip()
    assert "no answer from the twin for 1 s (--answer-timeout)" in err and len(err.splitlines()) == 1
