"""The closed-loop flight of `skytwin run`: every estimator online, the twin in its own process, a dataset.

The one place that joins simulator and estimators. A composition of the rig (`skytwin.flight.rig`), two
sinks (the dataset writer and the online estimator's stream) and the twin loop (`skytwin.twin.loop`). Per
physics step, in hook order:
- **IMU** (100 Hz): recorded; the IMU model's sample → the rate loop's gyro, the online estimator, the twin.
- **setpoints** (`setpoint_rate_hz`): the trajectory's setpoint → the twin, the setpoint baseline.
- **estimate** (`estimate_rate_hz`): the online estimator's causal `gps_vo_imu_naive` or `gps_vo_imu`
  (`measurement`) → the twin loop (the twin's prediction for that time, over the signed MAVLink link in
  lock-step; the twin EKF) → the controller. The flight is closed on `gps_vo_imu_twin`, never on truth.
- **wind** (each estimate): the wind filter (`skytwin.fusion.wind`: the twin's nominal drag against the IMU's
  specific force, at the EKF's velocity and attitude; airborne by `skytwin.flight.landing`) → `wind.csv`;
  once a second (on whole simulation seconds) WIND_COV to the twin over the link.
- **mag, baro, GPS**: recorded; the magnetometer and GPS also go to the online estimator, the barometer's
  samples to the twin EKF (those since its previous step, at each estimate).
- **camera** (20 Hz): the frame is rendered now and delivered one camera period later (the renderer's
  pipeline): recorded and handed to the online VIO then; every `GroundRangeOptions.period_s` its depth's
  ground plane (`skytwin.fusion.ground_range`, at the twin EKF's latest attitude) is a `GroundRange` for the
  twin EKF, beside the barometer's samples, and for the robust pose graph (`gps_vo_imu`).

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
from skytwin.core.measurements import GroundContact, ImuSample, PoseEstimate, Setpoint
from skytwin.core.scenario import Scenario
from skytwin.flight.landing import StrikeDetector, TouchdownDetector
from skytwin.fusion.ground_range import GroundRanger

log = logging.getLogger(__name__)
LAUNCH_PAD_HEIGHT_M = 0.0  #: ENU height of the ground where the vehicle takes off (the playground's ground)
WIND_LINK_PERIOD_S = 1.0  #: WIND_COV to the twin once per this many simulation seconds
ROWS = ("t", "truth", "z", "ekf", "status", "twin", "setpoint")


@dataclass
class LoopOptions:
    """The closed loop's settings (rates in Hz)."""

    #: the twin EKF's measurement: gps_fixes (the raw fixes; the default, see BENCHMARKS "fault lifecycle"),
    #: gps_vo_imu_naive (the paper's) or gps_vo_imu
    measurement: str = "gps_fixes"
    estimate_rate_hz: float = 10.0
    setpoint_rate_hz: float = 50.0
    twin: str = "process"  #: "process" (its own process over the signed link) or "in_process" (tests)
    link_guard_s: float = 30.0  #: lock-step wall-clock guard per twin answer [s]
    #: TwinEkfOptions overrides for the online pipeline (tuned on `default`, seed 0): the twin's acceleration
    #: error at 10 Hz (Q_v), the GPS-fused estimate's slow error that its own covariance does not show (R
    #: floor), and a shorter rollback (it must not reach back before the GPS alignment)
    ekf_options: dict = field(default_factory=lambda: {"q_velocity_sigma_m_s": 0.5, "r_floor_m": 0.7,
                                                        "rollback_min_s": 10.0})
    images: bool = True  #: record the camera's PNGs (False: the frames still feed the VIO; no images written)
    #: render in a process of its own (`skytwin.render.camera_process`): the same frames, and the render
    #: overlaps the loop's Python on the other core; False renders in this process (a benchmark's baseline)
    camera_process: bool = True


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
    sample_frames: list = field(default_factory=list)  #: a few recorded RGB-D frames, for the report
    wind_estimates: list = field(default_factory=list)  #: the wind filter's `WindEstimate`s, one per EKF output
    #: the twin EKF's inputs per step and its options (JSON), for `skytwin twin replay`
    ekf_inputs: list = field(default_factory=list)
    ekf_options_json: str = "{}"
    ground_strikes: list = field(default_factory=list)  #: `GroundStrike`s in flight (`skytwin.flight.landing`)
    ground_ranges: int = 0  #: the depth camera's ground ranges measured (`skytwin.fusion.ground_range`)


