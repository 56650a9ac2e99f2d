"""Twin–Kalman fusion (paper §3.3, eq. 16–23) extended from attitude to position, velocity and attitude.

State (error-state EKF, world ENU, body FLU): position p [m], velocity v [m/s], attitude R (FLU → ENU)
with a world-frame (left) attitude error δθ [rad]: R = Exp(δθ)·R̂, and the twin's model error as an
acceleration b [m/s²] (the wind and parameter errors the nominal twin does not know), a first-order
Markov process exactly in the paper's form (eq. 17–18: ḃ = −β·b + w, φ = e^(−βT)). Error state
x = [δp, δv, δθ, δb] (12); on raw fixes the receiver's slow error follows (3), and from the first barometer
sample the barometer's bias and the VIO's vertical velocity error (2).

Process model = the twin's prediction. Between two estimate times t₀ < t₁ the twin gives its state at
t₀ *after* its re-synchronisation (`TwinStep.base`) and its prediction at t₁; the filter applies the
twin's increments (the nominal dynamics flying the reported setpoints), with its own velocity carried:
    p₁ = p₀ + (p_twin(t₁) − p_base) + (v₀ − v_base)·T + ½·b·T²,   v₁ = v₀ + (v_twin(t₁) − v_base) + b·T,
    R₁ = R₀·(R_baseᵀ·R_twin(t₁)),   b₁ = e^(−β_b·T)·b,   T = t₁ − t₀.
So the twin supplies the acceleration and rotation, the filter's own velocity (corrected by the
fault-free velocity measurement, when there is one) keeps the position coupled to the real motion, and
b learns what the twin gets wrong. F = [[I, T·I, 0, ½T²·I], [0, I, 0, T·I], [0, 0, I, 0], [0, 0, 0, φ_b·I]].

Q is diagonal in the paper's form (eq. 19): the model error of each component is a first-order Markov
process with stationary σ and inverse time constant β, q = σ²·(1 − exp(−2·β·T)) per axis, for the
position, velocity and attitude blocks (the paper's φ = diag(e^(−βT)) is its correlation; the
propagated error itself integrates, F above). Without a fresh twin prediction (stale or lost link) the
filter propagates at constant velocity with Q × `stale_q_scale`: it degrades to the multi-sensor
estimate with a covariance that grows, and takes the twin back on its return.

Measurement = the multi-sensor estimate (`measurement`: `gps_vo_imu_naive` or `gps_vo_imu`), in three
blocks updated and gated separately: velocity (if the estimate has one), attitude, then position.
- R of the position block: `r_model = "estimate"` uses the estimate's own covariance × `r_scale` plus a
  floor; `"paper"` is eq. 22–23: along/cross-track σ_x, σ_y rotated by the heading α (atan2 of the
  filter's horizontal velocity, ENU), σ_e² = σ_x²cos²α + σ_y²sin²α, σ_n² = σ_x²sin²α + σ_y²cos²α,
  σ_en = (σ_x² − σ_y²)·cos α·sin α (the paper prints σ_x² in both and a + in σ_en; these are the
  rotated-covariance terms it means), plus σ_z vertical. Attitude: the estimate's covariance, else σ_θ².
- χ² gate per block: NIS = νᵀS⁻¹ν ≤ χ²_dof(`gate_p`).
- Slow-drift detector on the position innovations: a two-sided CUSUM per axis on n = ν/√diag(S)
  (clipped to ±`cusum_clip`), and a windowed NIS (sum of the last `window` NIS against the χ²₃·window
  quantile at `window_p`). Either alarm puts the position into a fault state: its measurements are
  rejected (the filter rides on the twin and the velocity) until the CUSUM, which keeps running on the
  rejected innovations (clipped at `cusum_cap`), has fallen below `recover_level` and `recover_count`
  consecutive innovations pass the gate; then the CUSUM and window restart. Without any velocity
  measurement for `max_fault_unaided_s` the drift detector is off (only the χ² gate acts, so the
  position keeps the velocity observable), a fault ends, and a position gated for that long is taken
  from the measurement again (`position_reset`): unaided dead reckoning on the twin has no bound. A hold
  also ends that way when its horizontal innovation has moved faster than `hold_divergence_m_s` for a whole
  `hold_divergence_window_s` (`_hold_diverged`): the estimate, not the receiver, is running away.
  While in fault the position variance grows by `fault_q_position_m2_s` per second on top of Q (the
  dead reckoning may carry part of the fault accepted before the alarm), so a filter that is itself off
  can come back; a ramp or step that persists keeps its innovations outside the gate.
- On an alarm the filter rolls back (as the robust pose graph removes the fixes since a drift's onset):
  it restores its state from just before the onset (the alarming CUSUM accumulator's last zero, or the
  start of the NIS window, and at least `rollback_min_s` back) and replays the steps since, with the
  same twin increments and velocity and attitude updates but without their position measurements.
  Outputs already given are not changed (the output is causal); only the current state is.
- Jumps (raw fixes, `jump_sigma`): `FixJumps` follows each fix against the filter's dead-reckoned position. At
  an alarm the largest level shift of the last `rollback_min_s` (`_classify_onset`) is either
  - the end of a slow fault the filter had followed: the fixes jumped back, along the shift, to within 0.3× of
    it of their level 30–120 s before (`JUMP_LOOKBACKS_S`, never before the last hold's end). The hold then
    ends on the fixes once `FixJumps.span` of them follow the jump (`position_reset`): the filter's state
    carries the fault it followed, and its innovations would take long to look consistent again;
  - or a step fault's start: more than `jump_sigma` × a σ (`jump_scale`: the receiver's slow-error σ from its
    eph by default, or the shifts' own robust σ as the fixes show it) and no such return. The
    hold recovers only after a later shift has brought the fixes back to their level before it, to half the
    threshold or to `FixJumps.undo_tolerance` (the noise of two measured shifts): a long hold's covariance
    grows until the stepped fixes pass the gate.
  A shift that starts inside a hold (`_review_hold_jump`; the hold's alarm had another cause) is the same
  news: no recovery rests on the fixes until its span has measured it, and one larger than the threshold
  with no such return opens a jump as at an alarm, the hold's clock (`max_hold_s`) starting again there.
  The receiver's own slow error can make a step's start look like a slow fault's end (it wandered as far
  before the step); then the hold takes the stepped fixes, and the jump that undoes it, at the step's end,
  ends the fault again at once. `max_hold_s` still ends any hold.
Barometer (`baro` samples per step, `TwinEkfOptions.baro`): the mean ISA altitude of the samples since the
last step is the height plus a bias, z = p_z − v_z·(t − t̄) + b_baro + white, on a χ²₁ gate of its own; the
bias is a random walk (plus, with `baro_bias_sigma_m`, a first-order Markov share about its start value), a
state added at the first sample (b = altitude − p̂_z then, with its covariance: the
barometer is zeroed where the filter then stands) and started again after `baro_reset_s` outside its gate.
It is the height's reference between fixes and through every horizontal fault, so the height no longer
rides on the VIO's vertical velocity, and the receiver's vertical bias becomes observable against it.
A `GroundContact` among the step's samples (a ground strike in flight) is a height measurement, ungated
(`ground_contact_sigma_m`): the strike says the height was wrong, by however far; the barometer's bias takes
up the correction through its correlation with the height.
A `GroundRange` (the depth camera's ground plane, `skytwin.fusion.ground_range`) is a height measurement on
the same χ²₁ gate (`ground_range`): the ground's height (`ground_height_m`) plus the range. While the ground
is in view it holds the height to the ground and, through the same correlation, measures the barometer's
bias, so the barometer's drift never builds up to a strike.
Velocity and attitude come from the VIO side, which the GPS faults do not touch; they are used even
when the position is rejected, so the loop keeps seeing the real motion. If one of them fails its gate,
the twin is the suspect: with `reanchor_on_gate` the block is taken from the measurement.

Output per estimate: a `PoseEstimate` (status "ok", "position_rejected", "position_fault",
"position_reset", "twin_stale") and a `TwinEkfRecord` with the NIS values, the CUSUM level and the fault flags.
Honesty: nothing here imports vehicle/, scene/ or twin_link/, or reads truth.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from skytwin.core.atmosphere import isa_altitude_m
from skytwin.core.errors import FusionError
from skytwin.core.measurements import BaroSample, GroundContact, GroundRange, PoseEstimate
from skytwin.core.twin_ekf_options import TwinEkfOptions
from skytwin.fusion.fix_jumps import LOOKBACKS_S as JUMP_LOOKBACKS_S
from skytwin.fusion.fix_jumps import UNDO_FRACTION as CARRIED_UNDO_FRACTION
from skytwin.fusion.fix_jumps import FixJumps
from skytwin.fusion.gating import Cusum


@dataclass(frozen=True)
class TwinStep:
    """The twin over one interval: its state at the interval's start after any re-sync (`base`), and its
    prediction at the end (`prediction`). Both world ENU with velocity; `base` None = no re-sync info
    (then the previous prediction is the base)."""

    prediction: PoseEstimate
    base: PoseEstimate | None = None


@dataclass
class TwinEkfRecord:
    """What the filter did at one estimate time."""

    t: float
    decision: str  # used, gated, drift_alarm, fault_hold, recovered, position_reset, no_measurement
    nis_position: float = float("nan")
    nis_velocity: float = float("nan")
    nis_attitude: float = float("nan")
    cusum: float = float("nan")
    window_nis: float = float("nan")
    fault: bool = False
    twin_fresh: bool = False
    window_alarm: bool = False
    rolled_back: int = 0  #: steps replayed without their position measurement on an alarm
    reanchored: bool = False  #: velocity or attitude taken from the measurement (gate failed)
    nis_baro: float = float("nan")
    nis_range: float = float("nan")  #: the depth camera's ground range (NaN: none this step)
    range_used: bool = False  #: the ground range passed its gate
    reason: str = ""  #: why, at a transition (alarm, recovery, reset, the twin's re-sync); no commas


def paper_position_r(sigma_along: float, sigma_cross: float, sigma_up: float, heading_rad: float) -> np.ndarray:
    """Eq. 22–23: the horizontal covariance of along/cross-track σ rotated to ENU by the heading α, plus σ_z."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    sx2, sy2 = sigma_along ** 2, sigma_cross ** 2
    return np.array([[sx2 * c * c + sy2 * s * s, (sx2 - sy2) * c * s, 0.0],
                     [(sx2 - sy2) * c * s, sx2 * s * s + sy2 * c * c, 0.0],
                     [0.0, 0.0, sigma_up ** 2]])


