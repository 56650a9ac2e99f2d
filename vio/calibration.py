"""Online camera–IMU calibration: the time offset and the mount rotation as states of a small GTSAM problem.

A calibration tool's `sensor.yaml` is a prior, not the truth. Between two consecutive frames A and B, a
feature with depth z_A at ray x_A in camera A must appear at ray x_B in camera B where the camera's motion
puts it:

    p_B = R_cB_cA · (z_A·x_A − t_cA_cB),   R_cA_cB = R_bcᵀ · R_bA_bB(δ) · R_bc,
    t_cA_cB = R_bcᵀ · (d_A + (R_bA_bB(δ) − I) · t_bc),

where R_bA_bB(δ) integrates the bias-corrected gyro over [t_A + δ, t_B + δ], δ is the camera's residual time
offset on the IMU's clock (the image's middle row truly exposed at t + δ; the written `timeshift_cam_imu`
already applied) and d_A is the body's displacement over the interval from the VIO's propagated velocity.
Over 50 ms the camera's rotation dominates the image motion, so a wrong mount rotation or time offset
shows as a pixel residual of every feature; the translation's share, and with it the depth noise, stays
small. (Two-view rotations between frames further apart, by PnP or the essential matrix, are not used: at
6–10 m depth and a 55° field of view the rotation and the translation trade off, and their errors were
degrees.) The two states (Rot3 R_bc, Vector1 δ) have priors at the written values; all pixel residuals enter
as one vectorised CustomFactor (numerical Jacobians over the four parameters), with Huber weights and a
pixel noise taken from the residuals' own spread (never a simulator constant). Levenberg–Marquardt solves it
every few pairs over a sliding window, and gtsam.Marginals gives the σ.

Observability and safety: while the motion excites nothing, the prior holds the state and the marginal σ
stays near the prior's. An estimate farther from its prior than `gate_sigmas` prior σ is refused (counted),
and the VIO uses an estimate only once its σ is below `apply_below` times the prior σ. The mount
translation is not estimated here (over 50 ms it moves a feature by far less than a pixel): it stays at its
prior, and its σ is reported as the prior's.

Frames: body = IMU = FLU, camera optical; R_bc maps camera vectors into the body. The rotation estimate is
reported as the body-frame rotation vector ρ with R_bc = Exp(ρ) · R_bc,prior.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import gtsam
import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.vio.options import CalibrationOptions

C = gtsam.symbol_shorthand.C  # the mount rotation R_bc
D = gtsam.symbol_shorthand.D  # the residual time offset δ [s]

#: gyro samples kept [s]: longer than the longest pair plus the largest offset searched
GYRO_HISTORY_S = 3.0
#: half-width [s] of the window the rate at a pair's ends is averaged over
RATE_HALF_WINDOW_S = 0.02
#: numerical-Jacobian step (rad for the rotation, s for the offset)
JACOBIAN_STEP = (1e-6, 1e-6)


@dataclass(frozen=True)
class CalibrationEstimate:
    """One solve's result: time [s], δ [s], R_bc, ρ [rad] (body frame), and their 1-σ."""

    t: float
    time_offset_s: float
    R_body_camera: np.ndarray
    rotation_error_rad: np.ndarray
    time_offset_sigma_s: float
    rotation_sigma_rad: np.ndarray
    pairs: int
    translation_m: np.ndarray | None = None  #: the mount translation [m] and its σ, when it was estimated
    translation_sigma_m: np.ndarray | None = None


@dataclass
class _Pair:
    """Two consecutive frames A → B: their shared features, the gyro around them and the VIO's motion."""

    t_a: float
    t_b: float
    bias: np.ndarray  # gyro bias [rad/s] for the integration
    displacement_body: np.ndarray  # the body's displacement A → B in body A [m] (the VIO's velocity · dt)
    samples: tuple[np.ndarray, np.ndarray]  # the gyro samples around the interval
    points_a: np.ndarray  # n×3 [m], camera A
    rays_b: np.ndarray  # n×3 normalised rays (z = 1), camera B
    delta_lin: float = 0.0
    R_gyro: np.ndarray = field(default_factory=lambda: np.eye(3))  # R_bA_bB integrated at delta_lin
    omega_a: np.ndarray = field(default_factory=lambda: np.zeros(3))
    omega_b: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class _Frame:
    t: float
    ids: np.ndarray
    rays: np.ndarray  # N×3 normalised pinhole rays (z = 1), middle-row time
    depth: np.ndarray  # N [m], NaN where unknown
    velocity_world: np.ndarray
    R_world_body: np.ndarray
    bias: np.ndarray


