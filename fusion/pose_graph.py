"""The GPS/VO/IMU pose graph (paper §3.2), online in ISAM2: `gps_vo_imu` (robust) and `gps_vo_imu_naive`.

Variables:
- X_k: the VIO keyframe poses (gtsam Pose3), expressed in the VIO's own gravity-aligned world frame;
- A: the VIO → ENU alignment T_enu_vio (Pose3 with a tight zero-tilt prior: yaw + translation free).
The ENU body pose of keyframe k is A ∘ X_k.

Factors:
- a tight prior X_0 = V_0 (fixes the VIO frame's gauge);
- an AttitudeFactorPose3 per keyframe: the VIO's gravity direction (`tilt_sigma_rad`), so GPS cannot tilt
  the chain;
- BetweenFactorPose3(X_{k−1}, X_k) = V_{k−1}⁻¹ V_k, its covariance from the VIO marginals (the growth
  of the `.cov.csv` covariance between the two keyframes, floored, plus `vio_rel_sigma_per_m` per
  metre); the paper's 0.1 when the VIO gives none;
- GPS: for a fix at time t_f between keyframes k and k+1 (time alignment: the VIO is interpolated at the
  fix's time of validity; a fix without VIO poses within `match_max_gap_s` on both sides is dropped), a
  CustomFactor on (A, X_k) with residual A·(X_k·δ).t − z, δ = V_k⁻¹ V(t_f), covariance diag(eph², eph², epv²).
- ground ranges (robust mode, `ground_range`): the depth camera's height above the ground plane at t_r, at most one
  every `ground_range_period_s`, as a CustomFactor on (A, X_k) with residual (A·(X_k·δ)).t_z − (ground + range),
  its σ the range's own, Huber, after a χ²₁ gate on its innovation (a roof or a table fails it). The VIO's climb
  (a mount rotation error tilts its travel) and the receiver's slow vertical error are otherwise told apart by
  nothing; the ground is. A range is used once the VIO keyframe after it is in the graph and a later one is being
  added (the same order online, where the range of a frame arrives after that frame's keyframe, and offline).

A is first initialised in closed form (4-DoF) once the GPS has moved `align_min_baseline_m`; the
buffered fixes then enter the graph. Online: a keyframe enters when the VIO delivers it, a fix when it
has arrived (t_f + latency) and the VIO keyframe after t_f exists. Output (causal) at every keyframe.

Robust mode (`gps_vo_imu`) models the GPS error as a Gauss–Markov bias plus white noise (the usual
single-frequency receiver model: a share of eph²/epv² is a bias with correlation time `gps_bias_tau_s`),
one bias state G_j per used fix, so the slow GPS error is not averaged away as if it
were white and the covariance stays honest. The share is measured on the receiver's own fixes
(`gps_error_model: estimate`, `fusion.gps_error_split`: the fix-to-fix changes against the VIO's are its white
part), from `gps_model_min_fixes` changes on; until then, and with `fixed`, it is `gps_bias_fraction`, a generic
receiver's figure, the same as `gps_imu`'s, not the simulator's. It also adds the Huber kernel on GPS factors, a
χ² gate on each fix's innovation (ν, S = J P Jᵀ + R with P the joint marginal of A, X_k and the bias), and a CUSUM
on the normalised innovations of the fixes that passed it. The CUSUM starts only once the alignment's yaw
σ is down to `drift_arm_yaw_sigma_deg`: before that the fixes are still what the heading rests on, a drift
cannot be told from a heading error, and an alarm would remove the heading with them. A CUSUM alarm
puts the GPS into a fault state: the GPS factors added since the drift's onset (the CUSUM's last zero) are
removed from the graph, and fixes are refused until `recover_fixes` consecutive fixes pass the gate again.

A step fault outlasts that test: while fixes are refused the graph's uncertainty grows, until a fix 10 m off
passes the gate and the graph follows the step; when the step ends, the true fixes are then the ones refused.
So the robust graph also follows each fix against its own dead reckoning (`FixJumps`: the fix-to-fix change
less the VIO's, through the alignment). When a fix is refused or raises the alarm, a level shift in the last
`STEP_LOOKBACK_S` larger than `step_jump_sigma` × the shifts' own robust σ, which took the fixes away from the
graph's estimate (the end of a fault the graph held against brings them back to it) and not back to an earlier
level, is a step's start: the GPS is held (`fault_hold`) until a later shift undoes it, then
recovers as after any alarm. Every decision is recorded per fix.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field

import gtsam
import numpy as np
from gtsam.symbol_shorthand import A, G, X

from skytwin.core.errors import FusionError
from skytwin.core.measurements import GroundRange, PoseEstimate
from skytwin.fusion.align import fit_yaw_translation
from skytwin.fusion.covariance import tangent_to_world, world_to_tangent
from skytwin.fusion.fix_jumps import LOOKBACKS_S, UNDO_FRACTION, FixJumps
from skytwin.fusion.gating import ChiSquareGate, Cusum
from skytwin.fusion.gps import GpsTrack
from skytwin.fusion.gps_error_split import SlowShareEstimator
from skytwin.fusion.options import PoseGraphOptions
from skytwin.fusion.vio_track import VioTrack

log = logging.getLogger(__name__)
ALIGN_KEY = A(0)
HISTORY_FIXES = 120  # how far back a drift alarm may remove fixes
HEADING_GUESS_SIGMA_DEG = 15.0  # 1-σ of a compass heading with uncalibrated hard iron, before the GPS alignment
STEP_LOOKBACK_S = 30.0  # how far back from a refused fix a step's start is looked for [s]


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _quat_wxyz(rot: gtsam.Rot3) -> np.ndarray:
    q = rot.toQuaternion()
    return np.array([q.w(), q.x(), q.y(), q.z()])


def gps_prediction(a: gtsam.Pose3, x: gtsam.Pose3, delta: gtsam.Pose3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(h, ∂h/∂ξ_A, ∂h/∂ξ_X) of h = A·(X·δ).t, right-perturbation Jacobians (3×6 each, [ω, v])."""
    R_a, R_x = a.rotation().matrix(), x.rotation().matrix()
    p = x.transformFrom(delta.translation())
    h = a.transformFrom(p)
    H_a = np.hstack([-R_a @ _skew(p), R_a])
    H_x = R_a @ np.hstack([-R_x @ _skew(delta.translation()), R_x])
    return h, H_a, H_x


