"""All of a scenario's non-camera sensors, built with their stream names and seeds."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from skytwin.core.scenario import ImuConfig, Scenario
from skytwin.vehicle.sensors.baro import BaroModel
from skytwin.vehicle.sensors.gps import GpsModel, GpsQuality
from skytwin.vehicle.sensors.imu import ImuModel
from skytwin.vehicle.sensors.mag import MagModel
from skytwin.vehicle.sensors.sky import BuildingFootprint, SkyMask
from skytwin.vehicle.sensors.vibration import RotorVibration


@dataclass
class SensorSuite:
    """imu0, gps0, mag0, baro0 of one scenario; each has its own Generator `scenario.rng(name)`."""

    imu: ImuModel
    gps: GpsModel
    mag: MagModel
    baro: BaroModel

    @classmethod
    def from_scenario(cls, scenario: Scenario, sky: SkyMask | Sequence[BuildingFootprint] | None = None,
                      noise: bool = True, imu_config: ImuConfig | None = None) -> SensorSuite:
        """`imu_config` replaces the scenario's IMU section (the rig's true calibration of it)."""
        return cls(
            imu=ImuModel(imu_config or scenario.imu, scenario.rng("imu0"), noise=noise,
                         vibration=RotorVibration(scenario.rng("imu0.vibration"))
                         if scenario.sensor_realism == "on" else None),
            gps=GpsModel(scenario.gps, scenario.origin, scenario.rng("gps0"), sky=sky, noise=noise,
                         quality=GpsQuality(scenario.rng("gps0.quality")) if scenario.sensor_realism == "on" else None),
            mag=MagModel(scenario.mag, scenario.rng("mag0"), noise=noise),
            baro=BaroModel(scenario.baro, scenario.origin.altitude, scenario.rng("baro0"), noise=noise),
        )