def _gyro_at(times: np.ndarray, rates: np.ndarray, t: float) -> np.ndarray:
    """The body rate [rad/s] at `t`: the linearly interpolated gyro averaged over ±`RATE_HALF_WINDOW_S`, so the
    offset's Jacobian follows the motion rather than the gyro's white noise."""
    grid = t + np.linspace(-RATE_HALF_WINDOW_S, RATE_HALF_WINDOW_S, 9)
    return np.array([np.interp(grid, times, rates[:, i]).mean() for i in range(3)])


def body_frame_sigma(R_bc: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """The per-axis 1-σ, in the body frame, of a 3×3 covariance of a right (camera-side) perturbation ξ of the mount
    R_bc: the body-frame perturbation is R_bc·ξ."""
    R = np.asarray(R_bc, float)
    return np.sqrt(np.clip(np.diag(R @ np.asarray(covariance, float) @ R.T), 0.0, None))


def integrate_gyro(times: np.ndarray, rates: np.ndarray, bias: np.ndarray, t0: float, t1: float) -> Rotation:
    """R_b(t0)_b(t1): the bias-corrected gyro, linearly interpolated between samples, integrated with the
    midpoint of each piece."""
    inner = times[(times > t0) & (times < t1)]
    knots = np.concatenate([[t0], inner, [t1]])
    mids = 0.5 * (knots[:-1] + knots[1:])
    omega = np.stack([np.interp(mids, times, rates[:, i]) for i in range(3)], axis=1) - bias
    steps = Rotation.from_rotvec(omega * np.diff(knots)[:, None])
    out = Rotation.identity()
    for step in steps:
        out = out * step
    return out


class OnlineCalibration:
    """Collects keyframe pairs and the gyro; solves for (R_bc, δ) with their priors. See the module docstring."""

    def __init__(self, options: CalibrationOptions, T_body_camera_prior: np.ndarray) -> None:
        self.options = options
        T = np.asarray(T_body_camera_prior, float)
        self.R_prior = Rotation.from_matrix(T[:3, :3])
        self.t_bc = T[:3, 3].copy()  #: the mount translation [m] (the prior; not estimated)
        self.K: np.ndarray | None = None  #: the pinhole camera matrix, set with the first frame
        self.R = self.R_prior  # current estimate
        self.t_mount: np.ndarray | None = None  #: the smoother's mount translation [m] and σ (mount_in_smoother)
        #: the smoother's latest intrinsics: (t [s], (fx, fy, cx, cy) [px], their σ) (intrinsics_in_smoother)
        self.intrinsics: tuple[float, np.ndarray, np.ndarray] | None = None
        self.sigma_t_mount: np.ndarray | None = None
        self.delta = 0.0
        self.sigma_rot = np.full(3, np.radians(options.rotation_prior_sigma_deg))
        self.sigma_delta = options.time_offset_prior_sigma_s
        self._times: deque[float] = deque()
        self._rates: deque[np.ndarray] = deque()
        self._previous: _Frame | None = None
        self._pending: deque[tuple[_Frame, _Frame]] = deque()
        self._margin = 0.05 + 5.0 * options.time_offset_prior_sigma_s  #: gyro kept around a pair [s]
        self._pairs: deque[_Pair] = deque(maxlen=options.window_pairs)
        self._new_pairs = 0
        self.history: list[CalibrationEstimate] = []
        self.stats = {"pairs": 0, "solves": 0, "refused": 0, "thin_pairs": 0}

    @property
    def pairs_enabled(self) -> bool:
        """The frame-pair solve runs: for the time offset or the pairs' mount rotation."""
        return self.options.time_offset or self.options.extrinsic_rotation

    @property
    def enabled(self) -> bool:
        """Anything is estimated (and so written to the calibration CSV)."""
        return self.pairs_enabled or self.options.mount_in_smoother

    def record_mount(self, t: float, T_body_camera: np.ndarray, covariance_pose3: np.ndarray,
                     intrinsics: np.ndarray | None = None,
                     intrinsics_sigma: np.ndarray | None = None) -> CalibrationEstimate:
        """The smoother's mount estimate at `t` [s] with its 6×6 Pose3-tangent marginal (rotation, translation; camera
        frame), beside the pairs' current time offset: one history row. `intrinsics` (fx, fy, cx, cy [px]) and
        their σ, when the smoother estimates them too, are kept as the latest in `self.intrinsics`."""
        if intrinsics is not None:
            self.intrinsics = (float(t), np.asarray(intrinsics, float), np.asarray(intrinsics_sigma, float))
        T = np.asarray(T_body_camera, float)
        R_bc = Rotation.from_matrix(T[:3, :3])
        rho = (R_bc * self.R_prior.inv()).as_rotvec()  # body frame: R_bc = Exp(ρ)·R_prior
        # the tangent is in the camera frame; rotation and translation σ are rotated into the body frame
        R = R_bc.as_matrix()
        self.R = R_bc
        self.sigma_rot = body_frame_sigma(R, covariance_pose3[:3, :3])
        self.t_mount = T[:3, 3].copy()
        self.sigma_t_mount = body_frame_sigma(R, covariance_pose3[3:, 3:])
        estimate = CalibrationEstimate(float(t), self.delta, R, rho, self.sigma_delta, self.sigma_rot,
                                       len(self._pairs), self.t_mount, self.sigma_t_mount)
        self.history.append(estimate)
        self.stats["mount_updates"] = self.stats.get("mount_updates", 0) + 1
        return estimate

    # -- inputs ---------------------------------------------------------------------------------
    def add_gyro(self, t: float, gyro: np.ndarray) -> None:
        """One gyro sample (body, rad/s) on the IMU's clock, in time order."""
        self._times.append(float(t))
        self._rates.append(np.asarray(gyro, float))
        while self._times and self._times[0] < t - GYRO_HISTORY_S:
            self._times.popleft()
            self._rates.popleft()

    def add_frame(self, t: float, ids: np.ndarray, uv: np.ndarray, depth_m: np.ndarray,
                  velocity_world: np.ndarray, R_world_body: np.ndarray,
                  gyro_bias: np.ndarray) -> CalibrationEstimate | None:
        """A tracked frame at `t` (IMU clock, written shift applied): track ids, pinhole pixels at the middle-row
        time (rolling shutter removed), depth [m] at each (NaN if none), and the VIO's propagated world
        velocity [m/s], attitude and gyro bias [rad/s]. Returns a new estimate when a solve ran."""
        if not self.pairs_enabled or self.K is None:
            return None
        o = self.options
        ids = np.asarray(ids, np.int64)
        uv = np.asarray(uv, float)
        rays = np.linalg.solve(self.K, np.vstack([uv.T, np.ones(len(uv))])).T if len(uv) else np.zeros((0, 3))
        frame = _Frame(float(t), ids, rays, np.asarray(depth_m, float), np.asarray(velocity_world, float),
                       np.asarray(R_world_body, float), np.asarray(gyro_bias, float))
        previous, self._previous = self._previous, frame
        if previous is not None and 0.0 < t - previous.t <= o.max_pair_interval_s:
            self._pending.append((previous, frame))
        # a pair waits until the gyro covers it with the margin the offset may need
        while self._pending and self._times and self._pending[0][1].t + self._margin <= self._times[-1]:
            if self._pair(*self._pending.popleft()):
                self._new_pairs += 1
        if self._new_pairs < o.solve_every:
            return None
        self._new_pairs = 0
        return self.solve(t)

    def _pair(self, a: _Frame, b: _Frame) -> bool:
        o = self.options
        _common, ia, ib = np.intersect1d(a.ids, b.ids, assume_unique=True, return_indices=True)
        ok = np.isfinite(a.depth[ia])
        ia, ib = ia[ok], ib[ok]
        if len(ia) < o.min_pair_points:
            self.stats["thin_pairs"] += 1
            return False
        times, rates = np.array(self._times), np.array(self._rates)
        margin = self._margin
        if len(times) < 4 or times[0] > a.t - margin:
            return False
        if len(ia) > o.features_per_pair:  # an even spread over the tracks, deterministic
            pick = np.linspace(0, len(ia) - 1, o.features_per_pair).round().astype(int)
            ia, ib = ia[pick], ib[pick]
        lo, hi = np.searchsorted(times, a.t - margin), np.searchsorted(times, b.t + margin, side="right")
        dt = b.t - a.t
        v = 0.5 * (a.velocity_world + b.velocity_world)
        pair = _Pair(a.t, b.t, 0.5 * (a.bias + b.bias), a.R_world_body.T @ (v * dt), (times[lo:hi], rates[lo:hi]),
                     a.rays[ia] * a.depth[ia][:, None], b.rays[ib])
        self._linearise(pair, self.delta)
        self._pairs.append(pair)
        self.stats["pairs"] += 1
        return True

    def _linearise(self, pair: _Pair, delta: float) -> None:
        """Integrate the pair's gyro over its interval shifted by `delta` [s]; the rates at both ends give the
        first-order change for offsets nearby."""
        times, rates = pair.samples
        a, b = pair.t_a + delta, pair.t_b + delta
        pair.delta_lin = delta
        pair.R_gyro = integrate_gyro(times, rates, pair.bias, a, b).as_matrix()
        pair.omega_a = _gyro_at(times, rates, a) - pair.bias
        pair.omega_b = _gyro_at(times, rates, b) - pair.bias

    # -- the problem ----------------------------------------------------------------------------
    def _stack(self) -> dict[str, np.ndarray]:
        """The window's pairs as arrays: per pair (P) and per feature (F, with its pair's index)."""
        pairs = self._pairs
        n = np.array([len(p.points_a) for p in pairs])
        return {"index": np.repeat(np.arange(len(pairs)), n), "points": np.concatenate([p.points_a for p in pairs]),
                "rays": np.concatenate([p.rays_b for p in pairs]), "R_gyro": np.stack([p.R_gyro for p in pairs]),
                "omega_a": np.stack([p.omega_a for p in pairs]), "omega_b": np.stack([p.omega_b for p in pairs]),
                "delta_lin": np.array([p.delta_lin for p in pairs]),
                "displacement": np.stack([p.displacement_body for p in pairs]),
                "sigma_t": np.array([self.options.velocity_sigma_m_s * (p.t_b - p.t_a) for p in pairs]),
                "sigma_rot": np.array([self.options.gyro_rotation_sigma_rad_sqrt_s * np.sqrt(p.t_b - p.t_a)
                                       for p in pairs])}

    def _residuals(self, data: dict[str, np.ndarray], R_bc: np.ndarray, delta: float,
                   scale: np.ndarray | None = None) -> np.ndarray:
        """Where each feature's depth point lands in camera B minus where it was seen [px].

        Without `scale`: the F×2 pixel residuals at the VIO's translation. With it (F×1, 1/σ with the Huber
        weight): the whitened residuals, F×2 then P×6. Each pair's camera rotation and translation then get a
        nuisance correction solved in closed form (one Gauss–Newton step, under priors of σ_g·√dt for the
        gyro's integrated noise and σ_v·dt for the VIO's velocity), so neither the gyro's noise nor an error in
        the VIO's velocity is mistaken for a calibration error, and the features of one pair do not count as
        independent evidence."""
        d = (delta - data["delta_lin"])[:, None]
        wa = Rotation.from_rotvec(-data["omega_a"] * d).as_matrix()
        wb = Rotation.from_rotvec(data["omega_b"] * d).as_matrix()
        G = wa @ data["R_gyro"] @ wb  # R_bA_bB(δ), first order in δ about the linearisation point
        R_cb_ca = R_bc.T @ np.transpose(G, (0, 2, 1)) @ R_bc  # R_cB_cA = (R_bcᵀ G R_bc)ᵀ
        lever = (G - np.eye(3)) @ self.t_bc
        t_ab = (R_bc.T @ (data["displacement"] + lever).T).T  # camera B's origin in camera A
        i = data["index"]
        M = R_cb_ca[i]
        p_b = np.einsum("fij,fj->fi", M, data["points"] - t_ab[i])
        z = np.maximum(p_b[:, 2], 0.1)
        focal = np.array([self.K[0, 0], self.K[1, 1]])
        r = (p_b[:, :2] / z[:, None] - data["rays"][:, :2]) * focal
        if scale is None:
            return r
        # ∂r/∂ε = f · ∂proj/∂p · (−[p_B]×) for a small rotation ε of camera B; ∂r/∂t_ab = −f · ∂proj/∂p · M
        J_proj = np.zeros((len(z), 2, 3))
        J_proj[:, 0, 0] = J_proj[:, 1, 1] = 1.0 / z
        J_proj[:, :, 2] = -p_b[:, :2] / (z * z)[:, None]
        J_proj = focal[None, :, None] * J_proj * scale[:, :, None]
        skew = np.zeros((len(z), 3, 3))
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -p_b[:, 2], p_b[:, 1], -p_b[:, 0]
        skew -= np.transpose(skew, (0, 2, 1))
        J = np.concatenate([-J_proj @ skew, -J_proj @ M], axis=2)  # F×2×6
        rw = r * scale
        n_pairs = len(data["delta_lin"])
        H = np.zeros((n_pairs, 6, 6))
        g = np.zeros((n_pairs, 6))
        for a in range(6):
            g[:, a] = np.bincount(i, (J[:, :, a] * rw).sum(axis=1), n_pairs)
            for b in range(a, 6):
                H[:, a, b] = H[:, b, a] = np.bincount(i, (J[:, :, a] * J[:, :, b]).sum(axis=1), n_pairs)
        prior_sigma = np.concatenate([np.repeat(data["sigma_rot"][:, None], 3, 1),
                                      np.repeat(data["sigma_t"][:, None], 3, 1)], axis=1)
        H[:, range(6), range(6)] += 1.0 / prior_sigma ** 2
        step = -np.linalg.solve(H, g[:, :, None])[:, :, 0]
        rw = rw + np.einsum("fki,fi->fk", J, step[i])
        return np.concatenate([rw.ravel(), (step / prior_sigma).ravel()])

    def solve(self, t: float) -> CalibrationEstimate | None:
        """Re-solve over the window's pairs; None when there are too few or the estimate was refused."""
        o = self.options
        if len(self._pairs) < o.min_pairs:
            return None
        for pair in self._pairs:  # re-integrate where the offset moved from the linearisation point
            if abs(pair.delta_lin - self.delta) > 1e-3:
                self._linearise(pair, self.delta)
        data = self._stack()
        r0 = self._residuals(data, self.R.as_matrix(), self.delta)
        # the pixel noise from the residuals' own spread (MAD), floored; Huber weights at the current estimate
        sigma = max(1.4826 * float(np.median(np.abs(r0 - np.median(r0, axis=0)))), o.pixel_sigma_floor_px)
        norm = np.linalg.norm(r0, axis=1) / sigma
        weights = np.where(norm <= o.huber_k, 1.0, o.huber_k / np.maximum(norm, 1e-12))
        scale = np.sqrt(weights)[:, None] / sigma
        r0 = self._residuals(data, self.R.as_matrix(), self.delta, scale)
        rot_on, delta_on = o.extrinsic_rotation, o.time_offset
        # with the mount in the VIO's smoother the pairs take its latest rotation as known
        R_fixed, delta_fixed = (self.R if o.mount_in_smoother else self.R_prior), 0.0

        def unpack(values: gtsam.Values) -> tuple[np.ndarray, float]:
            R_bc = values.atRot3(C(0)).matrix() if rot_on else R_fixed.as_matrix()
            delta = float(values.atVector(D(0))[0]) if delta_on else delta_fixed
            return R_bc, delta

        def whitened(R_bc: np.ndarray, delta: float) -> np.ndarray:
            return self._residuals(data, R_bc, delta, scale)

        def error(_factor, values: gtsam.Values, jacobians) -> np.ndarray:
            R_bc, delta = unpack(values)
            e = whitened(R_bc, delta)
            if jacobians is not None:
                col = 0
                if rot_on:  # gtsam's Rot3 tangent: R · Exp(ξ)
                    J = np.zeros((e.size, 3))
                    for i in range(3):
                        step = np.zeros(3)
                        step[i] = JACOBIAN_STEP[0]
                        moved = R_bc @ Rotation.from_rotvec(step).as_matrix()
                        J[:, i] = (whitened(moved, delta) - e) / JACOBIAN_STEP[0]
                    jacobians[col] = J
                    col += 1
                if delta_on:
                    jacobians[col] = ((whitened(R_bc, delta + JACOBIAN_STEP[1]) - e) / JACOBIAN_STEP[1])[:, None]
            return e

        keys = ([C(0)] if rot_on else []) + ([D(0)] if delta_on else [])
        graph = gtsam.NonlinearFactorGraph()
        initial = gtsam.Values()
        graph.add(gtsam.CustomFactor(gtsam.noiseModel.Unit.Create(r0.size), gtsam.KeyVector(keys), error))
        if rot_on:
            prior_noise = gtsam.noiseModel.Isotropic.Sigma(3, np.radians(o.rotation_prior_sigma_deg))
            graph.add(gtsam.PriorFactorRot3(C(0), gtsam.Rot3(self.R_prior.as_matrix()), prior_noise))
            initial.insert(C(0), gtsam.Rot3(self.R.as_matrix()))
        if delta_on:
            graph.add(gtsam.PriorFactorVector(D(0), np.zeros(1), gtsam.noiseModel.Isotropic.Sigma(
                1, o.time_offset_prior_sigma_s)))
            initial.insert(D(0), np.array([self.delta]))
        try:
            result = gtsam.LevenbergMarquardtOptimizer(graph, initial, gtsam.LevenbergMarquardtParams()).optimize()
            marginals = gtsam.Marginals(graph, result)
        except RuntimeError:
            self.stats["refused"] += 1
            return None
        R_bc, delta = unpack(result)
        R_bc = Rotation.from_matrix(R_bc)
        rho = (R_bc * self.R_prior.inv()).as_rotvec()
        if rot_on:
            sigma_rot = body_frame_sigma(R_bc.as_matrix(), marginals.marginalCovariance(C(0)))
        else:
            sigma_rot = self.sigma_rot if o.mount_in_smoother else np.full(3, np.radians(o.rotation_prior_sigma_deg))
        sigma_delta = float(np.sqrt(max(marginals.marginalCovariance(D(0))[0, 0], 0.0))) if delta_on \
            else o.time_offset_prior_sigma_s
        if (np.linalg.norm(rho) > o.gate_sigmas * np.radians(o.rotation_prior_sigma_deg)
                or abs(delta) > o.gate_sigmas * o.time_offset_prior_sigma_s):
            self.stats["refused"] += 1
            return None
        self.R, self.delta, self.sigma_rot, self.sigma_delta = R_bc, delta, sigma_rot, sigma_delta
        self.stats["solves"] += 1
        estimate = CalibrationEstimate(t, delta, R_bc.as_matrix(), rho, sigma_delta, sigma_rot, len(self._pairs),
                                       self.t_mount, self.sigma_t_mount)
        self.history.append(estimate)
        return estimate

    # -- what the VIO uses ----------------------------------------------------------------------
    def applied_rotation(self) -> np.ndarray | None:
        """R_bc for the VIO's factors once the rotation is observed well enough, else None (keep the prior)."""
        o = self.options
        if not o.extrinsic_rotation or not self.history:
            return None
        if np.max(self.sigma_rot) > o.apply_below * np.radians(o.rotation_prior_sigma_deg):
            return None
        return self.R.as_matrix()

    def applied_time_offset(self) -> float:
        """δ [s] the VIO applies to its measurements (0 until it is observed well enough)."""
        o = self.options
        if not o.time_offset or not self.history or self.sigma_delta > o.apply_below * o.time_offset_prior_sigma_s:
            return 0.0
        return self.delta


def calibration_table(calibration: OnlineCalibration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The solves as `skytwin.io.calibration_csv` rows: t [s], (timeshift_cam_imu [s] = written + δ, R_bc as
    a rotation vector [rad], t_bc [m]) and their 1-σ (the translation's is its prior's unless the smoother
    estimated the mount)."""
    o = calibration.options
    history = calibration.history
    t = np.array([h.t for h in history], float)
    values = np.array([[o.written_timeshift_s + h.time_offset_s, *Rotation.from_matrix(h.R_body_camera).as_rotvec(),
                        *(calibration.t_bc if h.translation_m is None else h.translation_m)] for h in history],
                      float).reshape(-1, 7)
    sigmas = np.array([[h.time_offset_sigma_s, *h.rotation_sigma_rad,
                        *(np.full(3, o.translation_prior_sigma_m) if h.translation_sigma_m is None
                          else h.translation_sigma_m)] for h in history], float).reshape(-1, 7)
    return t, values, sigmas