MEASUREMENTS = ("gps_vo_imu_naive", "gps_vo_imu", "gps_fixes")


def twin_ekf_options(scenario: Scenario, options: LoopOptions):
    """The loop's TwinEkfOptions: its defaults, then the scenario's `twin_ekf`, then the measurement chosen;
    a ConfigError naming the scenario for a bad field."""
    from skytwin.core.config import validate
    from skytwin.core.twin_ekf_options import MEASUREMENT_PROFILES
    from skytwin.fusion.twin_ekf import TwinEkfOptions

    data = {**options.ekf_options, **MEASUREMENT_PROFILES.get(options.measurement, {}), **scenario.twin_ekf,
            "measurement": options.measurement}
    if options.measurement == "gps_fixes":  # the launch pad, as the pose graphs are told it
        data.setdefault("takeoff_height_m", takeoff_height_m())
    data.setdefault("ground_height_m", LAUNCH_PAD_HEIGHT_M)  # what the ground ranges are measured from
    return validate(TwinEkfOptions, data, f"scenario {scenario.name!r}: twin_ekf")


def pose_graph_options(scenario: Scenario):
    """Both pose graphs' PoseGraphOptions: the launch pad's height, then the scenario's `pose_graph`."""
    from skytwin.core.config import validate
    from skytwin.fusion.options import PoseGraphOptions

    return validate(PoseGraphOptions, {"takeoff_height_m": takeoff_height_m(), **scenario.pose_graph},
                    f"scenario {scenario.name!r}: pose_graph")


def gps_imu_options(scenario: Scenario):
    """`gps_imu`'s GpsImuOptions: its defaults, then the scenario's `gps_imu`."""
    from skytwin.core.config import validate
    from skytwin.fusion.options import GpsImuOptions

    return validate(GpsImuOptions, scenario.gps_imu, f"scenario {scenario.name!r}: gps_imu")


def twin_options(scenario: Scenario):
    """The twin's TwinPredictorOptions: its defaults, then the scenario's `twin`."""
    from skytwin.core.config import validate
    from skytwin.twin.predictor import TwinPredictorOptions

    return validate(TwinPredictorOptions, scenario.twin, f"scenario {scenario.name!r}: twin")


def vio_config(rig):
    """The online VIO's VioConfig: what the rig's written calibration says (the camera mount, the IMU's
    datasheet noise, cam0's time shift and shutter), then the scenario's `vio`, merged one level deep."""
    from skytwin.core.config import merge_one_level, validate_merged
    from skytwin.vio.options import VioConfig, camera_calibration_prior

    noise = rig.written_imu_noise()
    imu = {k: float(v) for k, v in noise.items() if k in ("gyroscope_noise_density", "accelerometer_noise_density",
                                                          "gyroscope_random_walk", "accelerometer_random_walk",
                                                          "rate_hz")}
    calibration = camera_calibration_prior(rig.written_camera_keys(), "closed-loop cam0 keys")
    data = {"T_body_camera": rig.T_body_camera.tolist(), "imu": imu, "calibration": calibration}
    overrides = rig.scenario.vio
    return validate_merged(VioConfig, merge_one_level(data, overrides), overrides, "closed-loop VIO config",
                           f"scenario {rig.scenario.name!r}: vio")


