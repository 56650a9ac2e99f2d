"""The MuJoCo twin predictor: the nominal vehicle, in still air, flying the setpoints the vehicle reports.

`MujocoTwinPredictor` implements `Predictor` for `TwinServer` (`skytwin twin serve --predictor mujoco`).
It owns a `QuadrotorSim` built from the NOMINAL parameters (`load_nominal_params`) with no wind, and the
same `CascadeController` the vehicle flies, closed on the twin's own simulated state. It never sees the
real vehicle's parameters, its wind or its truth: only what comes over the link (estimates, setpoints,
IMU). Frames: world ENU, body FLU; times on the twin's clock [s].

- Setpoints (`update_setpoint`) are queued and handed to the controller as the twin's time passes them
  (a `LiveSetpoints` extrapolates the latest one, as the vehicle's own controller does between setpoints).
- `predict(t)` steps the twin's physics (800 Hz) forward to `t` and returns its pose and velocity. Time
  only moves forward: a prediction for a time before the twin's clock returns the current state. With
  `rollout` the prediction is made on a copy (the twin stays where it is; for horizons > 0).
- `update_estimate(e)` re-synchronises the twin (position, velocity, attitude and body rate; the motors
  keep their state, and so do the controller's integrators, unless `trim_to_attitude` sets the horizontal
  velocity integrator to the re-synced tilt) only when the estimate is
  *trusted*: its covariance is known (an unknown, NaN covariance is the vehicle's fault flag, as MAVLink
  marks an unusable covariance), its `status` is not a fault status, and its position NIS against the
  twin's own prediction, νᵀ(P_twin + P_est)⁻¹ν with ν = p_est − p_twin, is at most the χ²₃ quantile
  `resync_gate_p`. Every re-sync increments `reset_counter` (MAVLink ODOMETRY `reset_counter` semantics)
  and records the state re-synced to in `base`, so a filter that differences predictions knows the jump.
  Over the link, `TwinServer` sends the counter in each answer's ODOMETRY `reset_counter`; the answer to
  estimate k leaves after the twin took estimate k in, so it counts the re-syncs up to and including k.
  `resync_mode = "hard"` takes the estimate's state; `"kalman"` (default) moves each block towards it
  by K = P_twin·(P_twin + P_est)⁻¹ (the link carries no velocity covariance: `estimate_velocity_sigma_m_s`),
  so the twin does not copy the estimate's noise.
- Covariance: the re-sync estimate's covariance plus a white-acceleration model error since the re-sync,
  τ = t − t_resync: position σ_a²·τ³/3 + σ_v0²·τ² per axis, attitude σ_g²·τ [rad²]. It grows until the
  next re-sync.

The first estimate always initialises the twin (there is nothing to check it against).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import mujoco
import numpy as np
from pydantic import Field
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from skytwin.core.config import StrictModel
from skytwin.core.measurements import ImuSample, PoseEstimate, Setpoint, WindEstimate
from skytwin.twin_link.predictor import Predictor
from skytwin.vehicle.trajectory import LiveSetpoints

if TYPE_CHECKING:
    from skytwin.vehicle.params import VehicleParams
    from skytwin.vehicle.sim import QuadrotorSim

#: estimate statuses that mark it as not to be trusted (besides a NaN covariance)
FAULT_STATUSES = frozenset({"lost", "gps_fault", "gps_rejected", "twin_fault", "fault", "aligning"})


class TwinPredictorOptions(StrictModel):
    """Options of the MuJoCo twin predictor (units in the names; σ are 1-σ)."""

    params: str = "airsim_quad"  #: the nominal parameter set (assets/vehicle/NAME.yaml)
    resync_gate_p: float = Field(0.999, gt=0.5, lt=1.0)  #: χ²₃ probability of the re-sync trust gate
    accel_sigma_m_s2: float = Field(0.3, gt=0.0)  #: white model-error acceleration (wind, parameter errors)
    velocity_sigma_m_s: float = Field(0.1, ge=0.0)  #: velocity error at a re-sync [m/s]
    attitude_sigma_rad_sqrt_s: float = Field(0.02, ge=0.0)  #: attitude random walk [rad/√s]
    default_position_var_m2: float = Field(0.04, gt=0.0)  #: re-sync variance when the estimate has none
    default_attitude_var_rad2: float = Field(1e-4, gt=0.0)
    setpoint_max_extrapolation_s: float = Field(0.5, ge=0.0)
    use_imu_rate: bool = True  #: re-sync the body rate from the latest IMU gyro (else keep the twin's)
    rollout: bool = False  #: predict on a copy, leaving the twin at its last estimate's time
    #: "hard": take the estimate's state; "kalman": blend it with the twin's by their covariances
    resync_mode: Literal["hard", "kalman"] = "kalman"
    estimate_velocity_sigma_m_s: float = Field(0.1, gt=0.0)  #: the link carries no velocity covariance
    twin_velocity_sigma_m_s: float = Field(0.05, gt=0.0)  #: twin velocity error at a re-sync, plus σ_a·√τ
    max_step_s: float = Field(30.0, gt=0.0)  #: a prediction further ahead than this is refused (None)
    airborne_above_m: float = Field(0.3, ge=0.0)  #: first estimate below this height: start on the ground
    #: at each re-sync while airborne, set the controller's horizontal velocity integrator so the thrust it
    #: commands points along the re-synced attitude (`CascadeController.trim_to_attitude`). Halves the error of
    #: the twin's 0.1-s velocity increments, but the twin EKF on top of it was less accurate on `paper` flights
    #: (BENCHMARKS.md, "The twin trimmed to the re-synced tilt"), so it is off by default
    trim_to_attitude: bool = False
    #: fly in the vehicle's horizontal wind estimate (`update_wind`, WIND_COV over the link; made with the
    #: nominal drag) instead of still air; the vertical wind stays zero
    fly_in_wind: bool = False


@dataclass(frozen=True)
class TwinBase:
    """The state the twin was last re-synchronised to: time [s], position [m], velocity [m/s] (ENU),
    attitude quat_wxyz (FLU → ENU), and `reset_counter` after it."""

    t: float
    position_world: np.ndarray
    velocity_world: np.ndarray
    quat_wxyz: np.ndarray
    reset_counter: int


class _StillAir:
    """The twin's wind: none (it does not know the real wind), or the vehicle's estimate of it with `fly_in_wind`.
    Same interface as `WindModel`."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.velocity_world = np.zeros(3)

    def step(self) -> np.ndarray:
        return self.velocity_world


