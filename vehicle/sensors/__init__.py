"""Sensor models fed by simulator truth (`BodyState`): IMU, GPS, magnetometer, barometer.

Pure numpy, one seeded Generator per sensor (`Scenario.rng("imu0")` etc.), frames as in docs/DESIGN.md
(world ENU, body FLU). `SensorSuite.from_scenario` builds all four with the dataset's stream names.
"""

from skytwin.vehicle.sensors.baro import BaroModel, isa_altitude_m, isa_pressure_pa
from skytwin.vehicle.sensors.gps import GpsModel, fix_to_enu
from skytwin.vehicle.sensors.imu import STANDARD_GRAVITY, ImuBatch, ImuModel, specific_force_body
from skytwin.vehicle.sensors.mag import MagModel, earth_field_enu
from skytwin.vehicle.sensors.sky import BuildingFootprint, BuildingSkyMask, open_sky
from skytwin.vehicle.sensors.suite import SensorSuite

__all__ = [
    "STANDARD_GRAVITY", "BaroModel", "BuildingFootprint", "BuildingSkyMask", "GpsModel", "ImuBatch", "ImuModel",
    "MagModel", "SensorSuite", "earth_field_enu", "fix_to_enu", "isa_altitude_m", "isa_pressure_pa", "open_sky",
    "specific_force_body",
]
