"""FixJumps: level shifts in the fixes against the dead reckoning (a step fault's start and end)."""

from __future__ import annotations

import numpy as np

from skytwin.fusion.fix_jumps import FixJumps


def _track(offsets: list[float], seed: int = 0, sigma: float = 0.9) -> FixJumps:
    """One fix a second whose east error is `offsets[k]` plus white noise: the changes the filter would see."""
    rng = np.random.default_rng(seed)
    jumps = FixJumps()
    previous = None
    for k, offset in enumerate(offsets):
        y = np.array([offset, 0.0]) + sigma * rng.standard_normal(2)
        jumps.add(float(k), None if previous is None else y - previous)
        previous = y
    return jumps


def test_a_step_and_its_end_are_found_and_paired() -> None:
    jumps = _track([0.0] * 40 + [10.0] * 30 + [0.0] * 10)
    index, shift = jumps.largest(since_t=30.0, min_step_m=3.5)
    assert index == 40 and jumps.time_of(index) == 40.0 and abs(shift[0] - 10.0) < 1.5 and abs(shift[1]) < 1.5
    assert jumps.undoing(index, shift, tolerance_m=3.5) == 70


def test_a_step_that_does_not_end_is_not_undone() -> None:
    jumps = _track([0.0] * 40 + [10.0] * 40)
    index, shift = jumps.largest(since_t=30.0, min_step_m=3.5)
    assert jumps.undoing(index, shift, tolerance_m=3.5) is None
    # a smaller shift back (5 of the 10 m) does not undo it either
    partly = _track([0.0] * 40 + [10.0] * 30 + [5.0] * 10)
    assert partly.undoing(*partly.largest(30.0, 3.5), tolerance_m=3.5) is None


def test_white_noise_is_no_jump_and_a_median_beats_one_fix() -> None:
    jumps = _track([0.0] * 300, seed=3)
    best = jumps.largest(since_t=0.0, min_step_m=3.0)
    assert best is None or np.linalg.norm(best[1]) < 3.0
    # a 5-m shift whose first fix is 2.4 m too far: one fix says 7.4 m, the median of three about 5
    track = FixJumps()
    easts = [0.0, 0.0, 0.0, 7.4, 5.0, 5.0]
    for k, east in enumerate(easts):
        track.add(float(k), None if k == 0 else np.array([east - easts[k - 1], 0.0]))
    shift, after = track.shift(3)
    assert after == 3 and shift[0] == 5.0


def test_a_restart_clears_the_track() -> None:
    jumps = FixJumps()
    jumps.add(0.0, None)
    jumps.add(1.0, np.array([1.0, 0.0]))
    jumps.add(2.0, None)
    assert len(jumps.track) == 1 and jumps.shift(2) is None


def test_the_shift_scatter_is_measured_on_the_fixes_and_a_step_does_not_move_it() -> None:
    """White noise σ per axis: a shift is a difference of two 3-fix medians, so its σ is about 1.2·σ·√(2/3)
    ≈ 0.96·σ; a 10-m step among the last 120 fixes leaves that robust figure where it was."""
    quiet = _track([0.0] * 200, sigma=2.0).shift_scatter()
    stepped = _track([0.0] * 140 + [10.0] * 60, sigma=2.0).shift_scatter()
    assert 1.6 < quiet < 2.3 and abs(stepped - quiet) < 0.3
    assert _track([0.0] * 20).shift_scatter() is None  # too few fixes to say


def test_the_undo_tolerance_follows_the_shifts_noise_but_never_passes_half_the_jump() -> None:
    """Two shifts measured on noisy fixes sum to their noise even when the fault's start and end are exactly
    opposite: the tolerance is 3 σ of that sum where that is more than 30 % of the jump, and at most half of it."""
    noisy = _track([0.0] * 200, sigma=1.2)
    scatter = noisy.shift_scatter()
    assert noisy.undo_tolerance(12.0) == 3.0 * np.sqrt(2.0) * scatter  # 4.5 m: over 30 % of 12 m, under half
    assert noisy.undo_tolerance(40.0) == 0.3 * 40.0  # a large jump: its size's 30 % is the wider
    assert _track([0.0] * 200, sigma=3.0).undo_tolerance(8.0) == 4.0  # the noise is wider than half: capped
    assert FixJumps().undo_tolerance(8.0) == 0.3 * 8.0  # no scatter measured yet
