"""Options for the link endpoints (pydantic v2, unknown keys rejected)."""

from __future__ import annotations

from pydantic import Field

from skytwin.core.config import StrictModel


class GeoOriginOptions(StrictModel):
    """Geodetic ENU origin [deg, deg, m] (the dataset's gps0/sensor.yaml `origin`)."""

    latitude: float = Field(ge=-90, le=90)
    longitude: float = Field(ge=-180, le=180)
    altitude: float = 0.0


class VehicleLinkOptions(StrictModel):
    """The vehicle's side of the twin link."""

    url: str
    system_id: int = Field(1, ge=1, le=255)
    #: 1 when the vehicle stands in for the autopilot (simulation, replay); 197 beside a real autopilot
    component_id: int = Field(1, ge=1, le=255)
    twin_system_id: int = Field(255, ge=1, le=255)
    twin_component_id: int | None = Field(190, ge=0, le=255)
    heartbeat_period_s: float = Field(1.0, gt=0)
    timesync_period_s: float = Field(1.0, gt=0)
    origin: GeoOriginOptions | None = None  #: GLOBAL_POSITION_INT is sent only with an origin
    #: lock-step: wait for the twin's answer to each estimate before the next (offline, deterministic)
    lockstep: bool = False
    #: lock-step deadlock guard [s, wall clock]: a LinkError, never a silent skip
    lockstep_guard_s: float = Field(10.0, gt=0)
    #: raise LinkError when the twin has not answered for this long [s, wall clock]; None = never
    answer_timeout_s: float | None = Field(None, gt=0)
    max_predictions: int = Field(100_000, ge=1)  #: predictions kept in memory (oldest dropped)


class TwinServerOptions(StrictModel):
    """The ground twin's side of the link."""

    url: str
    system_id: int = Field(255, ge=1, le=255)
    component_id: int = Field(190, ge=1, le=255)
    vehicle_system_id: int = Field(1, ge=1, le=255)
    vehicle_component_ids: tuple[int, ...] = (1, 197)
    heartbeat_period_s: float = Field(1.0, gt=0)
    timesync_period_s: float = Field(1.0, gt=0)
    horizon_s: float = Field(0.0, ge=0)  #: predict this far past each estimate's time [s]
    lockstep: bool = False  #: the vehicle runs on simulation time: clocks are shared, no TIMESYNC requests


class BridgeOptions(StrictModel):
    """Pose estimates to a PX4/ArduPilot autopilot as ODOMETRY (see README, "MAVLink link")."""

    url: str
    system_id: int = Field(1, ge=1, le=255)  #: must match the autopilot's system id
    component_id: int = Field(197, ge=1, le=255)  #: MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
    rate_hz: float = Field(30.0, ge=30.0, le=50.0)
    shadow: bool = False
    reset_jump_m: float = Field(1.0, gt=0)  #: a position jump larger than this bumps reset_counter
    reset_jump_rad: float = Field(0.3, gt=0)
    quality_sigma_m: float = Field(2.0, gt=0)  #: 1-σ position error [m] that maps to quality 1
    heartbeat_period_s: float = Field(1.0, gt=0)
    wind_period_s: float = Field(1.0, gt=0, le=1.0)  #: WIND_COV at least once a second, with a wind estimate
