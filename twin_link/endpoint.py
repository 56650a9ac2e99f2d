"""One MAVLink 2 endpoint: a transport, a framer, a signature check, an id filter and a packer.

Receive path, in order, each step counted in `LinkCounters` when it drops a frame:
framing + CRC (`framing.FrameParser`) → MAVLink 1 / unsigned frames rejected while signing is on →
signature verified *before* the stream timestamp is stored (`signing.SignatureVerifier`) → replay
check → system/component id filter → decode. Only then does the sender become the UDP reply peer.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable
from dataclasses import dataclass

from skytwin.core.errors import LinkError
from skytwin.twin_link.counters import LinkCounters
from skytwin.twin_link.framing import FrameParser
from skytwin.twin_link.link_health import SignatureWatch
from skytwin.twin_link.mav import IFLAG_SIGNED, mavlink
from skytwin.twin_link.signing import SignatureVerifier, Verdict, signing_timestamp_now
from skytwin.twin_link.transport import Transport, open_transport

log = logging.getLogger(__name__)

_VERDICT_COUNTER = {
    Verdict.BAD_SIGNATURE: "bad_signature",
    Verdict.REPLAYED: "replayed",
    Verdict.STALE_STREAM: "stale_stream",
}


@dataclass(frozen=True)
class PeerId:
    """A MAVLink system id and (optionally) component id we accept; component None = any."""

    system: int
    component: int | None = None

    def matches(self, system: int, component: int) -> bool:
        return system == self.system and (self.component is None or component == self.component)


class MavEndpoint:
    """A signed (or explicitly unsigned) MAVLink 2 endpoint on one connection string.

    `key` None means signing is off (the caller decided so explicitly, e.g. `--no-signing`).
    `peers` None accepts any system/component id; otherwise frames from other ids are ignored.
    Nothing is opened until `open()` (or `with endpoint:`).
    """

    def __init__(self, url: str, system_id: int, component_id: int, key: bytes | None,
                 peers: Iterable[PeerId] | None = None, link_id: int = 0, source: str = "connection string") -> None:
        for name, value in (("system_id", system_id), ("component_id", component_id), ("link_id", link_id)):
            if not 0 <= value <= 255:
                raise LinkError(f"{source}: {name} {value} is outside 0..255")
        self.url = url
        self.transport: Transport = open_transport(url, source)
        self.counters = LinkCounters()
        self.parser = FrameParser(self.counters)
        self.peers = None if peers is None else tuple(peers)
        self.signing = key is not None
        self.verifier = SignatureVerifier(key) if key is not None else None
        self._rx = mavlink.MAVLink(None)  # decoder only: no key, so it never touches signing state
        self._tx = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        if key is not None:
            self._tx.signing.secret_key = bytes(key)
            self._tx.signing.sign_outgoing = True
            self._tx.signing.link_id = link_id
            self._tx.signing.timestamp = signing_timestamp_now()
        self.system_id = system_id
        self.component_id = component_id
        self.signature_watch = SignatureWatch(f"{source} {url}")

    # -- lifecycle -------------------------------------------------------------------------------
    def open(self) -> MavEndpoint:
        self.transport.open()
        return self

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> MavEndpoint:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- sending ---------------------------------------------------------------------------------
    def pack(self, msg) -> bytes:
        """Encode (and sign) one message with this endpoint's ids and sequence number."""
        if self.signing:
            self._tx.signing.timestamp = max(self._tx.signing.timestamp, signing_timestamp_now())
        data = msg.pack(self._tx)
        self._tx.seq = (self._tx.seq + 1) % 256
        return data

    def send(self, msg) -> bool:
        """Send one message; False (and `send_error` counted) if it could not go out, e.g. no peer yet."""
        ok = self.transport.send(self.pack(msg))
        if ok:
            self.counters.sent += 1
        else:
            self.counters.send_error += 1
        return ok

    # -- receiving -------------------------------------------------------------------------------
    def poll(self, timeout_s: float = 0.0) -> list:
        """Messages accepted within `timeout_s` [s, wall clock; 0 = only what is already waiting]."""
        if timeout_s > 0 and not self.transport.wait(timeout_s):
            return []
        out = []
        for data, address in self.transport.recv():
            out.extend(self.accept(data, address))
        return out

    def accept(self, data: bytes, address: object = None) -> list:
        """Run received bytes through every check; the decoded messages that pass."""
        counters = self.counters
        counters.datagrams += 1
        counters.bytes_in += len(data)
        out = []
        for frame in self.parser.feed(data, datagram=self.transport.datagram):
            v2 = frame[0] == mavlink.PROTOCOL_MARKER_V2
            system, component = (frame[5], frame[6]) if v2 else (frame[3], frame[4])
            if self.verifier is not None:
                if not v2:
                    counters.mavlink1 += 1
                    continue
                if not frame[2] & IFLAG_SIGNED:
                    counters.unsigned += 1
                    continue
                verdict = self.verifier.verify(frame, system, component)
                if verdict is not Verdict.OK:
                    setattr(counters, _VERDICT_COUNTER[verdict], getattr(counters, _VERDICT_COUNTER[verdict]) + 1)
                    continue
            if self.peers is not None and not any(p.matches(system, component) for p in self.peers):
                counters.foreign_id += 1
                continue
            try:
                msg = self._rx.decode(bytearray(frame))
            except mavlink.MAVError:
                counters.decode_error += 1
                continue
            counters.accepted += 1
            self.transport.set_peer(address)
            out.append(msg)
        if counters.bad_signature:
            self.signature_watch.check(counters, time.monotonic())
        return out

    def state_size(self) -> dict[str, int]:
        """How much receiver state is held (all of it is bounded): streams, buffered bytes."""
        return {"signing_streams": len(self.verifier.streams) if self.verifier is not None else 0,
                "parser_buffer_bytes": self.parser.buffered}

    def wait_for(self, predicate, max_wall_s: float, what: str):
        """Poll until a message satisfies `predicate`; LinkError after `max_wall_s` [s] (a deadlock guard)."""
        deadline = time.monotonic() + max_wall_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LinkError(f"{self.url}: no {what} within {max_wall_s:g} s; counters {self.counters.as_dict()}")
            for msg in self.poll(min(remaining, 0.05)):
                if predicate(msg):
                    return msg
