"""`generate`: fly a scenario in the simulator and write its dataset (EuRoC + TUM) — the one driver that
joins scene, vehicle, sensors, camera and the dataset writer.

Plain generation flies on truth (the controller reads the simulator state): it makes datasets, not
twin experiments. The "real" vehicle has the scenario's true parameter errors and wind
(`vehicle.truth.draw_truth`); its controller is built from the nominal parameters, as a real one is.

Every sensor samples exactly on physics steps (800 Hz) through FlightDriver hooks: IMU 100/200/400 Hz
(+ ground truth at the IMU rate), magnetometer and barometer, GPS 1 Hz, RGB-D 20 Hz. The camera is
mounted per `camera.pitch_down_deg` and `camera.translation_body_m`; its motion during the exposure
(linear and angular velocity in the optical frame) goes to the effects.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.errors import DatasetError
from skytwin.core.frames import camera_mount_T_body_camera
from skytwin.core.measurements import ActuatorCommand, BodyState, D435_COLOR_640x480, Intrinsics, Setpoint
from skytwin.core.scenario import Scenario, TrajectoryConfig, load_scenario
from skytwin.io.marker import check_replaceable
from skytwin.io.writer import DatasetMeta, DatasetWriter

log = logging.getLogger(__name__)

#: IMU samples measured and written per batch (the IMU model gives the same numbers batched or not)
IMU_BATCH = 256
#: playground boxes that hide GPS satellites (the rest are too small to matter)
GPS_BLOCKING_KINDS = ("building", "stand")


@dataclass
class GenerateResult:
    """What `generate` did: the dataset path, counts, and the split per stage [s].

    setup, physics (simulator + controller + trajectory), sensors (IMU/GPS/mag/baro + truth rows),
    render (GL), effects (colour pipeline + depth model), write_wait (main thread blocked on the encoder
    pool) and finalize are main-thread wall time; encode and disk are summed over the encoder threads.
    """

    out: Path
    scenario: Scenario
    duration_s: float
    wall_s: float
    stages: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (≥ 1 is faster than real time)."""
        return self.duration_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary(self) -> str:
        split = ", ".join(f"{k} {v:.1f} s" for k, v in self.stages.items())
        return (f"{self.out}: {self.duration_s:g} s simulated in {self.wall_s:.1f} s wall "
                f"(real-time factor {self.real_time_factor:.2f}); {split}")


def camera_intrinsics(scenario: Scenario) -> Intrinsics:
    """The scenario's colour intrinsics: explicit, or the D435's scaled to the resolution."""
    w, h = scenario.camera.resolution
    if scenario.camera.intrinsics is not None:
        fx, fy, cx, cy = scenario.camera.intrinsics
        return Intrinsics(fx, fy, cx, cy, w, h)
    base = D435_COLOR_640x480
    sx, sy = w / base.width, h / base.height
    return Intrinsics(base.fx * sx, base.fy * sy, base.cx * sx, base.cy * sy, w, h)


def build_trajectory(config: TrajectoryConfig, duration_s: float):
    """The scenario's mission (take-off, patterns, landing): `skytwin.vehicle.scenario.trajectory_from_config`."""
    from skytwin.vehicle.scenario import trajectory_from_config

    return trajectory_from_config(config, duration_s)


def _gps_footprints(layout) -> list:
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


def _timed(fn: Callable, stages: dict[str, float], name: str) -> Callable:
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            stages[name] += time.perf_counter() - t0

    return wrapper


def _camera_motion(state: BodyState, T_body_camera: np.ndarray):
    """Camera velocity during the exposure in its optical frame: linear (incl. lever arm) and angular."""
    from skytwin.render.camera import CameraMotion

    w, x, y, z = state.quat_wxyz
    R_wb = Rotation.from_quat([x, y, z, w]).as_matrix()
    R_bc, t_bc = T_body_camera[:3, :3], T_body_camera[:3, 3]
    omega_b = np.asarray(state.angular_velocity_body)
    v_cam_world = np.asarray(state.velocity_world) + R_wb @ np.cross(omega_b, t_bc)
    R_wc = R_wb @ R_bc
    return CameraMotion(linear_velocity=R_wc.T @ v_cam_world, angular_velocity=R_bc.T @ omega_b)


