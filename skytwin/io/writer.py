"""Dataset writer: the EuRoC/ASL `mav0/` layout plus `tum/` lists, exactly as docs/DESIGN.md's contracts say.

    OUT/mav0/cam0/{data.csv, sensor.yaml, data/<ns>.png}        RGB (8-bit, 3 channels)
    OUT/mav0/depth0/{data.csv, sensor.yaml, data/<ns>.png}      16-bit depth, depth_scale 1000/m, 0 invalid
    OUT/mav0/imu0/{data.csv, sensor.yaml}                       Kalibr noise keys
    OUT/mav0/gps0/{data.csv, sensor.yaml, faults.csv}           origin, latency_s; faults = evaluation truth
    OUT/mav0/cam0/faults.csv                                    camera faults (evaluation truth; not in older data)
    OUT/mav0/mag0, baro0, setpoint0, actuator0/{data.csv, sensor.yaml}
    OUT/mav0/state_groundtruth_estimate0/{data.csv, sensor.yaml} body pose in world ENU (truth)
    OUT/truth/params.yaml, OUT/truth/scenario.yaml             what the twin does not know (truth)
    OUT/truth/calibration.yaml, OUT/truth/wind.csv             the true calibration, the wind met (truth;
                                                               not written for the older, idealised data)
    OUT/tum/{rgb.txt, depth.txt, groundtruth.txt, associations.txt, orbslam3_rgbd.yaml, kalibr_imu.yaml}

t = 0 is the scenario start; EuRoC timestamps are integer ns, TUM ones the same instants in seconds.
`tum/groundtruth.txt` is the colour camera's pose (T_world_cam = T_world_body · T_BS); the TUM lists
point at the mav0 images (`../mav0/cam0/data/<ns>.png`), no second copy. Without images (`images=False`)
there is no tum/groundtruth.txt either: the body's truth stays in state_groundtruth_estimate0.

Atomic: everything goes into a hidden temp dir beside the target (`.NAME.partial-XXXX`), renamed to
OUT only when complete. An existing OUT is refused unless `force`. Any OSError (full disk,
unwritable path) becomes a DatasetError and the temp dir is removed, so nothing that looks complete
is left behind. PNGs are encoded in a thread pool (cv2 releases the GIL).
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.errors import DatasetError
from skytwin.core.measurements import (
    ActuatorCommand,
    BaroSample,
    BodyState,
    GpsFix,
    ImuSample,
    Intrinsics,
    MagSample,
    RgbdFrame,
    Setpoint,
)
from skytwin.core.scenario import GpsFaultConfig, Origin, Scenario
from skytwin.io.csvio import csv_row, fmt, ns_to_tum, seconds_to_ns
from skytwin.io.marker import check_replaceable, umask_mode, write_marker
from skytwin.io.png import EncoderPool, encode_depth, encode_rgb
from skytwin.io.sensor_yaml import dump_yaml, transform_to_yaml

DEPTH_SCALE = 1000  # units per metre, RealSense-native

IMU_HEADER = ("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
              "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]")
GPS_HEADER = ("#timestamp [ns],latitude [deg],longitude [deg],altitude [m],eph [m],epv [m],hdop,num_sats,"
              "fix_type")
GT_HEADER = ("#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z [],"
             "v_RS_R_x [m s^-1],v_RS_R_y [m s^-1],v_RS_R_z [m s^-1],b_w_RS_S_x [rad s^-1],b_w_RS_S_y [rad s^-1],"
             "b_w_RS_S_z [rad s^-1],b_a_RS_S_x [m s^-2],b_a_RS_S_y [m s^-2],b_a_RS_S_z [m s^-2]")
CAM_HEADER = "#timestamp [ns],filename"
MAG_HEADER = "#timestamp [ns],m_x [uT],m_y [uT],m_z [uT]"
BARO_HEADER = "#timestamp [ns],pressure [Pa],temperature [degC]"
SETPOINT_HEADER = "#timestamp [ns],p_x [m],p_y [m],p_z [m],v_x [m s^-1],v_y [m s^-1],v_z [m s^-1],yaw [rad]"
ACTUATOR_HEADER = "#timestamp [ns],u1,u2,u3,u4"
FAULTS_HEADER = "#t_start [s],t_end [s],kind,axis,magnitude"
CAMERA_FAULTS_HEADER = "#t_start [s],t_end [s],kind,magnitude"
WIND_HEADER = "#timestamp [ns],w_x [m s^-1],w_y [m s^-1],w_z [m s^-1]"


@dataclass(frozen=True)
class DatasetMeta:
    """Everything the sensor.yaml files and the TUM set need besides the samples themselves.

    `T_body_camera` is cam0's (and depth0's) T_BS: p_body = T_BS · p_optical. `imu_noise` holds the
    Kalibr keys (gyroscope_noise_density, gyroscope_random_walk, accelerometer_noise_density,
    accelerometer_random_walk). `truth_params` and `scenario` go under truth/ (evaluation only).

    With a calibration that is not perfect, `T_body_camera` is the written mount and `T_body_camera_true`
    the true one (the TUM ground truth is the true camera's pose); `camera_extra` / `imu_extra` add written
    keys to cam0+depth0 / imu0's sensor.yaml, `calibration_truth` is truth/calibration.yaml and `wind` asks
    for truth/wind.csv; `camera_faults` asks for mav0/cam0/faults.csv (evaluation truth).
    """

    origin: Origin
    imu_rate_hz: float
    imu_noise: dict[str, float]
    gps_rate_hz: float = 1.0
    gps_latency_s: float = 0.0
    gps_faults: Sequence[GpsFaultConfig] = ()
    intrinsics: Intrinsics | None = None
    T_body_camera: np.ndarray = field(default_factory=lambda: np.eye(4))
    camera_rate_hz: float = 20.0
    depth_baseline_m: float = 0.050
    depth_max_m: float = 10.0
    mag_rate_hz: float = 50.0
    baro_rate_hz: float = 50.0
    truth_params: dict[str, Any] | None = None
    scenario: dict[str, Any] | None = None
    extra_sensor_info: dict[str, dict[str, Any]] = field(default_factory=dict)
    T_body_camera_true: np.ndarray | None = None
    camera_extra: dict[str, Any] = field(default_factory=dict)
    imu_extra: dict[str, Any] = field(default_factory=dict)
    calibration_truth: dict[str, Any] | None = None
    wind: bool = False
    #: `mav0/cam0/faults.csv` rows (CameraFaultConfig); None = no such file (the older data)
    camera_faults: Sequence[Any] | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario, imu_noise: dict[str, float], intrinsics: Intrinsics | None,
                      T_body_camera: np.ndarray, truth_params: dict[str, Any] | None = None) -> DatasetMeta:
        return cls(
            origin=scenario.origin, imu_rate_hz=float(scenario.imu.rate_hz), imu_noise=dict(imu_noise),
            gps_rate_hz=scenario.gps.rate_hz, gps_latency_s=scenario.gps.latency_s,
            gps_faults=tuple(scenario.gps.faults), intrinsics=intrinsics, T_body_camera=np.asarray(T_body_camera),
            camera_rate_hz=scenario.camera.rate_hz, mag_rate_hz=scenario.mag.rate_hz,
            baro_rate_hz=scenario.baro.rate_hz, truth_params=truth_params,
            scenario=scenario.truth_dump(),
            extra_sensor_info={
                "mag0": {"field_model": {"declination_deg": scenario.mag.declination_deg,
                                         "inclination_deg": scenario.mag.inclination_deg,
                                         "intensity_uT": scenario.mag.intensity_uT},
                         "noise_uT": scenario.mag.noise_uT},
                "baro0": {"noise_pa": scenario.baro.noise_pa, "reference_altitude_m": scenario.origin.altitude},
            },
        )


@dataclass
class WriterStats:
    """Counts per stream and the cost split: encode/disk are summed over threads (core-seconds)."""

    counts: dict[str, int] = field(default_factory=dict)
    encode_s: float = 0.0
    disk_s: float = 0.0
    finalize_s: float = 0.0
    bytes_images: int = 0


def _write_bytes(path: Path, data: bytes) -> None:
    """Write one file (the single funnel for image bytes, so tests can simulate a full disk)."""
    with open(path, "wb") as handle:
        handle.write(data)


class _Table:
    """One incrementally written CSV with strictly increasing timestamps."""

    def __init__(self, path: Path, header: str, name: str) -> None:
        self.path = path
        self.name = name
        self._handle: IO[str] | None = open(path, "w", encoding="utf-8", newline="\n", buffering=1 << 16)
        self._handle.write(header + "\n")
        self._last_ns: int | None = None
        self.count = 0

    def row(self, ns: int, values: Sequence[object]) -> None:
        if self._last_ns is not None and ns <= self._last_ns:
            raise DatasetError(f"{self.name}: timestamps must increase, got {ns} ns after {self._last_ns} ns")
        self._last_ns = ns
        assert self._handle is not None
        self._handle.write(csv_row([ns, *values]))
        self.count += 1

    def text_row(self, ns: int, line: str) -> None:
        """A pre-formatted line (space-separated tables such as TUM's), same timestamp rule."""
        if self._last_ns is not None and ns <= self._last_ns:
            raise DatasetError(f"{self.name}: timestamps must increase, got {ns} ns after {self._last_ns} ns")
        self._last_ns = ns
        assert self._handle is not None
        self._handle.write(line + "\n")
        self.count += 1

    def close(self) -> None:
        if self._handle is not None:
            handle, self._handle = self._handle, None
            handle.close()


def _as_dataset_error(error: OSError, where: str) -> DatasetError:
    reason = "disk full" if error.errno in (errno.ENOSPC, errno.EDQUOT) else (error.strerror or str(error))
    return DatasetError(f"{where}: {reason} (errno {error.errno}); nothing was left at the target")


class DatasetWriter:
    """Write one dataset atomically. Use as a context manager; normal exit commits, an exception aborts.

    >>> # with DatasetWriter("out/run", meta) as w: w.imu(sample); w.frame(rgbd); ...
    """

    def __init__(self, out_dir: str | Path, meta: DatasetMeta, force: bool = False, encode_workers: int = 2,
                 images: bool = True) -> None:
        self.out_dir = Path(out_dir).absolute()
        self.meta = meta
        #: write the camera's PNGs (False: `frame` records nothing; cam0/depth0 keep only their sensor.yaml, and
        #: tum/ only kalibr_imu.yaml)
        self.images = images
        self.force = force
        self.stats = WriterStats()
        if self.out_dir.exists() and not force:
            raise DatasetError(f"{self.out_dir}: already exists; pass force=True (--force) to replace it")
        check_replaceable(self.out_dir)
        parent = self.out_dir.parent
        if not parent.is_dir():
            raise DatasetError(f"{self.out_dir}: parent directory {parent} does not exist or is not a directory")
        try:
            self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.out_dir.name}.partial-", dir=parent))
        except OSError as error:
            raise _as_dataset_error(error, f"{self.out_dir}: cannot create a temp dir in {parent}") from None
        try:
            os.chmod(self._tmp, umask_mode())  # mkdtemp's 0700 is for secrets; a dataset follows the umask
            write_marker(self._tmp, "dataset")  # first, so even a partial folder says who made it
        except OSError as error:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise _as_dataset_error(error, f"{self.out_dir}: cannot set up {self._tmp}") from None
        except DatasetError:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        self._tables: dict[str, _Table] = {}
        self._frames: list[int] = []
        self._committed = False
        self._closed = False
        self._pool = EncoderPool(encode_workers)
        try:
            self._open_tables()
        except OSError as error:
            self.abort()
            raise _as_dataset_error(error, f"{self.out_dir}: cannot write") from None

    # -- set-up -------------------------------------------------------------------------------------
    def _open_tables(self) -> None:
        mav = self._tmp / "mav0"
        specs = {
            "imu0": IMU_HEADER, "gps0": GPS_HEADER, "mag0": MAG_HEADER, "baro0": BARO_HEADER,
            "setpoint0": SETPOINT_HEADER, "actuator0": ACTUATOR_HEADER, "state_groundtruth_estimate0": GT_HEADER,
        }
        if self.meta.intrinsics is not None and self.images:
            specs["cam0"] = CAM_HEADER
            specs["depth0"] = CAM_HEADER
            (mav / "cam0" / "data").mkdir(parents=True)
            (mav / "depth0" / "data").mkdir(parents=True)
        for name, header in specs.items():
            (mav / name).mkdir(parents=True, exist_ok=True)
            self._tables[name] = _Table(mav / name / "data.csv", header, name)
        (self._tmp / "tum").mkdir()
        (self._tmp / "truth").mkdir()
        if self.meta.wind:
            self._tables["wind"] = _Table(self._tmp / "truth" / "wind.csv", WIND_HEADER, "truth/wind.csv")
        if self.images:  # the camera's pose is for TUM RGB-D tools, which need the images beside it
            self._tables["tum_gt"] = _Table(self._tmp / "tum" / "groundtruth.txt",
                                            "# colour camera (cam0 optical) pose in world ENU, TUM convention\n"
                                            "# timestamp tx ty tz qx qy qz qw", "tum/groundtruth.txt")

    def _guard(self, fn, *args) -> None:
        if self._closed:
            raise DatasetError(f"{self.out_dir}: writer is already closed")
        try:
            fn(*args)
        except OSError as error:
            self.abort()
            raise _as_dataset_error(error, f"{self.out_dir}: writing failed") from None
        except BaseException:
            self.abort()
            raise

    # -- samples ------------------------------------------------------------------------------------
    def imu(self, sample: ImuSample) -> None:
        """imu0: gyro [rad/s] then accel [m/s²], body FLU."""
        self._guard(lambda: self._tables["imu0"].row(seconds_to_ns(sample.t), [*sample.gyro_rad_s,
                                                                              *sample.accel_m_s2]))

    def gps(self, fix: GpsFix) -> None:
        """gps0: one fix at its time of validity."""
        values = [fix.latitude_deg, fix.longitude_deg, fix.altitude_m, fix.eph_m, fix.epv_m, fix.hdop,
                  int(fix.num_sats), int(fix.fix_type)]
        self._guard(lambda: self._tables["gps0"].row(seconds_to_ns(fix.t), values))

    def wind(self, t: float, wind_world: np.ndarray) -> None:
        """truth/wind.csv: the wind the vehicle met [m/s, ENU] (only when the meta asks for it)."""
        if "wind" in self._tables:
            self._guard(lambda: self._tables["wind"].row(seconds_to_ns(t), [float(v) for v in wind_world]))

    def mag(self, sample: MagSample) -> None:
        self._guard(lambda: self._tables["mag0"].row(seconds_to_ns(sample.t), list(sample.field_uT)))

    def baro(self, sample: BaroSample) -> None:
        self._guard(lambda: self._tables["baro0"].row(seconds_to_ns(sample.t),
                                                      [sample.pressure_pa, sample.temperature_c]))

    def setpoint(self, sp: Setpoint) -> None:
        self._guard(lambda: self._tables["setpoint0"].row(seconds_to_ns(sp.t), [*sp.position_world,
                                                                               *sp.velocity_world, sp.yaw_rad]))

    def actuator(self, cmd: ActuatorCommand) -> None:
        self._guard(lambda: self._tables["actuator0"].row(seconds_to_ns(cmd.t), list(cmd.u)))

    def groundtruth(self, state: BodyState, bias_gyro: np.ndarray | None = None,
                    bias_accel: np.ndarray | None = None) -> None:
        """state_groundtruth_estimate0 (body in world ENU, with the IMU's true biases) and the TUM
        groundtruth.txt of the colour camera at the same instant."""
        bw = np.zeros(3) if bias_gyro is None else np.asarray(bias_gyro, float)
        ba = np.zeros(3) if bias_accel is None else np.asarray(bias_accel, float)
        self.groundtruth_rows(np.array([state.t]), state.position_world[None], state.quat_wxyz[None],
                              state.velocity_world[None], bw[None], ba[None])

    def imu_rows(self, t: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray) -> None:
        """imu0 rows for N samples at once (t (N) [s], gyro and accel N×3, body FLU)."""

        def write() -> None:
            table = self._tables["imu0"]
            for ti, g, a in zip(np.asarray(t).tolist(), np.asarray(gyro_rad_s).tolist(),
                                np.asarray(accel_m_s2).tolist(), strict=True):
                table.row(seconds_to_ns(ti), [*g, *a])

        self._guard(write)

    def groundtruth_rows(self, t: np.ndarray, position_world: np.ndarray, quat_wxyz: np.ndarray,
                         velocity_world: np.ndarray, bias_gyro: np.ndarray, bias_accel: np.ndarray) -> None:
        """`groundtruth` for N states at once (arrays N×…; the camera poses are computed vectorised)."""
        t = np.asarray(t, dtype=float)
        p = np.asarray(position_world, dtype=float)
        q = np.asarray(quat_wxyz, dtype=float)
        R_wb = Rotation.from_quat(q[:, [1, 2, 3, 0]])
        T_bc = self.meta.T_body_camera if self.meta.T_body_camera_true is None else self.meta.T_body_camera_true
        R_bc = Rotation.from_matrix(T_bc[:3, :3])
        p_c = p + R_wb.apply(T_bc[:3, 3])
        q_c = (R_wb * R_bc).as_quat()  # xyzw
        q_c[q_c[:, 3] < 0] *= -1.0

        def write() -> None:
            gt, tum = self._tables["state_groundtruth_estimate0"], self._tables.get("tum_gt")
            rows = zip(t.tolist(), p.tolist(), q.tolist(), np.asarray(velocity_world).tolist(),
                       np.asarray(bias_gyro).tolist(), np.asarray(bias_accel).tolist(), p_c.tolist(), q_c.tolist(),
                       strict=True)
            for ti, pi, qi, vi, bw, ba, pc, qc in rows:
                ns = seconds_to_ns(ti)
                gt.row(ns, [*pi, *qi, *vi, *bw, *ba])
                if tum is not None:
                    tum.text_row(ns, " ".join([ns_to_tum(ns), *(fmt(v) for v in pc), *(fmt(v) for v in qc)]))

        self._guard(write)

    def frame(self, frame: RgbdFrame) -> None:
        """cam0 + depth0 at `frame.t` (same file name <ns>.png in both); encoded in the pool."""
        if self.meta.intrinsics is None:
            raise DatasetError("DatasetWriter.frame: the meta has no camera intrinsics, so no cam0/depth0")
        if frame.depth_scale != DEPTH_SCALE:
            raise DatasetError(f"DatasetWriter.frame: depth_scale must be {DEPTH_SCALE:g}, got {frame.depth_scale}")
        if not self.images:
            return
        ns = seconds_to_ns(frame.t)
        name = f"{ns}.png"
        # copies: the encoder threads must not see a caller reuse or modify the arrays (~0.2 ms a frame)
        rgb, depth = np.array(frame.rgb, order="C", copy=True), np.array(frame.depth, order="C", copy=True)

        def write() -> None:
            self._tables["cam0"].row(ns, [name])
            self._tables["depth0"].row(ns, [name])
            self._frames.append(ns)
            self._pool.submit(self._encode_and_write, rgb, self._tmp / "mav0" / "cam0" / "data" / name, encode_rgb)
            self._pool.submit(self._encode_and_write, depth, self._tmp / "mav0" / "depth0" / "data" / name,
                              encode_depth)

        self._guard(write)

    def _encode_and_write(self, image: np.ndarray, path: Path, encoder) -> None:
        t0 = time.perf_counter()
        data = encoder(image)
        t1 = time.perf_counter()
        _write_bytes(path, data)
        t2 = time.perf_counter()
        self.stats.encode_s += t1 - t0  # float += under the GIL: close enough for a cost split
        self.stats.disk_s += t2 - t1
        self.stats.bytes_images += len(data)

    # -- commit / abort -----------------------------------------------------------------------------
    def close(self) -> Path:
        """Finish every file, then rename the temp dir to the target. Returns the target path."""
        if self._closed:
            raise DatasetError(f"{self.out_dir}: writer is already closed")
        t0 = time.perf_counter()
        try:
            self._pool.drain()
            for table in self._tables.values():
                table.close()
            self.stats.counts = {name: table.count for name, table in self._tables.items()}
            self._write_metadata()
            self._commit()
        except OSError as error:
            self.abort()
            raise _as_dataset_error(error, f"{self.out_dir}: finishing failed") from None
        except BaseException:
            self.abort()
            raise
        self._closed = True
        self._pool.close()
        self.stats.finalize_s = time.perf_counter() - t0
        return self.out_dir

    def abort(self) -> None:
        """Drop everything written so far (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._pool.close()
        for table in self._tables.values():
            try:
                table.close()
            except OSError:
                pass
        shutil.rmtree(self._tmp, ignore_errors=True)

    def _commit(self) -> None:
        old = None
        if self.out_dir.exists() or self.out_dir.is_symlink():
            if not self.force:
                raise DatasetError(f"{self.out_dir}: appeared while writing; not replacing it without force")
            check_replaceable(self.out_dir)
            old = Path(tempfile.mkdtemp(prefix=f".{self.out_dir.name}.old-", dir=self.out_dir.parent))
            os.rename(self.out_dir, old / "previous")
        os.rename(self._tmp, self.out_dir)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    # -- metadata files -----------------------------------------------------------------------------
    def _write_text(self, relative: str, text: str) -> None:
        path = self._tmp / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(text)

    def _write_metadata(self) -> None:
        from skytwin.io.tum_set import orbslam3_rgbd_settings, tum_lists  # same package; keeps this file short

        m = self.meta
        identity = transform_to_yaml(np.eye(4))
        self._write_text("mav0/imu0/sensor.yaml", dump_yaml({
            "sensor_type": "imu", "comment": "body FLU = IMU frame; Kalibr continuous-time noise figures",
            "T_BS": identity, "rate_hz": float(m.imu_rate_hz), **{k: float(v) for k, v in m.imu_noise.items()},
            **m.imu_extra,
        }))
        self._write_text("mav0/gps0/sensor.yaml", dump_yaml({
            "sensor_type": "gnss", "comment": "fix time of validity; delivered latency_s later; eph/epv 1-sigma "
            "per axis [m]", "T_BS": identity, "rate_hz": float(m.gps_rate_hz),
            "origin": {"latitude": float(m.origin.latitude), "longitude": float(m.origin.longitude),
                       "altitude": float(m.origin.altitude)},
            "latency_s": float(m.gps_latency_s),
        }))
        faults = "".join(f"{fmt(f.t_start_s)},{fmt(f.t_end_s)},{f.kind},{f.axis},{fmt(f.magnitude)}\n"
                         for f in m.gps_faults)
        self._write_text("mav0/gps0/faults.csv", FAULTS_HEADER + "\n" + faults)
        for name, rate, comment in (("mag0", m.mag_rate_hz, "magnetic field [uT], body FLU"),
                                    ("baro0", m.baro_rate_hz, "static pressure [Pa]")):
            self._write_text(f"mav0/{name}/sensor.yaml", dump_yaml({
                "sensor_type": "magnetometer" if name == "mag0" else "barometer", "comment": comment,
                "T_BS": identity, "rate_hz": float(rate), **m.extra_sensor_info.get(name, {}),
            }))
        self._write_text("mav0/setpoint0/sensor.yaml", dump_yaml({
            "sensor_type": "setpoint", "comment": "controller reference: position/velocity world ENU, ENU yaw"}))
        self._write_text("mav0/actuator0/sensor.yaml", dump_yaml({
            "sensor_type": "actuator", "comment": "normalised rotor commands u1..u4 in [0, 1]"}))
        self._write_text("mav0/state_groundtruth_estimate0/sensor.yaml", dump_yaml({
            "sensor_type": "visual-inertial", "comment": "simulator truth: body (IMU) pose in world ENU, true IMU "
            "biases; evaluation only", "T_BS": identity}))
        if m.intrinsics is not None:
            k = m.intrinsics
            camera = {
                "T_BS": transform_to_yaml(m.T_body_camera), "rate_hz": float(m.camera_rate_hz),
                "resolution": [int(k.width), int(k.height)], "camera_model": "pinhole",
                "intrinsics": k.as_list(), "distortion_model": k.distortion_model,
                "distortion_coefficients": [float(c) for c in k.distortion_coefficients] or [0.0, 0.0, 0.0, 0.0],
                **m.camera_extra,
            }
            self._write_text("mav0/cam0/sensor.yaml", dump_yaml({
                "sensor_type": "camera", "comment": "RGB, 8-bit PNG, optical frame", **camera}))
            if m.camera_faults is not None:
                self._write_text("mav0/cam0/faults.csv", CAMERA_FAULTS_HEADER + "\n" + "".join(
                    f"{fmt(f.t_start_s)},{fmt(f.t_end_s)},{f.kind},{fmt(f.magnitude)}\n" for f in m.camera_faults))
            self._write_text("mav0/depth0/sensor.yaml", dump_yaml({
                "sensor_type": "depth", "comment": "16-bit PNG aligned to cam0; value / depth_scale = metres; "
                "0 = invalid", **camera, "depth_scale": DEPTH_SCALE, "max_range_m": float(m.depth_max_m)}))
            if self.images:
                for relative, text in tum_lists(self._frames, DEPTH_SCALE).items():
                    self._write_text(f"tum/{relative}", text)
                self._write_text("tum/orbslam3_rgbd.yaml", orbslam3_rgbd_settings(
                    k, m.camera_rate_hz, DEPTH_SCALE, m.depth_baseline_m, m.depth_max_m))
        self._write_text("tum/kalibr_imu.yaml", dump_yaml({
            "rostopic": "/imu0", "update_rate": float(m.imu_rate_hz),
            **{k: float(v) for k, v in m.imu_noise.items()}}))
        self._write_text("truth/params.yaml", dump_yaml(
            {"comment": "the simulated vehicle's true parameters (evaluation only; the twin does not know them)",
             **(m.truth_params or {})}))
        if m.scenario is not None:
            self._write_text("truth/scenario.yaml", dump_yaml(m.scenario))
        if m.calibration_truth is not None:
            self._write_text("truth/calibration.yaml", dump_yaml(m.calibration_truth))
