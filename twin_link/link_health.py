"""Saying out loud when a link carries nothing usable, instead of finishing quietly with empty results.

With different signing keys on the two ends every frame fails its signature check: the receiver drops
them all, and the twin (which answers only frames it accepted) never replies. `SignatureWatch` makes
a receiving endpoint log that within `WARN_AFTER_S`; `AnswerWatch` makes the vehicle log when no
valid frame came back, and raise once no answer has come for `answer_timeout_s`. Times are
wall-clock seconds (time.monotonic).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from skytwin.core.errors import LinkError
from skytwin.twin_link.counters import LinkCounters

log = logging.getLogger("skytwin.twin_link")

#: the longest a user waits for the word [s]
WARN_AFTER_S = 1.0
#: badly signed frames, with none accepted, that are enough to say so at once
BAD_FRAMES_ENOUGH = 3

KEY_HINT = ("the two ends use different signing keys (compare --key / $SKYTWIN_LINK_KEY / "
            "~/.config/skytwin/link.key on both), so nothing sent is accepted")
#: what the vehicle can say when nothing at all comes back (a twin answers only frames it could verify)
SILENT_HINT = ("either no twin is listening there or it uses a different signing key (a twin answers only "
               "frames it can verify; it then logs that it receives only badly signed frames)")


@dataclass
class SignatureWatch:
    """Warns once when every signed frame this endpoint received failed its signature check."""

    where: str
    warned: bool = False
    _first_bad_s: float | None = None

    def check(self, counters: LinkCounters, now_s: float) -> bool:
        """Call after each received datagram; True when it warned (once)."""
        if self.warned or counters.bad_signature == 0 or counters.accepted > 0:
            return False
        if self._first_bad_s is None:
            self._first_bad_s = now_s
        if counters.bad_signature >= BAD_FRAMES_ENOUGH or now_s - self._first_bad_s >= WARN_AFTER_S:
            self.warned = True
            log.warning("%s: receives only badly signed frames (%d so far, none accepted): %s", self.where,
                        counters.bad_signature, KEY_HINT)
            return True
        return False


@dataclass
class AnswerWatch:
    """The vehicle's view: warns when the twin sends nothing valid; raises after `answer_timeout_s` unanswered."""

    where: str
    answer_timeout_s: float | None = None
    warned: bool = False
    _since_s: float | None = None
    _answers: int = 0

    def tick(self, now_s: float, sent: int, answers: int, counters: LinkCounters) -> None:
        """Call on every poll with estimates sent and answers (predictions or "no prediction") received."""
        if sent == 0:
            return
        if self._since_s is None or answers != self._answers:
            self._since_s, self._answers = now_s, answers
            return
        waited = now_s - self._since_s
        if not self.warned and counters.accepted == 0 and waited >= WARN_AFTER_S:
            self.warned = True
            why = KEY_HINT if counters.bad_signature else SILENT_HINT
            log.warning("%s: no valid frame from the twin in %.1f s (%d badly signed): %s", self.where, waited,
                        counters.bad_signature, why)
        if self.answer_timeout_s is not None and waited > self.answer_timeout_s:
            why = KEY_HINT if counters.bad_signature else SILENT_HINT
            raise LinkError(f"{self.where}: no answer from the twin for {self.answer_timeout_s:g} s "
                            f"(--answer-timeout) after {sent} estimates sent; {why}; counters {counters.as_dict()}")
