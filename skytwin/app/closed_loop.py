"""The closed-loop flight of `skytwin run`: every estimator online, the twin in its own process, a dataset.

The one driver that joins simulator and estimators (DESIGN.md: "Only one driver joins simulator and
estimator"). Per physics step, in `FlightDriver` hook order:
- **IMU** (100 Hz): the IMU model's sample → the rate loop's gyro, the online estimator, the twin (link).
- **setpoints** (`setpoint_rate_hz`): the trajectory's setpoint → the twin (link), the setpoint baseline.
- **estimate** (`estimate_rate_hz`): the online estimator's causal `gps_vo_imu_naive` or `gps_vo_imu`
  (`measurement`) → the twin's prediction for that time (lock-step exchange over the signed MAVLink link)
  → the twin EKF → the controller. The flight is closed on `gps_vo_imu_twin`, never on truth.
- **mag, baro, GPS**: recorded; the magnetometer and GPS also go to the online estimator.
- **camera** (20 Hz): the frame is rendered now and delivered one camera period later (the renderer's
  pipeline): recorded and handed to the online VIO then.

Until the online estimator has its first ENU estimate (the VIO's first keyframe and the first GPS fix,
≈ 0.3 s), the vehicle waits on the ground with its motors off (`EstimateSource.ready`).

The "real" vehicle has the scenario's parameter errors and wind; the twin (`MujocoTwinPredictor` in the
`skytwin twin serve` process) has the nominal parameters and still air. The truth is read here only to
record the dataset's evaluation files and, after the fact, the per-estimate truth for scoring.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skytwin.core.errors import SkytwinError
from skytwin.core.measurements import BodyState, ImuSample, PoseEstimate
from skytwin.core.scenario import Scenario

log = logging.getLogger(__name__)
LAUNCH_PAD_HEIGHT_M = 0.0  #: ENU height of the ground where the vehicle takes off (the playground's ground)


@dataclass
class LoopOptions:
    """The closed loop's settings (rates in Hz)."""

    measurement: str = "gps_vo_imu_naive"  #: the twin EKF's measurement: gps_vo_imu_naive (paper) or gps_vo_imu
    estimate_rate_hz: float = 10.0
    setpoint_rate_hz: float = 50.0
    twin: str = "process"  #: "process" (its own process over the signed link) or "in_process" (tests)
    link_guard_s: float = 30.0  #: lock-step wall-clock guard per twin answer [s]
    #: TwinEkfOptions overrides for the online pipeline (tuned on `default`, seed 0): the twin's acceleration
    #: error at 10 Hz (Q_v), the GPS-fused estimate's slow error that its own covariance does not show (R
    #: floor), and a shorter rollback (it must not reach back before the GPS alignment)
    ekf_options: dict = field(default_factory=lambda: {"q_velocity_sigma_m_s": 0.5, "r_floor_m": 0.7,
                                                        "rollback_min_s": 10.0})


@dataclass
class FlightRecord:
    """What the loop did, per estimate time (arrays N×3 unless said): the dataset, the truth (scoring only),
    the measurement the EKF got, the EKF output the controller flew on, the predictions, the online
    estimator's full result and the link's figures."""

    dataset: Path
    t: np.ndarray
    truth: np.ndarray
    measurement: np.ndarray  #: NaN rows before the estimator was ready
    control: np.ndarray  #: the twin EKF output (gps_vo_imu_twin)
    ekf_status: list[str]
    twin_prediction: np.ndarray
    setpoint_prediction: np.ndarray
    twin_estimates: list[PoseEstimate]  #: gps_vo_imu_twin, causal (what the controller flew on)
    online: object  #: skytwin.fusion.online.OnlineResult
    wind_mean_m_s: float
    truth_params_differ: bool
    wall_s: float
    armed_at_s: float = float("nan")
    link: dict = field(default_factory=dict)
    ekf_records: list = field(default_factory=list)  #: the twin EKF's `TwinEkfRecord`s, one per step


