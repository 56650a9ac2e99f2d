"""Twin flights on a stand-in estimate: fast predictor and twin-EKF studies without rendering.

The real pipeline (rendered camera, online VIO and pose graphs, the twin over the link, the twin EKF
flying the vehicle) is `skytwin.app.closed_loop` (`skytwin run`); this module keeps the cheaper flight
whose multi-sensor estimate is a sensor model of one (below), for predictor scores over many seeds
(`benchmarks/twin.py`) and the EKF's behaviour on a known error. It also holds what both share:
`RemoteTwin` (the twin in its own process over the signed link) and `twin_step` (the EKF's process input).

What each side sees:
- The "real" vehicle: `real_vehicle(scenario)` (the seed's parameter errors and wind). Its controller
  (nominal gains) is closed on an estimate through `EstimateSource`, never on truth. Its rate loop runs on
  the IMU model's gyro (`SensorSuite` stream "imu0").
- The multi-sensor estimate is a **stand-in** here, not the project's `gps_vo_imu` pipeline (which needs the
  rendered camera and the VIO): a pose-estimate sensor model, truth + a Gauss–Markov error (σ
  `bias_sigma_m`, τ `bias_tau_s`, like the GPS-dominated error of a fused estimate) + white noise, plus the
  scenario's GPS faults (`gps.faults`, passed straight through, as the naive pose graph does), with a
  fault-free velocity (truth + white, like a VIO's) and attitude. Its random stream is "twin.estimate".
  Its stated covariance is its true error variance (an honest estimator's).
- The twin (`MujocoTwinPredictor`) gets only link inputs: the estimates the vehicle reports (with a NaN
  covariance — the fault flag — while the twin EKF holds a position fault), the setpoints at
  `setpoint_rate_hz`, the IMU samples. It predicts each estimate's time from inputs before it, exactly in
  `TwinServer`'s order (predict, then ingest).
- `control = "estimate"`: the vehicle flies on the stand-in estimate; `"twin_ekf"`: on the twin EKF's
  output (the paper's loop: `gps_vo_imu_twin`). `no_twin_ablation` runs the same filter beside it with
  no twin (constant velocity, the stale-twin mode) on the same estimates; it does not fly.
- `estimate_velocity = False` drops the VIO-like velocity from the estimate: the trap of a loop that,
  while the position is rejected, only sees the twin (which knows no wind).

Predictor scores, per estimate time t_k (prediction made before the estimate at t_k, horizon 1/rate):
- `truth_rmse_m`: |p̂(t_k) − p_true(t_k)| RMS — the error that counts; bounded below by the error of the
  estimates the twin re-synchronises to.
- `estimate_rmse_m`: |p̂(t_k) − z_k| RMS — what the EKF's innovation sees.
Evaluation truth is read here only to score, after the fact; no predictor or filter sees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydantic import Field

from skytwin.core.config import StrictModel
from skytwin.core.measurements import ImuSample, PoseEstimate
from skytwin.core.scenario import Scenario, load_scenario


class TwinFlightOptions(StrictModel):
    """A twin flight (units in the names)."""

    duration_s: float | None = Field(None, gt=0.0)  #: None = the scenario's
    seed: int | None = None  #: None = the scenario's
    estimate_rate_hz: float = Field(10.0, gt=0.0)
    setpoint_rate_hz: float = Field(50.0, gt=0.0)
    imu_rate_hz: float = Field(100.0, gt=0.0)
    white_sigma_m: float = Field(0.05, ge=0.0)
    bias_sigma_m: float = Field(0.0, ge=0.0)
    bias_tau_s: float = Field(30.0, gt=0.0)
    velocity_sigma_m_s: float = Field(0.05, ge=0.0)
    attitude_sigma_rad: float = Field(0.005, ge=0.0)
    faults: bool = True  #: apply the scenario's GPS faults to the stand-in estimate
    control: str = Field("estimate", pattern="^(estimate|twin_ekf)$")
    estimate_velocity: bool = True  #: the stand-in carries the VIO-like velocity (False: the trap experiment)
    no_twin_ablation: bool = True  #: also run the same EKF without the twin (constant velocity) on the same data
    score_after_s: float = Field(5.0, ge=0.0)  #: skip the take-off transient in the scores


def twin_step(prediction: PoseEstimate | None, base_before, previous: PoseEstimate | None):
    """The twin EKF's process input for one interval, or None without a prediction.

    `base_before` is the twin's re-sync state (`TwinBase`) before this estimate went in; it is the interval's
    start only if the twin was re-synced at the previous prediction's time, else the previous prediction is.
    """
    from skytwin.fusion.twin_ekf import TwinStep

    if prediction is None:
        return None
    base = None
    if base_before is not None and previous is not None and abs(base_before.t - previous.t) < 1e-9:
        base = PoseEstimate(base_before.t, base_before.position_world, base_before.quat_wxyz,
                            velocity_world=base_before.velocity_world)
    return TwinStep(prediction, base)


class StandInEstimate:
    """The stand-in multi-sensor estimate of the twin experiments (NOT an estimator: a sensor model of one).

    Position = truth + first-order Gauss–Markov error (σ `bias_sigma_m`, τ `bias_tau_s`) + white error
    (+ the scenario's GPS faults), attitude = truth ∘ small random rotation, velocity = truth + white error,
    at `estimate_rate_hz`; one Generator (`scenario.rng("twin.estimate")`). Only `fly_twin` uses it;
    `skytwin run` flies on the real online estimators.
    """

    def __init__(self, scenario: Scenario, options: TwinFlightOptions) -> None:
        o = options
        self.options, self.faults = o, (scenario.gps.faults if o.faults else [])
        self.rng = scenario.rng("twin.estimate")
        self.phi = math.exp(-1.0 / (o.estimate_rate_hz * o.bias_tau_s))
        self.bias = o.bias_sigma_m * self.rng.standard_normal(3)
        var = o.white_sigma_m ** 2 + o.bias_sigma_m ** 2
        self.covariance = np.diag([max(var, 1e-6)] * 3 + [max(o.attitude_sigma_rad ** 2, 1e-8)] * 3)

    def measure(self, t: float, s) -> PoseEstimate:
        """The stand-in estimate at `t` [s] of the true body state `s` (a `BodyState`)."""
        from scipy.spatial.transform import Rotation

        o, rng = self.options, self.rng
        self.bias = self.phi * self.bias + o.bias_sigma_m * math.sqrt(1.0 - self.phi ** 2) * rng.standard_normal(3)
        p = s.position_world + self.bias + o.white_sigma_m * rng.standard_normal(3)
        for fault in self.faults:
            p = p + fault.offset_enu(t)
        w, x, y, z = s.quat_wxyz
        r = Rotation.from_rotvec(o.attitude_sigma_rad * rng.standard_normal(3)) * Rotation.from_quat([x, y, z, w])
        qx, qy, qz, qw = r.as_quat()
        v = s.velocity_world + o.velocity_sigma_m_s * rng.standard_normal(3)
        return PoseEstimate(t, p, np.array([qw, qx, qy, qz]), self.covariance, v if o.estimate_velocity else None,
                            status="ok")


@dataclass
class TwinFlightResult:
    """Per-estimate-time arrays (t, truth, stand-in estimate, predictions, EKF output) and the scores."""

    t: np.ndarray
    truth: np.ndarray
    estimate: np.ndarray
    predictions: dict[str, np.ndarray]
    ekf: np.ndarray | None = None
    ekf_status: list[str] = field(default_factory=list)
    scores: dict[str, dict[str, float]] = field(default_factory=dict)
    twin_stats: dict = field(default_factory=dict)
    truth_params_differ: bool = True
    wind_mean_m_s: float = 0.0
    ekf_no_twin: np.ndarray | None = None  #: the same EKF without the twin (ablation), not in the loop


class RemoteTwin:
    """The twin in its own process (`skytwin twin serve --predictor mujoco --lockstep`) over the signed link.

    Lock-step on simulation time: IMU samples and setpoints are sent as they happen; `exchange(estimate)`
    sends the estimate and waits for the twin's answer (its prediction for that time, made before the
    estimate). The twin's re-sync count comes back in ODOMETRY `reset_counter` (the answer to estimate k
    counts up to and including k), so `base` — the state the twin was re-synchronised to at the previous
    estimate, for the EKF's increments — is known without a side channel: with `resync_mode: hard` it is
    the estimate sent; with `kalman` (the default) it is `kalman_resync` of the twin's answer (its
    prediction and covariance, both on the link) towards the estimate sent. `options` must be the twin
    process's `TwinPredictorOptions` (`--twin-options`).
    """

    def __init__(self, url: str, key: bytes | None, guard_s: float = 30.0, options=None) -> None:
        from skytwin.twin_link.options import VehicleLinkOptions
        from skytwin.twin_link.vehicle import VehicleLink

        class _Link(VehicleLink):
            def handle(self, msg) -> None:
                if msg.get_type() == "ODOMETRY":
                    self.reset_counters[msg.time_usec] = msg.reset_counter
                super().handle(msg)

        self.link = _Link(VehicleLinkOptions(url=url, lockstep=True, lockstep_guard_s=guard_s), key)
        self.link.reset_counters = {}
        self.link.__enter__()
        from skytwin.twin_link.twin_predictor import TwinPredictorOptions
        from skytwin.vehicle.params import load_nominal_params

        self.options = options or TwinPredictorOptions()
        self.floor_m = load_nominal_params().body.box_size_m[2] / 2.0  # the twin's ground clearance
        self.base = None
        self._last_counter: int | None = None
        self.stats: dict = {"exchanges": 0}

    def _send(self, item) -> None:
        self.link.clock.t = item.t
        self.link.service(item.t)
        self.link.emit(item)
        self.link.pump(0.0)

    def update_imu(self, imu: ImuSample) -> None:
        self._send(imu)

    def update_setpoint(self, setpoint) -> None:
        self._send(setpoint)

    def exchange(self, estimate: PoseEstimate) -> PoseEstimate | None:
        from skytwin.twin_link import codec
        from skytwin.twin_link.twin_predictor import TwinBase, kalman_resync

        want = codec.t_to_usec(estimate.t)
        count = self.link.prediction_count
        self._send(estimate)
        self.link._await(lambda: self.link._answered_usec == want, f"the estimate at t={estimate.t:.6f} s")
        self.stats["exchanges"] += 1
        pred = self.link.predictions[-1] if self.link.prediction_count > count else None
        counter = self.link.reset_counters.get(want, 0)
        resynced = self._last_counter is not None and counter != self._last_counter
        self._last_counter = counter
        v = estimate.velocity_world
        if not (resynced or self.base is None):
            return pred
        if self.options.resync_mode == "kalman" and self.base is not None and pred is not None:
            p, q, v, _cov = kalman_resync(pred.position_world, pred.quat_wxyz, pred.velocity_world, pred.covariance,
                                          estimate, max(0.0, estimate.t - self.base.t), self.options)
        else:  # hard re-sync (and the first estimate, which initialises the twin): it took this estimate
            p, q = np.array(estimate.position_world, dtype=float), np.asarray(estimate.quat_wxyz)
            if v is None or not np.isfinite(v).all():
                v = pred.velocity_world if pred is not None else None
        if v is None:
            self.base = None  # the twin kept a velocity the link did not tell
            return pred
        p, v = np.array(p, dtype=float), np.array(v, dtype=float)
        if p[2] < self.floor_m:  # ... never inside the ground (MujocoTwinPredictor._above_ground)
            p[2], v[2] = self.floor_m, max(0.0, v[2])
        self.base = TwinBase(float(estimate.t), p, v, np.asarray(q, dtype=float), counter)
        return pred

    def finish(self) -> None:
        """The closing TIMESYNC barrier, then close the link."""
        replies = self.link.timesync.replies
        self.link.endpoint.send(self.link.timesync.request())
        self.link._await(lambda: self.link.timesync.replies > replies, "the closing TIMESYNC")
        self.stats.update(self.link.endpoint.counters.as_dict())
        self.link.__exit__(None, None, None)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def fly_twin(scenario: Scenario | str, options: TwinFlightOptions | None = None, predictors: dict | None = None,
             twin_options=None, ekf_options=None) -> TwinFlightResult:
    """Fly `scenario` as the module docstring says; `predictors` (name → Predictor) default to the MuJoCo
    twin, the setpoint baseline and constant velocity. The twin EKF runs on the predictor named "twin"."""
    from skytwin.fusion.twin_ekf import TwinEkf
    from skytwin.twin_link.predictor import ConstantVelocityPredictor
    from skytwin.twin_link.twin_predictor import MujocoTwinPredictor, SetpointPredictor
    from skytwin.vehicle.controller import CascadeController
    from skytwin.vehicle.driver import FlightDriver
    from skytwin.vehicle.scenario import real_vehicle, trajectory_from_config
    from skytwin.vehicle.sensors import SensorSuite
    from skytwin.vehicle.state_source import EstimateSource

    o = options or TwinFlightOptions()
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    scenario = scenario.with_overrides(duration_s=o.duration_s, seed=o.seed)
    truth, sim = real_vehicle(scenario)
    trajectory = trajectory_from_config(scenario.trajectory, scenario.duration_s)
    imu = SensorSuite.from_scenario(scenario).imu
    if predictors is None:
        predictors = {"twin": MujocoTwinPredictor(twin_options), "setpoint": SetpointPredictor(),
                      "constant_velocity": ConstantVelocityPredictor()}
    twin = predictors.get("twin")
    ekf = TwinEkf(ekf_options) if o.control == "twin_ekf" or ekf_options is not None else None
    ablation = TwinEkf(ekf_options) if ekf is not None and o.no_twin_ablation else None
    if o.control == "twin_ekf" and not isinstance(twin, MujocoTwinPredictor | RemoteTwin):
        raise ValueError("control='twin_ekf' needs the MuJoCo twin (in-process or RemoteTwin) as predictors['twin']")

    gyro = [np.zeros(3)]
    source = EstimateSource(lambda: gyro[0], max_age_s=2.0)
    driver = FlightDriver(sim, CascadeController(truth.nominal), trajectory, source)
    estimate_model = StandInEstimate(scenario, o)
    rows: dict[str, list] = {"t": [], "truth": [], "z": [], "ekf": [], "no_twin": []}
    pred_rows: dict[str, list] = {k: [] for k in predictors}
    state = {"fault": False, "prev_pred": None}
    statuses: list[str] = []

    def stand_in(t: float) -> PoseEstimate:
        return estimate_model.measure(t, sim.state())

    def on_imu(t: float, d) -> None:
        sample: ImuSample = imu.measure(d.sim.state())
        gyro[0] = np.asarray(sample.gyro_rad_s)
        for p in predictors.values():
            p.update_imu(sample)

    def on_setpoint(t: float, d) -> None:
        sp = trajectory.setpoint(t)
        for p in predictors.values():
            p.update_setpoint(sp)

    def on_estimate(t: float, d) -> None:
        z = stand_in(t)
        true_p = d.sim.state().position_world
        sent = z if not state["fault"] else PoseEstimate(t, z.position_world, z.quat_wxyz, np.full((6, 6), np.nan),
                                                         z.velocity_world, status="twin_fault")
        base_before = getattr(twin, "base", None)
        preds = {}
        for name, p in predictors.items():
            if isinstance(p, RemoteTwin):
                preds[name] = p.exchange(sent)
            else:
                preds[name] = p.predict(t)
                p.update_estimate(sent)
        control = z
        if ekf is not None:
            pred = preds.get("twin")
            out = ekf.step(z, twin_step(pred, base_before, state["prev_pred"]))
            state["fault"] = out.status == "position_fault"
            state["prev_pred"] = pred
            statuses.append(out.status)
            rows["ekf"].append(out.position_world)
            if ablation is not None:
                rows["no_twin"].append(ablation.step(z, None).position_world)
            if o.control == "twin_ekf":
                control = out
        source.push(control)
        rows["t"].append(t)
        rows["truth"].append(true_p)
        rows["z"].append(z.position_world)
        for name, pr in preds.items():
            pred_rows[name].append(pr.position_world if pr is not None else np.full(3, np.nan))

    driver.add_hook(o.imu_rate_hz, on_imu)
    driver.add_hook(o.setpoint_rate_hz, on_setpoint)
    driver.add_hook(o.estimate_rate_hz, on_estimate)
    driver.run_until(scenario.duration_s)
    if isinstance(twin, RemoteTwin):
        twin.finish()

    t = np.array(rows["t"])
    truth_p, z_p = np.array(rows["truth"]), np.array(rows["z"])
    preds_arr = {k: np.array(v) for k, v in pred_rows.items()}
    scored = t >= o.score_after_s
    scores = {}
    for name, p in preds_arr.items():
        ok = scored & np.isfinite(p).all(axis=1)
        scores[name] = {"truth_rmse_m": _rms(np.linalg.norm(p[ok] - truth_p[ok], axis=1)),
                        "estimate_rmse_m": _rms(np.linalg.norm(p[ok] - z_p[ok], axis=1))}
    scores["estimate"] = {"truth_rmse_m": _rms(np.linalg.norm(z_p[scored] - truth_p[scored], axis=1))}
    ekf_p = np.array(rows["ekf"]) if rows["ekf"] else None
    if ekf_p is not None:
        scores["twin_ekf"] = {"truth_rmse_m": _rms(np.linalg.norm(ekf_p[scored] - truth_p[scored], axis=1))}
    no_twin = np.array(rows["no_twin"]) if rows["no_twin"] else None
    if no_twin is not None:
        scores["ekf_no_twin"] = {"truth_rmse_m": _rms(np.linalg.norm(no_twin[scored] - truth_p[scored], axis=1))}
    differ = any(abs(e) > 0 for e in truth.relative_errors.values())
    return TwinFlightResult(t, truth_p, z_p, preds_arr, ekf_p, statuses, scores,
                            dict(getattr(twin, "stats", {})), differ, float(np.linalg.norm(truth.wind_mean_world)),
                            no_twin)


def fault_window_errors(result: TwinFlightResult, scenario: Scenario, positions: np.ndarray) -> dict:
    """Max and RMS position error [m] inside the scenario's GPS fault windows, and RMS outside them."""
    err = np.linalg.norm(positions - result.truth, axis=1)
    inside = np.zeros(len(result.t), dtype=bool)
    for f in scenario.gps.faults:
        inside |= (result.t >= f.t_start_s) & (result.t < f.t_end_s)
    return {"max_m": float(err[inside].max()) if inside.any() else float("nan"),
            "rmse_m": _rms(err[inside]), "outside_faults_rmse_m": _rms(err[~inside])}


