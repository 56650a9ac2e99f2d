"""A missing `imu0/sensor.yaml` or `gps0/sensor.yaml` is worth a word: estimates then rest on defaults.

Without imu0's noise figures gps_imu assumes a conservative (noisy) MEMS IMU, which can move the ATE
several-fold; without gps0's, the GPS is taken as undelayed with its origin from the first fix. The
warning names the file and those defaults, once per file and process.
"""

from __future__ import annotations

import logging
from pathlib import Path

log = logging.getLogger("skytwin.io")

#: what each reader falls back to when a sensor's sensor.yaml is absent
DEFAULTS: dict[str, str] = {
    "imu0": "T_BS identity, rate from the timestamps, gps_imu's conservative IMU noise gyroscope_noise_density "
            "3e-4 rad/s/√Hz, gyroscope_random_walk 3e-5 rad/s²/√Hz, accelerometer_noise_density 5e-3 m/s²/√Hz, "
            "accelerometer_random_walk 3e-4 m/s³/√Hz",
    "gps0": "T_BS identity, latency_s 0, ENU origin at the first usable fix",
}

#: the keys whose absence changes the estimates, with the value then used (by gps_imu: fusion.imu.ImuNoise)
KEY_DEFAULTS: dict[str, dict[str, str]] = {
    "imu0": {"gyroscope_noise_density": "3e-4", "gyroscope_random_walk": "3e-5",
             "accelerometer_noise_density": "5e-3", "accelerometer_random_walk": "3e-4"},
    "gps0": {"latency_s": "0", "origin": "the first usable fix"},
}

_warned: set[str] = set()


def warn_missing_sensor_yaml(path: Path, sensor: str, has_data: bool) -> bool:
    """Warn once that `path` is missing and which defaults apply; True if a warning was logged.

    Only for sensors whose numbers change the estimates (imu0, gps0) and that have data.
    """
    key = str(Path(path).absolute())
    if sensor not in DEFAULTS or not has_data or key in _warned:
        return False
    _warned.add(key)
    log.warning("%s is missing; using defaults: %s", path, DEFAULTS[sensor])
    return True


def warn_missing_keys(path: Path, sensor: str, data: dict) -> list[str]:
    """Warn once per file when a present sensor.yaml lacks keys in KEY_DEFAULTS; the keys missing."""
    missing = [key for key in KEY_DEFAULTS.get(sensor, {}) if key not in data]
    key = f"{Path(path).absolute()}#keys"
    if missing and key not in _warned:
        _warned.add(key)
        log.warning("%s has no %s; using defaults: %s", path, ", ".join(missing),
                    ", ".join(f"{k} {KEY_DEFAULTS[sensor][k]}" for k in missing))
    return missing
