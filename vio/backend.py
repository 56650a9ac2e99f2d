"""Tightly coupled backend: a GTSAM fixed-lag smoother over keyframe states and landmarks.

Keys: X(k) body pose (Pose3, body FLU → world ENU), V(k) world velocity [m/s], B(k) IMU bias
(imuBias.ConstantBias, accel then gyro), L(j) landmark position (Point3, world ENU [m]).

Factors:
- CombinedImuFactor between consecutive keyframes (vio mode): preintegrated IMU plus bias random walk;
- GenericProjectionFactorCal3_S2 for a depth-less observation, GenericStereoFactor3D for one with valid
  depth: the depth becomes a virtual right-camera coordinate u_R = u_L − f_x·b/Z with a disparity
  noise, so the depth prior has the stereo error model (σ_Z ∝ Z²). Both carry T_body_camera and a
  Huber kernel;
- priors on the first keyframe (and after a re-initialisation), a weak BetweenFactorPose3 per keyframe
  in vo mode (no IMU).

With `calibration.mount_in_smoother` the camera mount is a state, E (Pose3 T_body_camera, prior at the written
`T_BS`), as OpenVINS keeps its extrinsics in its filter: each pixel is a ProjectionFactorPPP on (X(k), E, L(j))
and each depth a RangeFactorWithTransform3D from the camera's centre (the written mount translation; a range does
not depend on the mount's rotation) to the landmark, σ_range = |ray|·Z²·σ_d / (f_x·b): the virtual-stereo factor's
own error model, split into its independent pixel and disparity parts. E is re-stamped at every update, so the
lag never marginalises it; what the keyframes that left the window knew of it stays in the smoother's
marginal prior.

The smoother is gtsam.IncrementalFixedLagSmoother (or BatchFixedLagSmoother) with `lag_s`; keys older
than the lag are marginalised. The latest pose's marginal covariance is in gtsam's Pose3 tangent order
(rotation, translation; body frame) and is converted by `world_covariance`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gtsam
import gtsam_unstable
import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.measurements import Intrinsics
from skytwin.vio.options import VioConfig

X = gtsam.symbol_shorthand.X
V = gtsam.symbol_shorthand.V
B = gtsam.symbol_shorthand.B
E = gtsam.symbol_shorthand.E(0)  #: the camera mount T_body_camera, when it is a state of the smoother
KCAL = gtsam.symbol_shorthand.K(0)  #: the pinhole intrinsics (Cal3_S2), when they are a state too
#: the mount's marginal covariance is recomputed every this many keyframes (for its σ and a restart's prior)
MOUNT_COVARIANCE_EVERY = 10


@dataclass
class KeyframeState:
    """The smoother's estimate of keyframe k: pose, velocity, bias, and the 6×6 Pose3 marginal."""

    index: int
    t: float
    pose: gtsam.Pose3
    velocity: np.ndarray
    bias: gtsam.imuBias.ConstantBias
    covariance_pose3: np.ndarray

    @property
    def nav_state(self) -> gtsam.NavState:
        return gtsam.NavState(self.pose, self.velocity)


def world_covariance(pose: gtsam.Pose3, cov_pose3: np.ndarray) -> np.ndarray:
    """Pose3 tangent covariance (δω, δt in body) → (x, y, z, roll, pitch, yaw) in the world frame.

    δp_world = R·δt; δθ_world = R·δω; the roll/pitch/yaw (ZYX Euler) Jacobian with respect to a
    world-frame rotation perturbation is taken numerically through scipy.
    """
    R = pose.rotation().matrix()
    base = Rotation.from_matrix(R)
    rpy0 = base.as_euler("ZYX")[::-1]
    J = np.zeros((3, 3))
    eps = 1e-6
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        rpy = (Rotation.from_rotvec(d) * base).as_euler("ZYX")[::-1]
        J[:, i] = (np.unwrap(np.stack([rpy0, rpy]), axis=0)[1] - rpy0) / eps
    A = np.zeros((6, 6))
    A[0:3, 3:6] = R
    A[3:6, 0:3] = J @ R
    out = A @ cov_pose3 @ A.T
    return 0.5 * (out + out.T)


def _restart_noise(covariance: np.ndarray | None, prior_sigmas: np.ndarray) -> gtsam.noiseModel.Base:
    """A calibration state's prior for a restarted smoother: its last marginal, or the written prior's σ."""
    if covariance is not None and np.isfinite(covariance).all():
        return gtsam.noiseModel.Gaussian.Covariance(covariance)
    return gtsam.noiseModel.Diagonal.Sigmas(prior_sigmas)