def markov_q(sigma: float, beta: float, dt: float) -> float:
    """Eq. 19: σ²·(1 − exp(−2βT)), the per-step variance of a first-order Markov process."""
    return float(sigma ** 2 * (1.0 - np.exp(-2.0 * beta * dt)))


def _rot(q_wxyz) -> Rotation:
    w, x, y, z = (float(c) for c in q_wxyz)
    return Rotation.from_quat([x, y, z, w])


def _wxyz(r: Rotation) -> np.ndarray:
    x, y, z, w = r.as_quat()
    return np.array([w, x, y, z])


def _velocity(e: PoseEstimate) -> np.ndarray | None:
    v = e.velocity_world
    if v is None:
        return None
    v = np.asarray(v, dtype=float)
    return v if np.isfinite(v).all() else None


@dataclass
class TwinEkf:
    """The filter of the module docstring. Feed it in time order: `step(measurement, twin)` per estimate."""

    options: TwinEkfOptions | None = field(default_factory=TwinEkfOptions)
    #: keep every step's arguments in `inputs` (`skytwin.io.ekf_inputs`: a replay of the same filter)
    record_inputs: bool = False

    def __post_init__(self) -> None:
        if self.options is None:
            self.options = TwinEkfOptions()
        o = self.options
        self.gate3 = float(chi2.ppf(o.gate_p, 3))
        #: the position axes the fault lifecycle watches: on raw fixes the horizontal ones; the height has a
        #: gate of its own (as PX4 fuses GPS position and height apart: the receiver's vertical error is
        #: larger and slower, and the VIO and the launch pad hold the height well)
        self.position_axes = [0, 1] if o.measurement == "gps_fixes" else [0, 1, 2]
        dof = len(self.position_axes)
        self.position_gate = float(chi2.ppf(o.gate_p, dof))
        self.height_gate = float(chi2.ppf(o.gate_p, 1))
        self.window_gate = float(chi2.ppf(o.window_p, dof * o.window))
        self.cusum = Cusum(o.cusum_k, o.cusum_h, axes=dof)
        self.nis_window: deque[float] = deque(maxlen=o.window)
        self.recent_nis: deque[float] = deque(maxlen=o.recover_count)  #: for `recover_on_window`
        #: (t [s], horizontal position innovation [m, ENU]) of the fixes during a hold (`hold_divergence_m_s`)
        self.hold_innovations: list[tuple[float, np.ndarray]] = []
        self.hold_diverging_since: float | None = None  #: since when [s] that innovation has moved too fast
        self.recover_gate = float(chi2.ppf(o.window_p, dof * o.recover_count))
        #: raw fixes: the last fix less the horizontal position once its step was done [m, ENU]
        self.fix_residual: np.ndarray | None = None
        self.fix_jumps = FixJumps()  #: the fixes against the dead reckoning, for their level shifts (`jump_sigma`)
        #: the fix index of the shift that opened the hold, which its recovery waits to see undone; None: no
        #: jump opened the hold, or it has been undone
        self.open_jump: int | None = None
        #: the last fix whose shift a hold has looked at (`_review_hold_jump`): later ones are news
        self.reviewed_jump = -1
        self.open_threshold = 0.0  #: the jump threshold [m] when that hold began (eph moves; the onset does not)
        #: the fix index of a slow fault's end that opened the hold (`_classify_onset`); None: not such a hold
        self.slow_fault_end: int | None = None
        self.hold_ended_t = -np.inf  #: when [s] the last hold ended (the fixes before it may carry that fault)
        #: (fix index, shift [m]) of the last jump a hold took for a slow fault's end: if a later jump undoes it,
        #: it was a step's start
        self.taken_jump: tuple[int, np.ndarray] | None = None
        #: a jump a hold ended on without telling it (`_note_carried_jump`): its undo ends that fault
        self.carried_jump: tuple[int, np.ndarray] | None = None
        self.jump_note = ""  #: why the open jump no longer holds the recovery, for the recovery's reason
        self.t: float | None = None
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.R = Rotation.identity()
        self.b = np.zeros(3)
        #: the receiver's slow error [m, ENU], a state only when the measurement is the raw GPS fixes
        self.gps_bias_state = o.measurement == "gps_fixes"
        self.n = 15 if self.gps_bias_state else 12
        self.bg = np.zeros(3)
        #: the barometer's bias [m] and its index in the state (None until the first sample adds it)
        self.bb = 0.0
        self.bb_anchor = 0.0  #: the bias's value when it was (re)started, where a Markov bias returns to
        self.ib: int | None = None
        #: the VIO's vertical velocity error [m/s, ENU] and its index (added with the barometer's bias: with an
        #: absolute height reference between fixes the VIO's slow vertical drift is observable)
        self.bvz = 0.0
        self.iv: int | None = None
        self.baro_gated_since: float | None = None
        self.gps_sigma = np.array([o.r_along_sigma_m, o.r_cross_sigma_m, o.r_vertical_sigma_m])
        self.P = np.eye(self.n)
        self.fault = False
        self.ok_run = 0
        self.prev_twin: PoseEstimate | None = None
        self.records: list[TwinEkfRecord] = []
        #: (state before the step, measurement, twin step, CUSUM accumulators [g⁺, g⁻] after it, body velocity,
        #: barometer samples)
        self.history: deque[tuple] = deque(maxlen=self.options.history)
        self._replaying = False
        self._velocity_body: np.ndarray | None = None
        self._baro: tuple[BaroSample | GroundContact | GroundRange, ...] = ()  #: this step's height samples
        self.last_velocity_t = -np.inf  #: last time a velocity measurement was used [s]
        self.fault_since = np.inf
        self.gated_since: float | None = None
        self.inputs: list[tuple] = []  #: (z, twin, t, velocity_body, baro) per step, with `record_inputs`

    def _snapshot(self) -> tuple:
        return (self.t, self.p.copy(), self.v.copy(), self.R, self.b.copy(), self.P.copy(), self.prev_twin,
                self.bg.copy(), self.bb, self.bb_anchor, self.ib, self.bvz, self.iv, self.baro_gated_since)

    def _restore(self, snap: tuple) -> None:
        (self.t, p, v, self.R, b, P, self.prev_twin, bg, self.bb, self.bb_anchor, self.ib, self.bvz, self.iv,
         self.baro_gated_since) = snap
        self.p, self.v, self.b, self.P, self.bg = p.copy(), v.copy(), b.copy(), P.copy(), bg.copy()
        self.n = self.P.shape[0]

    # -- model ----------------------------------------------------------------------------------------
    def _q(self, dt: float, stale: bool) -> np.ndarray:
        o = self.options
        q = np.concatenate([np.full(3, markov_q(o.q_position_sigma_m, o.q_position_beta_hz, dt)),
                            np.full(3, markov_q(o.q_velocity_sigma_m_s, o.q_velocity_beta_hz, dt)),
                            np.full(3, markov_q(o.q_attitude_sigma_rad, o.q_attitude_beta_hz, dt))])
        q = q * (o.stale_q_scale if stale else 1.0)
        q = np.concatenate([q, np.full(3, markov_q(o.q_accel_sigma_m_s2, o.q_accel_beta_hz, dt))])
        if self.gps_bias_state:
            q = np.concatenate([q, [markov_q(s, 1.0 / o.gps_bias_tau_s, dt) for s in self._gps_bias_sigma()]])
        if self.ib is not None:
            markov = 0.0 if o.baro_bias_sigma_m is None else markov_q(o.baro_bias_sigma_m, 1.0 / o.baro_bias_tau_s, dt)
            q = np.concatenate([q, [o.baro_bias_walk_m_sqrt_s ** 2 * dt + markov,
                                    markov_q(o.vio_vertical_velocity_bias_sigma_m_s,
                                             1.0 / o.vio_vertical_velocity_bias_tau_s, dt)]])
        return np.diag(q)

    def _gps_bias_sigma(self) -> np.ndarray:
        """Stationary 1-σ [m] of the receiver's slow error per ENU axis: the slow share of its reported σ."""
        return self.gps_sigma * np.sqrt(1.0 - self.options.gps_white_fraction)

    def _initialise(self, z: PoseEstimate) -> None:
        o = self.options
        self.t = float(z.t)
        self.p = np.asarray(z.position_world, dtype=float).copy()
        v = _velocity(z)
        self.v = v.copy() if v is not None else np.zeros(3)
        self.R = _rot(z.quat_wxyz)
        cov = np.asarray(z.covariance, dtype=float)
        P = np.zeros((self.n, self.n))
        P[:3, :3] = cov[:3, :3] if np.isfinite(cov[:3, :3]).all() else np.eye(3) * o.r_vertical_sigma_m ** 2
        if self.gps_bias_state:  # the first fix's error is split between the position and the receiver's bias
            self.gps_sigma = np.sqrt(np.maximum(np.diag(P[:3, :3]), 1e-6))
            P[12:15, 12:15] = np.diag(self._gps_bias_sigma() ** 2)
            if o.takeoff_height_m is not None:  # on the pad: the height is known, the fix's offset is the bias
                self.bg[2] = self.p[2] - o.takeoff_height_m
                self.p[2] = o.takeoff_height_m
                P[2, 2] = o.takeoff_height_sigma_m ** 2
                P[14, 14] = o.gps_white_fraction * self.gps_sigma[2] ** 2 + o.takeoff_height_sigma_m ** 2
        P[3:6, 3:6] = np.eye(3) * (o.r_velocity_sigma_m_s if v is not None else o.init_velocity_sigma_m_s) ** 2
        P[6:9, 6:9] = cov[3:, 3:] if np.isfinite(cov[3:, 3:]).all() else np.eye(3) * o.r_attitude_sigma_rad ** 2
        P[9:12, 9:12] = np.eye(3) * o.q_accel_sigma_m_s2 ** 2
        self.P = P

    def propagate(self, t: float, twin: TwinStep | None) -> bool:
        """Propagate the state to `t` [s]; returns True if a fresh twin prediction drove it."""
        if self.t is None:
            raise FusionError("twin EKF: propagate before the first measurement")
        dt = float(t) - self.t
        if dt < 0:
            raise FusionError(f"twin EKF: time went backwards ({self.t:.6f} → {t:.6f} s)")
        o = self.options
        fresh = False
        base = None
        if twin is not None and abs(twin.prediction.t - t) <= 1e-6:
            base = twin.base if twin.base is not None else self.prev_twin
            fresh = base is not None and 0.0 <= t - base.t <= o.twin_timeout_s + 1e-9 \
                and _velocity(base) is not None and _velocity(twin.prediction) is not None
        if fresh:
            pred = twin.prediction
            vb, vt = _velocity(base), _velocity(pred)
            self.p = self.p + (np.asarray(pred.position_world) - np.asarray(base.position_world)) + (self.v - vb) * dt \
                + 0.5 * self.b * dt * dt
            self.v = self.v + (vt - vb) + self.b * dt
            self.R = self.R * (_rot(base.quat_wxyz).inv() * _rot(pred.quat_wxyz))
        else:
            self.p = self.p + self.v * dt
        phi = float(np.exp(-o.q_accel_beta_hz * dt))
        self.b = phi * self.b
        F = np.eye(self.n)
        F[:3, 3:6] = np.eye(3) * dt
        if fresh:  # without the twin there is no model error to integrate
            F[:3, 9:12] = np.eye(3) * 0.5 * dt * dt
            F[3:6, 9:12] = np.eye(3) * dt
        F[9:12, 9:12] = np.eye(3) * phi
        if self.gps_bias_state:
            phi_g = float(np.exp(-dt / o.gps_bias_tau_s))
            self.bg = phi_g * self.bg
            F[12:15, 12:15] = np.eye(3) * phi_g
        if self.ib is not None and o.baro_bias_sigma_m is not None:
            phi_b = float(np.exp(-dt / o.baro_bias_tau_s))
            self.bb = self.bb_anchor + phi_b * (self.bb - self.bb_anchor)
            F[self.ib, self.ib] = phi_b
        if self.iv is not None:
            phi_v = float(np.exp(-dt / o.vio_vertical_velocity_bias_tau_s))
            self.bvz = phi_v * self.bvz
            F[self.iv, self.iv] = phi_v
        self.P = F @ self.P @ F.T + self._q(dt, stale=not fresh)
        if self.fault:
            self.P[:3, :3] += np.eye(3) * o.fault_q_position_m2_s * dt
        self.t = float(t)
        self.prev_twin = twin.prediction if twin is not None else None
        return fresh

    # -- updates --------------------------------------------------------------------------------------
    def _update(self, nu: np.ndarray, H: np.ndarray, Rm: np.ndarray) -> None:
        S = H @ self.P @ H.T + Rm
        K = np.linalg.solve(S, H @ self.P).T
        dx = K @ nu
        self.p = self.p + dx[:3]
        self.v = self.v + dx[3:6]
        self.R = Rotation.from_rotvec(dx[6:9]) * self.R
        self.b = self.b + dx[9:12]
        if self.gps_bias_state:
            self.bg = self.bg + dx[12:15]
        if self.ib is not None:
            self.bb = self.bb + float(dx[self.ib])
            self.bvz = self.bvz + float(dx[self.iv])
        I_KH = np.eye(self.n) - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ Rm @ K.T  # Joseph form
        self.P = 0.5 * (self.P + self.P.T)

    def _reanchor(self, block: slice, Rm: np.ndarray) -> None:
        """Take a block from the measurement (its covariance, no cross terms): the twin's model disagrees
        with the fault-free VIO side, so the model, not the measurement, is the suspect."""
        self.P[block, :] = 0.0
        self.P[:, block] = 0.0
        self.P[block, block] = Rm
        if block.start == 3:  # the twin's model error b is unknown again
            self.P[9:12, :] = 0.0
            self.P[:, 9:12] = 0.0
            self.P[9:12, 9:12] = np.eye(3) * self.options.q_accel_sigma_m_s2 ** 2
            self.b = np.zeros(3)

    def _reset_position(self, z: PoseEstimate, Rm: np.ndarray) -> None:
        """Unaided or held too long: position from the measurement; velocity and model error uncertain again.
        On raw fixes only the horizontal position is taken (the height keeps its own gate and bias), and the
        receiver's horizontal slow error is unknown again."""
        n = len(self.position_axes)
        self._reanchor(slice(0, n), Rm[:n, :n])
        self.p[:n] = np.asarray(z.position_world, dtype=float)[:n]
        self._reanchor(slice(3, 6), np.eye(3) * self.options.init_velocity_sigma_m_s ** 2)
        if self.gps_bias_state:
            self._reanchor(slice(12, 12 + n), np.diag(self._gps_bias_sigma()[:n] ** 2))
            self.bg[:n] = 0.0

    def _innovation(self, nu: np.ndarray, H: np.ndarray, Rm: np.ndarray) -> tuple[float, np.ndarray]:
        S = H @ self.P @ H.T + Rm
        return float(nu @ np.linalg.solve(S, nu)), S

    def position_r(self, z: PoseEstimate) -> np.ndarray:
        """R of the position block [m²]. For raw fixes it is the white share of the receiver's reported
        covariance (the slow share is the bias state's), and the fix's eph/epv set that state's σ."""
        o = self.options
        cov = np.asarray(z.covariance, dtype=float)[:3, :3]
        if self.gps_bias_state and np.isfinite(cov).all():
            self.gps_sigma = np.sqrt(np.maximum(np.diag(cov), 1e-6))
            return cov * o.gps_white_fraction + np.eye(3) * o.r_floor_m ** 2
        if o.r_model == "paper" or not np.isfinite(cov).all():
            heading = float(np.arctan2(self.v[1], self.v[0]))
            return paper_position_r(o.r_along_sigma_m, o.r_cross_sigma_m, o.r_vertical_sigma_m, heading)
        return cov * o.r_scale + np.eye(3) * o.r_floor_m ** 2

    def step(self, z: PoseEstimate | None, twin: TwinStep | None, t: float | None = None,
             velocity_body: np.ndarray | None = None, baro: tuple[BaroSample, ...] = ()) -> PoseEstimate:
        """One estimate time: propagate with the twin to z.t (or `t` without a measurement), update, output.

        `baro` are the barometer samples since the previous step (module docstring; ignored unless
        `options.baro`), and any `GroundRange` (`ground_range`) and `GroundContact` (`ground_contact_sigma_m`)
        since then.

        `velocity_body` [m/s, FLU] is a body-frame velocity measurement (a VIO's v_b = R_vioᵀ·v_vio does not
        depend on the VIO's yaw or origin, so it needs no VIO → ENU alignment); it is used when `z` has no
        world velocity. Model h = Rᵀ·v, H_v = R̂ᵀ, H_θ = R̂ᵀ·[v]×."""
        self._velocity_body = None if velocity_body is None else np.asarray(velocity_body, dtype=float)
        if self.record_inputs:
            self.inputs.append((z, twin, t, None if velocity_body is None else self._velocity_body.copy(), tuple(baro)))
        self._baro = tuple(b for b in baro if self.options.baro or isinstance(b, GroundContact | GroundRange))
        if self.t is None:
            if z is None:
                raise FusionError("twin EKF: the first step needs a measurement")
            self._initialise(z)
            self.prev_twin = twin.prediction if twin is not None else None
            self.records.append(TwinEkfRecord(float(z.t), "initialised", twin_fresh=False))
            return self.output()
        t_now = float(z.t) if z is not None else float(t)
        snap = self._snapshot()
        fresh = self.propagate(t_now, twin)
        rec = TwinEkfRecord(t_now, "no_measurement", twin_fresh=fresh)
        if z is not None:
            self._measure(z, rec)
        else:
            self._baro_update(rec)
        rec.fault = self.fault
        rec.cusum = self.cusum.level
        self.records.append(rec)
        self.history.append((snap, z, twin, np.concatenate([self.cusum.pos, self.cusum.neg]), self._velocity_body,
                             self._baro))
        if rec.decision == "drift_alarm" and self.options.rollback:
            self._rollback(rec)
        if self.gps_bias_state and z is not None and np.isfinite(np.asarray(z.position_world, dtype=float)).all():
            self.fix_residual = np.asarray(z.position_world, dtype=float)[:2] - self.p[:2]
        return self.output(rec)

    def _rollback(self, rec: TwinEkfRecord) -> None:
        """Replay from just before the drift's onset without position measurements (module docstring)."""
        entries = list(self.history)
        acc = entries[-1][3]
        if rec.window_alarm:
            start = max(0, len(entries) - self.options.window)
        else:
            which = int(np.argmax(acc))
            start = 0
            for i, entry in enumerate(entries[:-1]):
                if entry[3][which] == 0.0:
                    start = i + 1
        t_min = rec.t - self.options.rollback_min_s
        start = min(start, next((i for i, e in enumerate(entries) if e[0][0] is not None and e[0][0] >= t_min),
                                start))
        self._restore(entries[start][0])
        current = self._velocity_body, self._baro
        for _snap, z, twin, _acc, velocity_body, baro in entries[start:]:
            self.propagate(float(z.t) if z is not None else self.t, twin)
            self._baro = baro
            if z is not None:
                self._velocity_body = velocity_body  # each step's own body velocity
                self._measure(z, TwinEkfRecord(float(z.t), "replay"), position=False)
            else:
                self._baro_update(TwinEkfRecord(self.t, "replay"))
        self._velocity_body, self._baro = current
        rec.rolled_back = len(entries) - start

    def _measure(self, z: PoseEstimate, rec: TwinEkfRecord, position: bool = True) -> None:
        o = self.options
        cov = np.asarray(z.covariance, dtype=float)
        v = _velocity(z)
        vb = self._velocity_body
        # attitude first: a body-frame velocity is compared through the attitude
        H = np.zeros((3, self.n))
        H[:, 6:9] = np.eye(3)
        Rm = cov[3:, 3:] if np.isfinite(cov[3:, 3:]).all() else np.eye(3) * o.r_attitude_sigma_rad ** 2
        nu = (_rot(z.quat_wxyz) * self.R.inv()).as_rotvec()
        rec.nis_attitude, _ = self._innovation(nu, H, Rm)
        if rec.nis_attitude <= self.gate3:
            self._update(nu, H, Rm)
        elif o.reanchor_on_gate:
            self._reanchor(slice(6, 9), Rm)
            self.R = _rot(z.quat_wxyz)
            rec.reanchored = True
        if v is None and vb is not None and np.isfinite(vb).all():
            Rt = self.R.as_matrix().T
            v_vio = self.v + np.array([0.0, 0.0, self.bvz])  # the VIO's world velocity, with its vertical error
            H = np.zeros((3, self.n))
            H[:, 3:6] = Rt
            H[:, 6:9] = Rt @ np.array([[0.0, -v_vio[2], v_vio[1]], [v_vio[2], 0.0, -v_vio[0]],
                                       [-v_vio[1], v_vio[0], 0.0]])
            if self.iv is not None:
                H[:, self.iv] = Rt[:, 2]
            Rm = np.eye(3) * o.r_velocity_sigma_m_s ** 2
            nu = vb - Rt @ v_vio
            rec.nis_velocity, _ = self._innovation(nu, H, Rm)
            if rec.nis_velocity <= self.gate3:
                self._update(nu, H, Rm)
                self.last_velocity_t = float(z.t)
            elif o.reanchor_on_gate:  # the twin is the suspect: take the velocity (world = R̂·v_b)
                self._reanchor(slice(3, 6), self.R.as_matrix() @ Rm @ self.R.as_matrix().T)
                self.v = self.R.as_matrix() @ vb - np.array([0.0, 0.0, self.bvz])
                rec.reanchored = True
                self.last_velocity_t = float(z.t)
        if v is not None:
            H = np.zeros((3, self.n))
            H[:, 3:6] = np.eye(3)
            Rm = np.eye(3) * o.r_velocity_sigma_m_s ** 2
            nu = v - self.v
            rec.nis_velocity, _ = self._innovation(nu, H, Rm)
            if rec.nis_velocity <= self.gate3:
                self._update(nu, H, Rm)
                self.last_velocity_t = float(z.t)
            elif o.reanchor_on_gate:
                self._reanchor(slice(3, 6), Rm)
                self.v = v.copy()
                rec.reanchored = True
                self.last_velocity_t = float(z.t)
        self._baro_update(rec)
        if position:
            self._position(z, rec)
        elif len(self.position_axes) < 3 and np.isfinite(z.position_world).all():
            self._height(z)  # a replay drops the horizontal fixes; the height is not under that lifecycle

    def _baro_update(self, rec: TwinEkfRecord) -> None:
        """This step's height samples: the barometer's, then the latest ground range, then a ground contact's."""
        pressures = [s for s in self._baro if isinstance(s, BaroSample)]
        ranges = [s for s in self._baro if isinstance(s, GroundRange)]
        contacts = [s for s in self._baro if isinstance(s, GroundContact)]
        if pressures:
            self._pressure_update(pressures, rec)
        if ranges and self.options.ground_range:
            self._range_update(ranges[-1], rec)
        if contacts and self.options.ground_contact_sigma_m is not None:
            self._contact_update(contacts[-1], rec)

    def _height_at(self, t: float, height_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(ν, H) of a height measurement [m] made at `t` [s], before the filter's time: the height then is
        p_z − v_z·(self.t − t)."""
        lag = self.t - t
        H = np.zeros((1, self.n))
        H[0, 2], H[0, 5] = 1.0, -lag
        return np.array([height_m - (self.p[2] - lag * self.v[2])]), H

    def _range_update(self, reading: GroundRange, rec: TwinEkfRecord) -> None:
        """A ground range: the height at its time is the ground's (`ground_height_m`) plus the range, on the
        height's χ²₁ gate (a plane that is not the ground, a roof or a table, fails it). Through the height's
        correlation with the barometer's bias the bias is measured too: the barometer's drift stays out of
        the height while the ground is in view."""
        nu, H = self._height_at(float(reading.t), self.options.ground_height_m + float(reading.range_m))
        Rm = np.array([[float(reading.sigma_m) ** 2]])
        rec.nis_range, _ = self._innovation(nu, H, Rm)
        if rec.nis_range <= self.height_gate:
            self._update(nu, H, Rm)
            rec.range_used = True

    def _contact_update(self, contact: GroundContact, rec: TwinEkfRecord) -> None:
        """A ground strike: the height at its time is the ground's (± `ground_contact_sigma_m`), ungated, since
        the strike itself says the filter's height was wrong. Through the height's correlation with the
        barometer's bias, the bias takes the correction too, so the barometer does not pull the height back."""
        nu, H = self._height_at(float(contact.t), float(contact.height_m))
        self._update(nu, H, np.array([[self.options.ground_contact_sigma_m ** 2]]))
        rec.reason = "; ".join(r for r in (rec.reason, f"ground strike at {contact.t:.2f} s: the height was "
                                                        f"{-float(nu[0]):.1f} m above the ground") if r)

    def _pressure_update(self, samples: list[BaroSample], rec: TwinEkfRecord) -> None:
        """The barometer samples (module docstring): add the height states at the first, then update."""
        o = self.options
        altitude = float(np.mean(isa_altitude_m([s.pressure_pa for s in samples])))
        lag = self.t - float(np.mean([s.t for s in samples]))  # the samples' mean time is this much earlier
        height = self.p[2] - lag * self.v[2]  # the filter's height at the samples' mean time
        Rm = np.array([[o.baro_sigma_m ** 2]])
        first = self.ib is None
        if first:
            self._add_height_states()
        H = np.zeros((1, self.n))
        H[0, 2], H[0, 5] = 1.0, -lag
        if first:  # the barometer is zeroed where the filter stands now
            self._start_baro_bias(altitude - height, H, Rm)
            return
        nu = np.array([altitude - (height + self.bb)])
        Hb = H.copy()
        Hb[0, self.ib] = 1.0
        rec.nis_baro, _ = self._innovation(nu, Hb, Rm)
        if rec.nis_baro <= self.height_gate:
            self._update(nu, Hb, Rm)
            self.baro_gated_since = None
            return
        if self.baro_gated_since is None:
            self.baro_gated_since = self.t
        if self.t - self.baro_gated_since > o.baro_reset_s:  # a jump (weather, a new sensor): zero it again
            self._start_baro_bias(float(nu[0]) + self.bb, H, Rm)
            rec.reason = "; ".join(r for r in (rec.reason, f"baro outside its gate for more than {o.baro_reset_s:g} s:"
                                                            " bias started again") if r)

    def _add_height_states(self) -> None:
        """Append the barometer's bias (started by `_start_baro_bias`) and the VIO's vertical velocity bias."""
        o = self.options
        P = np.zeros((self.n + 2, self.n + 2))
        P[:self.n, :self.n] = self.P
        P[self.n + 1, self.n + 1] = o.vio_vertical_velocity_bias_sigma_m_s ** 2
        self.ib, self.iv, self.n, self.P = self.n, self.n + 1, self.n + 2, P
        self.bb, self.bvz = 0.0, 0.0

    def _start_baro_bias(self, bias_m: float, H: np.ndarray, Rm: np.ndarray) -> None:
        """Set the baro bias to b = altitude − H·x (H without the bias): variance and cross terms from that."""
        J = -H[0].copy()
        J[self.ib] = 0.0
        row = J @ self.P
        row[self.ib] = 0.0
        self.P[self.ib, :] = row
        self.P[:, self.ib] = row
        self.P[self.ib, self.ib] = float(J @ self.P @ J) + float(Rm[0, 0])
        self.bb = self.bb_anchor = float(bias_m)
        self.baro_gated_since = None

    def _fix_terms(self, z: PoseEstimate) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ν, H, R) of a position measurement on all three axes (with the receiver-bias state on raw fixes)."""
        H_all = np.zeros((3, self.n))
        H_all[:, :3] = np.eye(3)
        nu_all = np.asarray(z.position_world, dtype=float) - self.p
        if self.gps_bias_state:  # z = p + b_gps + white
            H_all[:, 12:15] = np.eye(3)
            nu_all = nu_all - self.bg
        return nu_all, H_all, self.position_r(z)

    def _height(self, z: PoseEstimate) -> None:
        """The fix's height on its own χ²₁ gate (raw fixes; see `position_axes`), whatever the horizontal fault
        state: the faults the lifecycle watches are horizontal, and without the fix's height the height rides
        on the VIO's vertical velocity alone, whose drift has no bound."""
        nu_all, H_all, R_all = self._fix_terms(z)
        nu, H, Rm = nu_all[2:], H_all[2:], R_all[2:, 2:]
        nis, _S = self._innovation(nu, H, Rm)
        if nis <= self.height_gate:
            self._update(nu, H, Rm)

    def _hold_diverged(self, t: float, rate: float) -> bool:
        """The hold's innovation has moved faster than `hold_divergence_m_s` at every fix for a whole
        `hold_divergence_window_s`. A receiver's fault drifts at walking pace at most (the paper's ramp:
        0.05 m/s); an estimate dead-reckoning on a wrong velocity (a failing VIO, a crashed vehicle whose twin
        flies on) moves at flying speed. A step in the measurement (a fault's start or end) raises the slope only
        while it is inside the window, never at both of its ends, so it cannot keep the test up for a window."""
        o = self.options
        if o.hold_divergence_m_s is None or rate <= o.hold_divergence_m_s:
            self.hold_diverging_since = None
            return False
        if self.hold_diverging_since is None:
            self.hold_diverging_since = t
        return t - self.hold_diverging_since >= o.hold_divergence_window_s

    def _hold_innovation_rate(self, t: float, nu_h: np.ndarray) -> float:
        """The speed [m/s] at which the horizontal innovation has moved over the last `hold_divergence_window_s`
        of the hold (least-squares slope per axis); 0 until that window is covered."""
        window = self.options.hold_divergence_window_s
        self.hold_innovations.append((t, np.asarray(nu_h, dtype=float)))
        self.hold_innovations = [(ti, v) for ti, v in self.hold_innovations if ti >= t - window]
        ts = np.array([ti for ti, _ in self.hold_innovations])
        if len(ts) < 4 or ts[-1] - ts[0] < 0.8 * window:
            return 0.0
        nus = np.array([v for _, v in self.hold_innovations])
        dt = ts - ts.mean()
        slope = dt @ (nus - nus.mean(axis=0)) / float(dt @ dt)
        return float(np.linalg.norm(slope))

    def _jump_threshold(self) -> float:
        """The size [m] of a level shift that is a jump: `jump_sigma` × the stationary horizontal σ of the
        receiver's slow error at the last fix's eph, or × the shifts' own robust σ (`jump_scale`; the eph's
        while the fixes are too few to measure it)."""
        o = self.options
        scatter = self.fix_jumps.shift_scatter() if o.jump_scale == "fixes" else None
        if scatter is None:
            return o.jump_sigma * float(np.mean(self._gps_bias_sigma()[:2]))
        return max(o.jump_min_m, o.jump_sigma * scatter)

    def _track_fix(self, t: float, fix_h: np.ndarray) -> int | None:
        """Add this fix to `fix_jumps` (raw fixes with `jump_sigma` only): the fix less the predicted position, less
        the same after the previous fix's step, is the fix's change less the filter's own change of position in
        between (the twin's increments and the VIO's velocity; not the receiver-bias state, whose mean-reversion
        is the filter's model, not the receiver's motion). Returns its index."""
        if not self.gps_bias_state or self.options.jump_sigma is None:
            return None
        residual = np.asarray(fix_h, dtype=float) - self.p[:2]
        change = None if self.fix_residual is None else residual - self.fix_residual
        return self.fix_jumps.add(t, change)

    def _review_open_jump(self, index: int | None) -> None:
        """In a hold a jump opened: re-measure that shift with the fixes since, and look for the one undoing it.
        Either clears `open_jump` and says why in `jump_note`."""
        if self.open_jump is None or index is None:
            return
        threshold = self.open_threshold
        measured = self.fix_jumps.shift(self.open_jump)
        if measured is None or float(np.linalg.norm(measured[0])) <= threshold:
            self.open_jump = None
            self.jump_note = "; the onset's shift measured less than a jump over more fixes"
            return
        tolerance = max(0.5 * threshold, self.fix_jumps.undo_tolerance(float(np.linalg.norm(measured[0]))))
        undo = self.fix_jumps.undoing(self.open_jump, measured[0], tolerance)
        if undo is not None:
            self.open_jump = None
            self.ok_run = min(self.ok_run, index - undo + 1)  # only what passed since the fixes jumped back counts
            self.reviewed_jump = max(self.reviewed_jump, undo)
            self.jump_note = f"; the jump was undone at {self.fix_jumps.time_of(undo):.1f} s"

    def _review_hold_jump(self, index: int | None, rec: TwinEkfRecord) -> bool:
        """In a hold, a shift in the fixes since it began that nothing has classified yet: True while one is still
        being measured (the stepped fixes of a step starting now can pass a long hold's wide gate, so no
        recovery may rest on them before the shift is known). Measured over its full span, one larger than the
        jump threshold that took the fixes farther from their level before the hold (`rollback_min_s` before its
        alarm) and not back to an earlier level (a slow fault's end) is a step starting inside the hold: it opens
        a jump, as at an alarm, and the hold's clock starts again there. One that brings them back towards it
        ends whatever the alarm had not classified (a step whose start it missed)."""
        if index is None or self.open_jump is not None:
            return False
        threshold = self._jump_threshold()
        before_hold = self.fix_jumps.level_before(self.fault_since - self.options.rollback_min_s)
        for i in self.fix_jumps.candidates(self.fault_since, 0.5 * threshold, after_index=self.reviewed_jump):
            measured = self.fix_jumps.shift(i)
            if measured is None or measured[1] < self.fix_jumps.span:
                return True
            self.reviewed_jump = i
            size = float(np.linalg.norm(measured[0]))
            level = self.fix_jumps.level_before(self.fix_jumps.time_of(i))
            towards = before_hold is not None and level is not None and \
                np.linalg.norm(level + measured[0] - before_hold) <= np.linalg.norm(level - before_hold)
            if size <= threshold or towards or self._undoes_carried(i, measured[0]) or self.fix_jumps.returned(
                    i, measured[0], JUMP_LOOKBACKS_S, since_t=self.hold_ended_t) is not None:
                continue
            self.open_jump, self.open_threshold = i, threshold
            self.fault_since, self.ok_run = self.fix_jumps.time_of(i), 0
            self.hold_innovations, self.hold_diverging_since = [], None
            rec.reason = (f"the fixes jumped {size:.1f} m at {self.fault_since:.1f} s inside the hold: a step; "
                          "recovery waits for it to be undone")
            return True
        return False

    def _unpaired_jump(self, since_t: float, tolerance_m: float) -> tuple[int, np.ndarray] | None:
        """The largest shift since `since_t` [s] (measured over a full span, more than `tolerance_m`) that no later
        one undid (back to within `tolerance_m`), or None: what the fixes a hold ends on carry that the fixes
        before it did not."""
        unpaired: list[tuple[int, np.ndarray]] = []
        for i in self.fix_jumps.candidates(since_t, tolerance_m):
            measured = self.fix_jumps.shift(i)
            if measured is None or measured[1] < self.fix_jumps.span or np.linalg.norm(measured[0]) <= tolerance_m:
                continue
            undone = next((k for k, (_j, opening) in enumerate(unpaired)
                           if np.linalg.norm(opening + measured[0]) <= tolerance_m), None)
            if undone is None:
                unpaired.append((i, measured[0]))
            else:
                del unpaired[undone]
        return max(unpaired, key=lambda jump: float(np.linalg.norm(jump[1])), default=None)

    def _note_carried_jump(self) -> None:
        """A hold ends on the fixes (recovered, or reset for a reason other than a slow fault's end): a jump in it
        that nothing undid is now in the filter's state (a step's start under the threshold, or one that began
        inside a hold another alarm had opened), so the jump undoing it, later, ends that fault."""
        if self.gps_bias_state and self.options.jump_sigma is not None:
            self.carried_jump = self._unpaired_jump(self.fault_since - self.options.rollback_min_s,
                                                    0.5 * self._jump_threshold()) or self.carried_jump

    def _undoes_carried(self, index: int, shift: np.ndarray) -> bool:
        """Whether the shift at fix `index` undoes `carried_jump`: later, the other way, and the same size to
        `FixJumps.undo_tolerance` (a slow fault's end and a step of the other sign differ in size; a step's start
        and end do not, but each is measured on noisy fixes). With `undo_span_max` above `FixJumps.span` the
        pair must also pass measured again over as many fixes each side as there are, up to it (half the fixes
        between them at most), against the tolerance of that span: the longer measure can only veto a pair
        (its windows may reach into a neighbouring jump the short one does not see)."""
        carried = self.carried_jump
        if carried is None or index <= carried[0]:
            return False
        jumps = self.fix_jumps

        def pair(opening: np.ndarray, closing: np.ndarray, span: int) -> bool:
            size = max(float(np.linalg.norm(opening)), float(np.linalg.norm(closing)))
            return float(np.linalg.norm(opening + closing)) <= jumps.undo_tolerance(size, span)

        if not pair(carried[1], shift, jumps.span):
            return False
        span = min(self.options.undo_span_max, (index - carried[0]) // 2, jumps.count - index)  # fixes since
        if span <= jumps.span:
            return True
        opening, closing = jumps.shift(carried[0], span), jumps.shift(index, span)
        return opening is None or closing is None or pair(opening[0], closing[0], span)

    def _review_carried_jump(self) -> None:
        """In a hold: a jump that undoes the one the filter carries (`_note_carried_jump`) is that fault's end."""
        carried = self.carried_jump
        if carried is None or self.slow_fault_end is not None:
            return
        for i in self.fix_jumps.candidates(-np.inf, 0.5 * self._jump_threshold(), after_index=carried[0]):
            measured = self.fix_jumps.shift(i)
            if measured is not None and measured[1] == self.fix_jumps.span and self._undoes_carried(i, measured[0]):
                self.slow_fault_end, self.carried_jump, self.open_jump = i, None, None
                self.reviewed_jump = max(self.reviewed_jump, i)
                self.jump_note = (f"; the fixes jumped back at {self.fix_jumps.time_of(i):.1f} s and undid the jump "
                                  f"taken in at {self.fix_jumps.time_of(carried[0]):.1f} s")
                return

    def _classify_onset(self, t: float, fix_index: int | None, rec: TwinEkfRecord) -> None:
        """At an alarm on raw fixes: the largest shift of the last `rollback_min_s` (`FixJumps`), if any, is either
        a step fault's start (more than the jump threshold, and the fixes did not come back to an earlier level:
        `open_jump`, recovery waits for it to be undone) or a slow fault's end (the fixes jumped back to where
        they were before the filter followed the fault: `slow_fault_end`, the hold ends on the fixes after it)."""
        self.open_jump = self.slow_fault_end = None
        if fix_index is None:
            return
        self.reviewed_jump = fix_index  # the shifts up to the alarm are the onset's
        threshold = self._jump_threshold()
        onset = self.fix_jumps.largest(t - self.options.rollback_min_s, 0.5 * threshold)
        if onset is None:
            return
        size, at = float(np.linalg.norm(onset[1])), self.fix_jumps.time_of(onset[0])
        returned = self.fix_jumps.returned(onset[0], onset[1], JUMP_LOOKBACKS_S, since_t=self.hold_ended_t)
        taken = self.taken_jump
        if self._undoes_carried(onset[0], onset[1]):
            carried, self.slow_fault_end, self.carried_jump = self.carried_jump, onset[0], None
            rec.reason += (f"; the fixes jumped {size:.1f} m at {at:.1f} s undoing the jump at "
                           f"{self.fix_jumps.time_of(carried[0]):.1f} s that a hold ended on: that fault ends here")
        elif taken is not None and onset[0] > taken[0] and np.linalg.norm(onset[1] + taken[1]) <= min(
                0.5 * threshold, CARRIED_UNDO_FRACTION * max(size, float(np.linalg.norm(taken[1])))):
            # the jump a hold took for a slow fault's end is undone: it was a step's start, and this is its end.
            # Or the slow fault's end was one, and this is a new step of the other way and about its size (the
            # paper's ramp, then its step): the hold ends on the fixes either way, and the jump it ends on is
            # carried, so that a later jump undoing it ends that fault too
            self.slow_fault_end, self.taken_jump = onset[0], None
            self.carried_jump = (onset[0], onset[1])
            rec.reason += (f"; the fixes jumped {size:.1f} m at {at:.1f} s undoing the jump at "
                           f"{self.fix_jumps.time_of(taken[0]):.1f} s: that was a step fault, which ends here")
        elif returned is not None:
            self.slow_fault_end, self.taken_jump = onset[0], (onset[0], onset[1])
            rec.reason += (f"; the fixes jumped {size:.1f} m at {at:.1f} s back to their level of {returned:g} s "
                           "before: the end of a slow fault the filter had followed")
        elif size > threshold:
            self.open_jump, self.open_threshold = onset[0], threshold
            rec.reason += f"; the fixes jumped {size:.1f} m at {at:.1f} s: recovery waits for that to be undone"

    def _position(self, z: PoseEstimate, rec: TwinEkfRecord) -> None:
        o = self.options
        if not np.isfinite(np.asarray(z.position_world, dtype=float)).all():  # no fix at this step (raw fixes
            rec.decision = "fault_hold" if self.fault else "no_fix"           # come at the receiver's rate)
            return
        axes = self.position_axes
        if len(axes) < 3:
            self._height(z)
        nu_all, H_all, R_all = self._fix_terms(z)  # after the height update
        H, Rm, nu = H_all[axes], R_all[np.ix_(axes, axes)], nu_all[axes]
        nis, S = self._innovation(nu, H, Rm)
        rec.nis_position = nis
        passes = nis <= self.position_gate
        fix_index = self._track_fix(float(z.t), np.asarray(z.position_world, dtype=float)[:2])
        self.cusum.update(np.clip(nu / np.sqrt(np.diag(S)), -o.cusum_clip, o.cusum_clip))
        self.cusum.pos = np.minimum(self.cusum.pos, o.cusum_cap)
        self.cusum.neg = np.minimum(self.cusum.neg, o.cusum_cap)
        self.nis_window.append(min(nis, 10.0 * self.position_gate))
        self.recent_nis.append(nis)
        window_alarm = len(self.nis_window) == o.window and sum(self.nis_window) > self.window_gate
        rec.window_nis = float(sum(self.nis_window))
        cusum_alarm = self.cusum.level > o.cusum_h
        if self.fault:
            self.ok_run = self.ok_run + 1 if passes else 0
            unaided = float(z.t) - max(self.fault_since, self.last_velocity_t)
            held = float(z.t) - self.fault_since
            rate = self._hold_innovation_rate(float(z.t), nu_all[:2])
            self._review_carried_jump()
            ended = self.slow_fault_end is not None and (self.fix_jumps.shift(self.slow_fault_end) or (0, 0))[1] \
                == self.fix_jumps.span
            why = (f"held {held:.1f} s > max_hold_s" if o.max_hold_s is not None and held > o.max_hold_s else
                   f"the fault ended at {self.fix_jumps.time_of(self.slow_fault_end):.1f} s (the fixes jumped back; "
                   f"{self.fix_jumps.span} fixes since)" if ended else
                   f"no velocity aid for {unaided:.1f} s in a fault" if unaided > o.max_fault_unaided_s else
                   f"the innovation moved faster than {o.hold_divergence_m_s:g} m/s for "
                   f"{o.hold_divergence_window_s:g} s (now {rate:.1f} m/s): the estimate (not the receiver) is "
                   "running away" if self._hold_diverged(float(z.t), rate) else None)
            if why is not None:
                if not ended:
                    self._note_carried_jump()
                why += self.jump_note if ended else ""
                self.fault, self.open_jump, self.slow_fault_end, self.jump_note = False, None, None, ""
                self.hold_ended_t = float(z.t)
                self.nis_window.clear()
                self.cusum.reset()
                self._reset_position(z, R_all)
                rec.decision = "position_reset"
                rec.reason = f"{why}: position from the measurement"
                return
            # consistent again: the gate passed `recover_count` times in a row, and either the CUSUM has run
            # down or (`recover_on_window`) those innovations' summed NIS is inside its χ²(3·count) quantile at
            # `window_p`. After a long hold the state carries a legitimate offset against the measurement (the
            # receiver's slow error moved while unobserved; a pose graph lets a fault it absorbed go slowly):
            # consistent but not zero-mean, it would hold the CUSUM up forever. A hold that a jump opened (a step
            # fault's start) also waits for a later jump to undo it: during a long hold the receiver-bias state's
            # variance returns to its stationary value and the receiver's own slow error can cancel part of the
            # step, until the stepped fixes pass the gate
            window_ok = (o.recover_on_window and len(self.recent_nis) == o.recover_count
                         and sum(self.recent_nis) <= self.recover_gate)
            self._review_open_jump(fix_index)
            measuring = self._review_hold_jump(fix_index, rec)
            if (not measuring and self.open_jump is None and self.ok_run >= o.recover_count
                    and (self.cusum.level < o.recover_level or window_ok)):
                self.fault, self.hold_ended_t = False, float(z.t)
                self.nis_window.clear()
                self.cusum.reset()
                rec.decision = "recovered"
                rec.reason = (f"gate passed {self.ok_run} times in a row and CUSUM {self.cusum.level:.2f}"
                              f" < {o.recover_level:g}" if not window_ok else
                              f"gate passed {self.ok_run} times in a row and the window NIS is consistent")
                rec.reason += self.jump_note
                self.jump_note = ""
                self._note_carried_jump()
                self._update(nu, H, Rm)
            else:
                rec.decision = "fault_hold"
            return
        aided = float(z.t) - self.last_velocity_t <= o.max_fault_unaided_s
        if (cusum_alarm or window_alarm) and aided:
            self.fault, self.ok_run = True, 0
            self.fault_since = float(z.t)
            self.hold_innovations, self.hold_diverging_since = [], None
            rec.window_alarm = window_alarm and not cusum_alarm
            rec.decision = "drift_alarm"
            rec.reason = (f"CUSUM {self.cusum.level:.1f} > {o.cusum_h:g}" if cusum_alarm else
                          f"window NIS {rec.window_nis:.0f} > {self.window_gate:.0f}")
            self._classify_onset(float(z.t), fix_index, rec)
            return
        if not passes:
            if self.gated_since is None:
                self.gated_since = float(z.t)
            if not aided and float(z.t) - self.gated_since > o.max_fault_unaided_s:
                rec.reason = (f"gated for {float(z.t) - self.gated_since:.1f} s without velocity aid:"
                              " position from the measurement")
                self._reset_position(z, R_all)
                self.gated_since = None
                rec.decision = "position_reset"
                return
            rec.decision = "gated"
            return
        self.gated_since = None
        self._update(nu, H, Rm)
        rec.decision = "used"

    # -- output ---------------------------------------------------------------------------------------
    def output(self, rec: TwinEkfRecord | None = None) -> PoseEstimate:
        """The filtered pose (world ENU) with its 6×6 covariance (x y z roll pitch yaw; the attitude
        block is the world-frame error's) and velocity; `status` says what happened to the position."""
        cov = np.zeros((6, 6))
        cov[:3, :3] = self.P[:3, :3]
        cov[:3, 3:] = self.P[:3, 6:9]
        cov[3:, :3] = self.P[6:9, :3]
        cov[3:, 3:] = self.P[6:9, 6:9]
        status = "ok"
        if rec is not None:
            if rec.decision in ("drift_alarm", "fault_hold"):
                status = "position_fault"
            elif rec.decision == "gated":
                status = "position_rejected"
            elif rec.decision == "position_reset":
                status = "position_reset"
            elif rec.decision == "no_fix" and not rec.twin_fresh:
                status = "twin_stale"
            elif not rec.twin_fresh:
                status = "twin_stale"
        return PoseEstimate(t=float(self.t), position_world=self.p.copy(), quat_wxyz=_wxyz(self.R), covariance=cov,
                            velocity_world=self.v.copy(), status=status)


def records_csv_text(records: list[TwinEkfRecord]) -> str:
    """Per-estimate decisions as CSV: `#timestamp [ns],decision,nis_position,nis_velocity,nis_attitude,
    cusum,window_nis,fault,twin_fresh,reason` (`reason` is empty except at a transition)."""
    lines = ["#timestamp [ns],decision,nis_position,nis_velocity,nis_attitude,cusum,window_nis,fault,twin_fresh,"
             "reason\n"]
    for r in records:
        lines.append(f"{int(round(r.t * 1e9))},{r.decision},{r.nis_position!r},{r.nis_velocity!r},"
                     f"{r.nis_attitude!r},{r.cusum!r},{r.window_nis!r},{int(r.fault)},{int(r.twin_fresh)},"
                     f"{r.reason.replace(',', ';')}\n")
    return "".join(lines)
