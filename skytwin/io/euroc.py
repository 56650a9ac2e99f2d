"""Reader for EuRoC/ASL-style dataset folders: ours, or recorded elsewhere.

Loads any subset of mav0/{cam0, depth0, imu0, gps0, mag0, baro0, setpoint0, actuator0} into the
measurement types, and streams them merged in time order. It never opens
`state_groundtruth_estimate0/`, `truth/` or `gps0/faults.csv`: those are evaluation truth
(`skytwin.io.truth` reads them), so an estimator's output is the same with them deleted.

Time: t [s] = (timestamp_ns − t0_ns) / 1e9 (correctly rounded). Our datasets start at 0 (t0_ns = 0). Other people's
carry absolute epochs (EuRoC: ~1.4e18 ns); `t0_ns=None` then picks the earliest timestamp of the
sensor streams present, so times stay precise in float seconds. `t0_ns` is exposed.

Malformed rows (too few columns, unparsable or NaN values) raise DatasetError naming the file,
line and value; `on_error="skip"` skips them instead and counts them in `reader.report`.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from skytwin.core.errors import CheckError, DatasetError
from skytwin.core.measurements import (
    ActuatorCommand,
    BaroSample,
    GpsFix,
    ImuSample,
    Intrinsics,
    MagSample,
    RgbdFrame,
    Setpoint,
)
from skytwin.io.csvio import ParseReport, iter_rows, parse_numeric_rows
from skytwin.io.rowcheck import checked_rows
from skytwin.io.sensor_defaults import warn_missing_keys, warn_missing_sensor_yaml
from skytwin.io.sensor_yaml import read_yaml, transform_from_yaml

SENSORS = ("cam0", "depth0", "imu0", "gps0", "mag0", "baro0", "setpoint0", "actuator0")
#: tie order in `stream()`: at equal times the IMU comes first, the camera frame last
STREAM_ORDER = ("imu0", "mag0", "baro0", "gps0", "setpoint0", "actuator0", "cam0")
ABSOLUTE_EPOCH_NS = 10**15  # timestamps above ~11.6 days are taken as absolute epochs
_DISTORTION_ALIASES = {"radial-tangential": "radtan", "radtan": "radtan", "plumb_bob": "radtan", "none": "none",
                       "pinhole": "none"}


def _keyed(source: Iterator[Any], delay: float, rank: int) -> Iterator[tuple[float, int, Any]]:
    for item in source:
        yield item.t + delay, rank, item


class EurocReader:
    """A dataset folder (the one holding `mav0/`, or `mav0/` itself).

    Args:
        path: dataset folder.
        t0_ns: the timestamp taken as t = 0; None = 0 for datasets that start near 0, else the earliest.
        on_error: "raise" (default) or "skip" malformed rows (counted in `report`).
    """

    def __init__(self, path: str | Path, t0_ns: int | None = None, on_error: str = "raise") -> None:
        root = Path(path)
        if (root / "mav0").is_dir():
            root = root / "mav0"
        if not root.is_dir():
            raise DatasetError(f"{path}: not a dataset folder (no mav0/ and not a directory)")
        self.root = root
        self.on_error = on_error
        self.report = ParseReport()
        self._yaml_cache: dict[str, dict[str, Any]] = {}
        present = self.sensors()
        if not present:
            raise DatasetError(f"{root}: no sensor folders found (looked for {', '.join(SENSORS)})")
        self.t0_ns = self._auto_t0() if t0_ns is None else int(t0_ns)

    # -- discovery & metadata -----------------------------------------------------------------------
    def sensors(self) -> list[str]:
        """The sensor folders present (those with a data.csv)."""
        return [s for s in SENSORS if (self.root / s / "data.csv").is_file()]

    def has(self, sensor: str) -> bool:
        return (self.root / sensor / "data.csv").is_file()

    def sensor_yaml(self, sensor: str) -> dict[str, Any]:
        """A sensor's sensor.yaml as a dict (empty if the file is absent)."""
        if sensor in ("state_groundtruth_estimate0",):
            raise DatasetError("EurocReader never opens ground truth; use skytwin.io.truth.TruthReader")
        if sensor not in self._yaml_cache:
            path = self.root / sensor / "sensor.yaml"
            if path.is_file():
                self._yaml_cache[sensor] = read_yaml(path)
                warn_missing_keys(path, sensor, self._yaml_cache[sensor])
            else:
                warn_missing_sensor_yaml(path, sensor, (self.root / sensor / "data.csv").is_file())
                self._yaml_cache[sensor] = {}
        return self._yaml_cache[sensor]

    def _first_ns(self, sensor: str) -> int | None:
        for _number, parts in iter_rows(self.root / sensor / "data.csv"):
            try:
                return int(parts[0])
            except ValueError:
                continue
        return None

    def _auto_t0(self) -> int:
        firsts = [ns for ns in (self._first_ns(s) for s in self.sensors()) if ns is not None]
        if not firsts:
            return 0
        earliest = min(firsts)
        return earliest if earliest > ABSOLUTE_EPOCH_NS else 0

    def _t(self, ns: int) -> float:
        return (int(ns) - self.t0_ns) / 1e9  # correctly rounded: 15000000000 ns → 15.0 exactly

    def T_BS(self, sensor: str) -> np.ndarray:
        """A sensor's extrinsic (p_body = T_BS · p_sensor); identity if its sensor.yaml has none."""
        data = self.sensor_yaml(sensor)
        if "T_BS" not in data:
            return np.eye(4)
        return transform_from_yaml(data["T_BS"], f"{self.root / sensor / 'sensor.yaml'}")

    def intrinsics(self, sensor: str = "cam0") -> Intrinsics:
        """Pinhole intrinsics from `intrinsics: [fx, fy, cx, cy]` and `resolution: [w, h]`."""
        data = self.sensor_yaml(sensor)
        source = self.root / sensor / "sensor.yaml"
        try:
            fx, fy, cx, cy = (float(v) for v in data["intrinsics"])
            width, height = (int(v) for v in data["resolution"])
        except (KeyError, TypeError, ValueError) as error:
            raise DatasetError(f"{source}: needs intrinsics [fx, fy, cx, cy] and resolution [w, h] ({error})") from None
        model = str(data.get("distortion_model", "none")).lower()
        if model not in _DISTORTION_ALIASES:
            raise DatasetError(f"{source}: distortion_model {model!r} is not supported (radial-tangential or none)")
        try:
            coeffs = tuple(float(c) for c in data.get("distortion_coefficients", []) or [])
        except (TypeError, ValueError) as error:
            raise DatasetError(f"{source}: distortion_coefficients must be a list of numbers ({error})") from None
        model = _DISTORTION_ALIASES[model]
        if model == "radtan" and not any(coeffs):
            model, coeffs = "none", ()
        try:
            return Intrinsics(fx, fy, cx, cy, width, height, model, coeffs)
        except CheckError as error:
            raise DatasetError(f"{source}: {error}") from None

    def rate_hz(self, sensor: str) -> float | None:
        value = self.sensor_yaml(sensor).get("rate_hz")
        return None if value is None else self._number(sensor, "rate_hz", value, positive=True)

    @property
    def depth_scale(self) -> float:
        """depth0's units per metre (1000 if not stated, the RealSense convention)."""
        return self._number("depth0", "depth_scale", self.sensor_yaml("depth0").get("depth_scale", 1000.0), True)

    @property
    def origin(self) -> dict[str, float] | None:
        """gps0's ENU origin {latitude, longitude, altitude}, or None."""
        value = self.sensor_yaml("gps0").get("origin") if self.has("gps0") else None
        if value is None:
            return None
        try:
            out = {k: float(value[k]) for k in ("latitude", "longitude", "altitude")}
        except (KeyError, TypeError, ValueError) as error:
            raise DatasetError(f"{self.root / 'gps0' / 'sensor.yaml'}: malformed origin ({error})") from None
        if not (np.isfinite(list(out.values())).all() and -90 <= out["latitude"] <= 90
                and -180 <= out["longitude"] <= 180):
            raise DatasetError(f"{self.root / 'gps0' / 'sensor.yaml'}: implausible origin {out}")
        return out

    @property
    def gps_latency_s(self) -> float:
        """gps0's delivery latency [s] after a fix's time of validity (0 if not stated)."""
        if not self.has("gps0"):
            return 0.0
        return self._number("gps0", "latency_s", self.sensor_yaml("gps0").get("latency_s", 0.0))

    @property
    def timeshift_cam_imu(self) -> float:
        """cam0's Kalibr `timeshift_cam_imu` [s] (t_imu = t_cam + shift; 0 if not stated). `frames` applies it,
        so frame times are on the IMU's clock."""
        if not self.has("cam0"):
            return 0.0
        value = self.sensor_yaml("cam0").get("timeshift_cam_imu", 0.0)
        try:
            shift = float(value)
        except (TypeError, ValueError):
            shift = float("nan")
        if not abs(shift) <= 0.5:
            raise DatasetError(f"{self.root / 'cam0' / 'sensor.yaml'}: timeshift_cam_imu {value!r} is not a time "
                               "offset within ±0.5 s")
        return shift

    def _number(self, sensor: str, key: str, value: Any, positive: bool = False) -> float:
        """A finite number from a sensor.yaml (> 0 if `positive`); DatasetError naming the file and key."""
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = float("nan")
        if not np.isfinite(number) or number < 0 or (positive and number == 0):
            raise DatasetError(f"{self.root / sensor / 'sensor.yaml'}: {key} {value!r} is not a "
                               f"{'positive' if positive else 'non-negative'} finite number")
        return number

    # -- streams ------------------------------------------------------------------------------------
    def _rows(self, sensor: str, columns: int, int_columns=(0,)) -> Iterator[tuple[int, list]]:
        path = self.root / sensor / "data.csv"
        if not path.is_file():
            raise DatasetError(f"{self.root}: has no {sensor}/data.csv")
        yield from checked_rows(path, parse_numeric_rows(path, columns, int_columns, on_error=self.on_error,
                                                         report=self.report), self.report)

    def _checked(self, sensor: str, number: int, make):
        try:
            return make()
        except (CheckError, ValueError) as error:
            if self.on_error == "skip":
                self.report.skipped.append((str(self.root / sensor / "data.csv"), number, str(error)))
                return None
            raise DatasetError(f"{self.root / sensor / 'data.csv'}:{number}: {error}") from None

    def imu(self) -> list[ImuSample]:
        """imu0: EuRoC columns ns, gyro xyz [rad/s], accel xyz [m/s²] (sensor frame = body here)."""
        out = []
        for number, v in self._rows("imu0", 7):
            s = self._checked("imu0", number, lambda v=v: ImuSample(self._t(v[0]), v[1:4], v[4:7]))
            if s is not None:
                out.append(s)
        return out

    def gps(self) -> list[GpsFix]:
        """gps0 fixes at their time of validity (see `gps_latency_s`)."""
        out = []
        for number, v in self._rows("gps0", 9, int_columns=(0, 7, 8)):
            def make(v=v, number=number):
                if not (-90 <= v[1] <= 90 and -180 <= v[2] <= 180) or v[4] < 0 or v[5] < 0:
                    raise ValueError(f"implausible fix lat {v[1]} lon {v[2]} eph {v[4]} epv {v[5]}")
                return GpsFix(self._t(v[0]), v[1], v[2], v[3], v[4], v[5], v[6], int(v[7]), int(v[8]))
            fix = self._checked("gps0", number, make)
            if fix is not None:
                out.append(fix)
        return out

    def mag(self) -> list[MagSample]:
        return [MagSample(self._t(v[0]), v[1:4]) for _n, v in self._rows("mag0", 4)]

    def baro(self) -> list[BaroSample]:
        return [BaroSample(self._t(v[0]), v[1], v[2] if len(v) > 2 else 15.0) for _n, v in self._rows("baro0", 2)]

    def setpoints(self) -> list[Setpoint]:
        """setpoint0: position [m], velocity [m/s] (world ENU) and yaw [rad]."""
        out = []
        for number, v in self._rows("setpoint0", 8):
            sp = self._checked("setpoint0", number, lambda v=v: Setpoint(self._t(v[0]), v[1:4], v[4:7], v[7]))
            if sp is not None:
                out.append(sp)
        return out

    def actuators(self) -> list[ActuatorCommand]:
        out = []
        for number, v in self._rows("actuator0", 5):
            cmd = self._checked("actuator0", number, lambda v=v: ActuatorCommand(self._t(v[0]), v[1:5]))
            if cmd is not None:
                out.append(cmd)
        return out

    def frame_index(self, sensor: str = "cam0") -> list[tuple[int, str]]:
        """(timestamp ns, file name) of every image listed in a camera's data.csv."""
        path = self.root / sensor / "data.csv"
        if not path.is_file():
            return []
        def parsed() -> Iterator[tuple[int, list]]:
            for number, parts in iter_rows(path):
                if len(parts) < 2:
                    if self.on_error == "skip":
                        self.report.skipped.append((str(path), number, "expected timestamp,filename"))
                        continue
                    raise DatasetError(f"{path}:{number}: expected '#timestamp [ns],filename', "
                                       f"got {','.join(parts)!r}")
                try:
                    yield number, [int(parts[0]), parts[1]]
                except ValueError:
                    if self.on_error == "skip":
                        self.report.skipped.append((str(path), number, f"bad timestamp {parts[0]!r}"))
                        continue
                    raise DatasetError(f"{path}:{number}: cannot parse timestamp {parts[0]!r}") from None

        return [(v[0], v[1]) for _number, v in checked_rows(path, parsed(), self.report)]

    def _read_image(self, sensor: str, name: str) -> np.ndarray:
        path = self.root / sensor / "data" / name
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise DatasetError(f"{path}: missing or not a readable image (listed in {self.root / sensor / 'data.csv'})")
        return image

    def frames(self, tolerance_s: float = 0.005) -> Iterator[RgbdFrame]:
        """Lazy RgbdFrames from cam0 with depth0 matched by timestamp (nearest within `tolerance_s`), at their
        stamps on the IMU's clock (`timeshift_cam_imu` applied).

        Grey images are expanded to 3 channels; without depth0 (or an unmatched frame) depth is all
        zeros (= invalid). Depth PNGs must be 16-bit.
        """
        if not self.has("cam0"):
            raise DatasetError(f"{self.root}: has no cam0/data.csv")
        intrinsics = self.intrinsics("cam0")
        shift = self.timeshift_cam_imu
        depth_index = self.frame_index("depth0")
        depth_ns = np.array([ns for ns, _ in depth_index], dtype=np.int64)
        scale = self.depth_scale if depth_index else 1000.0
        for ns, name in self.frame_index("cam0"):
            image = self._read_image("cam0", name)
            if image.ndim == 2:
                rgb = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
            else:
                rgb = cv2.cvtColor(image[:, :, :3], cv2.COLOR_BGR2RGB)
            if rgb.dtype != np.uint8:
                raise DatasetError(f"{self.root / 'cam0' / 'data' / name}: expected 8-bit colour, got {rgb.dtype}")
            depth = None
            if len(depth_ns):
                i = int(np.argmin(np.abs(depth_ns - ns)))
                if abs(int(depth_ns[i]) - ns) <= tolerance_s * 1e9:
                    depth = self._read_image("depth0", depth_index[i][1])
                    if depth.dtype != np.uint16 or depth.ndim != 2:
                        raise DatasetError(f"{self.root / 'depth0' / 'data' / depth_index[i][1]}: expected a "
                                           f"16-bit single-channel depth PNG, got {depth.dtype} {list(depth.shape)}")
            if depth is None:
                depth = np.zeros(rgb.shape[:2], dtype=np.uint16)
            try:
                yield RgbdFrame(self._t(ns) + shift if shift else self._t(ns), rgb, depth, intrinsics, scale)
            except CheckError as error:
                raise DatasetError(f"{self.root / 'cam0' / 'data' / name}: {error}") from None

    def stream(self, order: str = "validity", include: tuple[str, ...] | None = None) -> Iterator[Any]:
        """Every measurement merged in time order (stable; at equal times in STREAM_ORDER: IMU first).

        order="validity": by each sample's own t. order="arrival": GPS fixes are placed at
        t + gps_latency_s (when a live system would receive them; the fix's t is unchanged).
        `include` restricts the sensors (default: all present; depth0 rides along inside cam0 frames).
        """
        if order not in ("validity", "arrival"):
            raise DatasetError(f"stream order must be 'validity' or 'arrival', got {order!r}")
        wanted = include or self.sensors()
        chosen = [s for s in STREAM_ORDER if s in wanted and self.has(s)]
        loaders = {"imu0": self.imu, "gps0": self.gps, "mag0": self.mag, "baro0": self.baro,
                   "setpoint0": self.setpoints, "actuator0": self.actuators}
        iterators = []
        for rank, sensor in enumerate(chosen):
            if sensor == "cam0":
                source: Iterator[Any] = self.frames()
            else:
                source = iter(loaders[sensor]())
            delay = self.gps_latency_s if (sensor == "gps0" and order == "arrival") else 0.0
            iterators.append(_keyed(source, delay, rank))
        for _key, _rank, item in heapq.merge(*iterators, key=lambda x: (x[0], x[1])):
            yield item
