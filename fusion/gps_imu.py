"""`gps_imu`: IMU preintegration + GPS factors in ISAM2, no camera; causal output at ≥ 10 Hz.

Runs on any log with `mav0/imu0/` and `mav0/gps0/` (car or drone, GPS 0.1–10 Hz, IMU 100–400 Hz).
World ENU, body FLU. One call fuses one contiguous IMU segment (`fusion.imu.split_at_gaps` cuts a log at
its IMU gaps; `fusion.run` joins the segments).

- Keyframes sit at the fixes' times of validity, and every `keyframe_max_gap_s` without one. A fix is
  used only once it has *arrived* (t + latency_s), so the output at time τ knows only what a live
  system knew at τ.
- Consecutive keyframes are joined by a CombinedImuFactor (bias random walk inside), and by nothing
  else: between fixes the state is the IMU's dead reckoning, and no prior fights it. Each fix is a GPS
  factor with covariance diag(eph², eph², epv²) · `gps_sigma_scale`². With `gps_bias_model` that error
  is split into a Gauss–Markov bias state G_j per fix (`gps_bias_fraction` of the variance,
  correlation time `gps_bias_tau_s`) and a white part, so the covariance does not shrink as if the
  fixes were independent.
- The only priors sit on the first keyframe, where the graph needs them to be determinate: tilt from
  the accelerometer (`tilt_prior_rad`, widened ×`moving_tilt_scale` when the IMU says the vehicle was
  not at rest), a *weak* yaw prior of `yaw_prior_sigma_rad`, a weak first velocity (0 ±
  `velocity_prior_m_s`: an IMU cannot tell standing from cruising) and the biases.
- Heading without waiting: `heading_candidates` ISAM2 smoothers start at once from yaws 360°/n apart,
  each with that weak prior, and are fed the same factors. The output is the lowest-cost one; once the
  GPS has moved `heading_min_baseline_m` horizontally (over ≥ 3 fixes; 2 with the non-holonomic
  constraint), or after `heading_max_wait_s`
  (a vehicle standing still: the cost of eight graphs is then not worth paying), the others are dropped.
- Output between keyframes: the last keyframe's state predicted through the IMU received since, with
  the current bias estimate. Covariance: the keyframe's joint pose, velocity and bias marginal carried
  through that prediction, plus the preintegration covariance (an unknown speed shows as a position
  variance growing with Δt²). While several hypotheses run, the status is "initialising", and where
  their dead-reckoned positions disagree by more than `hypothesis_spread_m` (the heading matters: the
  vehicle has moved sideways since the last fix), the position is not one hypothesis's guess: after
  one fix it is the fix itself horizontally, the mean over a uniform heading, with the mixture's
  covariance; after two, the GPS's constant-velocity extrapolation.
- Smoothed output: one Levenberg–Marquardt pass over the whole graph (every keyframe, the early
  stretch included), started from the ISAM2 estimate, written at the causal grid's times by
  predicting each keyframe's smoothed state through the IMU and spreading the mismatch at the next
  keyframe linearly over the interval.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, G, V, X

from skytwin.core.errors import FusionError
from skytwin.core.measurements import PoseEstimate
from skytwin.fusion.covariance import tangent_to_world
from skytwin.fusion.gps import GpsTrack
from skytwin.fusion.imu import ImuArrays, ImuNoise, integrate, is_at_rest, preintegration_params, tilt_from_accel
from skytwin.fusion.options import GpsImuOptions

log = logging.getLogger(__name__)


def _quat_wxyz(rot: gtsam.Rot3) -> np.ndarray:
    q = rot.toQuaternion()
    return np.array([q.w(), q.x(), q.y(), q.z()])


@dataclass
class _Keyframe:
    t: float
    index: int
    fix: int | None  # index into the GpsTrack, or None


@dataclass
class GpsImuResult:
    causal: list[PoseEstimate]
    smoothed: list[PoseEstimate]
    stats: dict = field(default_factory=dict)


def _constant(a: np.ndarray) -> np.ndarray:
    """`a`, read-only: a Jacobian block shared by every call (gtsam copies what it is handed)."""
    a.flags.writeable = False
    return a


#: I₃, the Jacobian of a residual that is linear in a 3-vector state with unit gain. The custom factors'
#: callbacks run each time ISAM2 relinearises (tens of thousands of times a flight), so their constant
#: blocks are built once.
_EYE3 = _constant(np.eye(3))


def _biased_gps_error(z: np.ndarray):
    """Residual pose.t + b − z on (X, G); Jacobians [0 | R] and I."""
    z = np.array(z, dtype=float)

    def error(this, values, H):
        keys = this.keys()
        pose, b = values.atPose3(keys[0]), values.atVector(keys[1])
        if H is not None:
            J = np.zeros((3, 6))
            J[:, 3:] = pose.rotation().matrix()
            H[0] = J
            H[1] = _EYE3
        return pose.translation() + b - z
    return error


def _nonholonomic_error(this, values, H):
    """Residual: the body-frame lateral and vertical velocity, (Rᵀ·v)_{y,z}, on (X, V); Jacobians
    [[Rᵀv]×_{y,z} | 0] (right perturbation of the rotation) and (Rᵀ)_{y,z}."""
    keys = this.keys()
    pose, v = values.atPose3(keys[0]), values.atVector(keys[1])
    R = pose.rotation().matrix()
    v_body = R.T @ v
    if H is not None:
        skew = np.array([[0.0, -v_body[2], v_body[1]], [v_body[2], 0.0, -v_body[0]], [-v_body[1], v_body[0], 0.0]])
        H[0] = np.hstack([skew[1:], np.zeros((2, 3))])
        H[1] = R.T[1:]
    return v_body[1:]


def _gauss_markov(phi: float):
    """Residual b_j − φ b_{j−1}."""
    minus_phi = _constant(-phi * np.eye(3))

    def error(this, values, H):
        keys = this.keys()
        if H is not None:
            H[0] = minus_phi
            H[1] = _EYE3
        return values.atVector(keys[1]) - phi * values.atVector(keys[0])
    return error


class _Hypothesis:
    """One ISAM2 smoother started from one initial yaw."""

    def __init__(self, yaw: float):
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(0.01)
        params.relinearizeSkip = 1  # gtsam's default (10) would leave a sparse fix linearised at a stale state
        params.setFactorization("QR")  # Cholesky squares the condition number: a long outage then fails
        self.isam = gtsam.ISAM2(params)
        self.yaw0 = yaw
        self.nav: gtsam.NavState | None = None  # last keyframe's state
        self.bias = gtsam.imuBias.ConstantBias()
        self.gps_bias = np.zeros(3)  # last fix's G
        self.cov: np.ndarray | None = None  # last keyframe's world 6×6
        self.joint: np.ndarray | None = None  # last keyframe's joint 15×15 of (X tangent, V, B)

    def cost(self) -> float:
        return float(self.isam.getFactorsUnsafe().error(self.isam.calculateEstimate()))

    def refresh(self, k: int, with_gps_bias: bool, need_cov: bool) -> None:
        pose = self.isam.calculateEstimatePose3(X(k))
        self.nav = gtsam.NavState(pose, self.isam.calculateEstimateVector(V(k)))
        self.bias = self.isam.calculateEstimateConstantBias(B(k))
        if with_gps_bias:
            self.gps_bias = self.isam.calculateEstimateVector(G(k))
        if need_cov:
            self.joint = joint_state_covariance(self.isam, k)
            self.cov = tangent_to_world(self.joint[:6, :6], pose.rotation().matrix())


def joint_state_covariance(isam: gtsam.ISAM2, k: int) -> np.ndarray:
    """Joint marginal 15×15 of keyframe k: X(k) in its tangent [ω_b rad, v_b m], V(k) world [m/s],
    B(k) [accel m/s², gyro rad/s]. Dead reckoning from k needs the cross terms: the position error
    it adds is v·Δt plus the bias and tilt errors integrated, and they are correlated."""
    keys = [X(k), V(k), B(k)]
    joint = isam.jointMarginalCovariance(gtsam.KeyVector(keys))
    out = np.block([[np.atleast_2d(joint.at(a, b)) for b in keys] for a in keys])
    return 0.5 * (out + out.T)


def perturbed_states(nav: gtsam.NavState, bias, eps: float = 1e-6) -> list[tuple[gtsam.NavState, object]]:
    """The 15 (NavState, ConstantBias) of `prediction_jacobian`'s forward differences: the keyframe state
    with one coordinate of (X tangent, V, B) moved by `eps`. They depend on the keyframe only, so a
    predictor builds them once instead of at every output time."""
    pose, v = nav.pose(), nav.velocity()
    acc, gyro = bias.accelerometer(), bias.gyroscope()
    out = []
    for i in range(15):
        step = np.zeros(15)
        step[i] = eps
        out.append((gtsam.NavState(pose.retract(step[:6]), v + step[6:9]),
                    gtsam.imuBias.ConstantBias(acc + step[9:12], gyro + step[12:15])))
    return out


def prediction_jacobian(pim, nav: gtsam.NavState, bias, eps: float = 1e-6,
                        perturbed: list[tuple[gtsam.NavState, object]] | None = None) -> np.ndarray:
    """6×15 ∂(world position [m], world rotation [rad]) of `pim.predict(nav, bias)` with respect to the
    keyframe state (X tangent, V, B) of `joint_state_covariance`, by forward differences (the predict
    is linear in v and in the first-order bias correction, and smooth in the pose). `perturbed`: the
    `perturbed_states(nav, bias, eps)`, if already built."""
    base = pim.predict(nav, bias).pose()
    R_t = base.rotation()
    R, p = R_t.matrix(), base.translation()
    J = np.zeros((6, 15))
    for i, (n, b) in enumerate(perturbed if perturbed is not None else perturbed_states(nav, bias, eps)):
        out = pim.predict(n, b).pose()
        J[0:3, i] = (out.translation() - p) / eps
        J[3:6, i] = R @ gtsam.Rot3.Logmap(R_t.between(out.rotation())) / eps
    return J


class GpsImuFuser:
    """Offline driver of the online GPS/IMU smoother over one IMU segment (see the module docstring)."""

    def __init__(self, imu: ImuArrays, gps: GpsTrack, noise: ImuNoise, options: GpsImuOptions | None = None):
        self.imu, self.gps, self.o = imu, gps, options or GpsImuOptions()
        self.params = preintegration_params(noise, self.o.imu_noise_scale, self.o.imu_bias_walk_scale)
        self.keyframes: list[_Keyframe] = []
        self.hyps: list[_Hypothesis] = []
        self.best: _Hypothesis | None = None
        self.stats = {"fixes_used": 0, "fixes_dropped_late": 0, "keyframes_without_fix": 0,
                      "heading_resolved_t": None}
        self._last_fix_kf: _Keyframe | None = None

    # -- helpers ----------------------------------------------------------------------------------------
    def _pim(self, t_a: float, t_b: float, bias=None) -> gtsam.PreintegratedCombinedMeasurements:
        pim = gtsam.PreintegratedCombinedMeasurements(self.params, bias or gtsam.imuBias.ConstantBias())
        integrate(pim, self.imu, t_a, t_b)
        return pim

    def _gps_factors(self, k: int, fix: int) -> list:
        """The fix's factor(s) on keyframe k; with the bias model also the Gauss–Markov link of G(k) to the
        previous fix's bias (or its prior at the first fix)."""
        o = self.o
        sigma = self.gps.sigma[fix] * o.gps_sigma_scale
        if not o.gps_bias_model:
            return [gtsam.GPSFactor(X(k), self.gps.enu[fix], gtsam.noiseModel.Diagonal.Sigmas(sigma))]
        white = gtsam.noiseModel.Diagonal.Sigmas(sigma * np.sqrt(1.0 - o.gps_bias_fraction))
        factors = [gtsam.CustomFactor(white, [X(k), G(k)], _biased_gps_error(self.gps.enu[fix]))]
        var = o.gps_bias_fraction * sigma ** 2
        prev = self._last_fix_kf
        if prev is None:
            factors.append(gtsam.PriorFactorVector(G(k), np.zeros(3), gtsam.noiseModel.Diagonal.Sigmas(np.sqrt(var))))
        else:
            phi = float(np.exp(-(self.gps.t[fix] - prev.t) / o.gps_bias_tau_s))
            noise = gtsam.noiseModel.Diagonal.Sigmas(np.sqrt(var * (1.0 - phi ** 2)))
            factors.append(gtsam.CustomFactor(noise, [G(prev.index), G(k)], _gauss_markov(phi)))
        return factors

    def _phi(self, fix: int) -> float:
        prev = self._last_fix_kf
        return 0.0 if prev is None else float(np.exp(-(self.gps.t[fix] - prev.t) / self.o.gps_bias_tau_s))

    # -- start ------------------------------------------------------------------------------------------
    def _start(self, t: float, fix: int) -> None:
        """First keyframe: its priors and the yaw hypotheses (see the module docstring)."""
        o = self.o
        window = (self.imu.t >= t - o.rest_window_s) & (self.imu.t <= t + o.rest_window_s)
        if window.sum() < 2:  # too few samples around the first fix: the nearest ones
            window = np.zeros(len(self.imu.t), bool)
            window[:min(len(self.imu.t), 10)] = True
        at_rest = is_at_rest(self.imu.gyro[window], self.imu.accel[window])
        self.stats["at_rest_at_start"] = bool(at_rest)
        R0 = tilt_from_accel(self.imu.accel[window].mean(axis=0))
        tilt = o.tilt_prior_rad * (1.0 if at_rest else o.moving_tilt_scale)
        v_sigma = o.velocity_prior_m_s
        kf = _Keyframe(t, 0, fix)
        self.keyframes.append(kf)
        bias_prior = gtsam.noiseModel.Diagonal.Sigmas(np.r_[[o.accel_bias_prior_m_s2] * 3,
                                                            [o.gyro_bias_prior_rad_s] * 3])
        n = o.heading_candidates
        for j in range(n):
            yaw = 2 * np.pi * j / n
            hyp = _Hypothesis(yaw)
            graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
            pose = gtsam.Pose3(gtsam.Rot3.Yaw(yaw).compose(R0), self.gps.enu[fix])
            graph.add(gtsam.PriorFactorPose3(X(0), pose, gtsam.noiseModel.Diagonal.Sigmas(
                [tilt, tilt, o.yaw_prior_sigma_rad, 100.0, 100.0, 100.0])))
            graph.add(gtsam.PriorFactorVector(V(0), np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, v_sigma)))
            graph.add(gtsam.PriorFactorConstantBias(B(0), gtsam.imuBias.ConstantBias(), bias_prior))
            for factor in self._gps_factors(0, fix):
                graph.add(factor)
            values.insert(X(0), pose)
            values.insert(V(0), np.zeros(3))
            values.insert(B(0), gtsam.imuBias.ConstantBias())
            if o.gps_bias_model:
                values.insert(G(0), np.zeros(3))
            hyp.isam.update(graph, values)
            hyp.refresh(0, o.gps_bias_model, need_cov=False)
            self.hyps.append(hyp)
        self._last_fix_kf = kf
        self._choose()

    def _choose(self) -> None:
        """Pick the lowest-cost hypothesis; drop the others once the heading is observable."""
        k = self.keyframes[-1].index
        if len(self.hyps) > 1:
            costs = [h.cost() for h in self.hyps]
            self.best = self.hyps[int(np.argmin(costs))]
            fixes = [kf.fix for kf in self.keyframes if kf.fix is not None]
            span = self.gps.enu[fixes][:, :2]
            baseline = float(np.linalg.norm(span - span[0], axis=1).max())
            waited = self.keyframes[-1].t - self.keyframes[0].t
            # two fixes fix the heading of a vehicle that moves along its body x (the non-holonomic
            # constraint); otherwise the velocity and the yaw need a third
            min_fixes = 2 if self.o.nonholonomic_sigma_m_s is not None else 3
            if (len(fixes) >= min_fixes and baseline >= self.o.heading_min_baseline_m) \
                    or waited > self.o.heading_max_wait_s:
                self.hyps = [self.best]
                self.stats["heading_resolved_t"] = self.keyframes[-1].t
                if baseline < self.o.heading_min_baseline_m:
                    log.warning("gps_imu: no %.1f m of GPS travel in %.0f s; keeping the best heading hypothesis, "
                                "its yaw held only by the weak prior", self.o.heading_min_baseline_m, waited)
                yaw = self.best.nav.pose().rotation().ypr()[0]
                log.info("gps_imu: heading resolved at t=%.1f s: %.0f° (from the %.0f° hypothesis; costs %s)",
                         self.keyframes[-1].t, np.degrees(yaw), np.degrees(self.best.yaw0),
                         ", ".join(f"{c:.1f}" for c in costs))
        else:
            self.best = self.hyps[0]
        self.best.refresh(k, self.o.gps_bias_model and self.keyframes[-1].fix is not None, need_cov=True)

    # -- online steps -----------------------------------------------------------------------------------
    def _add_keyframe(self, t: float, fix: int | None) -> None:
        if not self.keyframes:
            self._start(t, fix)
            return
        prev = self.keyframes[-1]
        kf = _Keyframe(t, prev.index + 1, fix)
        self.keyframes.append(kf)
        k, o = kf.index, self.o
        pim = self._pim(prev.t, t, self.best.bias)
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.CombinedImuFactor(X(k - 1), V(k - 1), X(k), V(k), B(k - 1), B(k), pim))
        if fix is not None:
            for factor in self._gps_factors(k, fix):
                graph.add(factor)
        else:
            self.stats["keyframes_without_fix"] += 1
        if o.nonholonomic_sigma_m_s is not None:  # a wheeled vehicle does not slide sideways or leave the road
            graph.add(gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(2, o.nonholonomic_sigma_m_s),
                                         [X(k), V(k)], _nonholonomic_error))
        for hyp in self.hyps:
            predicted = pim.predict(hyp.nav, hyp.bias)
            values = gtsam.Values()
            values.insert(X(k), predicted.pose())
            values.insert(V(k), predicted.velocity())
            values.insert(B(k), hyp.bias)
            if fix is not None and o.gps_bias_model:
                values.insert(G(k), self._phi(fix) * hyp.gps_bias)
            try:
                hyp.isam.update(graph, values)
            except RuntimeError as error:
                raise FusionError(f"gps_imu: ISAM2 update failed at t={t:.2f} s "
                                  f"({str(error).strip().splitlines()[0]})") from None
            if fix is not None:  # a fix after a long dead-reckoned stretch: iterate, judge hypotheses converged
                for _ in range(o.heading_iterations if len(self.hyps) > 1 else o.fix_iterations):
                    hyp.isam.update()
            hyp.refresh(k, o.gps_bias_model and fix is not None, need_cov=False)
        if fix is not None:
            self._last_fix_kf = kf
        self._choose()

    def run(self) -> GpsImuResult:
        """Process the segment in arrival order; return causal (≥ 10 Hz) and smoothed estimates."""
        o = self.o
        ticks = self._ticks()
        causal: list[PoseEstimate] = []
        predictor: _Predictor | None = None
        others: list[_Predictor] = []
        for tick, changed in self._fuse(ticks):
            if changed or predictor is None:
                t_k = self.keyframes[-1].t
                predictor = _Predictor(self.params, self.imu, t_k, self.best.nav, self.best.bias, self.best.cov,
                                       joint=self.best.joint)
                others = [_Predictor(self.params, self.imu, t_k, h.nav, h.bias, np.zeros((6, 6)))
                          for h in self.hyps if h is not self.best]
            estimate = predictor.at(float(tick), status="ok" if len(self.hyps) == 1 else "initialising")
            if others:
                spread = max(np.linalg.norm(p.at(float(tick)).position_world - estimate.position_world)
                             for p in others)
                if spread > o.hypothesis_spread_m:
                    estimate = self._extrapolated(estimate)
            causal.append(estimate)
        self._settle_heading()
        return GpsImuResult(causal, self._smoothed(ticks), dict(self.stats))

    def fit(self) -> np.ndarray:
        """The graph of `run` (the same keyframes, factors and batch solve) without its outputs, which
        `estimate_gps_bias_share` does not use: the smoothed fix residuals z − p̂ (M×3, ENU [m]), as
        `smoothed_fix_residuals`."""
        for _ in self._fuse(self._ticks()):
            pass
        self._settle_heading()
        self._solve()
        return self.smoothed_fix_residuals

    def _ticks(self) -> np.ndarray:
        """The causal output grid [s], from the first fix's arrival to the segment's last IMU sample."""
        gps, imu = self.gps, self.imu
        inside = (gps.t >= imu.t[0]) & (gps.t <= imu.t[-1])
        if not inside.any():
            raise FusionError(f"gps_imu: no GPS fix inside the IMU's time span [{imu.t[0]:.3f}, {imu.t[-1]:.3f}] s")
        return self._grid(gps.t[np.flatnonzero(inside)[0]] + gps.latency_s, imu.t[-1])

    def _fuse(self, ticks: np.ndarray):
        """Add the keyframes due by each tick (the fixes arrived by then, or one after `keyframe_max_gap_s`
        without); yields (tick, whether a keyframe was added)."""
        gps, imu, o = self.gps, self.imu, self.o
        fixes = np.flatnonzero((gps.t >= imu.t[0]) & (gps.t <= imu.t[-1]))
        arrivals = gps.t[fixes] + gps.latency_s
        next_fix = 0
        for tick in ticks:
            changed = False
            while next_fix < len(fixes) and arrivals[next_fix] <= tick + 1e-9:
                i = int(fixes[next_fix])
                t_fix = float(gps.t[i])
                if self.keyframes and t_fix <= self.keyframes[-1].t + 1e-6:
                    self.stats["fixes_dropped_late"] += 1
                else:
                    self._add_keyframe(t_fix, i)
                    self.stats["fixes_used"] += 1
                    changed = True
                next_fix += 1
            if tick - self.keyframes[-1].t > o.keyframe_max_gap_s + 1e-9:
                self._add_keyframe(float(tick), None)
                changed = True
            yield tick, changed

    def _settle_heading(self) -> None:
        """At the segment's end, keep only the best heading hypothesis (warning if several still ran)."""
        if len(self.hyps) > 1:
            log.warning("gps_imu: the GPS never moved %.1f m horizontally; the heading stays the best of %d "
                        "hypotheses, with its weak prior's variance", self.o.heading_min_baseline_m, len(self.hyps))
            self.hyps = [self.best]

    def _extrapolated(self, estimate: PoseEstimate) -> PoseEstimate:
        """While the heading is unresolved, the IMU's dead reckoning may run off in any of the hypotheses'
        directions. After one fix, the position is `_heading_averaged`; after two, the GPS's own
        constant-velocity extrapolation from its last two fixes, with the fixes' covariance plus the
        distance extrapolated, squared, in every direction. Rotation is the best hypothesis's."""
        fixes = [kf for kf in self.keyframes if kf.fix is not None]
        last = fixes[-1]
        if len(fixes) == 1:
            return _heading_averaged(estimate, self.gps.enu[last.fix])
        p = self.gps.enu[last.fix]
        v = (p - self.gps.enu[fixes[-2].fix]) / (last.t - fixes[-2].t)
        dt = estimate.t - last.t
        cov = np.array(estimate.covariance)
        cov[:3, :3] = self.gps.covariance(last.fix) + np.eye(3) * (np.linalg.norm(v) * dt + 1.0) ** 2
        cov[:3, 3:] = cov[3:, :3] = 0.0
        return PoseEstimate(estimate.t, p + v * dt, estimate.quat_wxyz, cov, v, status="initialising")

    def _grid(self, t_first: float, t_last: float) -> np.ndarray:
        period = 1.0 / self.o.output_rate_hz
        first_tick = int(np.ceil(t_first / period - 1e-9))
        last_tick = int(np.floor(t_last / period + 1e-9))
        return np.round(np.arange(first_tick, last_tick + 1) * period, 9)

    def _solve(self):
        """(estimate, marginal covariance by key) of the best hypothesis's whole graph re-solved in batch by
        Levenberg–Marquardt from the ISAM2 estimate (that estimate if the batch solve fails); sets
        `stats["smoothed_cost"]` and `smoothed_fix_residuals` (M×3, ENU [m])."""
        isam = self.best.isam
        graph, initial = isam.getFactorsUnsafe(), isam.calculateEstimate()
        try:
            params = gtsam.LevenbergMarquardtParams()
            params.setMaxIterations(self.o.smoother_max_iterations)
            est = gtsam.LevenbergMarquardtOptimizer(graph, initial, params).optimize()
            marginals = gtsam.Marginals(graph, est)
            marginal = marginals.marginalCovariance
        except RuntimeError as error:  # the ISAM2 solution is still a smoothed one
            log.warning("gps_imu: batch smoothing failed (%s); the ISAM2 estimate is written",
                        str(error).strip().splitlines()[0])
            est, marginal = initial, isam.marginalCovariance
        self.stats["smoothed_cost"] = round(float(graph.error(est)), 3)
        self.smoothed_fix_residuals = np.array([self.gps.enu[kf.fix] - est.atPose3(X(kf.index)).translation()
                                                for kf in self.keyframes if kf.fix is not None])
        return est, marginal

    def _smoothed(self, ticks: np.ndarray) -> list[PoseEstimate]:
        """The whole graph re-solved in batch, written at `ticks` (and every keyframe before the first)."""
        est, marginal = self._solve()
        kfs = self.keyframes
        times = np.concatenate([[kfs[0].t], ticks[ticks > kfs[0].t + 1e-9]])
        out: list[PoseEstimate] = []
        j = 0
        for k, kf in enumerate(kfs):
            pose = est.atPose3(X(kf.index))
            nav = gtsam.NavState(pose, est.atVector(V(kf.index)))
            bias = est.atConstantBias(B(kf.index))
            cov = tangent_to_world(marginal(X(kf.index)), pose.rotation().matrix())
            t_end, mismatch = np.inf, None
            if k + 1 < len(kfs):
                t_end = kfs[k + 1].t
                pim = gtsam.PreintegratedCombinedMeasurements(self.params, bias)
                integrate(pim, self.imu, kf.t, t_end)
                mismatch = est.atPose3(X(kfs[k + 1].index)).translation() - pim.predict(nav, bias).pose().translation()
            predictor = _Predictor(self.params, self.imu, kf.t, nav, bias, cov, mismatch, t_end)
            while j < len(times) and times[j] < t_end - 1e-9:
                out.append(predictor.at(float(times[j])))
                j += 1
        return out


