"""`Vio`: the streaming estimator. Feed IMU samples and RGB-D frames in time order; get a causal
PoseEstimate of the body at every keyframe.

    vio = Vio(VioConfig.from_euroc(reader))
    for m in reader.stream(include=("imu0", "cam0")):
        out = vio.add_imu(m) if isinstance(m, ImuSample) else vio.add_frame(m)

Frames: the world is gravity-aligned ENU-like (z up) with the origin and yaw of the body at the first
keyframe; the pose is the body (IMU, FLU) in that world. Times are float seconds. The status of an
estimate is one of:

- "ok": visual and inertial factors (or visual only in vo mode) constrained this keyframe;
- "imu_only": too few visual factors (dark, featureless, blurred frame or camera gap): the pose is IMU
  propagation inside the smoother and its covariance grows accordingly;
- "lost": "imu_only" for longer than `LOST_AFTER_S` (or vo mode without features), still reported
  with its (large) covariance, never silently;
- "reinit": the smoother failed (indeterminate system) and was restarted from the prediction with
  widened priors.

Bad inputs never crash the estimator: non-finite or time-reversed IMU samples and time-reversed frames
are skipped and counted in `stats.skipped`; a frame whose arrays have the wrong shape, dtype or are
empty raises VioError.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field

import cv2
import gtsam
import numpy as np

from skytwin.core.camera_model import CameraModel
from skytwin.core.errors import VioError
from skytwin.core.measurements import ImuSample, PoseEstimate
from skytwin.vio.backend import Backend, KeyframeState, world_covariance
from skytwin.vio.calibration import OnlineCalibration
from skytwin.vio.frontend import Frontend, TrackSet
from skytwin.vio.initialisation import initial_state, is_static
from skytwin.vio.keyframes import KeyframePolicy
from skytwin.vio.landmarks import LandmarkMap
from skytwin.vio.options import VioConfig
from skytwin.vio.propagation import Propagator, preintegration_params

log = logging.getLogger(__name__)

#: "imu_only" for longer than this [s] is reported as "lost"
LOST_AFTER_S = 3.0
REINIT_MAX_SIGMAS = np.array([0.2, 0.2, 0.5, 10.0, 10.0, 10.0])  # re-init prior caps: rad ×3 (body), m ×3
#: fewer visual factors than this at a keyframe = "imu_only"
MIN_VISUAL_FACTORS = 12
#: margin [s] when deciding whether a key is still inside the smoother's window
KEY_MARGIN_S = 0.05
#: IMU samples kept before initialisation
IMU_HISTORY = 400
#: smoother failures closer than this [s] to the previous one are logged at debug level
FAILURE_LOG_GAP_S = 10.0


@dataclass
class VioStats:
    """Counts and per-stage wall time [s]: decode (grey + depth conversion), orb (detection),
    tracking (KLT + RANSAC), landmarks (association, PnP, triangulation), backend (smoother)."""

    frames: int = 0
    keyframes: int = 0
    imu_samples: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    status_counts: dict[str, int] = field(default_factory=dict)
    reinits: int = 0
    zupt_keyframes: int = 0  #: keyframes given the zero-velocity prior (at rest)
    landmarks_added: int = 0
    visual_factors: int = 0
    calibration: dict[str, int] = field(default_factory=dict)  #: the online calibration's counts (pairs, solves…)
    time_s: dict[str, float] = field(default_factory=lambda: dict.fromkeys(
        ("decode", "orb", "tracking", "landmarks", "backend"), 0.0))

    def skip(self, reason: str) -> None:
        self.skipped[reason] = self.skipped.get(reason, 0) + 1


def _pose_estimate(state: KeyframeState, t: float, status: str, pose: gtsam.Pose3 | None = None,
                   velocity: np.ndarray | None = None) -> PoseEstimate:
    pose = state.pose if pose is None else pose
    q = pose.rotation().toQuaternion()
    return PoseEstimate(t=t, position_world=np.asarray(pose.translation()), quat_wxyz=[q.w(), q.x(), q.y(), q.z()],
                        covariance=world_covariance(pose, state.covariance_pose3),
                        velocity_world=state.velocity if velocity is None else velocity, status=status)


class Vio:
    """Tightly coupled visual-inertial odometry (streaming). See the module docstring."""

    def __init__(self, config: VioConfig | None = None) -> None:
        self.config = config or VioConfig()
        self.stats = VioStats()
        self.frontend = Frontend(self.config.frontend)
        self.policy = KeyframePolicy(self.config.keyframes)
        self.landmarks = LandmarkMap()
        self.propagator = Propagator(preintegration_params(self.config.imu, self.config.gravity_m_s2))
        self.backend: Backend | None = None
        self._camera: CameraModel | None = None  #: the camera model of the first frame (keypoint undistortion)
        self._imu_history: list[ImuSample] = []
        self._recent_imu: deque[ImuSample] = deque()  # the last zupt_window_s of samples, for the ZUPT test
        self._t_imu = -np.inf
        self._t_frame = -np.inf
        self._k = -1
        self._kf_times: dict[int, float] = {}
        self._smoothed: dict[int, tuple[float, gtsam.Pose3]] = {}
        self._t_last_visual = -np.inf
        self._t_last_failure = -np.inf  #: the last smoother failure [s] (a run of them is logged once)
        self._vo_motion = gtsam.Pose3()
        self._T_bc = gtsam.Pose3(self.config.T_body_camera_array)
        self._imu_history_last: ImuSample | None = None
        self._prev_imu: ImuSample | None = None
        self._gyro_rot = gtsam.Rot3()  # R_b(last frame)_b(now) from the gyro
        self._gyro_bias0 = np.zeros(3)
        #: the online camera–IMU calibration (time offset, mount rotation) and what the VIO applies of it
        self.calibration = OnlineCalibration(self.config.calibration, self.config.T_body_camera_array)
        self.stats.calibration = self.calibration.stats
        self._flow: tuple[TrackSet, float, np.ndarray | None] | None = None  # last frame's tracks, dt, homography
        self._visual_count = 0  #: visual factors of the last keyframe (a projection, or a virtual-stereo pair)
        self._rows = 0

    @property
    def initialised(self) -> bool:
        return self.backend is not None and self.backend.latest is not None

    # -- inputs ---------------------------------------------------------------------------------
    def add_imu(self, sample: ImuSample) -> None:
        """Queue one IMU sample (body FLU, rad/s and m/s²). Skips (and counts) bad or out-of-order ones."""
        try:
            t = float(sample.t)
            gyro = np.asarray(sample.gyro_rad_s, dtype=float)
            accel = np.asarray(sample.accel_m_s2, dtype=float)
        except (AttributeError, TypeError, ValueError):
            self.stats.skip("imu_malformed")
            return
        if gyro.shape != (3,) or accel.shape != (3,):
            self.stats.skip("imu_malformed")
            return
        if not (np.isfinite(t) and np.isfinite(gyro).all() and np.isfinite(accel).all()):
            self.stats.skip("imu_nonfinite")
            return
        if t <= self._t_imu:
            self.stats.skip("imu_time_not_increasing")
            return
        if not isinstance(sample, ImuSample):
            sample = ImuSample(t, gyro, accel)
        if self._prev_imu is not None:  # body rotation since the last frame, for the KLT prediction
            bias_g = self.backend.latest.bias.gyroscope() if self.initialised else self._gyro_bias0
            omega = 0.5 * (self._prev_imu.gyro_rad_s + gyro) - bias_g
            self._gyro_rot = self._gyro_rot.compose(gtsam.Rot3.Expmap(omega * (t - self._prev_imu.t)))
        self._prev_imu = sample
        self._t_imu = t
        self.calibration.add_gyro(t, gyro)
        self._recent_imu.append(sample)
        while self._recent_imu and self._recent_imu[0].t < t - self.config.backend.zupt_window_s - 0.05:
            self._recent_imu.popleft()
        self.stats.imu_samples += 1
        if self.initialised:
            self.propagator.add(sample)
        else:
            self._imu_history.append(sample)
            if len(self._imu_history) > IMU_HISTORY:
                del self._imu_history[: len(self._imu_history) - IMU_HISTORY]

    def _check_frame(self, frame) -> tuple[np.ndarray, np.ndarray]:
        try:
            rgb, depth = np.asarray(frame.rgb), np.asarray(frame.depth)
            intr, scale, t = frame.intrinsics, float(frame.depth_scale), float(frame.t)
        except (AttributeError, TypeError, ValueError) as error:
            raise VioError(f"add_frame: not an RgbdFrame ({error})") from None
        if rgb.size == 0 or rgb.ndim not in (2, 3) or (rgb.ndim == 3 and rgb.shape[2] not in (1, 3)):
            raise VioError(f"add_frame at t={t}: expected a non-empty H×W×3 colour image, got shape {list(rgb.shape)}")
        if rgb.dtype != np.uint8:
            raise VioError(f"add_frame at t={t}: expected uint8 colour, got {rgb.dtype}")
        if depth.shape != rgb.shape[:2]:
            raise VioError(f"add_frame at t={t}: depth shape {list(depth.shape)} does not match the image "
                           f"{list(rgb.shape[:2])}")
        if depth.dtype != np.uint16:
            raise VioError(f"add_frame at t={t}: expected uint16 depth, got {depth.dtype}")
        if (intr.height, intr.width) != rgb.shape[:2]:
            raise VioError(f"add_frame at t={t}: intrinsics are {intr.width}×{intr.height}, image is "
                           f"{rgb.shape[1]}×{rgb.shape[0]}")
        if not (np.isfinite(scale) and scale > 0):
            raise VioError(f"add_frame at t={t}: depth_scale must be positive, got {scale}")
        return rgb, depth

    def add_frame(self, frame, force_keyframe: bool = False) -> PoseEstimate | None:
        """Process one RGB-D frame; returns the causal estimate if it became a keyframe, else None.

        `force_keyframe` makes it a keyframe regardless of the policy (e.g. the last frame of a run)."""
        rgb, depth = self._check_frame(frame)
        t = float(frame.t)
        if not np.isfinite(t) or t <= self._t_frame:
            self.stats.skip("frame_time_not_increasing")
            return None
        self.stats.frames += 1
        t0 = time.perf_counter()
        gray = rgb if rgb.ndim == 2 else (rgb[:, :, 0] if rgb.shape[2] == 1 else cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
        gray = np.ascontiguousarray(gray)
        depth_m = depth.astype(np.float32) * np.float32(1.0 / float(frame.depth_scale))
        self.stats.time_s["decode"] += time.perf_counter() - t0
        if self.backend is None:
            self.backend = Backend(self.config, frame.intrinsics)
            self._camera = CameraModel(frame.intrinsics)
            self.calibration.K = np.array(self.backend.K.K())
            self._rows = rgb.shape[0]
        if not self.initialised:
            if len(self._imu_history) < self.config.init.min_imu_samples or self._imu_history[-1].t < t - 0.1:
                self.stats.skip("frame_before_imu")
                return None
        gap = t - self._t_frame
        self._t_frame = t
        if gap > self.config.frontend.max_frame_gap_s:
            self.frontend.reset()
        H = None
        if gap <= self.config.frontend.max_frame_gap_s:
            R_bc = self._T_bc.rotation()
            R_c0_c1 = R_bc.inverse().compose(self._gyro_rot).compose(R_bc).matrix()
            K = frame.intrinsics.K
            H = K @ R_c0_c1.T @ np.linalg.inv(K)  # pixel map for points at infinity, frame 0 → frame 1
        self._gyro_rot = gtsam.Rot3()
        previous = self.frontend.tracks
        tracks = self._track(gray, H)
        self._flow = (previous, gap, H)
        if self.initialised and not force_keyframe and not self.policy.is_keyframe(t, tracks):
            self._calibrate(t, depth_m)
            return None
        estimate = self._keyframe(t, gray, depth_m, tracks)
        if estimate.status == "ok":
            self._calibrate(t, depth_m)
        return estimate

    # -- internals ------------------------------------------------------------------------------
    def _track(self, gray: np.ndarray, H: np.ndarray | None) -> TrackSet:
        before = self.frontend.stats.time_tracking_s
        tracks = self.frontend.track(gray, H)
        self.stats.time_s["tracking"] += self.frontend.stats.time_tracking_s - before
        return tracks

    def _redetect(self, gray: np.ndarray) -> TrackSet:
        if len(self.frontend.tracks) < self.config.frontend.redetect_below:
            before = self.frontend.stats.time_orb_s
            self.frontend.redetect(gray)
            self.stats.time_s["orb"] += self.frontend.stats.time_orb_s - before
        return self.frontend.tracks

    def _pinhole(self, tracks: TrackSet) -> TrackSet:
        """The tracks at their ideal pinhole pixels (the camera model's undistortion; the same tracks when the
        camera has no distortion): what the backend's pinhole factors and PnP take."""
        if self._camera is None or not self._camera.distorted or len(tracks) == 0:
            return tracks
        return TrackSet(tracks.ids, self._camera.undistort_keypoints(tracks.uv).astype(np.float32))

    def _pixel_velocity(self, tracks: TrackSet) -> np.ndarray:
        """Each track's image velocity [px/s] since the last frame; a track born at this frame moves with the
        gyro's rotational flow (the homography of points at infinity)."""
        vel = np.zeros((len(tracks), 2))
        if self._flow is None or len(tracks) == 0:
            return vel
        previous, dt, H = self._flow
        if not (np.isfinite(dt) and dt > 0):
            return vel
        if H is not None and np.isfinite(H).all():
            back = cv2.perspectiveTransform(tracks.uv.reshape(-1, 1, 2).astype(np.float64), np.linalg.inv(H))
            vel = (tracks.uv - back.reshape(-1, 2)) / dt
        _common, i_prev, i_now = np.intersect1d(previous.ids, tracks.ids, assume_unique=True, return_indices=True)
        vel[i_now] = (tracks.uv[i_now] - previous.uv[i_prev]) / dt
        return vel

    def _measured(self, tracks: TrackSet, with_time_offset: bool = True) -> TrackSet:
        """The tracks as the backend takes them: ideal pinhole pixels at the keyframe's time. Each feature is
        moved along its pixel velocity by its row's readout time (rolling shutter, the middle row at the stamp)
        plus the calibrated time offset, when either is known and switched on."""
        pinhole = self._pinhole(tracks)
        o = self.config.calibration
        rolling = o.rolling_shutter and o.line_delay_s is not None
        delta = self.calibration.applied_time_offset() if with_time_offset else 0.0
        if len(tracks) == 0 or (not rolling and delta == 0.0):
            return pinhole
        tau = np.full(len(tracks), delta)
        if rolling:
            tau = tau + (tracks.uv[:, 1].astype(float) - self._rows / 2.0) * o.line_delay_s
        uv = pinhole.uv.astype(float) - tau[:, None] * self._pixel_velocity(tracks)
        return TrackSet(pinhole.ids, uv.astype(np.float32))

    def _calibrate(self, t: float, depth_m: np.ndarray) -> None:
        """Feed the frame's tracks and the propagated state to the online calibration (vio mode); a
        well-observed rotation replaces the mount the backend's new factors use."""
        if not self.calibration.pairs_enabled or self.config.mode != "vio" or not self.initialised:
            return
        tracks = self.frontend.tracks
        nav = self.propagator.predict()
        rowtime = self._measured(tracks, with_time_offset=False)
        estimate = self.calibration.add_frame(t, rowtime.ids, rowtime.uv, self._depth_at(depth_m, tracks.uv),
                                              np.asarray(nav.velocity()), nav.pose().rotation().matrix(),
                                              np.asarray(self.propagator.bias.gyroscope()))
        R = self.calibration.applied_rotation() if estimate is not None else None
        if R is not None:
            T = self.backend.T_body_camera
            self.backend.T_body_camera = gtsam.Pose3(gtsam.Rot3(R), T.translation())
            self._T_bc = self.backend.T_body_camera

    def _depth_at(self, depth_m: np.ndarray, uv: np.ndarray) -> np.ndarray:
        """Depth [m] at each (u, v) (nearest pixel), NaN where invalid or outside the trusted range."""
        h, w = depth_m.shape
        u = np.clip(np.rint(uv[:, 0]).astype(int), 0, w - 1)
        v = np.clip(np.rint(uv[:, 1]).astype(int), 0, h - 1)
        d = depth_m[v, u].astype(float)
        o = self.config.backend
        d[(d < o.min_depth_m) | (d > o.max_depth_m)] = np.nan
        return d

    def _initialise(self, t: float) -> tuple[gtsam.NavState, gtsam.imuBias.ConstantBias]:
        init = initial_state(self._imu_history, self.config.init)
        log.info("VIO initialised at t=%.3f s (%s start, gyro bias %s rad/s)", t,
                 "static" if init.static else "moving", np.round(init.gyro_bias, 5).tolist())
        nav = gtsam.NavState(gtsam.Pose3(init.rotation, np.zeros(3)), np.zeros(3))
        bias = gtsam.imuBias.ConstantBias(np.zeros(3), init.gyro_bias)
        return nav, bias

    def _keyframe(self, t: float, gray: np.ndarray, depth_m: np.ndarray, tracks: TrackSet) -> PoseEstimate:
        first = not self.initialised
        cfg = self.config
        if first:
            nav_guess, bias_guess = self._initialise(t)
            pim = None
            self._imu_history_last = self._imu_history[-1]
        elif cfg.mode == "vio":
            pim = self.propagator.preintegrated(t)
            bias_guess = self.backend.latest.bias
            nav_guess = pim.predict(self.backend.latest.nav_state, bias_guess)
        else:
            pim, bias_guess = None, gtsam.imuBias.ConstantBias()
            nav_guess = gtsam.NavState(self.backend.latest.pose.compose(self._vo_motion), np.zeros(3))
        self._k += 1
        k = self._k
        self._kf_times[k] = t
        tracks = self._redetect(gray)
        t0 = time.perf_counter()
        nav_guess = self._pnp_check(self._measured(tracks), nav_guess)
        tracks = self.frontend.tracks
        visual, new_points, stamps, observed = self._visual_factors(k, t, self._measured(tracks), depth_m,
                                                                    nav_guess.pose(), depth_uv=tracks.uv)
        self.stats.time_s["landmarks"] += time.perf_counter() - t0
        status = "ok" if self._visual_count >= MIN_VISUAL_FACTORS else "imu_only"
        t0 = time.perf_counter()
        try:
            if first:
                static = self._static_start()
                o = cfg.backend
                tilt = o.prior_rotation_sigma_rad if static else max(o.prior_rotation_sigma_rad, 0.05)
                sig = np.array([tilt, tilt, o.prior_rotation_sigma_rad] + [o.prior_position_sigma_m] * 3)
                state = self.backend.start(k, t, nav_guess, bias_guess, visual, new_points, stamps, pose_sigmas=sig,
                                           velocity_sigma=None if static else 0.5)
            else:
                # at rest = the IMU at rest (which a constant-velocity flight also is, without vibration) AND
                # the image still: the tracks have not moved since the last keyframe
                zupt = cfg.mode == "vio" and cfg.backend.zupt and self._at_rest(t)
                self.stats.zupt_keyframes += int(zupt)
                state = self.backend.add_keyframe(k, t, nav_guess, bias_guess, pim, visual, new_points, stamps,
                                                  zero_velocity=zupt)
        except (RuntimeError, ValueError) as error:
            # a blind camera (lying on the ground, say) fails every keyframe: warn once per run of failures,
            # with the first line of GTSAM's message, not its whole explanation each time
            level = logging.DEBUG if t - self._t_last_failure < FAILURE_LOG_GAP_S else logging.WARNING
            self._t_last_failure = t
            detail = " ".join(str(error).strip().splitlines()[:3])
            log.log(level, "VIO smoother failed at t=%.3f s (%s); re-initialising from the prediction%s", t, detail,
                    "" if level == logging.DEBUG else f" (further failures less than {FAILURE_LOG_GAP_S:g} s apart "
                    "are logged at debug level; `skytwin vio` prints their count)")
            state = self._reinitialise(k, t, nav_guess, bias_guess)
            status = "reinit"
            observed = []
        if self.backend.mount_runaway():
            # the gate on the mount's prior: a state that ran away is put back at the prior, and the smoother restarts
            self.stats.calibration["mount_refused"] = self.stats.calibration.get("mount_refused", 0) + 1
            log.warning("VIO at t=%.3f s: the camera mount left its prior by more than %g σ; reset to sensor.yaml",
                        t, cfg.calibration.gate_sigmas)
            self.backend.reset_mount()
            state = self._reinitialise(k, t, nav_guess, bias_guess)
            status, observed = "reinit", []
        if self.backend.mount_state:
            self._T_bc = self.backend.T_body_camera
            if self.backend.mount_covariance_fresh:
                intrinsics, sigma = self.backend.intrinsics_estimate() or (None, None)
                self.calibration.record_mount(t, self._T_bc.matrix(), self.backend.mount_covariance, intrinsics, sigma)
        self.stats.time_s["backend"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        self._after_update(k, t, observed)
        self.stats.time_s["landmarks"] += time.perf_counter() - t0
        if status == "ok" or first:
            self._t_last_visual = t
        elif status == "imu_only" and t - self._t_last_visual > LOST_AFTER_S and not first:
            status = "lost"
        if cfg.mode == "vo" and status != "ok" and not first:
            status = "lost"
        if cfg.mode == "vo" and self.backend.latest is not None and k > 0:
            prev_t = self._kf_times.get(k - 1)
            prev = self._smoothed.get(k - 1)
            if prev is not None and prev_t is not None:
                self._vo_motion = prev[1].between(state.pose)
        if cfg.mode == "vio":
            last = self.propagator.last_sample or self._imu_history_last
            self.propagator.reset(t, state.nav_state, state.bias, last)
        self.policy.mark(t, self.frontend.tracks)
        self.landmarks.keep_only(self.frontend.tracks.ids)
        self.stats.keyframes += 1
        self.stats.status_counts[status] = self.stats.status_counts.get(status, 0) + 1
        return _pose_estimate(state, t, status)

    def _at_rest(self, t: float) -> bool:
        """The ZUPT test: the IMU at rest (which a constant-velocity flight without vibration also is) AND the
        image still (tracks moved < `zupt_max_parallax_px` since the last keyframe) — or, with a blind camera
        (too few tracks to tell), the gyro quieter than any flight (`zupt_blind_gyro_max_rad_s`)."""
        o = self.config.backend
        recent = [s for s in self._recent_imu if s.t >= t - o.zupt_window_s]
        if not is_static(recent, self.config.init):
            return False
        parallax = self.policy.parallax(self.frontend.tracks)
        if np.isfinite(parallax):
            return parallax < o.zupt_max_parallax_px
        return float(np.max([np.linalg.norm(s.gyro_rad_s) for s in recent])) < o.zupt_blind_gyro_max_rad_s

    def _static_start(self) -> bool:
        return initial_state(self._imu_history, self.config.init).static

    def _reinitialise(self, k: int, t: float, nav: gtsam.NavState, bias: gtsam.imuBias.ConstantBias) -> KeyframeState:
        self.stats.reinits += 1
        prev = self.backend.latest
        floor = np.array([0.02, 0.02, 0.05, 0.5, 0.5, 0.5])  # rad ×3, m ×3 (body tangent)
        sig = floor
        if prev is not None:
            grown = np.sqrt(np.clip(np.nan_to_num(np.diag(prev.covariance_pose3), nan=1.0), 0, None)) * 2.0
            # widened, but bounded: with the attitude free (σ → π) gravity no longer separates the tilt from the
            # accelerometer bias, and every later smoother update is indeterminate (seen after a landing)
            sig = np.clip(np.maximum(grown, floor), floor, REINIT_MAX_SIGMAS)
        self.landmarks.clear()
        self.frontend.reset()
        if not (np.isfinite(np.asarray(nav.pose().translation())).all() and np.isfinite(nav.velocity()).all()):
            raise VioError(f"VIO at t={t:.3f} s: the prediction is not finite; cannot re-initialise")
        try:
            return self.backend.start(k, t, nav, bias, pose_sigmas=sig, velocity_sigma=0.5)
        except (RuntimeError, ValueError) as error:
            raise VioError(f"VIO at t={t:.3f} s: re-initialisation failed ({error})") from None

    def _pnp_check(self, tracks: TrackSet, nav_guess: gtsam.NavState) -> gtsam.NavState:
        """RANSAC PnP of the tracked landmarks that have a position: drops outlier tracks; in vo mode
        its pose replaces the constant-velocity guess."""
        if len(tracks) == 0 or self.backend.latest is None:
            return nav_guess
        obj, img, ids = [], [], []
        for tid, uv in zip(tracks.ids, tracks.uv, strict=True):
            lm = self.landmarks.get(int(tid))
            if lm.position_world is not None and not lm.bad:
                obj.append(lm.position_world)
                img.append(uv)
                ids.append(int(tid))
        if len(obj) < 12:
            return nav_guess
        T_cw = self.backend.camera_pose(nav_guess.pose()).inverse()
        rvec0 = cv2.Rodrigues(T_cw.rotation().matrix())[0]
        tvec0 = np.asarray(T_cw.translation()).reshape(3, 1)
        K = np.array(self.backend.K.K())
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(np.array(obj, float), np.array(img, float), K, None,
                                                     rvec0.copy(), tvec0.copy(), useExtrinsicGuess=True,
                                                     iterationsCount=60, reprojectionError=3.0, confidence=0.99,
                                                     flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok or inliers is None or len(inliers) < max(12, 0.5 * len(obj)):
            return nav_guess
        inl = set(int(i) for i in inliers.ravel())
        bad_ids = np.array([ids[i] for i in range(len(ids)) if i not in inl], dtype=np.int64)
        if len(bad_ids):
            for tid in bad_ids:
                self.landmarks.get(int(tid)).bad = True
            keep = ~np.isin(self.frontend.tracks.ids, bad_ids)
            self.frontend.tracks = TrackSet(self.frontend.tracks.ids[keep], self.frontend.tracks.uv[keep])
        if self.config.mode == "vo":
            R_cw = cv2.Rodrigues(rvec)[0]
            T_wc = gtsam.Pose3(gtsam.Rot3(R_cw), tvec.ravel()).inverse()
            return gtsam.NavState(T_wc.compose(self._T_bc.inverse()), nav_guess.velocity())
        return nav_guess

    def _visual_factors(self, k: int, t: float, tracks: TrackSet, depth_m: np.ndarray, body_pose: gtsam.Pose3,
                        depth_uv: np.ndarray | None = None):
        """Visual factors of keyframe k: existing landmarks first (longest-lived first), then new ones
        from depth, then new ones triangulated from parallax; at most `max_observations_per_keyframe`.
        `tracks` are at pinhole pixels; `depth_uv` where they sit in the (distorted) depth image."""
        o = self.config.backend
        be = self.backend
        lag = o.lag_s
        graph = gtsam.NonlinearFactorGraph()
        new_points: dict[int, np.ndarray] = {}
        stamps: dict[int, float] = {}
        observed: list[tuple[int, np.ndarray]] = []
        self._visual_count = 0
        if len(tracks) == 0:
            return graph, new_points, stamps, observed
        depth = self._depth_at(depth_m, tracks.uv if depth_uv is None else depth_uv)
        ranges_before = be.range_factors
        T_wc = be.camera_pose(body_pose)
        old, fresh_depth, fresh_mono = [], [], []
        for i, tid in enumerate(tracks.ids):
            lm = self.landmarks.get(int(tid))
            if lm.bad:
                continue
            if LandmarkMap.key_alive(lm, t, lag, KEY_MARGIN_S):
                old.append((lm.observations, i, lm))
            elif np.isfinite(depth[i]):
                fresh_depth.append(i)
            else:
                fresh_mono.append(i)
        old.sort(key=lambda x: -x[0])
        budget = o.max_observations_per_keyframe
        for _n, i, lm in old:
            if budget <= 0:
                break
            uv = tracks.uv[i]
            if np.isfinite(depth[i]):
                be.add_depth_observation(graph, k, lm.key, uv, depth[i])
            else:
                graph.add(be.mono_factor(k, lm.key, uv))
            lm.observations += 1
            lm.last_t = t
            stamps[lm.key] = t
            observed.append((lm.track_id, uv))
            budget -= 1
        K = be.K
        for i in fresh_depth:
            if budget <= 0:
                break
            lm = self.landmarks.get(int(tracks.ids[i]))
            uv = tracks.uv[i]
            ray = np.array([(uv[0] - K.px()) / K.fx(), (uv[1] - K.py()) / K.fy(), 1.0])
            p = np.asarray(T_wc.transformFrom(ray * depth[i]))
            key = self.landmarks.new_key(lm)
            lm.position_world, lm.last_t, lm.observations, lm.pending = p, t, 1, []
            new_points[key] = p
            stamps[key] = t
            be.add_depth_observation(graph, k, key, uv, depth[i])
            observed.append((lm.track_id, uv))
            self.stats.landmarks_added += 1
            budget -= 1
        min_angle = np.deg2rad(o.min_triangulation_angle_deg)
        for i in fresh_mono:
            lm = self.landmarks.get(int(tracks.ids[i]))
            uv = tracks.uv[i]
            lm.key = None
            lm.pending = [(j, tj, u) for (j, tj, u) in lm.pending if tj > t - lag + KEY_MARGIN_S][-8:]
            lm.pending.append((k, t, uv.copy()))
            if budget <= 0 or len(lm.pending) < 2:
                continue
            poses, meas, ks = [], [], []
            for j, _tj, u in lm.pending:
                pose = body_pose if j == k else be.pose(j)
                if pose is not None:
                    poses.append(be.camera_pose(pose))
                    meas.append(np.asarray(u, float))
                    ks.append(j)
            if len(poses) < 2:
                continue
            c0, c1 = np.asarray(poses[0].translation()), np.asarray(poses[-1].translation())
            try:
                p = np.asarray(gtsam.triangulatePoint3(poses, K, meas, 1e-9, True))
            except RuntimeError:
                continue
            r0, r1 = p - c0, p - c1
            cosang = r0 @ r1 / (np.linalg.norm(r0) * np.linalg.norm(r1) + 1e-12)
            if not np.isfinite(p).all() or np.arccos(np.clip(cosang, -1, 1)) < min_angle:
                continue
            good = True
            for pose, u in zip(poses, meas, strict=True):
                pc = pose.transformTo(p)
                if pc[2] < o.min_depth_m or pc[2] > 300.0:
                    good = False
                    break
                proj = np.array([K.fx() * pc[0] / pc[2] + K.px(), K.fy() * pc[1] / pc[2] + K.py()])
                if np.linalg.norm(proj - u) > 2.0 * o.pixel_sigma + 1.0:
                    good = False
                    break
            if not good:
                continue
            key = self.landmarks.new_key(lm)
            lm.position_world, lm.last_t, lm.observations = p, t, len(ks)
            new_points[key] = p
            stamps[key] = t
            for j, u in zip(ks, meas, strict=True):
                graph.add(be.mono_factor(j, key, u))
            lm.pending = []
            observed.append((lm.track_id, uv))
            self.stats.landmarks_added += 1
            budget -= 1
        self._visual_count = graph.size() - (be.range_factors - ranges_before)  # a depth's range factor not counted
        self.stats.visual_factors += self._visual_count
        return graph, new_points, stamps, observed

    def _after_update(self, k: int, t: float, observed: list[tuple[int, np.ndarray]]) -> None:
        """Refresh landmark positions, drop landmarks that reproject badly, refresh the smoothed poses."""
        be = self.backend
        bad = []
        for tid, uv in observed:
            lm = self.landmarks.get(tid)
            if lm.key is None:
                continue
            p = be.point(lm.key)
            if p is not None:
                lm.position_world = p
            if be.reprojection_error(k, lm.key, uv) > self.config.backend.max_reprojection_error_px:
                lm.bad = True
                bad.append(tid)
        if bad:
            keep = ~np.isin(self.frontend.tracks.ids, np.array(bad, dtype=np.int64))
            self.frontend.tracks = TrackSet(self.frontend.tracks.ids[keep], self.frontend.tracks.uv[keep])
        lag = self.config.backend.lag_s
        for j in [j for j, tj in self._kf_times.items() if tj >= t - lag - 1.0]:
            pose = be.pose(j)
            if pose is not None:
                self._smoothed[j] = (self._kf_times[j], pose)
        for j in [j for j, tj in self._kf_times.items() if tj < t - lag - 1.0]:
            del self._kf_times[j]

    # -- outputs --------------------------------------------------------------------------------
    def propagated(self) -> PoseEstimate | None:
        """The IMU-rate state at the latest IMU sample, propagated from the last keyframe (vio mode)."""
        if not self.initialised or self.config.mode != "vio":
            return None
        t = max(self.propagator.t_last, self.backend.latest.t)
        nav = self.propagator.predict(t)
        return _pose_estimate(self.backend.latest, t, "propagated", pose=nav.pose(),
                              velocity=np.asarray(nav.velocity()))

    def smoothed(self) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """The final smoothed keyframe poses: (t [s], position_world, quat_wxyz), in time order."""
        out = []
        for j in sorted(self._smoothed):
            t, pose = self._smoothed[j]
            q = pose.rotation().toQuaternion()
            out.append((t, np.asarray(pose.translation()), np.array([q.w(), q.x(), q.y(), q.z()])))
        return out
