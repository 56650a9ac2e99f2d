"""The multi-sensor estimator online: the streaming VIO and both GPS/VIO pose graphs on one sensor stream.

`OnlineGpsVio` is what flies in the closed loop (`skytwin run`): IMU samples, RGB-D frames, GPS fixes and
magnetometer samples go in as they happen; `estimate(t, method)` returns the causal ENU body estimate of
`gps_vo_imu` or `gps_vo_imu_naive` at any time t, for the twin EKF and the controller.

- **VIO** (`skytwin.vio.Vio`): IMU samples are queued and handed to the VIO only up to each frame's time,
  so the VIO sees exactly the time-ordered stream it sees offline, even when frames arrive late (the
  renderer delivers a frame one camera period after its time of validity).
- **Pose graphs** (`GpsVioGraph`, robust and naive): they grow with the VIO's keyframes and the fixes
  (`VioTrack.append`, `GpsTrack.append_fix`), and the robust one with the depth camera's ground ranges
  (`add_range`), and step with `step_keyframe`, the same stepping as their offline `run()`, so the keyframe
  outputs here equal the offline ones on the same keyframes, fixes and ranges.
- **Between keyframes**: the last keyframe's ENU pose carried forward by the VIO's IMU propagation,
  `T_enu_body(t) = T_enu_body(k) · V_k⁻¹ · V(t)` (V: VIO frame), with the VIO's velocity rotated into
  ENU; the queued IMU samples after the VIO's last one are integrated ahead (gtsam preintegration).
- **Heading before the GPS alignment**: the VIO's yaw is arbitrary and the GPS gives none until the vehicle
  has moved `align_min_baseline_m`; the magnetometer (tilt-compensated by the VIO's gravity direction,
  the local declination known, hard iron not) gives the graphs' `heading_guess`, as an autopilot's
  compass heading does at arming.

Nothing here reads truth; vio/ and fusion/ only (no scene/, vehicle/ or twin_link/).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass, field

import gtsam
import numpy as np

from skytwin.core.errors import FusionError
from skytwin.core.measurements import GpsFix, GroundRange, ImuSample, MagSample, PoseEstimate
from skytwin.core.methods import METHODS
from skytwin.fusion.covariance import tangent_to_world, world_to_tangent
from skytwin.fusion.gps import GpsTrack
from skytwin.fusion.options import PoseGraphOptions
from skytwin.fusion.pose_graph import FixRecord, GpsVioGraph
from skytwin.fusion.vio_track import VioTrack, pose3
from skytwin.vio.calibration import OnlineCalibration
from skytwin.vio.estimator import Vio
from skytwin.vio.options import VioConfig
from skytwin.vio.propagation import Propagator

log = logging.getLogger(__name__)
GRAPH_METHODS = tuple(m.name for m in METHODS.values() if "fixes.csv" in m.outputs)  #: the pose graphs
MAG_SAMPLES_FOR_HEADING = 25  # magnetometer samples averaged for the heading at the first keyframe


def mag_heading_rotation(field_body_uT: np.ndarray, R_vio_body: np.ndarray, declination_deg: float) -> gtsam.Rot3:
    """R_enu_vio (a yaw) from a body-frame magnetometer reading and the VIO's attitude (gravity-aligned).

    The field's horizontal direction in ENU points at magnetic north, `declination_deg` east of true north:
    θ_enu = atan2(cos D, sin D) from east; in the VIO frame it is θ_vio = atan2(m_y, m_x) of R_vio_body·m."""
    m_vio = np.asarray(R_vio_body, dtype=float) @ np.asarray(field_body_uT, dtype=float)
    d = math.radians(declination_deg)
    theta_enu = math.atan2(math.cos(d), math.sin(d))
    theta_vio = math.atan2(m_vio[1], m_vio[0])
    return gtsam.Rot3.Yaw(theta_enu - theta_vio)


@dataclass
class OnlineResult:
    """Per method: causal keyframe estimates (as the offline pose graph writes them), the final smoothed
    trajectory and the per-fix decisions; plus the VIO's own keyframe estimates (`vo_imu`, VIO frame)."""

    vio_keyframes: list[PoseEstimate]
    causal: dict[str, list[PoseEstimate]]
    smoothed: dict[str, list[PoseEstimate]]
    fixes: dict[str, list[FixRecord]]
    stats: dict = field(default_factory=dict)
    calibration: OnlineCalibration | None = None  #: the VIO's online camera–IMU calibration (its solves)
    failed: dict[str, str] = field(default_factory=dict)  #: graph → why it stopped in flight