def estimate_gps_bias_share(imu: ImuArrays, gps: GpsTrack, noise: ImuNoise, options: GpsImuOptions
                            ) -> tuple[float | None, dict]:
    """The share of the receiver's eph²/epv² that is slow, from the log itself; None if it cannot tell.

    The first `gps_model_window_s` of the segment are smoothed with the GPS taken as white at its
    stated σ. A white error stays in the residuals z − p̂ (the IMU does not follow it); an error slow
    enough for the IMU trajectory to follow is absorbed. So mean(r²/σ²) over the fixes is the white
    share as the smoother sees it, and 1 − that is the slow share (clipped to
    [`gps_bias_share_min`, `gps_bias_share_max`]). It trusts eph/epv as the total; the correlation
    time is not estimated (`gps_bias_tau_s`, or the user's). Needs `gps_model_min_fixes` fixes."""
    o = options
    t_end = min(imu.t[-1], imu.t[0] + o.gps_model_window_s)
    inside = (gps.t >= imu.t[0]) & (gps.t <= t_end)
    if inside.sum() < o.gps_model_min_fixes:
        return None, {"gps_model": f"too few fixes ({int(inside.sum())}) to estimate; defaults used"}
    keep = imu.t <= t_end
    window = ImuArrays(imu.t[keep], imu.gyro[keep], imu.accel[keep])
    white = o.model_copy(update={"gps_bias_model": False})
    fuser = GpsImuFuser(window, gps, noise, white)
    residuals = fuser.fit()  # only the residuals are used: `run`'s outputs would be thrown away
    sigma = gps.sigma[[kf.fix for kf in fuser.keyframes if kf.fix is not None]] * o.gps_sigma_scale
    ratio = float(np.mean((residuals / sigma) ** 2))
    share = float(np.clip(1.0 - ratio, o.gps_bias_share_min, o.gps_bias_share_max))
    return share, {"gps_model": "estimated", "gps_white_ratio": round(ratio, 4),
                   "gps_model_fixes": int(inside.sum())}