def _gps_error_function(z: np.ndarray, delta: gtsam.Pose3, with_bias: bool):
    def error(this: gtsam.CustomFactor, values: gtsam.Values, H) -> np.ndarray:
        keys = this.keys()
        a, x = values.atPose3(keys[0]), values.atPose3(keys[1])
        h, H_a, H_x = gps_prediction(a, x, delta)
        if with_bias:
            h = h + values.atVector(keys[2])
        if H is not None:
            H[0] = H_a
            H[1] = H_x
            if with_bias:
                H[2] = np.eye(3)
        return h - z
    return error


def _height_error_function(z: float, delta: gtsam.Pose3):
    """(A·(X·δ)).t_z − z: the ENU height of the interpolated body pose against a ground range's [m]."""
    def error(this: gtsam.CustomFactor, values: gtsam.Values, H) -> np.ndarray:
        keys = this.keys()
        h, H_a, H_x = gps_prediction(values.atPose3(keys[0]), values.atPose3(keys[1]), delta)
        if H is not None:
            H[0] = H_a[2:3]
            H[1] = H_x[2:3]
        return np.array([h[2] - z])
    return error


def _gauss_markov_error_function(phi: float):
    """b_j − φ·b_{j−1} (first-order Gauss–Markov step), Jacobians [−φI, I]."""
    def error(this: gtsam.CustomFactor, values: gtsam.Values, H) -> np.ndarray:
        keys = this.keys()
        b0, b1 = values.atVector(keys[0]), values.atVector(keys[1])
        if H is not None:
            H[0] = -phi * np.eye(3)
            H[1] = np.eye(3)
        return b1 - phi * b0
    return error


@dataclass
class FixRecord:
    """What the graph did with one fix: `decision` ∈ used, used_initial, gated, drift_alarm, fault_hold,
    removed (used, then taken out on a drift alarm), unmatched, unaligned_end."""

    t: float
    decision: str
    chi2: float = float("nan")
    cusum: float = float("nan")


@dataclass
class PoseGraphResult:
    causal: list[PoseEstimate]
    smoothed: list[PoseEstimate]
    fixes: list[FixRecord]
    stats: dict = field(default_factory=dict)


