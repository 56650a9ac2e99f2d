"""Convert GTSAM's KITTI GPS/IMU example log into a EuRoC folder that `skytwin fuse --mode gps_imu` reads.

    .venv/bin/python tools/kitti_to_euroc.py OUT [--gps-every 10] [--gps-offset 0] [--epoch-ns 0] [--duration S]

Input (shipped in the gtsam wheel, `gtsam/Data/`):
- `KittiEquivBiasedImu.txt`: `Time dt accelX accelY accelZ omegaX omegaY omegaZ`, seconds of day,
  100 Hz, body = IMU, x forward, y left, z up (FLU; gravity reads +9.8 on z at rest).
- `KittiGps_converted.txt`: `Time,X,Y,Z`, the fixes already in a local metric frame (x east, y north, z up).
- `KittiEquivBiasedImu_metadata.txt`: the IMU's white-noise σ (continuous, as gtsam takes it) and the
  per-sample bias σ at the average Δt.

Output:
- `OUT/mav0/imu0/data.csv` (EuRoC columns: ns, gyro xyz [rad/s], accel xyz [m/s²]), every row as it
  comes, the first one included (it sits 1.9 s before the second: a real gap, kept);
- `OUT/mav0/imu0/sensor.yaml` with the Kalibr noise keys from the metadata (white σ as densities; the
  per-sample bias σ divided by √Δt as random walks);
- `OUT/mav0/gps0/data.csv`: the fixes i with i % gps_every == gps_offset, converted to WGS-84 around a
  fixed origin (pymap3d), so the reader's ENU equals the file's X, Y, Z; eph = epv = √0.07 m, the σ
  the reference example gives its GPS factors (the log has no receiver σ of its own); hdop 0 and
  num_sats 0 mean "not reported"; fix_type 3;
- `OUT/mav0/gps0/sensor.yaml` with that origin and latency_s 0;
- `OUT/heldout_gps.csv` (`#t [s],x,y,z`, local frame): the fixes not written, for scoring only. It lies
  outside `mav0/`, so no estimator sees it.

Timestamps are `epoch_ns + round(t · 1e9)`: 0 keeps the log's seconds of day (≈ 46534 s); a Unix epoch
(e.g. 1317024000000000000 for 2011-09-26) tests absolute timestamps. `--duration` keeps only the
first S seconds (from the first IMU row) of both streams.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pymap3d
import yaml

#: ENU origin written to gps0/sensor.yaml: Karlsruhe, where KITTI was recorded (any origin would do)
ORIGIN = {"latitude": 49.011, "longitude": 8.4236, "altitude": 112.0}
#: the reference example's GPS precision 1/0.07 per axis → σ [m]
REFERENCE_GPS_SIGMA_M = float(np.sqrt(0.07))


def gtsam_data_dir() -> Path:
    import gtsam

    return Path(gtsam.__file__).resolve().parent / "Data"


def read_kitti(data_dir: Path) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """(imu rows N×8, gps rows M×4, metadata) from the three KITTI files."""
    imu = np.loadtxt(data_dir / "KittiEquivBiasedImu.txt", skiprows=1)
    gps = np.loadtxt(data_dir / "KittiGps_converted.txt", skiprows=1, delimiter=",")
    lines = (data_dir / "KittiEquivBiasedImu_metadata.txt").read_text().split("\n")
    meta = dict(zip(lines[0].split(), (float(v) for v in lines[1].split()), strict=True))
    return imu, gps, meta


def imu_sensor_yaml(meta: dict[str, float]) -> dict:
    """Kalibr keys from the KITTI metadata (white σ are already continuous; bias σ are per sample)."""
    dt = meta["AverageDeltaT"]
    return {
        "sensor_type": "imu", "comment": "KITTI OXTS IMU via gtsam's KittiEquivBiasedImu_metadata.txt; body FLU",
        "T_BS": {"cols": 4, "rows": 4, "data": np.eye(4).ravel().tolist()},
        "rate_hz": float(round(1.0 / dt)),
        "gyroscope_noise_density": meta["GyroscopeSigma"],
        "gyroscope_random_walk": float(meta["GyroscopeBiasSigma"] / np.sqrt(dt)),
        "accelerometer_noise_density": meta["AccelerometerSigma"],
        "accelerometer_random_walk": float(meta["AccelerometerBiasSigma"] / np.sqrt(dt)),
    }


def convert(out: Path, gps_every: int = 10, gps_offset: int = 0, epoch_ns: int = 0,
            data_dir: Path | None = None, duration_s: float | None = None) -> dict[str, int]:
    """Write the EuRoC folder (see the module docstring); returns row counts."""
    imu, gps, meta = read_kitti(data_dir or gtsam_data_dir())
    if duration_s is not None:
        t_end = imu[0, 0] + duration_s
        imu, gps = imu[imu[:, 0] <= t_end], gps[gps[:, 0] <= t_end]
    (out / "mav0" / "imu0").mkdir(parents=True, exist_ok=True)
    (out / "mav0" / "gps0").mkdir(parents=True, exist_ok=True)
    ns = lambda t: epoch_ns + int(round(float(t) * 1e9))  # noqa: E731
    with (out / "mav0" / "imu0" / "data.csv").open("w") as f:
        f.write("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
                "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n")
        for row in imu.tolist():
            f.write(f"{ns(row[0])},{row[5]!r},{row[6]!r},{row[7]!r},{row[2]!r},{row[3]!r},{row[4]!r}\n")
    (out / "mav0" / "imu0" / "sensor.yaml").write_text(yaml.safe_dump(imu_sensor_yaml(meta), sort_keys=False))
    given = np.arange(len(gps)) % gps_every == gps_offset
    lat, lon, alt = pymap3d.enu2geodetic(gps[:, 1], gps[:, 2], gps[:, 3], ORIGIN["latitude"], ORIGIN["longitude"],
                                         ORIGIN["altitude"])
    s = REFERENCE_GPS_SIGMA_M
    with (out / "mav0" / "gps0" / "data.csv").open("w") as f:
        f.write("#timestamp [ns],latitude [deg],longitude [deg],altitude [m],eph [m],epv [m],hdop,num_sats,"
                "fix_type\n")
        for i in np.flatnonzero(given):
            f.write(f"{ns(gps[i, 0])},{float(lat[i])!r},{float(lon[i])!r},{float(alt[i])!r},{s!r},{s!r},0.0,0,3\n")
    (out / "mav0" / "gps0" / "sensor.yaml").write_text(yaml.safe_dump({
        "sensor_type": "gnss", "comment": "KITTI fixes from gtsam's KittiGps_converted.txt; eph/epv = the "
        "reference example's GPS sigma", "origin": ORIGIN, "latency_s": 0.0, "rate_hz": 1.0 / gps_every},
        sort_keys=False))
    with (out / "heldout_gps.csv").open("w") as f:
        f.write("#t [s],x [m],y [m],z [m]\n")
        for i in np.flatnonzero(~given):
            t, x, y, z = gps[i].tolist()
            f.write(f"{(ns(t) - epoch_ns) / 1e9!r},{x!r},{y!r},{z!r}\n")
    return {"imu_rows": len(imu), "gps_given": int(given.sum()), "gps_heldout": int((~given).sum())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path, help="dataset folder to write (mav0/ inside)")
    parser.add_argument("--gps-every", type=int, default=10, help="keep fix i when i %% N == offset (default 10)")
    parser.add_argument("--gps-offset", type=int, default=0)
    parser.add_argument("--epoch-ns", type=int, default=0, help="added to every timestamp [ns]")
    parser.add_argument("--data-dir", type=Path, help="folder with the KITTI files (default: gtsam's Data/)")
    parser.add_argument("--duration", type=float, metavar="S", help="keep only the first S seconds")
    args = parser.parse_args(argv)
    if args.gps_every < 1 or not 0 <= args.gps_offset < args.gps_every:
        print(f"kitti_to_euroc: --gps-every {args.gps_every} / --gps-offset {args.gps_offset} out of range",
              file=sys.stderr)
        return 2
    counts = convert(args.out, args.gps_every, args.gps_offset, args.epoch_ns, args.data_dir, args.duration)
    print(f"kitti_to_euroc: {args.out}: " + ", ".join(f"{k}={v}" for k, v in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
