"""Typed, timestamped measurements: what flows between stages.

Small frozen dataclasses, each with `t` in float seconds of simulation time (t = 0 is the scenario
start). Frames are in the names: world is ENU, body is FLU, camera is optical (x right, y down,
z forward). Quaternions are always `quat_wxyz` (w first); convert at the edges (scipy uses xyzw).
Arrays inside are read-only so a frozen dataclass really is immutable.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skytwin.core.checks import check_finite, check_positive, check_shape
from skytwin.core.errors import CheckError


def _frozen_array(value, dtype=float) -> np.ndarray:
    array = np.array(value, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels, for an image `width`×`height`.

    `distortion_model` follows ROS/Kalibr naming ("radtan" = Brown–Conrady k1 k2 p1 p2 [k3]);
    "none" means an ideal pinhole.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion_model: str = "none"
    distortion_coefficients: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or not 16 <= value <= 8192:
                raise CheckError(f"intrinsics.{name}: expected an integer in [16, 8192] pixels, got {value!r}")
        for name in ("fx", "fy"):
            value = getattr(self, name)
            check_positive(value, f"intrinsics.{name}")
            if value > 100 * max(self.width, self.height):
                raise CheckError(f"intrinsics.{name}: {value!r} px is absurd for a {self.width}×{self.height} image")
        for name, limit in (("cx", self.width), ("cy", self.height)):
            value = getattr(self, name)
            if not np.isfinite(value) or not 0 <= value <= limit:
                raise CheckError(f"intrinsics.{name}: expected a principal point inside [0, {limit}], got {value!r}")
        if self.distortion_model not in ("none", "radtan"):
            raise CheckError(
                f"intrinsics.distortion_model: expected 'none' or 'radtan', got {self.distortion_model!r}"
            )
        check_finite(np.asarray(self.distortion_coefficients, dtype=float), "intrinsics.distortion_coefficients")

    @property
    def K(self) -> np.ndarray:
        """The 3×3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def vertical_fov_rad(self) -> float:
        return float(2.0 * np.arctan2(self.height / 2.0, self.fy))

    def as_list(self) -> list[float]:
        """[fx, fy, cx, cy], as a dataset's sensor.yaml writes it."""
        return [float(self.fx), float(self.fy), float(self.cx), float(self.cy)]


#: RealSense D435 colour stream at 640×480, factory calibration (docs/DESIGN.md reference numbers).
D435_COLOR_640x480 = Intrinsics(fx=612.4, fy=610.6, cx=314.3, cy=237.8, width=640, height=480)


@dataclass(frozen=True)
class ImuSample:
    """One IMU sample: angular rate [rad/s] and specific force [m/s²], both in the body (FLU) frame."""

    t: float
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray

    def __post_init__(self) -> None:
        check_finite(self.t, "ImuSample.t")
        for name in ("gyro_rad_s", "accel_m_s2"):
            value = _frozen_array(getattr(self, name))
            check_shape(value, [3], f"ImuSample.{name}")
            check_finite(value, f"ImuSample.{name} at t={self.t}")
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class GpsFix:
    """A GNSS fix; `t` is its time of validity. eph/epv are 1-σ per-axis errors [m]."""

    t: float
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    eph_m: float
    epv_m: float
    hdop: float
    num_sats: int
    fix_type: int  # 0 no fix, 2 2-D, 3 3-D (MAVLink GPS_FIX_TYPE)


@dataclass(frozen=True)
class MagSample:
    """Magnetic field [µT] in the body (FLU) frame."""

    t: float
    field_uT: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "field_uT", _frozen_array(self.field_uT))


@dataclass(frozen=True)
class BaroSample:
    """Static pressure [Pa] (and optional temperature [°C])."""

    t: float
    pressure_pa: float
    temperature_c: float = 15.0


@dataclass(frozen=True)
class GroundContact:
    """The body struck the ground at `t` [s] (an IMU shock in flight): its ENU height then [m] is the ground's
    there plus its rest height. The playground is flat at the launch pad's height, so that is the pad's."""

    t: float
    height_m: float


@dataclass(frozen=True)
class GroundRange:
    """The body origin's height above the ground plane [m] at `t` [s], along the plane's normal, with its 1-σ
    [m]: a rangefinder's reading (here the depth camera's ground plane, `skytwin.fusion.ground_range`).
    `points` is how many depth points the plane rests on. Above the ground, not an ENU height: whoever knows
    the ground's height (the launch pad's survey) adds it."""

    t: float
    range_m: float
    sigma_m: float
    points: int = 0