def check_estimator_options(scenario: Scenario) -> None:
    """A ConfigError naming the scenario's section and field for any bad estimator option (`twin_ekf`, `twin`,
    `vio`, `pose_graph`, `gps_imu`), before anything flies."""
    from skytwin.core.config import merge_one_level, validate_merged
    from skytwin.vio.options import VioConfig

    twin_ekf_options(scenario, LoopOptions())
    twin_options(scenario)
    pose_graph_options(scenario)
    gps_imu_options(scenario)
    validate_merged(VioConfig, merge_one_level(VioConfig().model_dump(), scenario.vio), scenario.vio, "VIO defaults",
                    f"scenario {scenario.name!r}: vio")


def takeoff_height_m() -> float:
    """The body's ENU height [m] on the launch pad: the ground there plus the nominal model's rest height."""
    from skytwin.vehicle.params import load_nominal_params

    return LAUNCH_PAD_HEIGHT_M + load_nominal_params().body.box_size_m[2] / 2.0


def online_estimator(rig):
    """The online GPS/VIO estimator, told what a real vehicle's estimator knows: the camera mount, the
    IMU's datasheet noise, the camera's written time shift and shutter, the receiver latency, the local
    declination (as a dataset's sensor.yaml files say), and the launch pad (the ground at ENU height 0, from
    the site's survey like the origin, the body resting on its box: the nominal model's height, not the
    truth's), with the scenario's `vio` and `pose_graph` options over those; never the vehicle's truth."""
    from skytwin.fusion.online import OnlineGpsVio

    scenario = rig.scenario
    origin = {"latitude": float(scenario.origin.latitude), "longitude": float(scenario.origin.longitude),
              "altitude": float(scenario.origin.altitude)}
    return OnlineGpsVio(vio_config(rig), origin, float(scenario.gps.latency_s), pose_graph_options(scenario),
                        declination_deg=float(scenario.mag.declination_deg))


def wind_filter(rig):
    """The wind filter, told the twin's nominal drag per mass (c = k/m of `load_nominal_params`) and the
    accelerometer's written white noise; never the true parameters or the wind."""
    from skytwin.fusion.wind import WindFilter
    from skytwin.vehicle.params import load_nominal_params

    nominal = load_nominal_params()
    return WindFilter(nominal.drag_factor_kg_m / nominal.body.mass_kg,
                      float(rig.written_imu_noise()["accelerometer_noise_density"]))


class _TwinProcess:
    """The twin: `skytwin twin serve` in its own process over the signed link (a fresh key for this run,
    shared by file in `work`), or in this process (`in_process`, for tests)."""

    def __init__(self, options: LoopOptions, work: Path, origin_altitude_m: float, predictor_options=None) -> None:
        from skytwin.twin.predictor import MujocoTwinPredictor

        self.proc, self.key_file = None, None
        if options.twin != "process":
            self.twin = MujocoTwinPredictor(predictor_options)
            return
        from skytwin.twin.process import free_udp_port, start_twin_process
        from skytwin.twin.remote import RemoteTwin
        from skytwin.twin_link.keys import create_key_file

        self.key_file = work / "link.key"
        key = create_key_file(self.key_file)
        port = free_udp_port()
        options_file = None
        if predictor_options is not None and predictor_options.model_fields_set:
            import yaml

            options_file = work / "twin_options.yaml"  # the twin process and this side use the same options
            options_file.write_text(yaml.safe_dump(predictor_options.model_dump(mode="json")), encoding="utf-8")
        self.proc = start_twin_process(port, self.key_file, work / "twin.log", twin_options=options_file)
        self.twin = RemoteTwin(f"udpout:127.0.0.1:{port}", key, guard_s=options.link_guard_s,
                               options=predictor_options, origin_altitude_m=origin_altitude_m)

    def stop(self, link: dict) -> None:
        """Stop the twin process (its final JSON goes into `link`); the key is not an output."""
        if self.proc is None:
            return
        from skytwin.twin.process import last_json, stop_process

        link["twin_process"] = last_json(stop_process(self.proc))
        self.key_file.unlink(missing_ok=True)