class Backend:
    """Owns the smoother and builds factors; the estimator decides what goes in."""

    def __init__(self, config: VioConfig, intrinsics: Intrinsics) -> None:
        self.config = config
        o = config.backend
        self.options = o
        self.K = gtsam.Cal3_S2(intrinsics.fx, intrinsics.fy, 0.0, intrinsics.cx, intrinsics.cy)
        self.K_stereo = gtsam.Cal3_S2Stereo(intrinsics.fx, intrinsics.fy, 0.0, intrinsics.cx, intrinsics.cy,
                                            o.virtual_baseline_m)
        self.fx_b = intrinsics.fx * o.virtual_baseline_m
        self.T_body_camera = gtsam.Pose3(config.T_body_camera_array)
        huber = gtsam.noiseModel.mEstimator.Huber.Create(o.huber_k)
        self.mono_noise = gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Isotropic.Sigma(2, o.pixel_sigma))
        sp, sd = o.pixel_sigma ** 2, o.disparity_sigma ** 2
        # (u_L, u_R, v) with u_R = u_L − disparity: correlated through the shared u_L
        stereo_cov = np.array([[sp, sp, 0.0], [sp, sp + sd, 0.0], [0.0, 0.0, sp]])
        self.stereo_noise = gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Gaussian.Covariance(stereo_cov))
        c = config.calibration
        #: the mount is a state of the smoother (vio mode only: vo mode has no gravity to tell it from the pose)
        self.mount_state = bool(c.mount_in_smoother and config.mode == "vio")
        self.mount_prior = gtsam.Pose3(config.T_body_camera_array)
        self.mount_prior_sigmas = np.array([np.radians(c.rotation_prior_sigma_deg)] * 3
                                           + [c.mount_translation_sigma_m] * 3)
        self.mount_covariance: np.ndarray | None = None  #: E's 6×6 marginal (Pose3 tangent), when computed
        self.mount_covariance_fresh = False  #: the last update recomputed it
        self.intrinsics_state = self.mount_state and c.intrinsics_in_smoother
        self.intrinsics_prior = self.K
        pp = c.principal_point_prior_sigma_px
        self.intrinsics_prior_sigmas = np.array([c.focal_prior_sigma * intrinsics.fx,  # fx, fy, skew, cx, cy
                                                 c.focal_prior_sigma * intrinsics.fy, 1e-6, pp, pp])
        self.intrinsics_covariance: np.ndarray | None = None
        self._camera_centre = gtsam.Pose3(gtsam.Rot3(), self.mount_prior.translation())
        self._huber = huber
        self.range_factors = 0  #: depth factors added in the mount-state form (not counted as visual factors)
        self.smoother = None
        self.estimate = gtsam.Values()
        self.latest: KeyframeState | None = None
        self.time_s = 0.0
        self.updates = 0
        self.failures = 0
        self._cov: np.ndarray | None = None

    # -- factor builders ------------------------------------------------------------------------
    def mono_factor(self, k: int, key: int, uv: np.ndarray) -> gtsam.NonlinearFactor:
        if self.intrinsics_state:
            return gtsam_unstable.ProjectionFactorPPPCCal3_S2(np.asarray(uv, float), self.mono_noise, X(k), E, key,
                                                              KCAL, False, False)
        if self.mount_state:
            return gtsam_unstable.ProjectionFactorPPPCal3_S2(np.asarray(uv, float), self.mono_noise, X(k), E, key,
                                                             self.K, False, False)
        return gtsam.GenericProjectionFactorCal3_S2(np.asarray(uv, float), self.mono_noise, X(k), key, self.K,
                                                    self.T_body_camera)

    def add_depth_observation(self, graph: gtsam.NonlinearFactorGraph, k: int, key: int, uv: np.ndarray,
                              depth_m: float) -> None:
        """Landmark `key` seen at pixel `uv` with depth [m] from keyframe k: one virtual-stereo factor, or a
        projection and a range factor when the mount is a state (the range is not counted as a visual factor)."""
        u, v = float(uv[0]), float(uv[1])
        if not self.mount_state:
            measured = gtsam.StereoPoint2(u, u - self.fx_b / depth_m, v)
            graph.add(gtsam.GenericStereoFactor3D(measured, self.stereo_noise, X(k), key, self.K_stereo,
                                                  self.T_body_camera))
            return
        graph.add(self.mono_factor(k, key, uv))
        K = self.K
        ray_norm = float(np.sqrt(1.0 + ((u - K.px()) / K.fx()) ** 2 + ((v - K.py()) / K.fy()) ** 2))
        sigma = ray_norm * depth_m ** 2 * self.options.disparity_sigma / self.fx_b
        noise = gtsam.noiseModel.Robust.Create(self._huber, gtsam.noiseModel.Isotropic.Sigma(1, sigma))
        graph.add(gtsam.RangeFactorWithTransform3D(X(k), key, ray_norm * depth_m, noise, self._camera_centre))
        self.range_factors += 1

    def intrinsics_estimate(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The intrinsics state's (fx, fy, cx, cy) [px] and their σ from its last marginal, or None when not a state."""
        if not self.intrinsics_state or self.intrinsics_covariance is None:
            return None
        K = self.K
        sigma = np.sqrt(np.clip(np.diag(self.intrinsics_covariance)[[0, 1, 3, 4]], 0.0, None))  # skew left out
        return np.array([K.fx(), K.fy(), K.px(), K.py()]), sigma

    def mount_runaway(self) -> bool:
        """The mount state has left its prior by more than `gate_sigmas` prior σ in rotation (or translation)."""
        if not self.mount_state or not self.estimate.exists(E):
            return False
        delta = self.mount_prior.localCoordinates(self.estimate.atPose3(E))
        gate = self.config.calibration.gate_sigmas * self.mount_prior_sigmas
        return bool(np.linalg.norm(delta[:3]) > gate[0] or np.linalg.norm(delta[3:]) > gate[3])

    def reset_mount(self) -> None:
        """Forget what the mount learnt: the next `start` puts it back at the written prior."""
        self.mount_covariance = None
        self.intrinsics_covariance = None
        self.T_body_camera = self.mount_prior
        self.K = self.intrinsics_prior
        self.estimate = gtsam.Values()

    def camera_pose(self, body_pose: gtsam.Pose3) -> gtsam.Pose3:
        """T_world_camera for a body pose T_world_body."""
        return body_pose.compose(self.T_body_camera)

    def pose(self, k: int) -> gtsam.Pose3 | None:
        """Keyframe k's current pose estimate, or None once marginalised."""
        return self.estimate.atPose3(X(k)) if self.estimate.exists(X(k)) else None

    def point(self, key: int) -> np.ndarray | None:
        return np.asarray(self.estimate.atPoint3(key)) if self.estimate.exists(key) else None

    # -- smoother -------------------------------------------------------------------------------
    def _new_smoother(self):
        o = self.options
        if o.smoother == "batch":
            return gtsam.BatchFixedLagSmoother(o.lag_s)
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(o.relinearize_threshold)
        params.relinearizeSkip = 1
        params.findUnusedFactorSlots = self.options.reuse_factor_slots  # else removed factors leave slots
        if self.config.mode == "vo":
            params.setFactorization("QR")  # no IMU chain: the graph is closer to singular
        return gtsam.IncrementalFixedLagSmoother(o.lag_s, params)

    def start(self, k: int, t: float, nav: gtsam.NavState, bias: gtsam.imuBias.ConstantBias,
              visual: gtsam.NonlinearFactorGraph | None = None, new_points: dict[int, np.ndarray] | None = None,
              landmark_stamps: dict[int, float] | None = None, pose_sigmas: np.ndarray | None = None,
              velocity_sigma: float | None = None) -> KeyframeState:
        """A fresh smoother with priors on keyframe k (and its visual factors). `pose_sigmas` (rot xyz
        [rad], trans xyz [m], body tangent) and `velocity_sigma` [m/s] default to the first-keyframe priors."""
        o = self.options
        self.smoother = self._new_smoother()
        if pose_sigmas is None:
            pose_sigmas = np.array([o.prior_rotation_sigma_rad] * 3 + [o.prior_position_sigma_m] * 3)
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        graph.add(gtsam.PriorFactorPose3(X(k), nav.pose(), gtsam.noiseModel.Diagonal.Sigmas(pose_sigmas)))
        values.insert(X(k), nav.pose())
        stamps = {X(k): t}
        # a restart keeps what the calibration states had learnt: the estimate, and the marginal when one was computed
        if self.mount_state:
            mount = self.estimate.atPose3(E) if self.estimate.exists(E) else self.mount_prior
            graph.add(gtsam.PriorFactorPose3(E, mount, _restart_noise(self.mount_covariance, self.mount_prior_sigmas)))
            values.insert(E, mount)
            stamps[E] = t
        if self.intrinsics_state:
            K = self.estimate.atCal3_S2(KCAL) if self.estimate.exists(KCAL) else self.intrinsics_prior
            noise = _restart_noise(self.intrinsics_covariance, self.intrinsics_prior_sigmas)
            graph.add(gtsam.PriorFactorCal3_S2(KCAL, K, noise))
            values.insert(KCAL, K)
            stamps[KCAL] = t
        if self.config.mode == "vio":
            vs = o.prior_velocity_sigma_m_s if velocity_sigma is None else velocity_sigma
            graph.add(gtsam.PriorFactorVector(V(k), nav.velocity(), gtsam.noiseModel.Isotropic.Sigma(3, vs)))
            bias_sigmas = np.array([o.prior_accel_bias_sigma] * 3 + [o.prior_gyro_bias_sigma] * 3)
            graph.add(gtsam.PriorFactorConstantBias(B(k), bias, gtsam.noiseModel.Diagonal.Sigmas(bias_sigmas)))
            values.insert(V(k), nav.velocity())
            values.insert(B(k), bias)
            stamps.update({V(k): t, B(k): t})
        if visual is not None:
            graph.push_back(visual)
        for key, p in (new_points or {}).items():
            values.insert(key, gtsam.Point3(*p))
        stamps.update(landmark_stamps or {})
        self.estimate = gtsam.Values()
        self.latest = None
        self._cov = None
        return self._update(graph, values, stamps, k, t)

    def add_keyframe(self, k: int, t: float, nav_guess: gtsam.NavState, bias_guess: gtsam.imuBias.ConstantBias,
                     pim: gtsam.PreintegratedCombinedMeasurements | None, visual: gtsam.NonlinearFactorGraph,
                     new_points: dict[int, np.ndarray], landmark_stamps: dict[int, float],
                     zero_velocity: bool = False) -> KeyframeState:
        """Add keyframe k (after k−1) with its IMU factor (vio) or weak motion prior (vo) and visual factors;
        `zero_velocity` adds the ZUPT prior V(k) = 0 (vio mode)."""
        prev = self.latest
        if prev is None:
            raise RuntimeError("backend.add_keyframe before start")
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        values.insert(X(k), nav_guess.pose())
        stamps = {X(k): t}
        if self.config.mode == "vio":
            graph.add(gtsam.CombinedImuFactor(X(prev.index), V(prev.index), X(k), V(k), B(prev.index), B(k), pim))
            if zero_velocity:
                graph.add(gtsam.PriorFactorVector(V(k), np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(
                    3, self.options.zupt_velocity_sigma_m_s)))
            values.insert(V(k), nav_guess.velocity())
            values.insert(B(k), bias_guess)
            stamps.update({V(k): t, B(k): t})
        else:
            o = self.options
            sig = np.array([o.vo_motion_sigma_rad] * 3 + [o.vo_motion_sigma_m] * 3)
            graph.add(gtsam.BetweenFactorPose3(X(prev.index), X(k), prev.pose.between(nav_guess.pose()),
                                               gtsam.noiseModel.Diagonal.Sigmas(sig)))
        graph.push_back(visual)
        for key, p in new_points.items():
            values.insert(key, gtsam.Point3(*p))
        stamps.update(landmark_stamps)
        if self.mount_state:
            stamps[E] = t  # never older than the newest keyframe: the lag does not marginalise the mount
        if self.intrinsics_state:
            stamps[KCAL] = t
        return self._update(graph, values, stamps, k, t)

    def _update(self, graph, values, stamps, k: int, t: float) -> KeyframeState:
        t0 = time.perf_counter()
        try:
            self.smoother.update(graph, values, stamps)
            for _ in range(self.options.extra_iterations):
                self.smoother.update()
            self.estimate = self.smoother.calculateEstimate()
            every = self.options.covariance_every
            if self.latest is None or self._cov is None or self.updates % every == 0:
                self._cov = np.asarray(self.smoother.marginalCovariance(X(k)))
            cov = self._cov
        finally:
            self.time_s += time.perf_counter() - t0
            self.updates += 1
        pose = self.estimate.atPose3(X(k))
        if self.mount_state:
            self.T_body_camera = self.estimate.atPose3(E)
            self.mount_covariance_fresh = self.mount_covariance is None or self.updates % MOUNT_COVARIANCE_EVERY == 0
            if self.mount_covariance_fresh:
                self.mount_covariance = np.asarray(self.smoother.marginalCovariance(E))
                if self.intrinsics_state:
                    self.intrinsics_covariance = np.asarray(self.smoother.marginalCovariance(KCAL))
            if self.intrinsics_state:
                self.K = self.estimate.atCal3_S2(KCAL)  # what new landmarks, PnP and the gates use
        if self.config.mode == "vio":
            vel = np.asarray(self.estimate.atVector(V(k)))
            bias = self.estimate.atConstantBias(B(k))
        else:
            vel, bias = np.zeros(3), gtsam.imuBias.ConstantBias()
            if self.latest is not None and t > self.latest.t:
                vel = (pose.translation() - self.latest.pose.translation()) / (t - self.latest.t)
        self.latest = KeyframeState(k, t, pose, vel, bias, cov)
        return self.latest

    def reprojection_error(self, k: int, key: int, uv: np.ndarray) -> float:
        """Pixel distance between `uv` and landmark `key` projected into keyframe k (inf if behind)."""
        pose, p = self.pose(k), self.point(key)
        if pose is None or p is None:
            return np.inf
        cam = gtsam.PinholeCameraCal3_S2(self.camera_pose(pose), self.K)
        pc = self.camera_pose(pose).transformTo(p)
        if pc[2] <= 0.05:
            return np.inf
        return float(np.linalg.norm(cam.project(p) - np.asarray(uv, float)))
