"""FixJumps: level shifts in the fixes against the dead reckoning (a step fault's start and end)."""

from __future__ import annotations

import numpy as np

from skytwin.core.twin_ekf_options import TwinEkfOptions
from skytwin.fusion.fix_jumps import FixJumps
from skytwin.fusion.twin_ekf import TwinEkf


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


def test_a_longer_span_measures_a_shift_closer_and_narrows_the_tolerance() -> None:
    """Over ten fixes each side a shift's median sees more fixes (here a gradual rise: the first three after the
    jump short by 2.5, 1.1 and 0.4 m, as the closed loop's dead reckoning makes them), and the noise term of the
    tolerance shrinks by √(3/10)."""
    offsets = [0.0] * 100 + [10.0] * 60
    offsets[100:103] = [7.5, 8.9, 9.6]
    jumps = _track(offsets, sigma=0.8)
    short, long = jumps.shift(100)[0][0], jumps.shift(100, span=10)[0][0]
    assert abs(long - 10.0) < abs(short - 10.0) and abs(long - 10.0) < 0.8
    assert jumps.shift(100, span=10)[1] == 10
    scatter = jumps.shift_scatter()
    assert np.isclose(jumps.undo_tolerance(20.0, span=10), max(6.0, 3.0 * np.sqrt(2.0 * 3 / 10) * scatter))


def _carried_pair(opening_m: float, closing_m: float, seed: int, undo_span_max: int) -> bool:
    """A twin EKF carrying the shift at fix 150 (`opening_m`, east) that a hold ended on: is the shift at fix 250,
    which takes the track `closing_m` the other way over three fixes (short by 2.5, 1.1 and 0.4 m), its undo?"""
    ekf = TwinEkf(TwinEkfOptions(measurement="gps_fixes", undo_span_max=undo_span_max))
    offsets = [0.0] * 150 + [opening_m] * 100 + [opening_m + closing_m] * 50
    offsets[250:253] = [opening_m + closing_m - short for short in (2.5, 1.1, 0.4)]
    ekf.fix_jumps = _track(offsets, seed=seed, sigma=0.8)
    ekf.carried_jump = (150, ekf.fix_jumps.shift(150)[0])
    return ekf._undoes_carried(250, ekf.fix_jumps.shift(250)[0])


def test_a_step_twice_a_carried_slow_faults_end_is_not_its_undo() -> None:
    """A slow fault's end (5 m back) that a hold ended on is carried; 100 s later a 10-m step the other way
    starts. On three fixes each side the two shifts can sum to within their noise (the step's first fixes come in
    short, the ramp's end is measured small), and the step is then taken for the ramp end's undo, so the hold ends
    on the stepped fixes; measured again over ten fixes each side they cannot (seeds 0-7). A true pair (a 10-m
    step's start carried, its end 100 s later) that is one on three fixes stays one on ten (the longer measure
    only vetoes)."""
    misread = {span: sum(_carried_pair(-5.0, 10.0, seed, span) for seed in range(8)) for span in (3, 10)}
    assert misread[3] >= 3 and misread[10] == 0, misread
    paired = {span: [_carried_pair(-10.0, 10.0, seed, span) for seed in range(8)] for span in (3, 10)}
    assert paired[10] == paired[3] and sum(paired[10]) >= 7, paired
