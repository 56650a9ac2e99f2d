"""The rig: everything simulated in one flight, built from a `Scenario`, feeding pluggable sinks.

A `Rig` holds the playground, the "real" vehicle (the scenario's true parameter errors and wind: truth, for
the evaluation files only), its mission, the sensor suite, the RGB-D camera and its mount. `wire` puts its
streams on a `FlightDriver` (every sample lands on a physics step):
1. the IMU instants (`imu_state` to every sink), then any hooks the caller adds (a closed loop's estimator
   and twin), in the order given;
2. the sensor → stream table `SENSOR_STREAMS` (magnetometer, barometer, GPS): the one place that wires a
   sensor to the sinks;
3. the camera at its rate: a frame is rendered now and delivered to the sinks one camera period later,
   while its effects run on the camera's worker and the physics goes on.

The rig's calibration (`skytwin.flight.calibration`) is drawn per seed: the camera renders with the true
intrinsics and mount, the IMU has the true scale factor and misalignment, and a frame carries the camera's
stamp (its true time shifted by the camera–IMU offset, plus jitter) and the written intrinsics. The
scenario's camera faults are applied to the frames exposed inside their windows. Everything an
estimator is given (`dataset_meta`, `T_body_camera`, `written_imu_noise`) is the written calibration.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from skytwin.core.scenario import Scenario
from skytwin.flight.calibration import RigCalibration, draw_calibration
from skytwin.flight.camera import camera_intrinsics, camera_motion, camera_mount, camera_pose
from skytwin.flight.sinks import Sink

#: playground boxes that hide GPS satellites (the rest are too small to matter)
GPS_BLOCKING_KINDS = ("building", "stand")
STAGES = ("sensors", "render", "effects", "write_wait")  #: main-thread wall time the rig accounts [s]
#: the camera effects `sensor_realism: on` adds to the renderer's default set
REALISM_EFFECTS = ("rolling_shutter", "distortion")
#: a RealSense D435's colour sensor (OV2740) reads a 640×480 frame out in about 20–30 ms
ROLLING_SHUTTER_READOUT_S = 0.025
#: `sensor_realism: on`'s rate random walk (gyro rad/s²/√Hz, accel m/s³/√Hz): 2.5 % of the default bias
#: instability per √s, so the Allan deviation turns up past its floor after about 2000 s, as MEMS parts do
RATE_RANDOM_WALK = (5.6e-7, 8.8e-6)


@dataclass(frozen=True)
class SensorStream:
    """One row of the sensor → stream table: the scenario's rate for it, its model in the suite, the sink
    method that takes its samples."""

    name: str
    rate_hz: Callable[[Scenario], float]
    model: Callable[[object], Callable]
    sink_method: str


SENSOR_STREAMS: tuple[SensorStream, ...] = (
    SensorStream("mag0", lambda s: s.mag.rate_hz, lambda suite: suite.mag.measure, "mag"),
    SensorStream("baro0", lambda s: s.baro.rate_hz, lambda suite: suite.baro.measure, "baro"),
    SensorStream("gps0", lambda s: s.gps.rate_hz, lambda suite: suite.gps.fix, "gps"),
)


def gps_footprints(layout) -> list:
    """The playground's GPS-blocking boxes as building footprints for the sky mask."""
    from skytwin.vehicle.sensors.sky import BuildingFootprint

    out = []
    for box in layout.boxes:
        if box.kind not in GPS_BLOCKING_KINDS:
            continue
        (x, y, z), (sx, sy, sz) = box.center, box.size
        c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
        corners = np.array([[-sx / 2, -sy / 2], [sx / 2, -sy / 2], [sx / 2, sy / 2], [-sx / 2, sy / 2]])
        xy = corners @ np.array([[c, s], [-s, c]]) + [x, y]
        out.append(BuildingFootprint(xy, height_m=z + sz / 2, base_m=max(0.0, z - sz / 2)))
    return out


def build_trajectory(config, duration_s: float):
    """The scenario's mission (take-off, patterns, landing)."""
    from skytwin.vehicle.scenario import trajectory_from_config

    return trajectory_from_config(config, duration_s)