def fly(scenario: Scenario, out: Path, work: Path, options: LoopOptions | None = None, *, progress: bool = True,
        pacer=None) -> FlightRecord:
    """Fly `scenario` closed on gps_vo_imu_twin and record its dataset into `out` (see the module docstring).
    `work` holds the link key (deleted after) and `twin.log`."""
    from skytwin.app.generate import (
        _camera_motion,
        _gps_footprints,
        build_trajectory,
        camera_intrinsics,
        camera_pose,
        write_flight_logs,
        write_imu_batch,
    )
    from skytwin.app.run import Pacer, _bar
    from skytwin.app.twin_flight import RemoteTwin, twin_step
    from skytwin.core.frames import camera_mount_T_body_camera
    from skytwin.fusion.online import OnlineGpsVio
    from skytwin.fusion.options import PoseGraphOptions
    from skytwin.fusion.twin_ekf import TwinEkf
    from skytwin.io.writer import DatasetMeta, DatasetWriter
    from skytwin.render.camera import RgbdCamera
    from skytwin.scene.playground import build_playground, mujoco_geoms_xml
    from skytwin.twin_link.twin_predictor import MujocoTwinPredictor, SetpointPredictor
    from skytwin.vehicle.controller import CascadeController
    from skytwin.vehicle.driver import FlightDriver
    from skytwin.vehicle.params import load_nominal_params
    from skytwin.vehicle.scenario import real_vehicle
    from skytwin.vehicle.sensors import SensorSuite
    from skytwin.vehicle.state_source import EstimateSource
    from skytwin.vehicle.truth import truth_params_dict
    from skytwin.vio.options import VioConfig

    o = options or LoopOptions()
    if o.measurement not in ("gps_vo_imu_naive", "gps_vo_imu"):
        raise SkytwinError(f"closed loop: measurement must be gps_vo_imu_naive or gps_vo_imu, got {o.measurement!r}")
    ekf_options = twin_ekf_options(scenario, o)
    wall0 = time.perf_counter()
    pacer = pacer or Pacer(False)
    playground = build_playground(scenario.scene.seed)
    truth, sim = real_vehicle(scenario, world_fragment=mujoco_geoms_xml(playground.layout))
    trajectory = build_trajectory(scenario.trajectory, scenario.duration_s)
    sky = _gps_footprints(playground.layout) if scenario.scene.gps_blocking else None
    sensors = SensorSuite.from_scenario(scenario, sky=sky)
    loop_imu = SensorSuite.from_scenario(scenario).imu  # the same stream "imu0", measured one sample at a time
    T_body_camera = camera_mount_T_body_camera(scenario.camera.pitch_down_deg, scenario.camera.translation_body_m)
    effects = "default" if scenario.camera.effects is None else scenario.camera.effects
    rgbd = RgbdCamera(camera_intrinsics(scenario), effects=effects, seed=int(scenario.rng("cam0").integers(2**31)),
                      playground=playground)
    imu_noise = sensors.imu.kalibr_noise()
    meta = DatasetMeta.from_scenario(scenario, imu_noise, rgbd.intrinsics, T_body_camera,
                                     truth_params=truth_params_dict(truth))
    origin = {"latitude": float(scenario.origin.latitude), "longitude": float(scenario.origin.longitude),
              "altitude": float(scenario.origin.altitude)}
    # what the estimator knows: the camera mount, the IMU's datasheet noise, the receiver latency, the
    # local declination (as a dataset's sensor.yaml files say), never the vehicle's truth
    vio_config = VioConfig.from_dict({"T_body_camera": T_body_camera.tolist(),
                                      "imu": {k: float(v) for k, v in imu_noise.items() if k in (
                                          "gyroscope_noise_density", "accelerometer_noise_density",
                                          "gyroscope_random_walk", "accelerometer_random_walk", "rate_hz")}},
                                     "closed-loop VIO config")
    # the launch pad: the ground at ENU height 0 (the site's survey, like the origin), the body resting on its
    # box (the nominal model's height, not the truth's)
    rest_height_m = load_nominal_params().body.box_size_m[2] / 2.0
    estimator = OnlineGpsVio(vio_config, origin, float(scenario.gps.latency_s),
                             PoseGraphOptions(takeoff_height_m=LAUNCH_PAD_HEIGHT_M + rest_height_m),
                             declination_deg=float(scenario.mag.declination_deg))
    writer = DatasetWriter(out, meta, force=False, encode_workers=2)

    proc, key_file = None, None
    if o.twin == "process":
        from skytwin.app.twin_process import free_udp_port, start_twin_process
        from skytwin.twin_link.keys import create_key_file

        key_file = work / "link.key"
        key = create_key_file(key_file)  # a fresh key for this run, shared with the twin process by file
        port = free_udp_port()
        proc = start_twin_process(port, key_file, work / "twin.log")
        twin = RemoteTwin(f"udpout:127.0.0.1:{port}", key, guard_s=o.link_guard_s)
    else:
        twin = MujocoTwinPredictor()
    baseline = SetpointPredictor()
    ekf = TwinEkf(ekf_options)
    gyro = [np.zeros(3)]
    source = EstimateSource(lambda: gyro[0], max_age_s=2.0)
    driver = FlightDriver(sim, CascadeController(truth.nominal), trajectory, source)
    rows: dict[str, list] = {k: [] for k in ("t", "truth", "z", "ekf", "status", "twin", "setpoint")}
    nan3 = np.full(3, np.nan)
    state: dict = {"fault": False, "prev_pred": None, "armed": float("nan")}
    twin_estimates: list[PoseEstimate] = []
    imu_buffer: list[BodyState] = []
    pending: list = []

    def flush_imu() -> None:
        if imu_buffer:
            write_imu_batch(writer, sensors.imu, imu_buffer)
            imu_buffer.clear()

    def on_imu(t: float, d) -> None:
        s = d.sim.state()
        imu_buffer.append(s)
        if len(imu_buffer) >= 256:
            flush_imu()
        sample: ImuSample = loop_imu.measure(s)
        gyro[0] = np.asarray(sample.gyro_rad_s)
        estimator.add_imu(sample)
        twin.update_imu(sample)

    def on_setpoint(t: float, d) -> None:
        setpoint = trajectory.setpoint(t)
        twin.update_setpoint(setpoint)
        baseline.update_setpoint(setpoint)

    def on_estimate(t: float, d) -> None:
        z, v_body = estimator.estimate_and_body_velocity(t, o.measurement)
        rows["t"].append(t)
        rows["truth"].append(d.sim.state().position_world)  # scoring only, after the fact
        rows["setpoint"].append(_position(baseline.predict(t)))
        if z is None and np.isnan(state["armed"]):  # not ready yet: nothing to send or fly on (motors off)
            for key in ("z", "ekf", "twin"):
                rows[key].append(nan3)
            rows["status"].append("not_ready")
            return
        if z is None:  # the measurement's estimator failed in flight: the EKF carries on with the twin alone
            pred = twin.predict(t) if not isinstance(twin, RemoteTwin) else None
            out_est = ekf.step(None, twin_step(pred, None, state["prev_pred"]), t=t)
            state["prev_pred"] = pred
            source.push(out_est)
            twin_estimates.append(out_est)
            for key, value in (("z", nan3), ("ekf", out_est.position_world), ("status", out_est.status),
                               ("twin", _position(pred))):
                rows[key].append(value)
            return
        if np.isnan(state["armed"]):
            state["armed"] = t
            log.info("closed loop: estimator ready at t=%.2f s; motors armed", t)
        measured = PoseEstimate(t, z.position_world, z.quat_wxyz, z.covariance, None, status=z.status)
        sent = z if not state["fault"] else PoseEstimate(t, z.position_world, z.quat_wxyz, np.full((6, 6), np.nan),
                                                         z.velocity_world, status="twin_fault")
        base_before = twin.base
        if isinstance(twin, RemoteTwin):
            pred = twin.exchange(sent)
        else:
            pred = twin.predict(t)
            twin.update_estimate(sent)
        baseline.update_estimate(sent)
        out_est = ekf.step(measured, twin_step(pred, base_before, state["prev_pred"]), velocity_body=v_body)
        state["fault"], state["prev_pred"] = out_est.status == "position_fault", pred
        source.push(out_est)
        twin_estimates.append(out_est)
        for key, value in (("z", z.position_world), ("ekf", out_est.position_world), ("status", out_est.status),
                           ("twin", _position(pred))):
            rows[key].append(value)
        if log.isEnabledFor(logging.DEBUG) and abs(t - round(t)) < 1e-6:
            true_p = rows["truth"][-1]
            log.debug("t=%5.1f truth %s | errors: z %s (%s) ekf %s (%s) twin %s", t, np.round(true_p, 2),
                      np.round(z.position_world - true_p, 2), z.status, np.round(out_est.position_world - true_p, 2),
                      out_est.status, np.round(_position(pred) - true_p, 2))

    def on_slow(model, write, feed=None):
        def hook(t: float, d) -> None:
            sample = model(d.sim.state())
            if sample is not None:
                write(sample)
                if feed is not None:
                    feed(sample)
        return hook

    bar = _bar(progress, "1/3 flight", round(scenario.duration_s, 3), "sim-s")
    last_frame_t = round(scenario.duration_s * scenario.camera.rate_hz) / scenario.camera.rate_hz

    def deliver_pending() -> None:
        if pending:
            frame, _ = pending.pop().result()
            writer.frame(frame)
            estimator.add_frame(frame, force_keyframe=frame.t >= last_frame_t - 1e-9)

    def on_camera(t: float, d) -> None:
        s = d.sim.state()
        future = rgbd.render_async(camera_pose(s, T_body_camera), t, motion=_camera_motion(s, T_body_camera))
        deliver_pending()  # the previous frame: one camera period of pipeline latency
        pending.append(future)
        bar.update(min(1.0 / scenario.camera.rate_hz, bar.total - bar.n))
        pacer.wait(t)

    driver.add_hook(scenario.imu.rate_hz, on_imu)
    driver.add_hook(o.setpoint_rate_hz, on_setpoint)
    driver.add_hook(o.estimate_rate_hz, on_estimate)
    driver.add_hook(scenario.mag.rate_hz, on_slow(sensors.mag.measure, writer.mag, estimator.add_mag))
    driver.add_hook(scenario.baro.rate_hz, on_slow(sensors.baro.measure, writer.baro))
    driver.add_hook(scenario.gps.rate_hz, on_slow(sensors.gps.fix, writer.gps, estimator.add_gps))
    driver.add_hook(scenario.camera.rate_hz, on_camera)
    link: dict = {}
    try:
        try:
            driver.run_until(scenario.duration_s)
            if isinstance(twin, RemoteTwin):  # close the link first: the twin process exits when idle
                lk = twin.link
                link = {"predictions": lk.prediction_count, "no_prediction": lk.no_prediction,
                        "sent_estimates": lk.sent_estimates, "signing": True}
                twin.finish()
                link["counters"] = lk.endpoint.counters.as_dict()
            deliver_pending()
            flush_imu()
            write_flight_logs(writer, driver)
            path = writer.close()  # the recorded data are kept even if an estimator failed (below)
            online = estimator.finish()
        except BaseException:
            writer.abort()
            raise
        finally:
            bar.close()
            rgbd.close()
    finally:
        if proc is not None:
            from skytwin.app.twin_process import last_json, stop_process

            link["twin_process"] = last_json(stop_process(proc))
            key_file.unlink(missing_ok=True)  # the run's key is not an output
    differ = any(abs(e) > 0 for e in truth.relative_errors.values())
    arr = {k: np.array(rows[k]) for k in ("t", "truth", "z", "ekf", "twin", "setpoint")}
    return FlightRecord(path, arr["t"], arr["truth"], arr["z"], arr["ekf"], rows["status"], arr["twin"],
                        arr["setpoint"], twin_estimates, online, float(np.linalg.norm(truth.wind_mean_world)), differ,
                        time.perf_counter() - wall0, state["armed"], link, list(ekf.records))


def twin_ekf_options(scenario: Scenario, options: LoopOptions):
    """The loop's TwinEkfOptions: its defaults, then the scenario's `twin_ekf`, then the measurement chosen;
    a ConfigError naming the scenario for a bad field."""
    from skytwin.core.config import validate
    from skytwin.fusion.twin_ekf import TwinEkfOptions

    data = {**options.ekf_options, **scenario.twin_ekf, "measurement": options.measurement}
    return validate(TwinEkfOptions, data, f"scenario {scenario.name!r}: twin_ekf")


def _position(estimate: PoseEstimate | None) -> np.ndarray:
    return np.full(3, np.nan) if estimate is None else np.asarray(estimate.position_world, dtype=float)