class _QueuedSetpoints(LiveSetpoints):
    """A `LiveSetpoints` fed from a time-ordered queue as the twin's controller time passes each setpoint."""

    name = "twin-setpoints"

    def __init__(self, max_extrapolation_s: float) -> None:
        super().__init__(max_extrapolation_s=max_extrapolation_s)
        self.queue: list[Setpoint] = []
        self.latest_sp: Setpoint | None = None

    def add(self, sp: Setpoint) -> None:
        """Queue `sp`; one older than the last queued or flown setpoint is dropped (late)."""
        last = self.queue[-1] if self.queue else self.latest_sp
        if last is not None and sp.t < last.t:
            return
        self.queue.append(sp)

    def advance(self, t: float) -> None:
        i = 0
        while i < len(self.queue) and self.queue[i].t <= t + 1e-9:
            i += 1
        if i:
            self.push(self.queue[i - 1])
            self.latest_sp = self.queue[i - 1]
            del self.queue[:i]

    def has_setpoint(self, t: float) -> bool:
        self.advance(t)
        return self.latest_sp is not None

    def current(self, t: float):
        self.advance(t)
        return super().current(t)


def still_air_sim(params: VehicleParams) -> QuadrotorSim:
    """The twin's simulator: a `QuadrotorSim` of the (nominal) `params` in still air."""
    from skytwin.vehicle.sim import QuadrotorSim

    return QuadrotorSim(params, _StillAir(params.simulation.physics_dt_s))  # type: ignore[arg-type]