def camera_pose(state: BodyState, T_body_camera: np.ndarray) -> np.ndarray:
    """T_world_camera (optical) of the camera mounted at `T_body_camera` on the body in `state`."""
    T_wb = np.eye(4)
    w, x, y, z = state.quat_wxyz
    T_wb[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    T_wb[:3, 3] = state.position_world
    return T_wb @ T_body_camera


def write_imu_batch(writer: DatasetWriter, imu_model, states: list[BodyState]) -> None:
    """Measure buffered truth states as one IMU batch (same numbers as one at a time) and write the IMU rows
    and the matching ground-truth rows."""
    batch = imu_model.measure_states(states)
    writer.imu_rows(batch.t, batch.gyro_rad_s, batch.accel_m_s2)
    writer.groundtruth_rows(batch.t, np.array([s.position_world for s in states]),
                            np.array([s.quat_wxyz for s in states]), np.array([s.velocity_world for s in states]),
                            batch.bias_gyro_rad_s, batch.bias_accel_m_s2)


def write_flight_logs(writer: DatasetWriter, driver) -> None:
    """The setpoints a `FlightDriver` was asked to fly and the rotor commands it gave (setpoint0, actuator0)."""
    log_sp = driver.setpoint_log()
    for i in range(len(log_sp)):
        writer.setpoint(Setpoint(float(log_sp.t[i]), log_sp.position[i], log_sp.velocity[i], float(log_sp.yaw[i]),
                                 log_sp.acceleration[i]))
    t_u, u = driver.actuator_log()
    for ti, ui in zip(t_u, u, strict=True):
        writer.actuator(ActuatorCommand(float(ti), np.clip(ui, 0.0, 1.0)))


def generate(scenario: Scenario | str | Path, out: str | Path, *, duration_s: float | None = None,
             seed: int | None = None, force: bool = False, progress: bool = True,
             camera: bool | None = None, encode_workers: int = 2, playground=None,
             effect_params=None) -> GenerateResult:
    """Fly `scenario` and write its dataset to `out` (atomically; refuses an existing `out` unless `force`).

    `duration_s` truncates the scenario (events keep their absolute times); `seed` replaces its seed.
    `camera=False` skips rendering (IMU/GPS/mag/baro/truth only); None follows `scenario.camera.enabled`.
    `playground` (a `skytwin.scene.playground.Playground`) replaces `build_playground(scenario.scene.seed)`,
    e.g. a time-of-day or colour variant; `effect_params` (`skytwin.render.effects.EffectParams`) replaces
    the camera's default constants (exposure, noise). Both None = today's output, byte for byte.
    """
    from tqdm import tqdm

    from skytwin.scene.playground import build_playground, mujoco_geoms_xml
    from skytwin.vehicle.controller import CascadeController
    from skytwin.vehicle.driver import FlightDriver
    from skytwin.vehicle.scenario import real_vehicle
    from skytwin.vehicle.sensors import SensorSuite
    from skytwin.vehicle.truth import truth_params_dict

    wall0 = time.perf_counter()
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if Path(out).exists() and not force:  # fail before the expensive set-up (the writer checks again)
        raise DatasetError(f"{Path(out).absolute()}: already exists; pass --force to replace it")
    check_replaceable(out)  # --force replaces only a folder skytwin made
    planned_s = scenario.duration_s
    scenario = scenario.with_overrides(duration_s=duration_s, seed=seed)
    use_camera = scenario.camera.enabled if camera is None else camera
    stages = dict.fromkeys(("setup", "physics", "sensors", "render", "effects", "write_wait", "encode", "disk",
                            "finalize"), 0.0)

    if playground is None:
        playground = build_playground(scenario.scene.seed)
    truth, sim = real_vehicle(scenario, world_fragment=mujoco_geoms_xml(playground.layout))
    controller = CascadeController(truth.nominal)  # a real controller is tuned on the nominal model
    trajectory = build_trajectory(scenario.trajectory, scenario.duration_s)
    if trajectory.duration_s > planned_s + 1e-9:
        log.warning("trajectory %r lasts %.1f s; scenario %r stops it at %.1f s", trajectory.name,
                    trajectory.duration_s, scenario.name, planned_s)
    driver = FlightDriver(sim, controller, trajectory)
    sky = _gps_footprints(playground.layout) if scenario.scene.gps_blocking else None
    sensors = SensorSuite.from_scenario(scenario, sky=sky)
    intrinsics = camera_intrinsics(scenario)
    T_body_camera = camera_mount_T_body_camera(scenario.camera.pitch_down_deg, scenario.camera.translation_body_m)
    rgbd = None
    if use_camera:
        from skytwin.render.camera import RgbdCamera

        effects = "default" if scenario.camera.effects is None else scenario.camera.effects
        rgbd = RgbdCamera(intrinsics, effects=effects, seed=int(scenario.rng("cam0").integers(2**31)),
                          playground=playground, effect_params=effect_params)
        rgbd.render_raw = _timed(rgbd.render_raw, stages, "render")  # splits GL from the effects
    meta = DatasetMeta.from_scenario(scenario, sensors.imu.kalibr_noise(), rgbd.intrinsics if rgbd else None,
                                     T_body_camera, truth_params=truth_params_dict(truth))
    writer = DatasetWriter(out, meta, force=force, encode_workers=encode_workers)
    stages["setup"] = time.perf_counter() - wall0

    imu_buffer: list[BodyState] = []

    def flush_imu() -> None:
        """Measure and write the buffered truth states as one batch (same numbers as one at a time)."""
        if not imu_buffer:
            return
        t0 = time.perf_counter()
        write_imu_batch(writer, sensors.imu, imu_buffer)
        imu_buffer.clear()
        stages["sensors"] += time.perf_counter() - t0

    def on_imu(t: float, d: FlightDriver) -> None:
        imu_buffer.append(d.sim.state())
        if len(imu_buffer) >= IMU_BATCH:
            flush_imu()

    def on_slow(model, write) -> Callable[[float, FlightDriver], None]:
        def hook(t: float, d: FlightDriver) -> None:
            t0 = time.perf_counter()
            sample = model(d.sim.state())
            if sample is not None:
                write(sample)
            stages["sensors"] += time.perf_counter() - t0

        return hook

    bar = tqdm(total=round(scenario.duration_s, 3), unit="sim-s", disable=not progress, desc=scenario.name,
               bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim-s [{elapsed}<{remaining}, {rate_fmt}]")

    pending: list = []  # the frame whose effects run on the camera's worker while the physics goes on

    def write_pending() -> None:
        """Collect the previous frame (waiting for its effects if they are still running) and write it."""
        if pending:
            t0 = time.perf_counter()
            frame, _truth = pending.pop().result()
            t1 = time.perf_counter()
            stages["effects"] += t1 - t0
            writer.frame(frame)
            stages["write_wait"] += time.perf_counter() - t1

    def on_camera(t: float, d: FlightDriver) -> None:
        if rgbd is not None:
            state = d.sim.state()
            future = rgbd.render_async(camera_pose(state, T_body_camera), t,
                                       motion=_camera_motion(state, T_body_camera))
            write_pending()
            pending.append(future)
        bar.update(min(1.0 / scenario.camera.rate_hz, bar.total - bar.n))

    driver.add_hook(scenario.imu.rate_hz, on_imu)
    driver.add_hook(scenario.mag.rate_hz, on_slow(sensors.mag.measure, writer.mag))
    driver.add_hook(scenario.baro.rate_hz, on_slow(sensors.baro.measure, writer.baro))
    driver.add_hook(scenario.gps.rate_hz, on_slow(sensors.gps.fix, writer.gps))
    driver.add_hook(scenario.camera.rate_hz, on_camera)
    try:
        loop0 = time.perf_counter()
        driver.run_until(scenario.duration_s)
        write_pending()
        flush_imu()
        loop_s = time.perf_counter() - loop0
        write_flight_logs(writer, driver)
        path = writer.close()
    except BaseException:
        writer.abort()
        raise
    finally:
        bar.close()
        if rgbd is not None:
            rgbd.close()
    stats = writer.stats
    stages["physics"] = loop_s - stages["sensors"] - stages["render"] - stages["effects"] - stages["write_wait"]
    stages["encode"], stages["disk"], stages["finalize"] = stats.encode_s, stats.disk_s, stats.finalize_s
    wall = time.perf_counter() - wall0
    result = GenerateResult(path, scenario, scenario.duration_s, wall, stages, dict(stats.counts))
    log.info("%s", result.summary())
    return result