# -- replay: the twin EKF over a recorded dataset -----------------------------------------------------------
@dataclass
class TwinReplayResult:
    """`gps_vo_imu_twin` replayed over a dataset: the causal output, the per-estimate records, twin stats."""

    causal: list[PoseEstimate]
    records: list
    twin_stats: dict


def read_estimates(path: str) -> list[PoseEstimate]:
    """A TUM trajectory and its `.cov.csv` (if present; rows matched by time, else NaN) as PoseEstimates."""
    from skytwin.io.trajectory import covariance_path, read_covariance_csv, read_tum

    traj = read_tum(path)
    cov = np.full((len(traj.t), 6, 6), np.nan)
    cov_file = covariance_path(path)
    if cov_file.is_file():
        t_cov, c = read_covariance_csv(cov_file)
        index = {round(float(t) * 1e6): i for i, t in enumerate(t_cov)}
        for k, t in enumerate(traj.t):
            i = index.get(round(float(t) * 1e6))
            if i is not None:
                cov[k] = c[i]
    return [PoseEstimate(float(t), p, q, cv) for t, p, q, cv in zip(traj.t, traj.position_world, traj.quat_wxyz,
                                                                     cov, strict=True)]


def twin_replay(dataset, measurement: list[PoseEstimate], setpoint_rate_hz: float = 50.0, twin_options=None,
                ekf_options=None) -> TwinReplayResult:
    """Run the twin and the twin EKF over a dataset, offline and deterministic (replay mode).

    Reads only what the vehicle has: `mav0/imu0` and `mav0/setpoint0` through `EurocReader` (never the
    truth folders or faults.csv); `measurement` is the multi-sensor estimate (e.g. `skytwin fuse` output).
    Inputs go to the twin in `TwinServer`'s order (IMU, setpoints, then for each estimate: predict, ingest).
    The estimate sent to the twin carries a NaN covariance (the fault flag) while the EKF holds a position
    fault. Without the VIO's velocity in the measurement the EKF has no velocity update.
    """
    from skytwin.fusion.twin_ekf import TwinEkf
    from skytwin.io.euroc import EurocReader
    from skytwin.twin_link.twin_predictor import MujocoTwinPredictor
    from skytwin.twin_link.vehicle import merge_streams

    reader = EurocReader(dataset)
    imu = reader.imu() if reader.has("imu0") else []
    setpoints = reader.setpoints() if reader.has("setpoint0") else []
    every = max(1, round(len(setpoints) / max(1e-9, (setpoints[-1].t - setpoints[0].t)) / setpoint_rate_hz)) \
        if len(setpoints) > 1 else 1
    twin = MujocoTwinPredictor(twin_options)
    ekf = TwinEkf(ekf_options)
    causal: list[PoseEstimate] = []
    fault = False
    prev_pred = None
    for item in merge_streams(imu, setpoints[::every], measurement):
        if isinstance(item, ImuSample):
            twin.update_imu(item)
            continue
        if not isinstance(item, PoseEstimate):
            twin.update_setpoint(item)
            continue
        z = item
        sent = z if not fault else PoseEstimate(z.t, z.position_world, z.quat_wxyz, np.full((6, 6), np.nan),
                                                z.velocity_world, status="twin_fault")
        base_before = twin.base
        pred = twin.predict(z.t)
        twin.update_estimate(sent)
        out = ekf.step(z, twin_step(pred, base_before, prev_pred))
        fault = out.status == "position_fault"
        prev_pred = pred
        causal.append(out)
    return TwinReplayResult(causal, ekf.records, dict(twin.stats))
