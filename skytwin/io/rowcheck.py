"""One rule for every table reader: skipped rows are counted and logged, duplicates dropped with a count,
and time going backwards is refused, naming the first bad row.

Order is checked against the latest time accepted so far (not only the row before), so a shuffled
file is refused rather than read with some samples out of order. A row equal to the one before it
(same timestamp, same values) is a duplicate and is dropped; the same timestamp with different values
is ambiguous and refused. Timestamps are the first column (integer ns, or seconds for TUM files).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from skytwin.core.errors import DatasetError
from skytwin.io.csvio import ParseReport

log = logging.getLogger("skytwin.io")

DUPLICATE = "duplicate row"


def checked_rows(path: Path, rows: Iterator[tuple[int, list]], report: ParseReport | None = None
                 ) -> Iterator[tuple[int, list]]:
    """`rows` ((line, values) with the timestamp first) in strict time order, duplicates dropped.

    Skips (malformed rows a lenient read dropped into `report`, and duplicates) are logged once,
    with their count and the file name, when the rows are exhausted.
    """
    report = report if report is not None else ParseReport()
    start = len(report.skipped)
    last: tuple[int, list] | None = None
    for number, values in rows:
        if last is not None:
            last_number, last_values = last
            if values[0] < last_values[0]:
                raise DatasetError(f"{path}:{number}: time goes backwards (timestamp {values[0]} is earlier than "
                                   f"{last_values[0]} on line {last_number}); rows must be in time order")
            if values[0] == last_values[0]:
                if list(values) == list(last_values):
                    report.skipped.append((str(path), number, DUPLICATE))
                    continue
                raise DatasetError(f"{path}:{number}: timestamp {values[0]} repeats line {last_number} with "
                                   "different values")
        last = (number, values)
        yield number, values
    log_skips(path, report, start)


def log_skips(path: Path, report: ParseReport, start: int = 0) -> int:
    """Log (warning) how many rows of `path` were skipped since `report.skipped[start]`; return the count."""
    mine = [s for s in report.skipped[start:] if s[0] == str(path)]
    if mine:
        duplicates = sum(1 for s in mine if s[2] == DUPLICATE)
        first = next((s for s in mine if s[2] != DUPLICATE), mine[0])
        log.warning("%s: skipped %d rows (%d malformed, %d duplicates); first: line %d: %s", path, len(mine),
                    len(mine) - duplicates, duplicates, first[1], first[2])
    return len(mine)


def ordered_times(t: Sequence[float] | np.ndarray, source: str) -> np.ndarray:
    """Indices of `t` to keep: exact duplicates of the previous time dropped (logged with a count);
    DatasetError naming `source` and the first pose whose time goes backwards."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        return np.arange(0)
    running = np.maximum.accumulate(t)
    back = np.flatnonzero(t[1:] < running[:-1])
    if len(back):
        k = int(back[0]) + 1
        raise DatasetError(f"{source}: time goes backwards at pose {k + 1} ({t[k]!r} s after {running[k - 1]!r} s); "
                           "poses must be in time order")
    keep = np.concatenate([[True], np.diff(t) > 0])
    dropped = int((~keep).sum())
    if dropped:
        log.warning("%s: skipped %d rows (0 malformed, %d duplicates)", source, dropped, dropped)
    return np.flatnonzero(keep)
