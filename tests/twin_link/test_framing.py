"""Framing under corruption: a bad frame costs only itself (pymavlink's parser also loses the next one)."""

from __future__ import annotations

import numpy as np

from skytwin.twin_link.counters import LinkCounters
from skytwin.twin_link.framing import FrameParser
from skytwin.twin_link.mav import mavlink


def _frames(n: int) -> list[bytes]:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    out = []
    for k in range(n):
        out.append(mavlink.MAVLink_timesync_message(tc1=0, ts1=k + 1).pack(mav))
        mav.seq = (mav.seq + 1) % 256
    return out


def test_truncated_frame_costs_only_itself_in_a_datagram():
    a, b, c = _frames(3)
    counters = LinkCounters()
    got = FrameParser(counters).feed(a[:-5] + b + c)
    assert got == [b, c] and counters.truncated == 0 and counters.bad_crc >= 1


def test_cut_frame_at_the_end_of_a_datagram_is_counted():
    a, b = _frames(2)
    counters = LinkCounters()
    assert FrameParser(counters).feed(a + b[:7]) == [a] and counters.truncated == 1


def test_bad_crc_and_junk_are_skipped():
    a, b = _frames(2)
    bad = bytearray(a)
    bad[12] ^= 0x40
    counters = LinkCounters()
    got = FrameParser(counters).feed(b"\x00\x11junk" + bytes(bad) + b)
    assert got == [b] and counters.bad_crc >= 1 and counters.junk_bytes >= 6


def test_stream_mode_waits_for_the_rest_of_a_frame():
    (a,) = _frames(1)
    parser = FrameParser(LinkCounters())
    assert parser.feed(a[:10], datagram=False) == [] and parser.buffered == 10
    assert parser.feed(a[10:], datagram=False) == [a] and parser.buffered == 0


def test_random_bytes_never_raise_and_buffer_stays_bounded():
    rng = np.random.default_rng(0)
    counters = LinkCounters()
    parser = FrameParser(counters, max_buffer=4096)
    frames = _frames(50)
    good = 0
    for k in range(400):
        junk = rng.integers(0, 256, int(rng.integers(1, 400)), dtype=np.uint8).tobytes()
        good += len(parser.feed(junk + frames[k % 50], datagram=bool(k % 2)))
        assert parser.buffered <= 4096 + 400
    assert good > 150  # most real frames survive their junk prefix


def test_stock_pymavlink_loses_the_frame_after_a_truncated_one():
    """The finding we work around (docs/DESIGN.md): pymavlink's parser also drops the next frame."""
    a, b, c = _frames(3)
    stock = mavlink.MAVLink(None)
    stock.robust_parsing = True
    msgs = [m for m in (stock.parse_buffer(a[:-5] + b + c) or []) if m.get_type() == "TIMESYNC"]
    ours = FrameParser(LinkCounters()).feed(a[:-5] + b + c)
    assert len(ours) == 2 and len(msgs) < 2