class MujocoTwinPredictor(Predictor):
    """The twin of the module docstring. `params`: nominal `VehicleParams` (default: `options.params`).
    `sim`: a `still_air_sim(params)` to reuse instead of building one (the MJCF compile and the ground
    settling cost more than a short forward run's physics); the first estimate resets it completely, so a
    used one predicts exactly as a new one."""

    def __init__(self, options: TwinPredictorOptions | None = None, params=None, controller_options=None,
                 sim: QuadrotorSim | None = None) -> None:
        from skytwin.vehicle.controller import CascadeController
        from skytwin.vehicle.driver import FlightDriver
        from skytwin.vehicle.params import load_nominal_params

        self.options = o = options or TwinPredictorOptions()
        self.params = params if params is not None else load_nominal_params(o.params)
        self.sim = sim if sim is not None else still_air_sim(self.params)
        self.controller = CascadeController(self.params, controller_options)
        self.setpoints = _QueuedSetpoints(o.setpoint_max_extrapolation_s)
        self.driver = FlightDriver(self.sim, self.controller, self.setpoints, reset_sim=False)  # type: ignore[arg-type]
        self.gate = float(chi2.ppf(o.resync_gate_p, 3))
        self.initialised = False
        self.base: TwinBase | None = None
        self.base_cov = np.zeros((6, 6))
        self.reset_counter = 0
        self.last_gyro: np.ndarray | None = None
        self.last_estimate_t = -math.inf
        self.stats = {"estimates": 0, "resyncs": 0, "untrusted_nan": 0, "untrusted_status": 0,
                      "untrusted_nis": 0, "late": 0, "no_setpoint_steps": 0}
        self.last_nis = float("nan")
        self.last_trusted = False

    # -- inputs -------------------------------------------------------------------------------------------
    def update_setpoint(self, setpoint: Setpoint) -> None:
        self.setpoints.add(setpoint)

    def update_wind(self, wind: WindEstimate) -> None:
        if self.options.fly_in_wind and np.isfinite(wind.wind_world[:2]).all():
            self.sim.wind.velocity_world = np.array([float(wind.wind_world[0]), float(wind.wind_world[1]), 0.0])

    def update_imu(self, imu: ImuSample) -> None:
        self.last_gyro = np.asarray(imu.gyro_rad_s, dtype=float)

    def update_estimate(self, estimate: PoseEstimate) -> None:
        if estimate.t <= self.last_estimate_t:
            self.stats["late"] += 1
            return
        self.last_estimate_t = estimate.t
        self.stats["estimates"] += 1
        if not self.initialised:
            self._initialise(estimate)
            return
        self._advance(estimate.t)
        trusted = self.trusted(estimate)
        self.last_trusted = trusted
        if trusted:
            self._resync(estimate)

    # -- trust --------------------------------------------------------------------------------------------
    def trusted(self, estimate: PoseEstimate) -> bool:
        """Whether `estimate` may re-synchronise the twin (at the twin's current time; see module docstring)."""
        cov = np.asarray(estimate.covariance, dtype=float)
        if not np.isfinite(cov[:3, :3]).all():
            self.stats["untrusted_nan"] += 1
            return False
        if estimate.status in FAULT_STATUSES:
            self.stats["untrusted_status"] += 1
            return False
        pred = self._current_prediction(estimate.t)
        nu = np.asarray(estimate.position_world, dtype=float) - pred.position_world
        S = pred.covariance[:3, :3] + cov[:3, :3]
        try:
            self.last_nis = float(nu @ np.linalg.solve(S, nu))
        except np.linalg.LinAlgError:
            self.last_nis = float("inf")
        if not self.last_nis <= self.gate:
            self.stats["untrusted_nis"] += 1
            return False
        return True

    # -- prediction ---------------------------------------------------------------------------------------
    def predict(self, t: float) -> PoseEstimate | None:
        if not self.initialised:
            return None
        if t - self.sim.t > self.options.max_step_s:
            return None
        if self.options.rollout and t > self.sim.t:
            saved = self._save()
            self._advance(t)
            out = self._current_prediction(t)
            self._restore(saved)
            return out
        self._advance(t)
        return self._current_prediction(t)

    def covariance_at(self, t: float) -> np.ndarray:
        """The prediction covariance [m², rad²] (x y z roll pitch yaw, world) at `t`, from the last re-sync."""
        o = self.options
        tau = max(0.0, t - (self.base.t if self.base is not None else t))
        cov = np.array(self.base_cov, dtype=float)
        pos = o.accel_sigma_m_s2 ** 2 * tau ** 3 / 3.0 + o.velocity_sigma_m_s ** 2 * tau ** 2
        cov[:3, :3] += np.eye(3) * pos
        cov[3:, 3:] += np.eye(3) * o.attitude_sigma_rad_sqrt_s ** 2 * tau
        return cov

    def _current_prediction(self, t: float) -> PoseEstimate:
        d = self.sim.data
        return PoseEstimate(t=t, position_world=d.qpos[:3].copy(), quat_wxyz=d.qpos[3:7].copy(),
                            covariance=self.covariance_at(t), velocity_world=d.qvel[:3].copy(), status="twin")

    def _advance(self, t: float) -> None:
        target = round(t / self.sim.dt)
        while self.sim.step_count < target:
            if self.setpoints.has_setpoint(self.sim.t):
                self.driver.step()
            else:  # no setpoint yet: hold the motors (the vehicle has not been told to fly anything)
                self.stats["no_setpoint_steps"] += 1
                self.sim.step()

    # -- state handling -----------------------------------------------------------------------------------
    def _initialise(self, e: PoseEstimate) -> None:
        p = np.asarray(e.position_world, dtype=float)
        airborne = bool(p[2] > self.options.airborne_above_m)
        self.sim.reset((float(p[0]), float(p[1]), float(p[2])), 0.0, airborne=airborne)
        self.sim.step_count = round(e.t / self.sim.dt)
        self.controller.reset()
        self.initialised = True
        self._resync(e)

    def _resync(self, e: PoseEstimate) -> None:
        d = self.sim.data
        q = np.asarray(e.quat_wxyz, dtype=float)
        v = e.velocity_world
        o = self.options
        if o.resync_mode == "kalman" and self.base is not None:
            self._blend(e)
            return
        d.qpos[:3] = e.position_world
        d.qpos[3:7] = q / np.linalg.norm(q)
        if v is not None and np.isfinite(v).all():
            d.qvel[:3] = v
        if self.options.use_imu_rate and self.last_gyro is not None:
            d.qvel[3:6] = self.last_gyro
        self._above_ground()
        mujoco.mj_forward(self.sim.model, d)
        self._trim()
        cov = np.array(e.covariance, dtype=float)
        base = np.zeros((6, 6))
        base[:3, :3] = cov[:3, :3] if np.isfinite(cov[:3, :3]).all() \
            else np.eye(3) * self.options.default_position_var_m2
        base[3:, 3:] = cov[3:, 3:] if np.isfinite(cov[3:, 3:]).all() \
            else np.eye(3) * self.options.default_attitude_var_rad2
        self.base_cov = base
        self.reset_counter += 1
        self.stats["resyncs"] += 1
        self.base = TwinBase(float(e.t), d.qpos[:3].copy(), d.qvel[:3].copy(), d.qpos[3:7].copy(), self.reset_counter)

    def _blend(self, e: PoseEstimate) -> None:
        """Kalman re-sync (`kalman_resync`) of the twin's state at e.t towards the estimate `e`."""
        d = self.sim.data
        p, q, v, base_cov = kalman_resync(d.qpos[:3], d.qpos[3:7], d.qvel[:3], self.covariance_at(e.t), e,
                                          max(0.0, e.t - self.base.t), self.options)
        d.qpos[:3], d.qpos[3:7], d.qvel[:3] = p, q, v
        if self.options.use_imu_rate and self.last_gyro is not None:
            d.qvel[3:6] = self.last_gyro
        self._above_ground()
        mujoco.mj_forward(self.sim.model, d)
        self._trim()
        self.base_cov = base_cov
        self.reset_counter += 1
        self.stats["resyncs"] += 1
        self.base = TwinBase(float(e.t), d.qpos[:3].copy(), d.qvel[:3].copy(), d.qpos[3:7].copy(), self.reset_counter)

    def _trim(self) -> None:
        """Trim the controller to the re-synced tilt (`trim_to_attitude`), airborne and with a setpoint only: the
        tilt an estimate carries holds the vehicle's own trim against wind and parameter errors, which the twin
        (nominal, still air) cannot know, and its cascade would otherwise turn away from it within the step.
        The tilt is the estimate's, a sensor quantity: nothing of the true wind or parameters goes in."""
        if not self.options.trim_to_attitude or self.sim.data.qpos[2] < self.options.airborne_above_m:
            return
        if not self.setpoints.has_setpoint(self.sim.t):
            return
        p_ref, v_ref, a_ref, _yaw = self.setpoints.current(self.sim.t)
        self.controller.trim_to_attitude(self.sim.control_state(), p_ref, v_ref, a_ref)

    def _above_ground(self) -> None:
        """The twin knows its world's ground plane (z = 0): a re-sync never puts it inside the ground, where
        the contact would fire it upwards. Below ground clearance the vertical velocity is not downwards."""
        d = self.sim.data
        floor = self.params.body.box_size_m[2] / 2.0
        if d.qpos[2] < floor:
            d.qpos[2] = floor
            d.qvel[2] = max(0.0, d.qvel[2])

    def _save(self):
        data = mujoco.MjData(self.sim.model)
        mujoco.mj_copyData(data, self.sim.model, self.sim.data)
        return (data, self.sim.step_count, copy.deepcopy(self.controller.__dict__),
                copy.deepcopy(self.setpoints.__dict__), copy.deepcopy(self.driver.__dict__.get("_u")),
                self.stats["no_setpoint_steps"])

    def _restore(self, saved) -> None:
        data, steps, ctrl, sps, u, nss = saved
        mujoco.mj_copyData(self.sim.data, self.sim.model, data)
        self.sim.step_count = steps
        self.controller.__dict__.update(ctrl)
        self.setpoints.__dict__.update(sps)
        self.driver._u = u
        self.stats["no_setpoint_steps"] = nss


