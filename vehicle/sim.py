"""QuadrotorSim: the MuJoCo quadrotor with body drag and wind, stepped at the physics rate.

A pull API in the spirit of OpenVINS's Simulator: `step(u)` advances one physics step (1.25 ms), holding
the rotor commands u ∈ [0, 1]⁴ (rotor order 1 FR, 2 BL, 3 FL, 4 BR); `run_until(t, u)` repeats it;
`state()` returns the truth as a `BodyState`. The same class with nominal parameters and still air is
the twin's simulator; with `draw_truth(seed)` parameters and wind it is the "real" vehicle.

Body drag, applied at the centre of mass each step from the velocity relative to the air:
    F = −½·ρ·C_d·A·|v − w|·(v − w),  A = body-box top + 4 rotor discs = 0.184 m²
which is 0.92 N at 5 m/s airspeed with the nominal parameters (about 9 % of the weight).

`BodyState.acceleration_world` is the acceleration applied over the step that ended at `t`
(= (v(t) − v(t − dt))/dt exactly, MuJoCo's semi-implicit Euler), including contact forces. An IMU's
specific force is then Rᵀ·(a − g) with g = (0, 0, −9.80665).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.errors import VehicleError
from skytwin.core.frames import rotation_to_quat_wxyz
from skytwin.core.measurements import BodyState
from skytwin.vehicle.mjcf import BODY_NAME, build_mjcf
from skytwin.vehicle.params import VehicleParams
from skytwin.vehicle.state import ControlState
from skytwin.vehicle.wind import WindModel


class QuadrotorSim:
    """MuJoCo quadrotor. `params`: the vehicle's (true or nominal) parameters; `wind`: None = still air.

    `world_fragment` / `asset_fragment`: MJCF text inserted into `<worldbody>` / `<asset>` (the scene's
    static geoms); default a ground plane only. Time starts at 0 with the vehicle resting on the ground
    at `start_position` (x, y; z is ignored there) facing `start_yaw_rad` (ENU, 0 = east).
    """

    SETTLE_STEPS = 400  # physics steps (0.5 s) of contact settling when reset onto the ground

    def __init__(
        self,
        params: VehicleParams,
        wind: WindModel | None = None,
        *,
        world_fragment: str = "",
        asset_fragment: str = "",
        start_position: tuple[float, float, float] = (0.0, 0.0, 0.0),
        start_yaw_rad: float = 0.0,
    ) -> None:
        self.params = params
        self.dt = params.simulation.physics_dt_s
        self.wind = wind if wind is not None else WindModel.still(self.dt)
        if abs(self.wind.dt - self.dt) > 1e-12:
            raise VehicleError(f"wind model dt {self.wind.dt} s differs from the physics step {self.dt} s")
        xml = build_mjcf(params, world_fragment, asset_fragment)
        try:
            self.model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as error:
            raise VehicleError(f"MuJoCo cannot compile the vehicle MJCF (check the world fragment): {error}") from None
        self.data = mujoco.MjData(self.model)
        self.body_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, BODY_NAME)
        self._vehicle_geoms = {g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == self.body_id}
        self._drag_k = params.drag_factor_kg_m
        self._qpos = self.data.qpos
        self._qvel = self.data.qvel
        self._force = self.data.xfrc_applied[self.body_id]
        self._ctrl = self.data.ctrl
        self.step_count = 0
        self.reset(start_position, start_yaw_rad)

    # ---- set-up ---------------------------------------------------------------------------------------------
    def reset(
        self,
        position: tuple[float, float, float] = (0.0, 0.0, 0.0),
        yaw_rad: float = 0.0,
        *,
        airborne: bool = False,
        velocity_world: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Put the vehicle at `position` [m, ENU] (on the ground unless `airborne`), level, facing `yaw_rad`,
        with its motors already spinning at hover if airborne (else stopped). Time restarts at 0."""
        values = np.array([*position, yaw_rad, *velocity_world], dtype=float)
        if not np.isfinite(values).all():
            raise VehicleError(f"reset: non-finite position/yaw/velocity {values.tolist()}")
        mujoco.mj_resetData(self.model, self.data)
        z = float(position[2]) if airborne else self.params.body.box_size_m[2] / 2.0
        self._qpos[:3] = (position[0], position[1], z)
        self._qpos[3:7] = rotation_to_quat_wxyz(Rotation.from_euler("z", yaw_rad))
        self._qvel[:3] = velocity_world
        u0 = self.params.hover_throttle if airborne else 0.0
        self.data.act[:] = u0
        self._ctrl[:] = u0
        self._force[:] = 0.0
        if not airborne:  # let the contact settle so t = 0 really is "resting on the ground"
            for _ in range(self.SETTLE_STEPS):
                mujoco.mj_step(self.model, self.data)
            self._qvel[:] = 0.0
            self.data.time = 0.0
        self.step_count = 0
        mujoco.mj_forward(self.model, self.data)

    # ---- stepping -------------------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulation time [s] = step_count · dt (exact multiples, so sensors land on steps)."""
        return self.step_count * self.dt

    def set_command(self, u) -> None:
        """Set the rotor commands `u` (4 values in [0, 1], rotor order 1 FR, 2 BL, 3 FL, 4 BR), held until changed."""
        values = [float(x) for x in u] if len(u) == 4 else None
        if values is None or not (min(values) >= 0.0 and max(values) <= 1.0):  # NaN fails both comparisons
            raise VehicleError(f"rotor command u must be 4 finite values in [0, 1], got {np.asarray(u).tolist()}")
        self._ctrl[:] = values

    def step(self, u=None) -> None:
        """Advance one physics step, holding rotor commands `u` (None = keep the last ones)."""
        if u is not None:
            self.set_command(u)
        w = self.wind.step()
        qvel = self._qvel
        rx, ry, rz = qvel[0] - w[0], qvel[1] - w[1], qvel[2] - w[2]
        k = -self._drag_k * math.sqrt(rx * rx + ry * ry + rz * rz)
        force = self._force
        force[0] = k * rx
        force[1] = k * ry
        force[2] = k * rz
        mujoco.mj_step(self.model, self.data)
        self.step_count += 1
        if not math.isfinite(self._qpos[2]):
            raise VehicleError(f"simulation diverged at t={self.t:.4f} s (non-finite state)")

    def run_until(self, t: float, u=None) -> None:
        """Step with constant `u` (None = the last command) until the time reaches `t` [s] (nearest step)."""
        if u is not None:
            self.set_command(u)
        target = round(t / self.dt)
        while self.step_count < target:
            self.step()

    # ---- reading --------------------------------------------------------------------------------------------
    def state(self) -> BodyState:
        """Truth at the current time (world ENU, body FLU); see the module docstring for acceleration."""
        d = self.data
        return BodyState(
            t=self.t,
            position_world=d.qpos[:3].copy(),
            velocity_world=d.qvel[:3].copy(),
            quat_wxyz=d.qpos[3:7].copy(),
            angular_velocity_body=d.qvel[3:6].copy(),
            acceleration_world=d.qacc[:3].copy(),
            rotor_speed_rev_s=self.params.rotor.max_speed_rev_s * np.sqrt(np.clip(d.act, 0.0, 1.0)),
        )

    def control_state(self) -> ControlState:
        """Truth for the controller, cheaply (no validation)."""
        d = self.data
        return ControlState(
            self.t, d.qpos[:3].copy(), d.qvel[:3].copy(), d.xmat[self.body_id].reshape(3, 3).copy(), d.qvel[3:6].copy()
        )

    @property
    def rotor_thrust_n(self) -> np.ndarray:
        """Current (lagged) thrust of each rotor [N]."""
        return self.data.act * self.params.max_thrust_n

    @property
    def wind_velocity_world(self) -> np.ndarray:
        """The wind acting in the last step [m/s, ENU]."""
        return self.wind.velocity_world

    def in_contact(self) -> bool:
        """True if any vehicle geom touches anything (ground or scene)."""
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 in self._vehicle_geoms or c.geom2 in self._vehicle_geoms:
                return True
        return False