@dataclass(frozen=True)
class RgbdFrame:
    """What a real RGB-D camera delivers: colour and aligned depth, nothing more.

    `rgb` is uint8 H×W×3 (RGB order), `depth` uint16 H×W in units of 1/`depth_scale` metre
    (RealSense-native 1000 per metre), 0 = invalid.
    """

    t: float
    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    depth_scale: float = 1000.0

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        check_shape(self.rgb, [h, w, 3], "RgbdFrame.rgb")
        check_shape(self.depth, [h, w], "RgbdFrame.depth")
        if self.rgb.dtype != np.uint8 or self.depth.dtype != np.uint16:
            raise CheckError(f"RgbdFrame: expected rgb uint8 and depth uint16, got {self.rgb.dtype}/{self.depth.dtype}")


@dataclass(frozen=True)
class PoseEstimate:
    """An estimate of the body pose in world ENU with its 6×6 covariance.

    Covariance order is (x, y, z, roll, pitch, yaw), world frame, [m², rad²]. `velocity_world`
    [m/s] is optional. `status` says how the estimate was made ("ok", "imu_only", "lost", ...).
    """

    t: float
    position_world: np.ndarray
    quat_wxyz: np.ndarray
    covariance: np.ndarray = field(default_factory=lambda: np.full((6, 6), np.nan))
    velocity_world: np.ndarray | None = None
    status: str = "ok"

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_world", _frozen_array(self.position_world))
        object.__setattr__(self, "quat_wxyz", _frozen_array(self.quat_wxyz))
        object.__setattr__(self, "covariance", _frozen_array(self.covariance))
        check_shape(self.position_world, [3], "PoseEstimate.position_world")
        check_shape(self.quat_wxyz, [4], "PoseEstimate.quat_wxyz")
        check_shape(self.covariance, [6, 6], "PoseEstimate.covariance")
        if self.velocity_world is not None:
            object.__setattr__(self, "velocity_world", _frozen_array(self.velocity_world))


@dataclass(frozen=True)
class WindEstimate:
    """An estimate of the wind [m/s] in world ENU (the air's velocity over the ground) with its 3×3 covariance
    [m²/s²]. NED appears only at the MAVLink boundary (WIND_COV)."""

    t: float
    wind_world: np.ndarray
    covariance: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "wind_world", _frozen_array(self.wind_world))
        object.__setattr__(self, "covariance", _frozen_array(self.covariance))
        check_shape(self.wind_world, [3], "WindEstimate.wind_world")
        check_shape(self.covariance, [3, 3], "WindEstimate.covariance")

    @property
    def variance(self) -> np.ndarray:
        """Per-axis variance (east, north, up) [m²/s²]."""
        return np.diag(self.covariance).copy()


@dataclass(frozen=True)
class BodyState:
    """Simulator truth of the body at time `t` (evaluation and sensor models only, never estimators).

    position/velocity/acceleration in world ENU [m, m/s, m/s²]; attitude `quat_wxyz` rotates body FLU
    into world ENU; `angular_velocity_body` [rad/s] in FLU.
    """

    t: float
    position_world: np.ndarray
    velocity_world: np.ndarray
    quat_wxyz: np.ndarray
    angular_velocity_body: np.ndarray
    acceleration_world: np.ndarray = field(default_factory=lambda: np.zeros(3))
    #: each rotor's speed [rev/s] (1 FR, 2 BL, 3 FL, 4 BR), for the IMU's vibration; None where unknown
    rotor_speed_rev_s: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("position_world", "velocity_world", "quat_wxyz", "angular_velocity_body", "acceleration_world"):
            object.__setattr__(self, name, _frozen_array(getattr(self, name)))
        if self.rotor_speed_rev_s is not None:
            object.__setattr__(self, "rotor_speed_rev_s", _frozen_array(self.rotor_speed_rev_s))


@dataclass(frozen=True)
class Setpoint:
    """What the controller is asked to fly at `t`: position [m] and velocity [m/s] in world ENU, yaw [rad]
    (ENU yaw: 0 = facing east, counter-clockwise positive). `acceleration_world` is the feed-forward."""

    t: float
    position_world: np.ndarray
    velocity_world: np.ndarray
    yaw_rad: float
    acceleration_world: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        for name in ("position_world", "velocity_world", "acceleration_world"):
            value = _frozen_array(getattr(self, name))
            check_shape(value, [3], f"Setpoint.{name}")
            check_finite(value, f"Setpoint.{name} at t={self.t}")
            object.__setattr__(self, name, value)
        check_finite(self.yaw_rad, f"Setpoint.yaw_rad at t={self.t}")


@dataclass(frozen=True)
class ActuatorCommand:
    """Normalised rotor commands u1..u4 ∈ [0, 1] at `t` (rotor order as vehicle/ documents)."""

    t: float
    u: np.ndarray

    def __post_init__(self) -> None:
        value = _frozen_array(self.u)
        check_shape(value, [4], "ActuatorCommand.u")
        check_finite(value, f"ActuatorCommand.u at t={self.t}")
        if (value < 0).any() or (value > 1).any():
            raise CheckError(f"ActuatorCommand.u at t={self.t}: expected values in [0, 1], got {value.tolist()}")
        object.__setattr__(self, "u", value)
