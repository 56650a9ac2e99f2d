"""MAVLink 2 signing: keys, rejection counters, and the timestamp lock-out attack on stock pymavlink."""

from __future__ import annotations

import logging
import stat

import pytest

from skytwin.core.errors import LinkError
from skytwin.twin_link import keys
from skytwin.twin_link.endpoint import MavEndpoint, PeerId
from skytwin.twin_link.mav import mavlink
from skytwin.twin_link.signing import signing_timestamp_now


def _packer(key: bytes | None, system: int = 1, component: int = 1, timestamp: int | None = None, link_id: int = 0):
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = signing_timestamp_now() if timestamp is None else timestamp
    return mav


def _hb():
    return mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3)


def _receiver(key: bytes | None, peers=None) -> MavEndpoint:
    return MavEndpoint("udpin:127.0.0.1:0", 255, 190, key, peers=peers)  # never opened: fed bytes directly


def test_signed_frames_pass_and_the_rest_are_counted(key):
    rx = _receiver(key)
    good = _packer(key)
    assert len(rx.accept(_hb().pack(good))) == 1
    assert rx.accept(_hb().pack(_packer(None))) == []  # unsigned
    assert rx.accept(_hb().pack(_packer(bytes(32)))) == []  # signed with another key
    replay = _hb().pack(good)
    assert len(rx.accept(replay)) == 1
    assert rx.accept(replay) == []  # the same frame again
    v1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    assert rx.accept(_hb().pack(v1, force_mavlink1=True)) == []
    c = rx.counters
    assert (c.accepted, c.unsigned, c.bad_signature, c.replayed, c.mavlink1) == (2, 1, 1, 1, 1)


def test_stale_new_stream_is_refused(key):
    rx = _receiver(key)
    old = _packer(key, timestamp=signing_timestamp_now() - 10 * 60 * 100_000)  # ten minutes behind
    assert rx.accept(_hb().pack(old)) == [] and rx.counters.stale_stream == 1


def test_unexpected_ids_are_ignored(key):
    rx = _receiver(key, peers=[PeerId(1, None)])
    assert len(rx.accept(_hb().pack(_packer(key, system=1, component=197)))) == 1
    assert rx.accept(_hb().pack(_packer(key, system=42, component=1))) == []
    assert rx.counters.foreign_id == 1


def test_no_signing_accepts_unsigned():
    rx = _receiver(None)
    assert len(rx.accept(_hb().pack(_packer(None)))) == 1


def _forged_huge_timestamp_frame() -> bytes:
    """What an attacker without the key can send: a frame claiming to be system 1, timestamp 2^48 − 1."""
    return _hb().pack(_packer(bytes([0xAA] * 32), timestamp=(1 << 48) - 2))


def test_forged_timestamp_locks_out_the_real_sender_in_stock_pymavlink(key):
    """The flaw (docs/DESIGN.md, pymavlink findings): the stream timestamp is stored before the signature check."""
    stock = mavlink.MAVLink(None)
    stock.signing.secret_key = key
    stock.signing.timestamp = signing_timestamp_now()
    real = _packer(key)
    assert stock.decode(bytearray(_hb().pack(real))) is not None
    with pytest.raises(mavlink.MAVError, match="Invalid signature"):
        stock.decode(bytearray(_forged_huge_timestamp_frame()))
    with pytest.raises(mavlink.MAVError, match="Invalid signature"):  # the genuine sender is now locked out
        stock.decode(bytearray(_hb().pack(real)))


def test_forged_timestamp_attack_fails_against_our_link(key):
    rx = _receiver(key)
    real = _packer(key)
    assert len(rx.accept(_hb().pack(real))) == 1
    for _ in range(5):
        assert rx.accept(_forged_huge_timestamp_frame()) == []
    for _ in range(3):
        assert len(rx.accept(_hb().pack(real))) == 1  # still accepted
    assert rx.counters.bad_signature == 5 and rx.counters.accepted == 4


def test_key_file_created_0600_path_logged_key_never(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv(keys.KEY_ENV, raising=False)
    with caplog.at_level(logging.DEBUG):
        key = keys.load_key()
    path = tmp_path / ".config" / "skytwin" / "link.key"
    assert path.read_bytes() == key and len(key) == 32
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert str(path) in caplog.text and key.hex() not in caplog.text.lower()
    assert keys.load_key() == key  # reused, not recreated


def test_key_from_env_hex_or_path(tmp_path, key, key_file):
    assert keys.load_key(environ={keys.KEY_ENV: key.hex()}) == key
    assert keys.load_key(environ={keys.KEY_ENV: str(key_file)}) == key
    with pytest.raises(LinkError, match=keys.KEY_ENV) as info:
        keys.load_key(environ={keys.KEY_ENV: "not-a-key"})
    assert "not-a-key" not in str(info.value)


def test_key_errors_name_the_file(tmp_path):
    with pytest.raises(LinkError, match="missing.key does not exist"):
        keys.load_key(tmp_path / "missing.key")
    bad = tmp_path / "short.key"
    bad.write_bytes(b"abc")
    with pytest.raises(LinkError, match="short.key: not a signing key"):
        keys.load_key(bad)
    with pytest.raises(LinkError, match="contradict"):
        keys.resolve_key(bad, no_signing=True)
    assert keys.resolve_key(None, no_signing=True) is None


def test_reordered_frames_pass_duplicates_and_old_ones_do_not(key):
    rx = _receiver(key)
    real = _packer(key)
    frames = []
    for _ in range(4):
        frames.append(_hb().pack(real))
    assert len(rx.accept(frames[0])) == 1 and len(rx.accept(frames[2])) == 1
    assert len(rx.accept(frames[1])) == 1  # overtaken by frame 2, never seen: accepted (anti-replay window)
    assert rx.accept(frames[1]) == [] and rx.accept(frames[2]) == []  # exact duplicates
    late = _packer(key, timestamp=real.signing.timestamp + 200_000)  # same stream, 2 s later
    assert len(rx.accept(_hb().pack(late))) == 1
    assert rx.accept(frames[3]) == []  # now far older than the newest: refused
    assert rx.counters.replayed == 3
