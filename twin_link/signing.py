"""MAVLink 2 signature check that verifies before it remembers.

pymavlink's `MAVLink.check_signature` stores a stream's timestamp before it checks the signature,
so one forged frame carrying a huge timestamp makes every later genuine frame look "old" and locks
the real sender out. `SignatureVerifier` checks the signature first and only then compares and
stores the timestamp. Streams are keyed (link_id, system, component) as the MAVLink spec says.

Signature block (13 bytes): link_id (1), timestamp (6, little-endian, 10 µs units since
2015-01-01 00:00 UTC), signature (6) = first 6 bytes of SHA-256(key ‖ header ‖ payload ‖ CRC ‖
link_id ‖ timestamp).

Replay protection: the MAVLink spec accepts only timestamps above a stream's last one, so on a network
that reorders, every overtaken frame is lost as a "replay". We keep an anti-replay window instead (as
IPsec does): a frame is accepted if its timestamp is newer than the stream's newest, or less than
`REPLAY_WINDOW` older and not seen before (the last `REPLAY_MEMORY` timestamps are remembered; anything
older than the oldest remembered one is refused). Every exact duplicate and every old frame is still
refused; only genuinely new, slightly reordered frames get through.
"""

from __future__ import annotations

import hashlib
import hmac
import time
from collections import deque
from dataclasses import dataclass, field
from enum import Enum

from skytwin.core.errors import LinkError


class SigningKeyError(LinkError, ValueError):
    """A signing key of the wrong length (a ValueError too, for callers that caught that)."""


#: 2015-01-01 00:00:00 UTC as a Unix time [s], the MAVLink signing epoch
SIGNING_EPOCH_UNIX_S = 1420070400
#: a new stream may start at most this far behind our own timestamp [10 µs] (one minute, per spec)
NEW_STREAM_WINDOW = 60 * 100_000
#: at most this many streams are remembered (oldest forgotten first), so state stays bounded
MAX_STREAMS = 64
#: a reordered frame may be at most this much older than the stream's newest [10 µs] (0.5 s)
REPLAY_WINDOW = 50_000
#: timestamps remembered per stream for the duplicate check
REPLAY_MEMORY = 512


def signing_timestamp_now() -> int:
    """The current MAVLink signing timestamp [10 µs since 2015-01-01 UTC], from the wall clock."""
    return int((time.time() - SIGNING_EPOCH_UNIX_S) * 100_000)


class Verdict(Enum):
    OK = "accepted"
    BAD_SIGNATURE = "bad_signature"
    REPLAYED = "replayed"
    STALE_STREAM = "stale_stream"


@dataclass
class _Stream:
    newest: int
    seen: set[int] = field(default_factory=set)
    order: deque[int] = field(default_factory=deque)

    def remember(self, timestamp: int) -> None:
        self.seen.add(timestamp)
        self.order.append(timestamp)
        if len(self.order) > REPLAY_MEMORY:
            self.seen.discard(self.order.popleft())
        self.newest = max(self.newest, timestamp)

    def fresh(self, timestamp: int) -> bool:
        if timestamp > self.newest:
            return True
        floor = self.newest - REPLAY_WINDOW
        if len(self.order) >= REPLAY_MEMORY:
            floor = max(floor, min(self.seen))
        return timestamp > floor and timestamp not in self.seen


class SignatureVerifier:
    """Checks signed MAVLink 2 frames against one shared secret key."""

    def __init__(self, key: bytes, now: int | None = None, source: str = "the signing key") -> None:
        if len(key) != 32:
            raise SigningKeyError(f"{source}: must be 32 bytes, got {len(key)}")
        self._key = bytes(key)
        self.timestamp = signing_timestamp_now() if now is None else now  #: our own clock [10 µs]
        self.streams: dict[tuple[int, int, int], _Stream] = {}

    def signature(self, frame_without_sig: bytes) -> bytes:
        """The 6-byte signature of a frame whose last 7 bytes are link_id + timestamp."""
        return hashlib.sha256(self._key + frame_without_sig).digest()[:6]

    def verify(self, frame: bytes, system: int, component: int) -> Verdict:
        """Verdict on one whole signed frame (CRC already checked); updates state only on OK."""
        if not hmac.compare_digest(self.signature(frame[:-6]), bytes(frame[-6:])):
            return Verdict.BAD_SIGNATURE
        link_id = frame[-13]
        timestamp = int.from_bytes(frame[-12:-6], "little")
        key = (link_id, system, component)
        stream = self.streams.get(key)
        if stream is not None:
            if not stream.fresh(timestamp):
                return Verdict.REPLAYED
        elif timestamp + NEW_STREAM_WINDOW < self.timestamp:
            return Verdict.STALE_STREAM
        else:
            stream = self.streams[key] = _Stream(newest=timestamp)
        stream.remember(timestamp)
        while len(self.streams) > MAX_STREAMS:
            self.streams.pop(next(iter(self.streams)))
        self.timestamp = max(self.timestamp, timestamp)
        return Verdict.OK