class GpsVioGraph:
    """Runs the online pose graph over a VIO track and a GPS track (see the module docstring)."""

    def __init__(self, vio: VioTrack, gps: GpsTrack, options: PoseGraphOptions | None = None) -> None:
        self.vio, self.gps, self.o = vio, gps, options or PoseGraphOptions()
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(0.01)
        self.isam = gtsam.ISAM2(params)
        self.est: gtsam.Values | None = None
        self.n_keyframes = 0
        self.aligned = False
        self.buffer: list[tuple[int, int, float, gtsam.Pose3]] = []  # (fix, k, α, δ) before alignment
        self.records: list[FixRecord] = []
        self.gate = ChiSquareGate(self.o.gate_chi2_p)
        self.cusum = Cusum(self.o.cusum_k, self.o.cusum_h)
        self.fault = False
        self.drift_armed_t: float | None = None  # when the CUSUM started (see the module docstring)
        self.ok_run = 0
        # accepted fixes since the last CUSUM reset: (record index, factor index, CUSUM accumulators [g⁺, g⁻])
        self.history: list[tuple[int, int, np.ndarray]] = []
        self.last_fix_t = -np.inf
        self.last_decision = ""
        self.a_guess: gtsam.Pose3 | None = None
        self.bias_on = self.o.robust and self.o.gps_bias_model
        self.last_bias: tuple[int, float] | None = None  # (bias index j, fix time) of the newest G_j
        self.n_bias = 0
        self._pending_bias: dict[int, np.ndarray] = {}  # initial guesses of bias states not yet in the graph
        #: R_enu_vio before the GPS alignment (e.g. from the magnetometer); None = identity (yaw unknown)
        self.heading_guess: gtsam.Rot3 | None = None
        self._pending_fixes: list[int] = []  # fixes pushed, not yet due (online stepping)
        self.jumps = FixJumps()  # the fixes against the VIO's dead reckoning (robust mode, `step_jump_sigma`)
        #: the slow share of eph²/epv² in use: `gps_bias_fraction` until `gps_error_model: estimate` has measured
        #: it on the tracked fixes (`SlowShareEstimator`)
        self.bias_share = self.o.gps_bias_fraction
        self.share_estimator = SlowShareEstimator(self.o.gps_bias_tau_s, self.o.gps_model_min_fixes,
                                                  self.o.gps_bias_share_min, self.o.gps_bias_share_max)
        self._tracked: tuple[int, np.ndarray, np.ndarray] | None = None  # (fix, z ENU, VIO position) last tracked
        self.open_step: tuple[int, np.ndarray, float, float] | None = None  # (index, shift [m], t [s], tolerance)
        self._innovations: deque[tuple[int, np.ndarray]] = deque(maxlen=self.jumps.keep)  # (index, ν_h [m])
        self._pending_ranges: list[GroundRange] = []  # ground ranges pushed, not yet due
        self.range_gate = ChiSquareGate(self.o.gate_chi2_p, dof=1)
        self.last_range_t = -np.inf  # the last range taken into the graph [s]
        #: what became of each ground range pushed: used, gated, unaligned, unmatched, skipped (the period)
        self.range_decisions: dict[str, int] = {}

    # -- noise models -------------------------------------------------------------------------------------
    def _between_noise(self, k: int) -> gtsam.noiseModel.Base:
        o, vio = self.o, self.vio
        c0, c1 = vio.cov[k - 1], vio.cov[k]
        step = vio.poses[k - 1].between(vio.poses[k])
        dist = float(np.linalg.norm(step.translation()))
        if np.isfinite(c0).all() and np.isfinite(c1).all():
            floor = np.r_[[o.vio_min_step_var] * 3, [o.vio_min_step_rot_var] * 3]
            var_world = np.maximum(np.diag(c1) - np.diag(c0), floor) * o.vio_cov_scale
        else:
            var_world = np.full(6, o.vio_fallback_var)
        var_world[:3] += (o.vio_rel_sigma_per_m * dist) ** 2
        dt = float(vio.t[k] - vio.t[k - 1])
        var_world[:3] += o.vio_rel_sigma_per_sqrt_s ** 2 * dt
        var_world[2] += o.vio_vertical_sigma_per_sqrt_s ** 2 * dt
        var_world[3:] += o.vio_rel_sigma_rot_rad ** 2
        var_world = np.minimum(var_world, [o.vio_max_step_var] * 3 + [o.vio_max_step_rot_var] * 3)
        cov = world_to_tangent(np.diag(var_world), vio.poses[k - 1].rotation().matrix())
        return gtsam.noiseModel.Gaussian.Covariance(cov)

    def _sigma(self, fix: int) -> np.ndarray:
        return self.gps.sigma[fix] * self.o.gps_sigma_scale

    def _white_sigma(self, fix: int) -> np.ndarray:
        return self._sigma(fix) * (np.sqrt(1.0 - self.bias_share) if self.bias_on else 1.0)

    def _bias_step(self, fix: int) -> tuple[float, np.ndarray]:
        """(φ, process variance per axis) from the newest bias state to this fix; φ = 0 for the first."""
        var = self.bias_share * self._sigma(fix) ** 2
        if self.last_bias is None:
            return 0.0, var
        phi = float(np.exp(-(self.gps.t[fix] - self.last_bias[1]) / self.o.gps_bias_tau_s))
        return phi, var * (1.0 - phi ** 2)

    def _gps_noise(self, fix: int) -> gtsam.noiseModel.Base:
        base = gtsam.noiseModel.Diagonal.Sigmas(self._white_sigma(fix))
        if self.o.robust:
            return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(self.o.huber_k), base)
        return base

    def _gps_factors(self, fix: int, k: int, delta: gtsam.Pose3) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
        """The GPS factor of a fix (first in the graph) and, with the bias model, its new bias state G_j."""
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        keys = [ALIGN_KEY, X(k)]
        if self.bias_on:
            j = self.n_bias
            keys.append(G(j))
        graph.add(gtsam.CustomFactor(self._gps_noise(fix), keys,
                                     _gps_error_function(self.gps.enu[fix].copy(), delta, self.bias_on)))
        if self.bias_on:
            phi, q = self._bias_step(fix)
            if self.last_bias is None:
                graph.add(gtsam.PriorFactorVector(G(j), np.zeros(3), gtsam.noiseModel.Diagonal.Sigmas(np.sqrt(q))))
                values.insert(G(j), np.zeros(3))
            else:
                j0 = self.last_bias[0]
                graph.add(gtsam.CustomFactor(gtsam.noiseModel.Diagonal.Sigmas(np.sqrt(q)), [G(j0), G(j)],
                                             _gauss_markov_error_function(phi)))
                previous = self.est.atVector(G(j0)) if self.est is not None and self.est.exists(G(j0)) \
                    else self._pending_bias.get(j0, np.zeros(3))
                values.insert(G(j), phi * previous)
                self._pending_bias[j] = phi * previous
            self.last_bias = (j, float(self.gps.t[fix]))
            self.n_bias += 1
        return graph, values

    # -- graph steps --------------------------------------------------------------------------------------
    def _update(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values | None = None,
                remove: list[int] | None = None) -> list[int]:
        try:
            if remove:
                result = self.isam.update(graph, values or gtsam.Values(), remove)
            else:
                result = self.isam.update(graph, values or gtsam.Values())
        except RuntimeError as error:
            raise FusionError(f"pose graph: ISAM2 update failed ({error})") from None
        self.est = self.isam.calculateEstimate()
        return list(result.getNewFactorsIndices())

    def add_keyframe(self, k: int) -> None:
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        if k == 0:
            graph.add(gtsam.PriorFactorPose3(X(0), self.vio.poses[0], gtsam.noiseModel.Isotropic.Sigma(6, 1e-4)))
            values.insert(X(0), self.vio.poses[0])
        else:
            step = self.vio.poses[k - 1].between(self.vio.poses[k])
            graph.add(gtsam.BetweenFactorPose3(X(k - 1), X(k), step, self._between_noise(k)))
            values.insert(X(k), self.est.atPose3(X(k - 1)).compose(step))
            # the VIO's gravity direction (its frame is gravity-aligned): body "up" as the VIO measured it
            up_body = self.vio.poses[k].rotation().unrotate(np.array([0.0, 0.0, 1.0]))
            graph.add(gtsam.AttitudeFactorPose3(X(k), gtsam.Unit3(np.array([0.0, 0.0, 1.0])),
                                                gtsam.noiseModel.Isotropic.Sigma(2, self.o.tilt_sigma_rad),
                                                gtsam.Unit3(up_body)))
        self._update(graph, values)
        self.n_keyframes = k + 1

    def _try_align(self) -> None:
        fixes = [b[0] for b in self.buffer]
        z = self.gps.enu[fixes]
        if len(fixes) < self.o.align_min_fixes or np.linalg.norm((z - z[0])[:, :2], axis=1).max() \
                < self.o.align_min_baseline_m:
            return
        p = np.array([self.est.atPose3(X(k)).transformFrom(d.translation()) for _f, k, _a, d in self.buffer])
        yaw, t = fit_yaw_translation(p, z, 1.0 / self.gps.sigma[fixes, 0] ** 2)
        z_sigma = 1e3
        if self.o.takeoff_height_m is not None:  # the launch pad fixes the vertical offset
            t = np.array([t[0], t[1], self._takeoff_offset_z()])
            z_sigma = self.o.takeoff_height_sigma_m
        a0 = gtsam.Pose3(gtsam.Rot3.Yaw(yaw), t)
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        graph.add(gtsam.PriorFactorPose3(ALIGN_KEY, a0, gtsam.noiseModel.Diagonal.Sigmas(
            [1e-3, 1e-3, 10.0, 1e3, 1e3, z_sigma])))
        values.insert(ALIGN_KEY, a0)
        for fix, k, _alpha, delta in self.buffer:
            g, v = self._gps_factors(fix, k, delta)
            graph.push_back(g)
            values.insert(v)
            self.records.append(FixRecord(float(self.gps.t[fix]), "used_initial"))
        self._update(graph, values)
        self._update(gtsam.NonlinearFactorGraph())
        self.aligned = True
        self.buffer.clear()
        log.info("pose graph: VIO→ENU aligned at fix t=%.1f s (yaw %.1f°)", self.gps.t[fixes[-1]], np.degrees(yaw))

    def _innovation(self, fix: int, k: int, delta: gtsam.Pose3) -> tuple[np.ndarray, np.ndarray, float]:
        """(ν, S, the alignment's yaw variance [rad²]) of a fix before it is used."""
        a, x = self.est.atPose3(ALIGN_KEY), self.est.atPose3(X(k))
        h, H_a, H_x = gps_prediction(a, x, delta)
        keys, blocks = [ALIGN_KEY, X(k)], [H_a, H_x]
        extra = self._white_sigma(fix) ** 2
        if self.bias_on:
            phi, q = self._bias_step(fix)
            extra = extra + q
            if self.last_bias is not None:
                keys.append(G(self.last_bias[0]))
                blocks.append(phi * np.eye(3))
                h = h + phi * self.est.atVector(G(self.last_bias[0]))
        P = self.isam.jointMarginalCovariance(keys).fullMatrix()
        J = np.hstack(blocks)
        S = J @ P @ J.T + np.diag(extra)
        # A's tangent is [ω, v] in its own frame; its rotation is a yaw, so ω_z is the world yaw
        return self.gps.enu[fix] - h, S, float(P[2, 2])

    def add_fix(self, fix: int) -> None:
        t_f = float(self.gps.t[fix])
        match = self.vio.bracket(t_f, self.o.match_max_gap_s)
        if match is None:
            self.records.append(FixRecord(t_f, "unmatched"))
            if self.a_guess is None and self.est is not None:  # e.g. a fix just before the VIO's first pose
                k = int(np.argmin(np.abs(self.vio.t[:self.n_keyframes] - t_f)))
                if abs(self.vio.t[k] - t_f) <= 2.0 * self.o.match_max_gap_s:
                    self.a_guess = self._guess(self.gps.enu[fix], self.est.atPose3(X(k)).translation())
            return
        k, alpha = match
        delta = self.vio.relative(k, alpha)
        self.last_fix_t = t_f
        if not self.aligned:
            if self.a_guess is None:
                self.a_guess = self._guess(self.gps.enu[fix], self.est.atPose3(X(k)).transformFrom(delta.translation()))
            self.buffer.append((fix, k, alpha, delta))
            self._refresh_guess()
            self._try_align()
            self.last_decision = "aligning" if not self.aligned else "used"
            return
        if not self.o.robust:
            self._update(*self._one(fix, k, delta))
            self.records.append(FixRecord(t_f, "used"))
            self.last_decision = "used"
            return
        self._refresh_share()
        nu, S, yaw_var = self._innovation(fix, k, delta)
        stat = self.gate.statistic(nu, S)
        passes = stat <= self.gate.threshold
        if self.drift_armed_t is None and yaw_var <= np.radians(self.o.drift_arm_yaw_sigma_deg) ** 2:
            self.drift_armed_t = t_f
            log.info("pose graph: heading known to %.1f° at t=%.1f s; drift detection starts",
                     np.degrees(np.sqrt(yaw_var)), t_f)
        self._track(fix, k, delta, nu)
        if self.open_step is not None:
            ended = self._step_ended(t_f)
            if ended is None:
                self.records.append(FixRecord(t_f, "fault_hold", stat, self.cusum.level))
                self.last_decision = "gps_fault"
                return
            if ended == "undone":  # the fixes are back at their level before the step: as good as then
                self.fault = False
                self.cusum.reset()
                self.history.clear()
                passes = True
        if not passes:
            self._look_for_step(t_f)
        if self.fault:
            self.ok_run = self.ok_run + 1 if passes else 0
            if self.ok_run < self.o.recover_fixes:
                self.records.append(FixRecord(t_f, "fault_hold", stat, self.cusum.level))
                self.last_decision = "gps_fault"
                return
            self.fault = False
            self.cusum.reset()
            self.history.clear()
            log.info("pose graph: GPS consistent again at t=%.1f s; fault state ends", t_f)
        elif not passes:
            self.records.append(FixRecord(t_f, "gated", stat, self.cusum.level))
            self.last_decision = "gps_rejected"
            return
        alarm = self.drift_armed_t is not None and self.cusum.update(nu / np.sqrt(np.diag(S)))
        if alarm:
            self._drift_alarm(t_f, stat)
            self._look_for_step(t_f)
            return
        indices = self._update(*self._one(fix, k, delta))
        self.records.append(FixRecord(t_f, "used", stat, self.cusum.level))
        if self.drift_armed_t is None:  # the heading's own fixes are never removed
            self.last_decision = "used"
            return
        self.history.append((len(self.records) - 1, indices[0], np.concatenate([self.cusum.pos, self.cusum.neg])))
        del self.history[:-HISTORY_FIXES]
        self.last_decision = "used"

    # -- step faults (module docstring) -----------------------------------------------------------------------
    def _track(self, fix: int, k: int, delta: gtsam.Pose3, nu: np.ndarray) -> None:
        """Add the fix to `jumps`: its horizontal change since the previous fix less the VIO's own, rotated into
        ENU by the alignment (the track restarts after a fix that was not tracked); keep its innovation `nu`."""
        if self.o.step_jump_sigma is None:
            return
        p_vio = np.asarray(self.vio.poses[k].transformFrom(delta.translation()), dtype=float)
        z = np.asarray(self.gps.enu[fix], dtype=float)
        change = None
        if self._tracked is not None and self._tracked[0] == fix - 1:
            moved = self.est.atPose3(ALIGN_KEY).rotation().rotate(p_vio - self._tracked[2])
            change = (z - self._tracked[1])[:2] - np.asarray(moved, dtype=float)[:2]
            sigma = float(np.sqrt(0.5 * (self._sigma(fix)[0] ** 2 + self._sigma(fix - 1)[0] ** 2)))
            self.share_estimator.add(float(self.gps.t[fix] - self.gps.t[fix - 1]), change, sigma)
        self._tracked = (fix, z, p_vio)
        index = self.jumps.add(float(self.gps.t[fix]), change)
        self._innovations.append((index, np.asarray(nu, dtype=float)[:2].copy()))

    def _refresh_share(self) -> None:
        """With `gps_error_model: estimate`, the slow share measured on the fixes tracked so far (causal: a fix is
        weighed with what was known before it), once there are `gps_model_min_fixes` changes."""
        if self.bias_on and self.o.gps_error_model == "estimate":
            share = self.share_estimator.share()
            if share is not None:
                self.bias_share = share

    def _moved_away(self, index: int) -> bool:
        """Whether the shift at `index` took the fixes away from the graph's estimate: their mean horizontal
        innovation over the span after it is larger than over the span before. A step's start does; the end of
        a fault the graph did not follow (a ramp it held against) brings them back to the estimate."""
        span = self.jumps.span
        before = [v for i, v in self._innovations if index - span <= i < index]
        after = [v for i, v in self._innovations if index <= i < index + span]
        if not before or not after:
            return True
        return float(np.linalg.norm(np.mean(after, axis=0))) > float(np.linalg.norm(np.mean(before, axis=0)))

    def _step_threshold(self) -> float:
        """The size [m] a level shift must exceed to be a step's start (`step_jump_sigma`); inf while the track
        is too short to measure its own scatter."""
        scatter = self.jumps.shift_scatter()
        if scatter is None:
            return np.inf
        return max(self.o.step_jump_min_m, self.o.step_jump_sigma * scatter)

    def _look_for_step(self, t_f: float) -> None:
        """A refused fix or an alarm: a step's start in the last `STEP_LOOKBACK_S` (measured over a full span,
        larger than the threshold, away from the graph's estimate, not back to an earlier level) opens a hold that
        waits for its undoing."""
        if self.open_step is not None or self.drift_armed_t is None or self.o.step_jump_sigma is None:
            return
        threshold = self._step_threshold()
        if not np.isfinite(threshold):
            return
        for i in self.jumps.candidates(t_f - STEP_LOOKBACK_S, 0.5 * threshold):
            measured = self.jumps.shift(i)
            if (measured is None or measured[1] < self.jumps.span or np.linalg.norm(measured[0]) <= threshold
                    or not self._moved_away(i) or self.jumps.returned(i, measured[0], LOOKBACKS_S) is not None):
                continue
            # the undoing shift is the same size to UNDO_FRACTION, or to 3 σ of the sum of two shifts' noise
            tolerance = max(UNDO_FRACTION * float(np.linalg.norm(measured[0])),
                            3.0 * np.sqrt(2.0) * threshold / self.o.step_jump_sigma)
            self.open_step, self.fault, self.ok_run = (i, measured[0], t_f, tolerance), True, 0
            log.info("pose graph: the fixes jumped %.1f m at t=%.1f s (threshold %.1f m): a step fault; the GPS is "
                     "held until that is undone", float(np.linalg.norm(measured[0])), self.jumps.time_of(i), threshold)
            return

    def _step_ended(self, t_f: float) -> str | None:
        """Whether the open step is over: "undone" (a later shift undid it: the same size to its tolerance, the
        other way), "timeout" (held for `step_max_hold_s`; the ordinary recovery follows) or None."""
        index, shift, opened, tolerance = self.open_step
        undo = self.jumps.undoing(index, shift, tolerance)
        if undo is None and t_f - opened < self.o.step_max_hold_s:
            return None
        self.open_step, self.ok_run = None, 0
        if undo is not None:
            log.info("pose graph: the step of t=%.1f s was undone at t=%.1f s; the GPS is used again",
                     self.jumps.time_of(index), self.jumps.time_of(undo))
            return "undone"
        log.info("pose graph: the step of t=%.1f s not undone after %.0f s; the hold ends",
                 self.jumps.time_of(index), self.o.step_max_hold_s)
        return "timeout"

    def _guess(self, z: np.ndarray, p_vio: np.ndarray) -> gtsam.Pose3:
        """The VIO → ENU guess before the alignment: `heading_guess` (or identity) through one fix (its height
        from the launch pad when `takeoff_height_m` is known)."""
        rot = self.heading_guess or gtsam.Rot3()
        t = np.asarray(z, dtype=float) - rot.rotate(np.asarray(p_vio, dtype=float))
        if self.o.takeoff_height_m is not None:
            t[2] = self._takeoff_offset_z()
        return gtsam.Pose3(rot, t)

    def _refresh_guess(self) -> None:
        """Before the alignment: the guess's translation as the mean over the buffered fixes (one fix alone
        carries its full eph; the heading stays the guess's)."""
        rot = (self.a_guess or gtsam.Pose3()).rotation()
        offsets = [self.gps.enu[f] - rot.rotate(self.est.atPose3(X(k)).transformFrom(d.translation()))
                   for f, k, _a, d in self.buffer]
        t = np.mean(offsets, axis=0)
        if self.o.takeoff_height_m is not None:
            t[2] = self._takeoff_offset_z()
        self.a_guess = gtsam.Pose3(rot, t)

    def _takeoff_offset_z(self) -> float:
        """A's z translation that puts the first keyframe at the take-off height (A's rotation is a yaw)."""
        return float(self.o.takeoff_height_m - self.vio.poses[0].translation()[2])

    def _one(self, fix: int, k: int, delta: gtsam.Pose3) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
        return self._gps_factors(fix, k, delta)

    def _drift_alarm(self, t_f: float, stat: float) -> None:
        """Enter the fault state; remove the fixes since the onset of the alarming accumulator (its last zero)."""
        self.fault, self.ok_run = True, 0
        which = int(np.argmax(np.concatenate([self.cusum.pos, self.cusum.neg])))
        start = 0
        for i, (_r, _f, acc) in enumerate(self.history):
            if acc[which] == 0.0:
                start = i + 1
        onset = self.history[start:]
        remove = [factor for _r, factor, _acc in onset]
        for r, _factor, _acc in onset:
            self.records[r].decision = "removed"
        self.records.append(FixRecord(t_f, "drift_alarm", stat, self.cusum.level))
        if remove:
            self._update(gtsam.NonlinearFactorGraph(), None, remove)
        log.info("pose graph: GPS drift alarm at t=%.1f s; %d fixes since its onset removed", t_f, len(remove))
        self.history.clear()
        self.last_decision = "gps_fault"

    # -- output -------------------------------------------------------------------------------------------
    def enu_pose(self, k: int, values: gtsam.Values | None = None) -> tuple[gtsam.Pose3, np.ndarray]:
        """ENU body pose of keyframe k and its world (x y z roll pitch yaw) covariance."""
        values = values or self.est
        x = values.atPose3(X(k))
        if not self.aligned:
            a = self.a_guess or gtsam.Pose3()
            pose = a.compose(x)
            spread = 1e4 if self.a_guess is None else float(np.sum((pose.translation() - self._first_z()) ** 2))
            up = 25.0 if self.o.takeoff_height_m is None else self.o.takeoff_height_sigma_m ** 2 + 0.01
            yaw = np.pi ** 2 / 3 if self.heading_guess is None else np.radians(HEADING_GUESS_SIGMA_DEG) ** 2
            tilt = self.o.tilt_sigma_rad ** 2  # roll and pitch are the VIO's (gravity), aligned or not
            cov = np.diag([25.0 + spread, 25.0 + spread, up, tilt, tilt, yaw])
            return pose, cov
        a = values.atPose3(ALIGN_KEY)
        pose = a.compose(x)
        P = self.isam.jointMarginalCovariance([ALIGN_KEY, X(k)]).fullMatrix()
        J = np.hstack([x.inverse().AdjointMap(), np.eye(6)])
        return pose, tangent_to_world(J @ P @ J.T, pose.rotation().matrix())

    def _first_z(self) -> np.ndarray:
        return self.gps.enu[self.buffer[0][0]] if self.buffer else np.zeros(3)

    def output(self, k: int) -> PoseEstimate:
        pose, cov = self.enu_pose(k)
        status = "aligning" if not self.aligned else ("no_gps" if self.vio.t[k] - self.last_fix_t > 2.5
                                                       else (self.last_decision or "ok"))
        if status == "used":
            status = "ok"
        return PoseEstimate(float(self.vio.t[k]), pose.translation(), _quat_wxyz(pose.rotation()), cov,
                            status=status)

    # -- ground ranges ------------------------------------------------------------------------------------
    def push_range(self, reading: GroundRange) -> None:
        """Queue a ground range (robust mode with `ground_range` only; otherwise ignored). Pushed in time order."""
        if self.o.robust and self.o.ground_range:
            self._pending_ranges.append(reading)

    def _range_due(self, t_r: float, t_now: float) -> bool:
        """The keyframe at or after t_r is in the graph, and a later time is being stepped."""
        n = self.n_keyframes
        after = int(np.searchsorted(self.vio.t[:n], t_r, side="left"))
        return after < n and float(self.vio.t[after]) < t_now

    def _use_due_ranges(self, t_now: float) -> None:
        while self._pending_ranges and self._range_due(float(self._pending_ranges[0].t), t_now):
            self._add_range(self._pending_ranges.pop(0))

    def _decide_range(self, decision: str) -> None:
        self.range_decisions[decision] = self.range_decisions.get(decision, 0) + 1

    def _add_range(self, reading: GroundRange) -> None:
        t_r = float(reading.t)
        if t_r - self.last_range_t < self.o.ground_range_period_s - 1e-6:
            self._decide_range("skipped")
            return
        match = self.vio.bracket(t_r, self.o.match_max_gap_s)
        if match is None:
            self._decide_range("unmatched")
            return
        if not self.aligned:  # A's height is the launch pad's until then; nothing to tie a range to
            self._decide_range("unaligned")
            return
        self.last_range_t = t_r
        k, alpha = match
        delta = self.vio.relative(k, alpha)
        z = self.o.ground_height_m + float(reading.range_m)
        h, H_a, H_x = gps_prediction(self.est.atPose3(ALIGN_KEY), self.est.atPose3(X(k)), delta)
        J = np.hstack([H_a[2], H_x[2]])
        P = self.isam.jointMarginalCovariance([ALIGN_KEY, X(k)]).fullMatrix()
        S = np.array([[float(J @ P @ J) + float(reading.sigma_m) ** 2]])
        if not self.range_gate.passes(np.array([z - h[2]]), S):
            self._decide_range("gated")
            return
        noise = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(self.o.huber_k),
                                               gtsam.noiseModel.Isotropic.Sigma(1, float(reading.sigma_m)))
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.CustomFactor(noise, [ALIGN_KEY, X(k)], _height_error_function(z, delta)))
        self._update(graph)
        self._decide_range("used")

    # -- driver (the same stepping offline and online) -----------------------------------------------------
    def push_fix(self, fix: int) -> None:
        """Queue fix `fix` of the GPS track; it is used once due: it has arrived (t_f + latency) and the VIO
        keyframe after t_f exists. Pushing it early is harmless (nothing is used before it is due)."""
        self._pending_fixes.append(fix)

    def _due(self, fix: int, t_now: float, inclusive: bool) -> bool:
        t_f = float(self.gps.t[fix])
        n = self.n_keyframes
        after = int(np.searchsorted(self.vio.t[:n], t_f, side="left"))
        if after >= n:
            return False
        event = max(t_f + self.gps.latency_s, float(self.vio.t[after]))
        return event <= t_now if inclusive else event < t_now

    def _use_due_fixes(self, t_now: float, inclusive: bool) -> None:
        while self._pending_fixes and self._due(self._pending_fixes[0], t_now, inclusive):
            self.add_fix(self._pending_fixes.pop(0))

    def step_keyframe(self, k: int) -> PoseEstimate | None:
        """Take VIO keyframe k (already in the VIO track): the fixes due before it, the keyframe, the fixes
        due at its time; returns its causal ENU estimate (None before anything ties the VIO to ENU)."""
        t_k = float(self.vio.t[k])
        self._use_due_fixes(t_k, inclusive=False)
        self._use_due_ranges(t_k)
        self.add_keyframe(k)
        self._use_due_fixes(t_k, inclusive=True)
        if self.a_guess is not None or self.aligned:
            return self.output(k)
        return None

    def finish(self) -> PoseGraphResult:
        """Use the fixes still due after the last keyframe; the causal outputs are the caller's."""
        for fix in self._pending_fixes:
            after = int(np.searchsorted(self.vio.t[:self.n_keyframes], self.gps.t[fix], side="left"))
            if after >= self.n_keyframes:
                self.records.append(FixRecord(float(self.gps.t[fix]), "unmatched"))
            else:
                self.add_fix(fix)
        self._pending_fixes.clear()
        self._use_due_ranges(np.inf)
        self._decide_range_leftovers()
        if not self.aligned:
            raise FusionError("pose graph: the GPS never moved far enough to align the VIO with ENU "
                              f"({self.o.align_min_baseline_m} m horizontally over ≥ {self.o.align_min_fixes} "
                              "matched fixes)")
        self.records.sort(key=lambda r: r.t)
        smoothed = []
        for k in range(self.n_keyframes):
            pose, cov = self.enu_pose(k)
            smoothed.append(PoseEstimate(float(self.vio.t[k]), pose.translation(), _quat_wxyz(pose.rotation()), cov))
        decisions: dict[str, int] = {}
        for r in self.records:
            decisions[r.decision] = decisions.get(r.decision, 0) + 1
        stats = {"fix_decisions": decisions, "drift_detection_from_s": self.drift_armed_t}
        if self.bias_on:
            measured = self.o.gps_error_model == "estimate" and self.share_estimator.share() is not None
            stats.update({"gps_bias_share": round(self.bias_share, 4), "gps_bias_tau_s": self.o.gps_bias_tau_s,
                          "gps_model": "estimated" if measured else "fixed"})
        if self.range_decisions:
            stats["ground_ranges"] = dict(sorted(self.range_decisions.items()))
        return PoseGraphResult([], smoothed, self.records, stats)

    def _decide_range_leftovers(self) -> None:
        for _reading in self._pending_ranges:  # after the last keyframe: nothing to tie them to
            self._decide_range("unmatched")
        self._pending_ranges.clear()

    def run(self, ranges: list[GroundRange] | tuple[GroundRange, ...] = ()) -> PoseGraphResult:
        """Offline: every keyframe and fix of the two tracks (and the ground ranges given, in time order), in the
        online order."""
        for reading in ranges:
            self.push_range(reading)
        for fix in range(len(self.gps)):
            self.push_fix(fix)
        causal = [out for k in range(len(self.vio)) if (out := self.step_keyframe(k)) is not None]
        result = self.finish()
        result.causal = causal
        return result