class ClosedLoop:
    """One closed-loop flight (module docstring): built by `fly`, which runs it once."""

    def __init__(self, scenario: Scenario, out: Path, work: Path, options: LoopOptions, pacer) -> None:
        from skytwin.flight.rig import Rig
        from skytwin.fusion.twin_ekf import TwinEkf
        from skytwin.io.writer import DatasetWriter
        from skytwin.twin.loop import TwinLoop
        from skytwin.twin.predictor import SetpointPredictor
        from skytwin.vehicle.state_source import EstimateSource

        self.scenario, self.options, self.pacer = scenario, options, pacer
        ekf_options = twin_ekf_options(scenario, options)
        self.rig = Rig.build(scenario, camera=True, camera_process=options.camera_process)
        self.loop_imu = self.rig.online_imu()  # the same stream "imu0", measured one sample at a time
        self.estimator = online_estimator(self.rig)
        self.writer = DatasetWriter(out, self.rig.dataset_meta(), force=False, encode_workers=2,
                                    images=options.images)
        self.twin_process = _TwinProcess(options, work, float(scenario.origin.altitude), twin_options(scenario))
        self.wind = wind_filter(self.rig)
        self.wind_estimates: list = []
        self.pad_height_m = takeoff_height_m()
        self.touchdown = TouchdownDetector(self.pad_height_m)  #: when the wind filter may read the drag
        self.strikes = StrikeDetector()  #: impacts in flight, from the IMU (reported; `GroundContact`s)
        self.ranger = GroundRanger(self.rig.T_body_camera, seed=int(scenario.rng("ground_range").integers(2**31)))
        self.last_range_t = -float("inf")
        self.ground_ranges = 0  #: ground ranges measured (the depth camera's plane found)
        self.ekf_height_m = float("nan")  #: the twin EKF's latest height above the pad [m]
        self.setpoint: Setpoint | None = None  #: the latest setpoint the twin was given
        self.baseline = SetpointPredictor()
        self.ekf_options = ekf_options
        self.loop = TwinLoop({"twin": self.twin_process.twin, "setpoint": self.baseline},
                             TwinEkf(ekf_options, record_inputs=True))
        self.gyro = np.zeros(3)
        self.source = EstimateSource(lambda: self.gyro, max_age_s=2.0)
        self.driver = self.rig.driver(self.source)
        self.rows: dict[str, list] = {k: [] for k in ROWS}
        self.armed_at_s = float("nan")
        self._carrier_switched = False  #: the raw fixes travel with the naive graph (the robust one failed)
        self.twin_estimates: list[PoseEstimate] = []
        self.samples = None
        self.baro: list = []  #: barometer samples (and ground contacts) since the twin EKF's previous step

    def wire(self, bar) -> None:
        from skytwin.flight.sinks import DatasetSink, SampleFrames, StreamSink

        s, o, est = self.scenario, self.options, self.estimator
        last_frame_t = round(s.duration_s * s.camera.rate_hz) / s.camera.rate_hz
        stream = StreamSink(mag=est.add_mag, gps=est.add_gps, last_frame_t=last_frame_t,
                            tolerance_s=0.5 / s.camera.rate_hz,
                            frame=self.on_frame,
                            baro=self.baro.append)
        step = 1.0 / s.camera.rate_hz

        def tick(t: float) -> None:
            bar.update(min(step, bar.total - bar.n))
            self.pacer.wait(t)

        # without images the dataset is a study's record: the control logs at the twin's setpoint rate
        sinks = [DatasetSink(self.writer, self.rig.sensors.imu, None if o.images else o.setpoint_rate_hz), stream]
        if not o.images:  # the report's sample frames, kept in memory instead of read back from the PNGs
            every = round(1.0 / (s.camera.rate_hz * self.rig.sim.dt))
            self.samples = SampleFrames(round(s.duration_s / self.rig.sim.dt) // every + 1)
            sinks.append(self.samples)
        self.rig.wire(self.driver, sinks,
                      loop_hooks=[(s.imu.rate_hz, self.on_imu), (o.setpoint_rate_hz, self.on_setpoint),
                                  (o.estimate_rate_hz, self.on_estimate)], on_camera_tick=tick)

    # -- hooks ------------------------------------------------------------------------------------------------
    def on_imu(self, t: float, d) -> None:
        sample: ImuSample = self.loop_imu.measure(d.sim.state())
        self.gyro = np.asarray(sample.gyro_rad_s)
        self.estimator.add_imu(sample)
        self.wind.add_imu(sample)
        self.loop.twin.update_imu(sample)
        strike = self.strikes.add(t, sample.accel_m_s2, self.touchdown.near_ground(self.setpoint), self.ekf_height_m)
        if strike is not None:  # the twin EKF takes it as a height measurement (`ground_contact_sigma_m`)
            log.warning("closed loop: a ground strike at t=%.2f s (an IMU shock of %.0f m/s²) with the twin EKF "
                        "%.1f m above the pad: its height was that far off", t, strike.shock_m_s2, strike.ekf_height_m)
            self.baro.append(GroundContact(float(t), self.pad_height_m))

    def on_frame(self, frame, last: bool) -> None:
        """The VIO's frame; and, when due, its ground range (at the twin EKF's latest attitude) for the twin EKF and
        the robust pose graph."""
        self.estimator.add_frame(frame, force_keyframe=last)
        if frame.t - self.last_range_t < self.ranger.options.period_s - 1e-6:
            return
        self.last_range_t = frame.t
        attitude = self.twin_estimates[-1].quat_wxyz if self.twin_estimates else None
        reading = self.ranger.measure(frame, attitude)
        if reading is not None:
            self.ground_ranges += 1
            self.baro.append(reading)
            self.estimator.add_range(reading)

    def on_setpoint(self, t: float, d) -> None:
        setpoint = self.rig.trajectory.setpoint(t)
        self.setpoint = setpoint
        self.loop.twin.update_setpoint(setpoint)
        self.baseline.update_setpoint(setpoint)

    def on_estimate(self, t: float, d) -> None:
        raw = self.options.measurement == "gps_fixes"  # the robust graph carries the link and the attitude
        z, v_body = self.estimator.estimate_and_body_velocity(t, self._carrier() if raw else self.options.measurement)
        self.rows["t"].append(t)
        self.rows["truth"].append(d.sim.state().position_world)  # scoring only, after the fact
        self.rows["setpoint"].append(_position(self.baseline.predict(t)))
        if z is None and np.isnan(self.armed_at_s):  # not ready yet: nothing to send or fly on (motors off)
            self._record(None, None, None, "not_ready")
            self.baro.clear()
            return
        baro, self.baro[:] = tuple(self.baro), []
        if z is None:  # the measurement's estimator failed in flight: the EKF carries on with the twin alone
            step = self.loop.coast(t, baro)
        else:
            if np.isnan(self.armed_at_s):
                self.armed_at_s = t
                log.info("closed loop: estimator ready at t=%.2f s; motors armed", t)
            measured = self.estimator.fixes_measurement(t, z) if raw else \
                PoseEstimate(t, z.position_world, z.quat_wxyz, z.covariance, None, status=z.status)
            step = self.loop.step(z, measured=measured, velocity_body=v_body, t=t, baro=baro)
        out = step.output
        self.source.push(out)
        self.twin_estimates.append(out)
        self._wind(t, out)
        prediction = step.predictions.get("twin")
        self._record(z, out, prediction, out.status)
        if z is not None and log.isEnabledFor(logging.DEBUG) and abs(t - round(t)) < 1e-6:
            true_p = self.rows["truth"][-1]
            log.debug("t=%5.1f truth %s | errors: z %s (%s) ekf %s (%s) twin %s", t, np.round(true_p, 2),
                      np.round(z.position_world - true_p, 2), z.status, np.round(out.position_world - true_p, 2),
                      out.status, np.round(_position(prediction) - true_p, 2))

    def _carrier(self) -> str:
        """The graph whose attitude (the VIO's, in ENU) the raw fixes travel with: the robust one, or the naive
        one once the robust graph has failed in flight (the receiver's fixes must not stop with it)."""
        if "gps_vo_imu" not in self.estimator.failed or "gps_vo_imu_naive" in self.estimator.failed:
            return "gps_vo_imu"
        if not self._carrier_switched:
            self._carrier_switched = True
            log.warning("closed loop: gps_vo_imu failed; the raw fixes now travel with gps_vo_imu_naive's attitude")
        return "gps_vo_imu_naive"

    def _wind(self, t: float, out: PoseEstimate) -> None:
        """The wind filter at the EKF's output (velocity, its covariance, attitude); WIND_COV when due."""
        ekf = self.loop.ekf
        self.ekf_height_m = float(out.position_world[2]) - self.pad_height_m
        airborne = self.touchdown.airborne(self.setpoint, float(out.position_world[2]), float(out.velocity_world[2]))
        wind = self.wind.step(t, out.velocity_world, ekf.P[3:6, 3:6], out.quat_wxyz, airborne)
        self.wind_estimates.append(wind)
        if abs(t / WIND_LINK_PERIOD_S - round(t / WIND_LINK_PERIOD_S)) < 1e-6:
            self.loop.twin.update_wind(wind)

    def _record(self, z, out, prediction, status: str) -> None:
        self.rows["z"].append(_position(z))
        self.rows["ekf"].append(_position(out))
        self.rows["twin"].append(_position(prediction))
        self.rows["status"].append(status)

    # -- the flight -------------------------------------------------------------------------------------------
    def run(self, bar) -> tuple[Path, object, dict]:
        """Fly to the scenario's end; (dataset folder, online estimator result, link figures)."""
        link: dict = {}
        try:
            try:
                self.driver.run_until(self.scenario.duration_s)
                twin = self.loop.twin
                twin.finish()  # close the link first: the twin process exits when idle
                link = twin.link_summary()
                path = self.rig.finish(self.driver)  # the recorded data are kept even if an estimator failed
                online = self.estimator.finish()
            except BaseException:
                self.rig.abort()
                raise
            finally:
                bar.close()
                self.rig.close()
        finally:
            self.twin_process.stop(link)
        return path, online, link

    def record(self, path: Path, online, link: dict, wall_s: float) -> FlightRecord:
        arr = {k: np.array(self.rows[k]) for k in ROWS if k != "status"}
        return FlightRecord(path, arr["t"], arr["truth"], arr["z"], arr["ekf"], self.rows["status"], arr["twin"],
                            arr["setpoint"], self.twin_estimates, online, self.rig.wind_mean_m_s,
                            self.rig.truth_params_differ, wall_s, self.armed_at_s, link,
                            list(self.loop.ekf.records), self.samples.frames if self.samples else [],
                            self.wind_estimates, self.loop.ekf.inputs, self.ekf_options.model_dump_json(),
                            list(self.strikes.strikes), self.ground_ranges)


def fly(scenario: Scenario, out: Path, work: Path, options: LoopOptions | None = None, *, progress: bool = True,
        pacer=None) -> FlightRecord:
    """Fly `scenario` closed on gps_vo_imu_twin and record its dataset into `out` (see the module docstring).
    `work` holds the link key (deleted after) and `twin.log`."""
    from skytwin.flight.pacing import Pacer, progress_bar

    o = options or LoopOptions()
    if o.measurement not in MEASUREMENTS:
        raise SkytwinError(f"closed loop: measurement must be one of {', '.join(MEASUREMENTS)}, got {o.measurement!r}")
    wall0 = time.perf_counter()
    loop = ClosedLoop(scenario, out, work, o, pacer or Pacer(False))
    bar = progress_bar(progress, "1/3 flight", round(scenario.duration_s, 3), "sim-s")
    loop.wire(bar)
    path, online, link = loop.run(bar)
    return loop.record(path, online, link, time.perf_counter() - wall0)


def _position(estimate: PoseEstimate | None) -> np.ndarray:
    return np.full(3, np.nan) if estimate is None else np.asarray(estimate.position_world, dtype=float)