def _heading_averaged(estimate: PoseEstimate, fix_enu: np.ndarray) -> PoseEstimate:
    """The minimum-mean-square-error position after a single fix, when every heading is as likely.

    `estimate` is one hypothesis's dead reckoning from the fix: horizontal displacement d [m] from
    `fix_enu` (ENU [m]), position covariance P. The same displacement turned by a uniform yaw about
    the vertical averages to zero, so the mean is the fix horizontally and the hypothesis's height
    vertically, and the horizontal covariance is that of the mixture, ½ (tr P_hh + |d|²) I₂ [m²]: the
    distance the vehicle may have gone, in any direction."""
    p = np.asarray(estimate.position_world, dtype=float)
    d = p[:2] - fix_enu[:2]
    cov = np.array(estimate.covariance, dtype=float)
    horizontal = 0.5 * (np.trace(cov[:2, :2]) + float(d @ d))
    cov[:2, :2] = np.eye(2) * horizontal
    cov[:2, 2] = cov[2, :2] = 0.0
    cov[:3, 3:] = cov[3:, :3] = 0.0
    mean = np.array([fix_enu[0], fix_enu[1], p[2]])
    return PoseEstimate(estimate.t, mean, estimate.quat_wxyz, cov, np.zeros(3), status="initialising")


