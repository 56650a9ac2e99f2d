"""Twin flights on a stand-in estimate: fast predictor and twin-EKF studies without rendering.

The real pipeline (rendered camera, online VIO and pose graphs, the twin over the link, the twin EKF
flying the vehicle) is `skytwin.flight.closed_loop` (`skytwin run`); this module keeps the cheaper flight
whose multi-sensor estimate is a sensor model of one (below), for predictor scores over many seeds
(`benchmarks/twin.py`) and the EKF's behaviour on a known error. Both run the same twin loop
(`skytwin.twin.loop.TwinLoop`), with the twin in this process or over the link (`skytwin.twin.remote`).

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


class _StandInFlight:
    """The flight of `fly_twin`: the rig without a scene or camera, the stand-in estimate, the twin loop."""

    def __init__(self, scenario: Scenario, o: TwinFlightOptions, predictors: dict, ekf_options) -> None:
        from skytwin.flight.rig import Rig
        from skytwin.fusion.twin_ekf import TwinEkf
        from skytwin.twin.loop import TwinLoop
        from skytwin.vehicle.state_source import EstimateSource

        self.scenario, self.options, self.predictors = scenario, o, predictors
        self.rig = Rig.build(scenario, scene=False)
        ekf = TwinEkf(ekf_options) if o.control == "twin_ekf" or ekf_options is not None else None
        self.loop = TwinLoop(predictors, ekf)
        self.ablation = TwinEkf(ekf_options) if ekf is not None and o.no_twin_ablation else None
        self.gyro = np.zeros(3)
        self.source = EstimateSource(lambda: self.gyro, max_age_s=2.0)
        self.driver = self.rig.driver(self.source)
        self.estimate_model = StandInEstimate(scenario, o)
        self.rows: dict[str, list] = {"t": [], "truth": [], "z": [], "ekf": [], "no_twin": []}
        self.pred_rows: dict[str, list] = {k: [] for k in predictors}
        self.statuses: list[str] = []

    def on_imu(self, t: float, d) -> None:
        sample: ImuSample = self.rig.sensors.imu.measure(d.sim.state())
        self.gyro = np.asarray(sample.gyro_rad_s)
        for p in self.predictors.values():
            p.update_imu(sample)

    def on_setpoint(self, t: float, d) -> None:
        sp = self.rig.trajectory.setpoint(t)
        for p in self.predictors.values():
            p.update_setpoint(sp)

    def on_estimate(self, t: float, d) -> None:
        z = self.estimate_model.measure(t, self.rig.sim.state())
        true_p = d.sim.state().position_world
        step = self.loop.step(z)
        control = z
        if step.output is not None:
            self.statuses.append(step.output.status)
            self.rows["ekf"].append(step.output.position_world)
            if self.ablation is not None:
                self.rows["no_twin"].append(self.ablation.step(z, None).position_world)
            if self.options.control == "twin_ekf":
                control = step.output
        self.source.push(control)
        self.rows["t"].append(t)
        self.rows["truth"].append(true_p)
        self.rows["z"].append(z.position_world)
        for name, pr in step.predictions.items():
            self.pred_rows[name].append(pr.position_world if pr is not None else np.full(3, np.nan))

    def run(self) -> TwinFlightResult:
        o = self.options
        self.driver.add_hook(o.imu_rate_hz, self.on_imu)
        self.driver.add_hook(o.setpoint_rate_hz, self.on_setpoint)
        self.driver.add_hook(o.estimate_rate_hz, self.on_estimate)
        self.driver.run_until(self.scenario.duration_s)
        twin = self.loop.twin
        if twin is not None:
            twin.finish()
        rows = self.rows
        t = np.array(rows["t"])
        ekf_p = np.array(rows["ekf"]) if rows["ekf"] else None
        no_twin = np.array(rows["no_twin"]) if rows["no_twin"] else None
        preds = {k: np.array(v) for k, v in self.pred_rows.items()}
        truth_p, z_p = np.array(rows["truth"]), np.array(rows["z"])
        scores = _scores(t >= o.score_after_s, truth_p, z_p, preds, ekf_p, no_twin)
        return TwinFlightResult(t, truth_p, z_p, preds, ekf_p, self.statuses, scores,
                                dict(getattr(twin, "stats", {})), self.rig.truth_params_differ,
                                self.rig.wind_mean_m_s, no_twin)


def _scores(scored: np.ndarray, truth_p: np.ndarray, z_p: np.ndarray, preds: dict, ekf_p, no_twin) -> dict:
    """Per predictor: RMS error against truth and against the estimate; the estimate's and the filters'."""
    from skytwin.eval.metrics import rmse

    scores = {}
    for name, p in preds.items():
        ok = scored & np.isfinite(p).all(axis=1)
        scores[name] = {"truth_rmse_m": rmse(p[ok] - truth_p[ok]), "estimate_rmse_m": rmse(p[ok] - z_p[ok])}
    scores["estimate"] = {"truth_rmse_m": rmse(z_p[scored] - truth_p[scored])}
    if ekf_p is not None:
        scores["twin_ekf"] = {"truth_rmse_m": rmse(ekf_p[scored] - truth_p[scored])}
    if no_twin is not None:
        scores["ekf_no_twin"] = {"truth_rmse_m": rmse(no_twin[scored] - truth_p[scored])}
    return scores


def fly_twin(scenario: Scenario | str, options: TwinFlightOptions | None = None, predictors: dict | None = None,
             twin_options=None, ekf_options=None) -> TwinFlightResult:
    """Fly `scenario` as the module docstring says; `predictors` (name → Predictor) default to the MuJoCo
    twin, the setpoint baseline and constant velocity. The twin EKF runs on the predictor named "twin"."""
    from skytwin.twin.predictor import MujocoTwinPredictor, SetpointPredictor
    from skytwin.twin_link.predictor import ConstantVelocityPredictor

    o = options or TwinFlightOptions()
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    scenario = scenario.with_overrides(duration_s=o.duration_s, seed=o.seed)
    if predictors is None:
        predictors = {"twin": MujocoTwinPredictor(twin_options), "setpoint": SetpointPredictor(),
                      "constant_velocity": ConstantVelocityPredictor()}
    if o.control == "twin_ekf" and "twin" not in predictors:
        raise ValueError("control='twin_ekf' needs the twin (in this process or over the link) as predictors['twin']")
    return _StandInFlight(scenario, o, predictors, ekf_options).run()


def fault_window_errors(result: TwinFlightResult, scenario: Scenario, positions: np.ndarray) -> dict:
    """Max and RMS position error [m] inside the scenario's GPS fault windows, and RMS outside them."""
    from skytwin.eval.metrics import rmse as _rms

    err = np.linalg.norm(positions - result.truth, axis=1)
    inside = np.zeros(len(result.t), dtype=bool)
    for f in scenario.gps.faults:
        inside |= (result.t >= f.t_start_s) & (result.t < f.t_end_s)
    return {"max_m": float(err[inside].max()) if inside.any() else float("nan"),
            "rmse_m": _rms(err[inside]), "outside_faults_rmse_m": _rms(err[~inside])}
