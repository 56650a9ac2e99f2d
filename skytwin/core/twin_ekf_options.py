"""The twin EKF's options: part of the scenario schema (`Scenario.twin_ekf`), so every verb validates the
section the same way; the filter itself is `skytwin.fusion.twin_ekf.TwinEkf`."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from skytwin.core.config import StrictModel


class TwinEkfOptions(StrictModel):
    """Options of the twin EKF (units in the names; σ are 1-σ; β are inverse time constants [1/s])."""

    #: the estimate the filter fuses: a GPS/VIO pose graph, or the raw GPS fixes (with a bias state)
    measurement: Literal["gps_vo_imu_naive", "gps_vo_imu", "gps_fixes"] = "gps_vo_imu_naive"
    #: the state the twin is re-synchronised to at each step (`skytwin.twin.loop.TwinLoop`): `measurement`, the
    #: multi-sensor estimate (the paper's; flagged while the filter holds a fault), or `filter`, this filter's own
    #: last output carried to the step's time, the state the vehicle flies on. Re-synchronised to the robust
    #: graph, whose height runs metres from the barometer-aided one, the twin's controller answers errors the
    #: vehicle's does not see and a quarter of the velocity updates fail their gate; `filter` removes that and
    #: makes the covariance consistent, but offline on `paper` flights it was less accurate (BENCHMARKS.md,
    #: "Jumps in the fixes, and what the twin is re-synchronised to"), so it is not the default
    #: `measurement_filter_height`: the multi-sensor estimate (flagged in a hold, as `measurement`) with its height
    #: and vertical velocity replaced by this filter's carried output: the graph's horizontal state, which the
    #: faults are about, and the barometer-aided height the vehicle flies on
    twin_resync: Literal["measurement", "filter", "measurement_filter_height"] = "measurement"
    # Q, eq. 19: q = σ²(1 − exp(−2βT)) per axis
    q_position_sigma_m: float = Field(0.02, gt=0.0)
    q_position_beta_hz: float = Field(0.1, gt=0.0)
    q_velocity_sigma_m_s: float = Field(0.05, gt=0.0)
    q_velocity_beta_hz: float = Field(0.1, gt=0.0)
    q_attitude_sigma_rad: float = Field(0.05, gt=0.0)
    q_attitude_beta_hz: float = Field(0.1, gt=0.0)
    q_accel_sigma_m_s2: float = Field(0.1, gt=0.0)  #: twin model-error acceleration b: stationary σ
    q_accel_beta_hz: float = Field(0.02, gt=0.0)  #: ... and inverse correlation time (50 s)
    stale_q_scale: float = Field(25.0, ge=1.0)  #: × Q while the twin is stale or lost
    twin_timeout_s: float = Field(1.0, gt=0.0)  #: a twin prediction older than this is stale
    # R
    r_model: Literal["estimate", "paper"] = "estimate"
    r_scale: float = Field(1.0, gt=0.0)  #: × the estimate's own covariance
    r_floor_m: float = Field(0.05, ge=0.0)  #: σ floor added to the position block
    r_along_sigma_m: float = Field(1.0, gt=0.0)  #: paper R: σ_x along track
    r_cross_sigma_m: float = Field(1.0, gt=0.0)  #: paper R: σ_y cross track
    r_vertical_sigma_m: float = Field(1.5, gt=0.0)
    r_attitude_sigma_rad: float = Field(0.02, gt=0.0)  #: when the estimate gives no attitude covariance
    r_velocity_sigma_m_s: float = Field(0.05, gt=0.0)
    # gating and drift detection
    gate_p: float = Field(0.999, gt=0.5, lt=1.0)
    cusum_k: float = Field(0.75, ge=0.0)
    cusum_h: float = Field(10.0, gt=0.0)
    cusum_clip: float = Field(4.0, gt=0.0)
    cusum_cap: float = Field(20.0, gt=0.0)
    window: int = Field(25, ge=2)
    window_p: float = Field(0.9999, gt=0.5, lt=1.0)
    recover_level: float = Field(1.0, ge=0.0)
    recover_count: int = Field(10, ge=1)
    #: also end a fault when the last `recover_count` innovations, all inside the gate, have a consistent summed
    #: NIS (χ²(3·recover_count) at `window_p`) though the CUSUM has not run down (see `TwinEkf._position`)
    recover_on_window: bool = False
    fault_q_position_m2_s: float = Field(0.05, ge=0.0)
    #: a velocity or attitude innovation outside the gate re-anchors that block to the measurement (the VIO
    #: side is fault-free here; a twin that disagrees with it is the suspect)
    reanchor_on_gate: bool = True
    #: in a position fault with no velocity measurement for this long [s], take the position from the
    #: measurement again (unaided dead reckoning on the twin drifts without bound; see BENCHMARKS "trap")
    max_fault_unaided_s: float = Field(30.0, gt=0.0)
    rollback: bool = True  #: on an alarm, replay since the drift's onset without its position measurements
    history: int = Field(1500, ge=1)  #: steps kept for the rollback (300 s at 5 Hz)
    rollback_min_s: float = Field(30.0, ge=0.0)  #: roll back at least this far [s] (a ramp hides in the noise)
    # raw GPS fixes (`measurement: gps_fixes`): the receiver's reported σ (eph, eph, epv) split into a white
    # share and a slow first-order Markov error, a state of its own. These are a receiver-class guess, not
    # anything the simulator uses: NEO-M8N-class slow errors wander over minutes.
    gps_white_fraction: float = Field(0.3, gt=0.0, le=1.0)  #: share of the reported variance that is white
    gps_bias_tau_s: float = Field(120.0, gt=0.0)  #: correlation time of the slow share [s]
    #: the launch pad's ENU height [m] where the body rests at the first estimate (a site fact, as the pose
    #: graphs are given it): the first fix's vertical error goes into the receiver's bias, not the position
    takeoff_height_m: float | None = None
    takeoff_height_sigma_m: float = Field(0.1, gt=0.0)
    #: a position fault held this long [s] ends with the position taken from the measurement (PX4-style reset:
    #: the lifecycle ends even when the state carries an offset the gate will not pass); None = no limit
    max_hold_s: float | None = Field(None, gt=0.0)
    #: a hold also ends (position from the measurement) when the horizontal position innovation's speed (its
    #: least-squares slope over `hold_divergence_window_s`) has stayed above this [m/s] for that long again: no
    #: receiver fault drifts at flying speed, so it is the estimate that is running away; None = no such test
    hold_divergence_m_s: float | None = Field(2.0, gt=0.0)
    hold_divergence_window_s: float = Field(5.0, gt=0.0)
    #: raw fixes: a level shift in the fixes against the filter's dead-reckoned position larger than this ×
    #: `jump_scale`, which does not take the fixes back to an earlier level, is a step fault's start: its hold
    #: recovers only once a later shift has undone it. A shift back to an earlier level is a slow fault's end,
    #: and its hold ends on the fixes after it (`TwinEkf._classify_onset`). None: neither (the ordinary recovery
    #: test alone)
    jump_sigma: float | None = Field(4.0, gt=0.0)
    #: the σ that `jump_sigma` multiplies: "eph", the stationary σ of the receiver's slow error (the slow share
    #: of its eph); "fixes", the robust σ of a level shift as the fixes themselves show it
    #: (`FixJumps.shift_scatter`: a shift is two medians of a few fixes, so its noise is the receiver's white
    #: error, not its slow error, which hardly moves over a few seconds), never under `jump_min_m`
    jump_scale: Literal["eph", "fixes"] = "eph"
    jump_min_m: float = Field(3.0, gt=0.0)
    #: a jump that undoes the one a hold ended on (`TwinEkf._undoes_carried`) must also pass with both shifts
    #: measured again over up to this many fixes each side (never more than half the fixes between them, nor
    #: more than have come since): the two are far apart in time, each was measured on `FixJumps.span` noisy
    #: fixes, and a slow fault's end and a step of twice its size can then look like a pair. 3 (the span
    #: itself): no second measure
    undo_span_max: int = Field(10, ge=3)
    # the barometer (`TwinEkf.step(baro=...)`): its ISA altitude is the height's reference between GPS fixes, as
    # PX4 EKF2 uses it by default. Its bias state is zeroed at the first sample (where the filter then stands:
    # on the pad) and walks very slowly: as in PX4, the height reference's own bias is not something the other
    # sources may move. A looser walk lets the receiver's slow vertical error pull the height through the bias
    # (0.05 m/√s: 2 m on `default` seed 1002, and a 400-s flight flown into the ground; BENCHMARKS.md "The
    # twin EKF's height"). Neither figure is the simulator's: the white σ is 5× an MS5611-class datasheet's
    # 0.1 m RMS (prop wash and temperature are not in a datasheet).
    baro: bool = True  #: fuse barometer samples when they are given
    baro_sigma_m: float = Field(0.5, gt=0.0)  #: white error of one sample [m]
    baro_bias_walk_m_sqrt_s: float = Field(0.005, gt=0.0)  #: the bias's random walk [m/√s]
    #: a first-order Markov share of the bias, about its value where it was started [m] (None: the walk only),
    #: and its correlation time [s]
    baro_bias_sigma_m: float | None = Field(None, gt=0.0)
    baro_bias_tau_s: float = Field(600.0, gt=0.0)
    #: the baro bias is started again (from the current height) after this long [s] outside its gate
    baro_reset_s: float = Field(10.0, gt=0.0)
    #: a ground strike in flight (`GroundContact`) is a height measurement of this σ [m], taken ungated: the
    #: height was that far off (a drifting barometer); None = ignored
    ground_contact_sigma_m: float | None = Field(0.3, gt=0.0)
    #: fuse the depth camera's ground ranges (`GroundRange`, their own σ) when given, on the height's gate
    ground_range: bool = True
    #: the ENU height of the ground under the flight [m] (the launch pad's survey; the playground is flat)
    ground_height_m: float = 0.0
    #: the VIO's vertical velocity error, a first-order Markov state added with the barometer (a VIO-class
    #: guess: a few cm/s that wander over minutes)
    vio_vertical_velocity_bias_sigma_m_s: float = Field(0.05, gt=0.0)
    vio_vertical_velocity_bias_tau_s: float = Field(300.0, gt=0.0)
    # initial state
    init_velocity_sigma_m_s: float = Field(1.0, gt=0.0)


#: TwinEkfOptions overrides per measurement, over the closed loop's own (a scenario's `twin_ekf` wins).
#: Raw fixes come at the receiver's 1 Hz, not at the estimate rate, so counts are fixes: the drift window is
#: 12 s, and a fault ends after 10 fixes inside the gate with a consistent summed NIS (PX4 and ArduPilot trust
#: a source again after 10 s of passing innovations); the CUSUM need not run down, since after a hold the
#: receiver's slow error has moved unobserved. No R floor: R is the receiver's own. A hold ends after 120 s at
#: the latest (longer than the paper's 100-s faults). The twin is re-synchronised at this filter's height
#: (`measurement_filter_height`), with the attitude process noise the twin's increments need (0.25 rad), a
#: Markov share of the barometer's bias (1 m) and 0.05 m²/s of position noise in a hold: on the four `paper`
#: tuning flights (seeds 0–3, offline, `benchmarks/twin_resync.py`) these took the mean ATE from 4.2 to 3.3 m
#: and the NEES from 39 to 7 over the three that did not lose their VIO (BENCHMARKS.md, "What the twin is
#: re-synchronised to, on tuning seeds"); 0.2 m²/s did as well there (3.2 m) but followed a synthetic step
#: twice as far (`tests/fusion/test_twin_ekf.py`). Jumps stay measured against the eph's slow σ: the shifts'
#: own scatter (`jump_scale: fixes`) tells a step under the eph's threshold, but reads more ramp ends as steps'
#: starts, and flown on five `paper` report seeds it cost more than it gained (BENCHMARKS.md, "A step under
#: the eph's threshold").
MEASUREMENT_PROFILES: dict[str, dict] = {
    "gps_fixes": {"r_floor_m": 0.0, "window": 12, "recover_count": 10, "recover_on_window": True,
                  "fault_q_position_m2_s": 0.05, "max_hold_s": 120.0, "twin_resync": "measurement_filter_height",
                  "q_attitude_sigma_rad": 0.25, "baro_bias_sigma_m": 1.0},
}