class OnlineGpsVio:
    """The VIO and both pose graphs, fed one measurement at a time (see the module docstring).

    `origin` is the ENU origin {latitude, longitude, altitude} (the dataset's gps0 `origin`),
    `gps_latency_s` the receiver's delivery delay, `declination_deg` the local magnetic declination."""

    def __init__(self, vio_config: VioConfig, origin: dict[str, float], gps_latency_s: float = 0.0,
                 options: PoseGraphOptions | None = None, declination_deg: float | None = None) -> None:
        self.vio = Vio(vio_config)
        self.track = VioTrack.empty()
        self.gps = GpsTrack.empty(origin, gps_latency_s)
        o = options or PoseGraphOptions()
        self.graphs = {"gps_vo_imu": GpsVioGraph(self.track, self.gps, o.model_copy(update={"robust": True})),
                       "gps_vo_imu_naive": GpsVioGraph(self.track, self.gps, o.model_copy(update={"robust": False}))}
        self.declination_deg = declination_deg
        self._imu_queue: deque[ImuSample] = deque()
        self._mag: list[np.ndarray] = []
        self.vio_keyframes: list[PoseEstimate] = []
        self.causal: dict[str, list[PoseEstimate]] = {name: [] for name in self.graphs}
        self._latest: dict[str, tuple[PoseEstimate, gtsam.Pose3]] = {}  # method → (keyframe output, V_k⁻¹)
        self.gps_dropped: list[str] = []
        self.failed: dict[str, str] = {}  #: method → why it stopped
        self._fixes_taken = 0  #: raw fixes already handed out by `fixes_measurement`

    # -- inputs ---------------------------------------------------------------------------------------------
    def add_imu(self, sample: ImuSample) -> None:
        """An IMU sample (body FLU); queued until a frame after it is processed."""
        self._imu_queue.append(sample)

    def add_mag(self, sample: MagSample) -> None:
        """A magnetometer sample [µT, body]; the first ones (before the first keyframe) give the heading."""
        if not self.vio_keyframes and np.isfinite(sample.field_uT).all():
            self._mag.append(np.asarray(sample.field_uT, dtype=float))
            del self._mag[:-MAG_SAMPLES_FOR_HEADING]

    def add_gps(self, fix: GpsFix) -> None:
        """A fix at its time of validity; the graphs use it once it has arrived (t + latency)."""
        why = self.gps.append_fix(fix)
        if why is not None:
            self.gps_dropped.append(why)
            log.warning("online GPS: fix dropped: %s", why)
            return
        for graph in self.graphs.values():
            graph.push_fix(len(self.gps) - 1)

    def add_range(self, reading: GroundRange) -> None:
        """The depth camera's ground range of a frame already added (`add_frame`); the graphs that take ranges
        (the robust one, `PoseGraphOptions.ground_range`) use it from their next keyframe on."""
        for graph in self.graphs.values():
            graph.push_range(reading)

    def add_frame(self, frame, force_keyframe: bool = False) -> PoseEstimate | None:
        """An RGB-D frame (`RgbdFrame`); returns the VIO keyframe estimate if it became one."""
        while self._imu_queue and self._imu_queue[0].t <= frame.t:
            self.vio.add_imu(self._imu_queue.popleft())
        estimate = self.vio.add_frame(frame, force_keyframe=force_keyframe)
        if estimate is None:
            return None
        if not (np.isfinite(estimate.position_world).all() and np.isfinite(estimate.quat_wxyz).all()):
            log.warning("online: VIO keyframe at t=%.3f s is not finite; skipped", estimate.t)
            return None
        first = not self.vio_keyframes
        self.vio_keyframes.append(estimate)
        self.track.append(estimate)
        k = len(self.track) - 1
        if first and self._mag and self.declination_deg is not None:
            R_vb = pose3(estimate.position_world, estimate.quat_wxyz).rotation().matrix()
            heading = mag_heading_rotation(np.mean(self._mag, axis=0), R_vb, self.declination_deg)
            for graph in self.graphs.values():
                graph.heading_guess = heading
            log.info("online: magnetometer heading R_enu_vio yaw %.1f°", math.degrees(heading.yaw()))
        v_inv = self.track.poses[k].inverse()
        for name, graph in self.graphs.items():
            if name in self.failed:
                continue
            try:
                out = graph.step_keyframe(k)
            except FusionError as error:  # one estimator failing must not take the flight down with it
                headline = " ".join(str(error).split("Thrown when")[0].split())  # one line, not GTSAM's essay
                self.failed[name] = f"t={estimate.t:.2f} s: {headline[:300]}"
                self._latest.pop(name, None)
                log.error("online %s failed and stops: %s", name, self.failed[name])
                continue
            if out is not None:
                self.causal[name].append(out)
                self._latest[name] = (out, v_inv)
        return estimate

    # -- outputs --------------------------------------------------------------------------------------------
    def ready(self, method: str = "gps_vo_imu_naive") -> bool:
        return method in self._latest and self.vio.initialised

    def estimate(self, t: float, method: str = "gps_vo_imu_naive") -> PoseEstimate | None:
        """The causal ENU body estimate of `method` at time `t` [s] (None before the first ENU output)."""
        return self.estimate_and_body_velocity(t, method)[0]

    def estimate_and_body_velocity(self, t: float, method: str = "gps_vo_imu_naive"
                                   ) -> tuple[PoseEstimate | None, np.ndarray | None]:
        """`estimate(t, method)` and the VIO's body-frame velocity v_b = R_vioᵀ·v_vio [m/s, FLU] at t, which
        no GPS fault or VIO → ENU alignment touches (the twin EKF's fault-free velocity measurement)."""
        if not self.ready(method):
            return None, None
        out, v_inv = self._latest[method]
        nav = self._vio_now(t)
        if nav is None:
            return out, None
        T_enu_vio = pose3(out.position_world, out.quat_wxyz).compose(v_inv)
        pose = T_enu_vio.compose(nav.pose())
        R = T_enu_vio.rotation()
        velocity = np.asarray(R.rotate(np.asarray(nav.velocity())))
        q = pose.rotation().toQuaternion()
        cov = out.covariance
        if np.isfinite(cov).all():  # the keyframe's covariance, carried with the body (world-frame terms)
            tangent = world_to_tangent(cov, pose3(out.position_world, out.quat_wxyz).rotation().matrix())
            cov = tangent_to_world(tangent, pose.rotation().matrix())
        v_body = np.asarray(nav.pose().rotation().unrotate(np.asarray(nav.velocity())))
        return PoseEstimate(float(t), np.asarray(pose.translation()), np.array([q.w(), q.x(), q.y(), q.z()]),
                            cov, velocity, status=out.status), v_body

    def fixes_measurement(self, t: float, carrier: PoseEstimate) -> PoseEstimate:
        """The raw-GPS measurement at `t` [s] for the twin EKF (`measurement: gps_fixes`).

        Position: the newest fix that has arrived (t_fix + latency ≤ t) and was not handed out before, carried
        from its time of validity to `t` along `carrier`'s ENU velocity (0.1–0.2 s at a few m/s: the shift
        is metres' worth of nothing but timing); NaN when no new fix has arrived. Its covariance is the
        receiver's own, diag(eph², eph², epv²). Attitude and its covariance are `carrier`'s (the robust
        graph's estimate: the VIO's attitude in ENU), which the GPS position faults do not move."""
        arrived = int(np.searchsorted(self.gps.t + self.gps.latency_s, t + 1e-9, side="right"))
        cov = np.array(carrier.covariance, dtype=float)
        cov[:3, :] = np.nan
        cov[:, :3] = np.nan
        position = np.full(3, np.nan)
        if arrived > self._fixes_taken:
            i = arrived - 1
            velocity = carrier.velocity_world
            shift = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=float) * (t - self.gps.t[i])
            position = self.gps.enu[i] + (shift if np.isfinite(shift).all() else 0.0)
            cov[:3, :] = 0.0
            cov[:, :3] = 0.0
            cov[:3, :3] = self.gps.covariance(i)
            self._fixes_taken = arrived
        return PoseEstimate(float(t), position, carrier.quat_wxyz, cov, None, status="gps_fix")

    def _vio_now(self, t: float) -> gtsam.NavState | None:
        """The VIO's state (VIO frame) at its last IMU sample, integrated ahead over the queued samples ≤ t."""
        propagated = self.vio.propagated()
        if propagated is None:
            return None
        base = self.vio.propagator
        nav = gtsam.NavState(pose3(propagated.position_world, propagated.quat_wxyz),
                             np.asarray(propagated.velocity_world, dtype=float))
        ahead = [s for s in self._imu_queue if propagated.t < s.t <= t]
        if not ahead:
            return nav
        step = Propagator(base.params)
        step.reset(propagated.t, nav, base.bias, base.last_sample)
        for sample in ahead:
            step.add(sample)
        return step.predict()

    def finish(self) -> OnlineResult:
        """The end of the stream: the graphs' last fixes and smoothed trajectories. A graph that failed in flight
        has its causal estimates up to the failure, no smoothed trajectory and no fix decisions, and is named in
        `OnlineResult.failed`: one estimator failing does not take the other methods' results with it."""
        smoothed, fixes, stats = {}, {}, {"vio": self.vio.stats, "gps_dropped": len(self.gps_dropped)}
        for name, graph in self.graphs.items():
            if name in self.failed:
                smoothed[name], fixes[name] = [], []
                continue
            result = graph.finish()
            smoothed[name], fixes[name] = result.smoothed, result.fixes
            stats[name] = result.stats
        return OnlineResult(self.vio_keyframes, self.causal, smoothed, fixes, stats, self.vio.calibration,
                            dict(self.failed))