class _Predictor:
    """A keyframe's state carried forward through the IMU, sample by sample, for times ≥ its own.

    Covariance [world x y z roll pitch yaw]: with `joint` (the keyframe's 15×15, see
    `joint_state_covariance`) the keyframe's pose, velocity and bias errors propagated through the
    prediction, plus the IMU noise integrated since; without it, the keyframe's pose marginal plus that
    noise (the velocity and bias errors then left out).

    `mismatch` (3,) [m] at `t_end`, if given, is added in proportion (t − t_k)/(t_end − t_k): the
    smoothed output then meets the next keyframe."""

    def __init__(self, params, imu: ImuArrays, t_k: float, nav: gtsam.NavState, bias, cov: np.ndarray,
                 mismatch: np.ndarray | None = None, t_end: float | None = None, joint: np.ndarray | None = None):
        self.params, self.imu, self.t_k, self.nav, self.bias, self.cov = params, imu, t_k, nav, bias, cov
        self.joint = joint
        self.pim = gtsam.PreintegratedCombinedMeasurements(params, bias)
        self.t = t_k
        self.mismatch, self.t_end = mismatch, t_end
        self._perturbed: list | None = None  # `perturbed_states` of the keyframe, built on first use

    def at(self, t: float, status: str = "ok") -> PoseEstimate:
        if t > self.t:
            integrate(self.pim, self.imu, self.t, t)
            self.t = t
        nav, cov = self.nav, self.cov
        if t > self.t_k:
            nav = self.pim.predict(self.nav, self.bias)
            R = self.nav.pose().rotation().matrix()
            extra = self.pim.preintMeasCov()
            if self.joint is not None:  # the keyframe's own error carried forward, not only its pose's
                if self._perturbed is None:
                    self._perturbed = perturbed_states(self.nav, self.bias)
                J = prediction_jacobian(self.pim, self.nav, self.bias, perturbed=self._perturbed)
                cov = J @ self.joint @ J.T
            cov = cov.copy()
            cov[0:3, 0:3] += R @ extra[3:6, 3:6] @ R.T
            cov[3:6, 3:6] += R @ extra[0:3, 0:3] @ R.T
        pose = nav.pose()
        p = pose.translation()
        if self.mismatch is not None and self.t_end > self.t_k:
            p = p + self.mismatch * min(max((t - self.t_k) / (self.t_end - self.t_k), 0.0), 1.0)
        return PoseEstimate(t, p, _quat_wxyz(pose.rotation()), cov, nav.velocity(), status=status)