def kalman_resync(position_world, quat_wxyz, velocity_world, P: np.ndarray, e: PoseEstimate, tau_s: float,
                  options: TwinPredictorOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The Kalman re-sync of a twin state (position [m], quat_wxyz, velocity [m/s]; world ENU) with its 6×6
    covariance `P` (the twin's prediction covariance at e.t) towards the estimate `e`: each block moves by
    K = P·(P + R)⁻¹ (attitude on the world-frame rotation vector), the velocity by a scalar gain from the
    twin's velocity variance after `tau_s` since its last re-sync. Returns (p, q, v, covariance after).

    A pure function of what the link carries (the twin's prediction and covariance, the estimate), so the
    vehicle side can reproduce the state the twin re-synced to (`skytwin.flight.stand_in.RemoteTwin`)."""
    o = options
    cov = np.array(e.covariance, dtype=float)
    R = np.zeros((6, 6))
    R[:3, :3] = cov[:3, :3]
    R[3:, 3:] = cov[3:, 3:] if np.isfinite(cov[3:, 3:]).all() else np.eye(3) * o.default_attitude_var_rad2
    P = np.asarray(P, dtype=float)
    p0 = np.asarray(position_world, dtype=float)
    Kp = P[:3, :3] @ np.linalg.inv(P[:3, :3] + R[:3, :3])
    p = p0 + Kp @ (np.asarray(e.position_world, dtype=float) - p0)
    Ka = P[3:, 3:] @ np.linalg.inv(P[3:, 3:] + R[3:, 3:])
    r_twin = Rotation.from_quat(np.roll(np.asarray(quat_wxyz, dtype=float), -1))
    r_est = Rotation.from_quat(np.roll(np.asarray(e.quat_wxyz, dtype=float), -1))
    r_new = Rotation.from_rotvec(Ka @ (r_est * r_twin.inv()).as_rotvec()) * r_twin
    v = np.array(velocity_world, dtype=float)
    ve = e.velocity_world
    if ve is not None and np.isfinite(ve).all():
        pv = o.twin_velocity_sigma_m_s ** 2 + o.accel_sigma_m_s2 ** 2 * tau_s
        v = v + pv / (pv + o.estimate_velocity_sigma_m_s ** 2) * (np.asarray(ve, dtype=float) - v)
    after = np.zeros((6, 6))
    after[:3, :3] = (np.eye(3) - Kp) @ P[:3, :3]
    after[3:, 3:] = (np.eye(3) - Ka) @ P[3:, 3:]
    return p, np.roll(r_new.as_quat(), 1), v, 0.5 * (after + after.T)


class SetpointPredictor(Predictor):
    """The trivial baseline: "the vehicle is at its setpoint" (the latest setpoint at or before `t`,
    extrapolated with its velocity and acceleration as the controller does). Covariance unknown (NaN)."""

    def __init__(self, max_extrapolation_s: float = 0.5) -> None:
        self.setpoints = _QueuedSetpoints(max_extrapolation_s)
        self.last: PoseEstimate | None = None

    def update_setpoint(self, setpoint: Setpoint) -> None:
        self.setpoints.add(setpoint)

    def update_estimate(self, estimate: PoseEstimate) -> None:
        self.last = estimate

    def predict(self, t: float) -> PoseEstimate | None:
        if not self.setpoints.has_setpoint(t):
            return None
        p, v, _a, yaw = self.setpoints.current(t)
        q = np.array([math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)])
        return PoseEstimate(t=t, position_world=np.array(p), quat_wxyz=q, velocity_world=np.array(v), status="setpoint")


def make_predictor(name: str, options: TwinPredictorOptions | None = None) -> Predictor:
    """A predictor by its CLI name: `mujoco`, `constant-velocity` or `setpoint`."""
    from skytwin.twin_link.predictor import ConstantVelocityPredictor

    if name == "mujoco":
        return MujocoTwinPredictor(options)
    if name == "constant-velocity":
        return ConstantVelocityPredictor()
    if name == "setpoint":
        return SetpointPredictor()
    from skytwin.core.errors import LinkError

    raise LinkError(f"unknown predictor {name!r} (expected mujoco, constant-velocity or setpoint)")