@dataclass
class Rig:
    """One flight's simulated world (module docstring). Build it with `Rig.build`."""

    scenario: Scenario
    truth: object  #: `skytwin.vehicle.truth.VehicleTruth`: evaluation files only
    sim: object  #: `skytwin.vehicle.sim.QuadrotorSim` of the real vehicle
    trajectory: object
    sensors: object  #: `skytwin.vehicle.sensors.SensorSuite`
    T_body_camera: np.ndarray  #: the written mount (what the estimators are told); the truth is in `calibration`
    calibration: RigCalibration
    playground: object | None = None
    camera: object | None = None  #: `skytwin.render.camera.RgbdCamera`, or None without rendering
    stages: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    _pending: list = field(default_factory=list)
    _stamps: np.random.Generator | None = None
    _sinks: Sequence[Sink] = ()

    @classmethod
    def build(cls, scenario: Scenario, *, scene: bool = True, playground=None, camera: bool = False,
              effect_params=None, camera_process: bool = False) -> Rig:
        """The rig of `scenario`: with `scene`, the playground (`playground` or the scenario's) is in the
        physics world and hides GPS satellites; `camera` renders it (`effect_params` replaces the camera's
        default constants), in a process of its own with `camera_process` (the same frames; the render
        overlaps the caller's Python on the other core)."""
        from skytwin.scene.playground import build_playground, mujoco_geoms_xml
        from skytwin.vehicle.scenario import real_vehicle
        from skytwin.vehicle.sensors import SensorSuite

        if scene and playground is None:
            playground = build_playground(scenario.scene.seed)
        fragment = mujoco_geoms_xml(playground.layout) if scene else ""
        truth, sim = real_vehicle(scenario, world_fragment=fragment)
        trajectory = build_trajectory(scenario.trajectory, scenario.duration_s)
        sky = gps_footprints(playground.layout) if scene and scenario.scene.gps_blocking else None
        calibration = draw_calibration(scenario, camera_intrinsics(scenario), camera_mount(scenario))
        if scenario.sensor_realism == "on":  # real MEMS: a rate random walk under the bias instability
            imu = calibration.imu_true
            calibration = replace(calibration, imu_true=imu.model_copy(update={
                "gyro_random_walk": float(np.hypot(imu.gyro_random_walk, RATE_RANDOM_WALK[0])),
                "accel_random_walk": float(np.hypot(imu.accel_random_walk, RATE_RANDOM_WALK[1]))}))
        rig = cls(scenario, truth, sim, trajectory,
                  SensorSuite.from_scenario(scenario, sky=sky, imu_config=calibration.imu_true),
                  calibration.T_body_camera_written, calibration, playground if scene else None)
        rig._stamps = calibration.stamp_rng(scenario)
        if camera:
            rig.camera = rig._make_camera(effect_params, camera_process)
        return rig

    def _make_camera(self, effect_params, in_process: bool):
        from skytwin.render.camera import RgbdCamera
        from skytwin.render.camera_process import CameraProcess
        from skytwin.render.depth_noise import REALISTIC_DEPTH
        from skytwin.render.effects import DEFAULT_EFFECTS, EffectParams

        s = self.scenario
        if s.camera.effects is not None:
            effects = s.camera.effects
        elif s.sensor_realism == "on":  # a D435's colour sensor: rolling shutter, a real lens
            effects = [*DEFAULT_EFFECTS, *REALISM_EFFECTS]
        else:
            effects = "default"
        if s.sensor_realism == "on":
            effect_params = replace(effect_params or EffectParams(),
                                    line_readout_s=ROLLING_SHUTTER_READOUT_S / s.camera.resolution[1])
        depth_params = REALISTIC_DEPTH if s.sensor_realism == "on" else None  # correlated, grazing, flying pixels
        camera_class = CameraProcess if in_process else RgbdCamera
        rgbd = camera_class(self.calibration.intrinsics_true, effects=effects, seed=int(s.rng("cam0").integers(2**31)),
                            playground=self.playground, effect_params=effect_params, depth_params=depth_params)
        if in_process:  # the GL render and the effects both run in the process: "effects" is the wait for them
            rgbd.render_async = _timed(rgbd.render_async, self.stages, "render")
        else:
            rgbd.render_raw = _timed(rgbd.render_raw, self.stages, "render")  # splits GL from the effects
        if "rolling_shutter" in rgbd.effects:
            self.calibration = replace(self.calibration, line_delay_s=float(rgbd.effect_params.line_readout_s))
        return rgbd

    # -- what the rig's parts are --------------------------------------------------------------------------
    def driver(self, source=None):
        """A `FlightDriver` flying the mission; its controller is tuned on the nominal model, as a real one
        is, and closed on `source` (default: the truth, for plain dataset generation)."""
        from skytwin.vehicle.controller import CascadeController
        from skytwin.vehicle.driver import FlightDriver

        return FlightDriver(self.sim, CascadeController(self.truth.nominal), self.trajectory, source)

    def dataset_meta(self):
        """What the dataset's sensor.yaml and truth files say (no camera folder without a camera)."""
        from skytwin.io.writer import DatasetMeta
        from skytwin.vehicle.truth import truth_params_dict

        cal = self.calibration
        meta = DatasetMeta.from_scenario(self.scenario, self.written_imu_noise(), self.written_intrinsics,
                                         self.T_body_camera, truth_params=truth_params_dict(self.truth))
        faults = tuple(self.scenario.camera_faults)
        if self.camera is not None and (faults or not self.scenario.legacy):
            meta = replace(meta, camera_faults=faults)
        if self.scenario.legacy:
            return meta
        truth = cal.truth_yaml(self.sensors.imu.kalibr_noise(), self.camera.intrinsics if self.camera else None,
                               self._shutter_keys())
        return replace(meta, T_body_camera_true=cal.T_body_camera_true, calibration_truth=truth, wind=True,
                       camera_extra=self.written_camera_keys(), imu_extra=cal.imu_keys(cal.imu_written))

    def written_camera_keys(self) -> dict:
        """cam0 `sensor.yaml`'s timing keys as written (the calibration tool's time shift, the shutter): what an
        online estimator is told, as an offline one reads it. Empty for the older data."""
        if self.scenario.legacy:
            return {}
        return {"timeshift_cam_imu": float(self.calibration.timeshift_written_s), **self._shutter_keys()}

    def _shutter_keys(self) -> dict:
        """cam0's `shutter` (and `line_delay_s`, the readout delay of one row, the middle row at the stamp)."""
        if self.calibration.line_delay_s is None:
            return {"shutter": "global"}
        return {"shutter": "rolling", "line_delay_s": float(self.calibration.line_delay_s)}

    @property
    def written_intrinsics(self):
        """The camera's intrinsics as the calibration tool reported them (None without a camera)."""
        if self.camera is None:
            return None
        k, w = self.camera.intrinsics, self.calibration.intrinsics_written
        coefficients = (self.calibration.written_distortion(k.distortion_coefficients)
                        if k.distortion_model != "none" else k.distortion_coefficients)
        return replace(k, fx=w.fx, fy=w.fy, cx=w.cx, cy=w.cy, distortion_coefficients=coefficients)

    def written_imu_noise(self) -> dict[str, float]:
        """The IMU noise figures an estimator is told: the datasheet's (the generator's with `perfect`)."""
        return dict(self.calibration.imu_noise_written or self.sensors.imu.kalibr_noise())

    def online_imu(self):
        """A second model of the `imu0` stream, measured one sample at a time (the same numbers as the
        recorded one): what a closed loop's estimator and rate loop see."""
        from skytwin.vehicle.sensors import SensorSuite

        return SensorSuite.from_scenario(self.scenario, imu_config=self.calibration.imu_true).imu

    @property
    def truth_params_differ(self) -> bool:
        return any(abs(e) > 0 for e in self.truth.relative_errors.values())

    @property
    def wind_mean_m_s(self) -> float:
        return float(np.linalg.norm(self.truth.wind_mean_world))

    # -- the flight ----------------------------------------------------------------------------------------
    def wire(self, driver, sinks: Sequence[Sink], loop_hooks: Sequence[tuple[float, Callable]] = (),
             on_camera_tick: Callable[[float], None] | None = None) -> None:
        """Put the rig's streams on `driver` (module docstring for the order); `on_camera_tick(t)` runs at
        the camera rate after the frame (a progress bar, a wall-clock pacer)."""
        self._sinks = tuple(sinks)
        driver.add_hook(self.scenario.imu.rate_hz, self._imu_hook)
        for rate_hz, hook in loop_hooks:
            driver.add_hook(rate_hz, hook)
        for stream in SENSOR_STREAMS:
            driver.add_hook(stream.rate_hz(self.scenario), self._sensor_hook(stream))
        driver.add_hook(self.scenario.camera.rate_hz, self._camera_hook(on_camera_tick))

    def _imu_hook(self, t: float, d) -> None:
        t0 = time.perf_counter()
        state = d.sim.state()
        for sink in self._sinks:
            sink.imu_state(state)
        if not self.scenario.legacy:
            wind = d.sim.wind_velocity_world
            for sink in self._sinks:
                sink.wind(state.t, wind)
        self.stages["sensors"] += time.perf_counter() - t0

    def _sensor_hook(self, stream: SensorStream) -> Callable:
        measure = stream.model(self.sensors)

        def hook(t: float, d) -> None:
            t0 = time.perf_counter()
            sample = measure(d.sim.state())
            if sample is not None:
                for sink in self._sinks:
                    getattr(sink, stream.sink_method)(sample)
            self.stages["sensors"] += time.perf_counter() - t0

        return hook

    def _camera_hook(self, on_tick: Callable[[float], None] | None) -> Callable:
        def hook(t: float, d) -> None:
            if self.camera is not None:
                state = d.sim.state()
                T_bc = self.calibration.T_body_camera_true
                future = self.camera.render_async(camera_pose(state, T_bc), t, motion=camera_motion(state, T_bc))
                self.deliver_pending()  # the previous frame: one camera period of pipeline latency
                self._pending.append((future, self.calibration.stamp(t, self._stamps)))
            if on_tick is not None:
                on_tick(t)

        return hook

    def deliver_pending(self) -> None:
        """Collect the frame whose effects are running (waiting if need be) and hand it to the sinks."""
        if not self._pending:
            return
        t0 = time.perf_counter()
        future, stamp = self._pending.pop()
        frame, truth = future.result()
        if self.scenario.camera_faults:
            from skytwin.render.faults import faulty_frame

            frame = replace(frame, rgb=faulty_frame(frame.rgb, truth.t, self.scenario.camera_faults))
        if not self.calibration.perfect:  # what the camera says: its stamp, the written intrinsics
            frame = replace(frame, t=stamp, intrinsics=self.written_intrinsics)
        t1 = time.perf_counter()
        self.stages["effects"] += t1 - t0
        for sink in self._sinks:
            sink.frame(frame)
        self.stages["write_wait"] += time.perf_counter() - t1

    def finish(self, driver):
        """After the flight: the last frame and buffered samples to the sinks, then each sink's finish;
        returns the first folder a sink wrote (None if none did)."""
        self.deliver_pending()
        t0 = time.perf_counter()
        for sink in self._sinks:
            sink.flush()
        self.stages["sensors"] += time.perf_counter() - t0
        written = [sink.finish(driver) for sink in self._sinks]
        return next((w for w in written if w is not None), None)

    def abort(self) -> None:
        for sink in self._sinks:
            sink.abort()

    def close(self) -> None:
        """Release the renderer (its GL context and worker)."""
        if self.camera is not None:
            self.camera.close()


def _timed(fn: Callable, stages: dict[str, float], name: str) -> Callable:
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            stages[name] += time.perf_counter() - t0

    return wrapper
