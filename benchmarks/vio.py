"""VIO accuracy and speed benchmark, with OpenCV's RGB-D odometry side by side.

    .venv/bin/python benchmarks/vio.py [--scenarios default aggressive high-altitude] [--seeds 1000]
                                       [--data-dir /tmp/skytwin-bench-vio] [--out results.json]

For each scenario and seed: generate the dataset once (cached in --data-dir), then
- run `skytwin.vio.Vio` through its streaming API over the dataset: the time inside `add_imu`/`add_frame`
  is the "from memory" cost; adding the PNG reading (`EurocReader.frames`) gives the "from PNGs" cost;
  per stage: read_png, decode (grey + depth conversion), orb, tracking (KLT + RANSAC), landmarks
  (association, PnP, triangulation), backend (GTSAM smoother + marginal covariance); RSS sampled along;
- run `cv2.Odometry` (RGB_DEPTH, COMMON, max depth 10 m) chained frame to frame on the same frames; a
  failed `compute` holds the pose (identity motion) and is counted;
- score both with evo against the dataset's truth (evaluation only): APE translation RMSE after SE(3)
  alignment, RPE translation over 1 m and 10 m, path length, final heading drift (heading error at the
  end minus heading error at the first estimate).
Seeds 0–99 are for tuning; report on seeds ≥ 1000.
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from skytwin.core.measurements import ImuSample
from skytwin.flight.sinks import Sink
from skytwin.io.euroc import EurocReader
from skytwin.io.truth import TruthReader
from skytwin.vio import Vio, VioConfig
from skytwin.vio.options import ImuNoiseOptions

log = logging.getLogger("bench.vio")


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def ensure_dataset(data_dir: Path, scenario: str, seed: int, duration: float | None, rig: str = "realistic") -> Path:
    """The dataset of `scenario` at `seed`; `rig` `idealised` = `calibration: perfect` + `sensor_realism: off`,
    `perfect-calibration` = `calibration: perfect` with the realistic sensors (rolling shutter, lens, vibration)."""
    out = data_dir / (f"{scenario}_s{seed}" + ("" if duration is None else f"_{duration:g}") + f"_{rig}")
    if not (out / "mav0" / "cam0" / "data.csv").is_file():
        from skytwin.core.scenario import CalibrationConfig, load_scenario
        from skytwin.flight.generate import generate

        s = load_scenario(scenario)
        if rig == "idealised":
            s = s.model_copy(update={"calibration": CalibrationConfig(perfect=True), "sensor_realism": "off"})
        elif rig == "perfect-calibration":
            s = s.model_copy(update={"calibration": CalibrationConfig(perfect=True)})
        log.info("generating %s", out)
        generate(s, out, duration_s=duration, seed=seed, progress=False, force=out.exists())
    return out


#: the VIO's camera–IMU calibration modes: `off` trusts sensor.yaml as a global-shutter camera, `row-time` (the
#: default) adds the rolling shutter's row times from sensor.yaml, `time-offset` also estimates the camera–IMU
#: time offset, `online` the time offset and the mount rotation (from frame pairs); `mount` puts the mount in the
#: VIO's smoother, `mount-offset` also estimates the time offset from the pairs
CALIBRATION_MODES = {
    "off": {"rolling_shutter": False},
    "row-time": {},
    "time-offset": {"time_offset": True},
    "online": {"time_offset": True, "extrinsic_rotation": True},
    "mount": {"mount_in_smoother": True},
    "mount-offset": {"mount_in_smoother": True, "time_offset": True},
    "mount-intrinsics": {"mount_in_smoother": True, "intrinsics_in_smoother": True},
}


def run_vio(dataset: Path, calibration: str = "row-time") -> dict:
    reader = EurocReader(dataset)
    config = VioConfig.from_euroc(reader)
    config = config.model_copy(update={"calibration": config.calibration.model_copy(
        update=CALIBRATION_MODES[calibration])})
    vio = Vio(config)
    index = reader.frame_index("cam0")
    last_t = (index[-1][0] - reader.t0_ns) / 1e9
    stream = reader.stream(include=("imu0", "cam0"))
    t_read = t_proc = 0.0
    estimates, rss = [], []
    n = 0
    while True:
        t0 = time.perf_counter()
        try:
            m = next(stream)
        except StopIteration:
            break
        t1 = time.perf_counter()
        t_read += t1 - t0
        if isinstance(m, ImuSample):
            vio.add_imu(m)
        else:
            est = vio.add_frame(m, force_keyframe=m.t >= last_t)
            n += 1
            if est is not None:
                estimates.append(est)
            if n % 100 == 0:
                rss.append((m.t, rss_mb()))
        t_proc += time.perf_counter() - t1
    duration = last_t - (index[0][0] - reader.t0_ns) / 1e9
    stages = {"read_png": t_read, **vio.stats.time_s}
    return {"estimates": estimates, "t_proc": t_proc, "t_read": t_read, "duration": duration, "stages": stages,
            "rss": rss, "stats": vio.stats, "frames": n, "calibration": vio.calibration}


def intrinsics_errors(dataset: Path, calibration) -> dict | None:
    """The written and the smoother's final fx, fy, cx, cy minus truth/calibration.yaml's [px] (evaluation only), or
    None when the intrinsics were not estimated."""
    if calibration is None or calibration.intrinsics is None:
        return None
    true = np.asarray(TruthReader(dataset).calibration()["cam0"]["intrinsics"], float)
    written = np.asarray(EurocReader(dataset).sensor_yaml("cam0")["intrinsics"], float)
    return {"prior": (written - true).tolist(), "final": (calibration.intrinsics[1] - true).tolist(),
            "final_sigma": calibration.intrinsics[2].tolist()}


def calibration_errors(dataset: Path, calibration, after_s: float = 30.0) -> dict | None:
    """The written prior's and the online estimate's errors against truth/calibration.yaml (evaluation only):
    time offset [ms] and mount rotation [deg], at the first solve ≥ `after_s` into the flight and at the end."""
    from skytwin.eval.calibration import calibration_errors as errors
    from skytwin.vio.calibration import calibration_table

    if not calibration.history:
        return None
    return errors(dataset, *calibration_table(calibration), after_s=after_s)


def run_cv_odometry(dataset: Path, relaxed: bool = False) -> dict:
    """Chained cv2.Odometry. `relaxed` also widens its per-frame limits (OpenCV defaults: max translation
    0.15 m, max rotation 15°, max depth difference 0.07 m) to 1 m, 30° and 0.3 m."""
    reader = EurocReader(dataset)
    K = reader.intrinsics("cam0").K.astype(np.float32)
    settings = cv2.OdometrySettings()
    settings.setCameraMatrix(K)
    settings.setMaxDepth(10.0)
    if relaxed:
        settings.setMaxTranslation(1.0)
        settings.setMaxRotation(30.0)
        settings.setMaxDepthDiff(0.3)
    odo = cv2.Odometry(cv2.OdometryType_RGB_DEPTH, settings, cv2.OdometryAlgoType_COMMON)
    T_bc = reader.T_BS("cam0")
    T_cb = np.linalg.inv(T_bc)
    T_wc = T_bc.copy()  # world = body frame at the first frame
    prev = None
    t_list, poses, fails, t_odo = [], [], 0, 0.0
    for frame in reader.frames():
        t0 = time.perf_counter()
        depth = frame.depth.astype(np.float32) / np.float32(frame.depth_scale)
        gray = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)
        if prev is not None:
            ok, Rt = odo.compute(prev[0], prev[1], depth, gray)
            if ok and np.isfinite(Rt).all():
                T_wc = T_wc @ np.linalg.inv(Rt)  # Rt·p_src = p_dst
            else:
                fails += 1
        prev = (depth, gray)
        t_odo += time.perf_counter() - t0
        t_list.append(frame.t)
        poses.append(T_wc @ T_cb)
    return {"t": np.array(t_list), "poses": np.array(poses), "fails": fails, "pairs": max(len(t_list) - 1, 0),
            "t_proc": t_odo}


class VioSink(Sink):
    """A rig sink that feeds the IMU and frames straight into a Vio, in time order (frames arrive one camera
    period late, so IMU samples wait in a queue until their frame has been taken). Samples RSS as it goes."""

    def __init__(self, vio: Vio, imu_model) -> None:
        self.vio, self.imu_model = vio, imu_model
        self.imu: list = []
        self.keyframes = 0
        self.rss: list[tuple[float, float]] = []
        self.t_vio = 0.0

    def imu_state(self, state) -> None:
        self.imu.append(self.imu_model.measure(state))

    def frame(self, frame) -> None:
        t0 = time.perf_counter()
        while self.imu and self.imu[0].t <= frame.t:
            self.vio.add_imu(self.imu.pop(0))
        if self.vio.add_frame(frame) is not None:
            self.keyframes += 1
            if self.keyframes % 50 == 0:
                self.rss.append((frame.t, rss_mb()))
        self.t_vio += time.perf_counter() - t0


def stream_from_simulator(duration_s: float, seed: int) -> dict:
    """Fly `default` with extra laps for `duration_s`, rendering in memory, straight into the VIO."""
    from skytwin.core.scenario import load_scenario
    from skytwin.flight.rig import Rig

    scenario = load_scenario("default")
    laps = max(1, int(np.ceil(duration_s / 60.0)))
    scenario = scenario.model_copy(update={"trajectory": scenario.trajectory.model_copy(update={"laps": laps}),
                                           "duration_s": duration_s}).with_overrides(seed=seed)
    rig = Rig.build(scenario, camera=True)
    known = set(ImuNoiseOptions.model_fields)
    imu = {k: float(v) for k, v in rig.sensors.imu.kalibr_noise().items() if k in known}
    sink = VioSink(Vio(VioConfig(T_body_camera=rig.T_body_camera.tolist(), imu=imu)), rig.online_imu())
    driver = rig.driver()
    rig.wire(driver, [sink])
    try:
        wall0 = time.perf_counter()
        driver.run_until(scenario.duration_s)
        rig.finish(driver)
        wall = time.perf_counter() - wall0
    finally:
        rig.close()
    return {"duration_s": duration_s, "wall_s": wall, "vio_s": sink.t_vio, "rtf_vio": duration_s / sink.t_vio,
            "keyframes": sink.keyframes, "rss_mb": sink.rss, "status": dict(sink.vio.stats.status_counts)}


def score(dataset: Path, t: np.ndarray, p: np.ndarray, q_wxyz: np.ndarray) -> dict:
    from evo.core import metrics, sync
    from evo.core.trajectory import PoseTrajectory3D

    gt = TruthReader(dataset).groundtruth()
    ref = PoseTrajectory3D(gt.position_world, gt.quat_wxyz, gt.t)
    est = PoseTrajectory3D(np.asarray(p, float), np.asarray(q_wxyz, float), np.asarray(t, float))
    ref, est = sync.associate_trajectories(ref, est, max_diff=0.006)
    aligned = copy.deepcopy(est)
    aligned.align(ref, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, aligned))
    out = {"ate_aligned_m": float(ape.get_statistic(metrics.StatisticsType.rmse)),
           "ate_max_m": float(ape.get_statistic(metrics.StatisticsType.max)),
           "path_m": float(ref.path_length)}
    out["ate_percent"] = 100.0 * out["ate_aligned_m"] / out["path_m"]
    for delta in (1.0, 10.0):
        rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=delta, delta_unit=metrics.Unit.meters,
                          all_pairs=False)
        try:
            rpe.process_data((ref, aligned))
            out[f"rpe_{delta:g}m"] = float(rpe.get_statistic(metrics.StatisticsType.rmse))
        except Exception as error:  # evo raises if the path is shorter than delta
            log.warning("RPE %g m: %s", delta, error)
            out[f"rpe_{delta:g}m"] = float("nan")

    def yaw_error(i):
        y_est = Rotation.from_quat(est.orientations_quat_wxyz[i][[1, 2, 3, 0]]).as_euler("ZYX")[0]
        y_ref = Rotation.from_quat(ref.orientations_quat_wxyz[i][[1, 2, 3, 0]]).as_euler("ZYX")[0]
        return y_est - y_ref

    drift = np.angle(np.exp(1j * (yaw_error(len(est.timestamps) - 1) - yaw_error(0))))
    out["yaw_drift_deg"] = float(np.degrees(drift))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenarios", nargs="+", default=["default", "aggressive", "high-altitude"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[1000])
    parser.add_argument("--duration", type=float, help="truncate the scenarios [s] (default: full length)")
    parser.add_argument("--data-dir", type=Path, default=Path("/tmp/skytwin-bench-vio"))
    parser.add_argument("--no-baseline", action="store_true", help="skip cv2.Odometry")
    parser.add_argument("--rig", choices=("realistic", "perfect-calibration", "idealised"), default="realistic",
                        help="the default rig (calibration errors, optics, vibration), the same sensors with a "
                             "perfect calibration, or the older idealised rig")
    parser.add_argument("--calibration", nargs="+", choices=tuple(CALIBRATION_MODES), default=["row-time"],
                        help="the VIO's calibration modes, each run on every dataset: off (sensor.yaml, global "
                             "shutter), row-time (the default: + rolling-shutter row times), time-offset (+ the "
                             "time offset estimated), online (+ time offset and mount rotation estimated from frame "
                             "pairs), mount (row-time + the mount as a state of the smoother), mount-offset (mount + "
                             "the time offset), mount-intrinsics (mount + fx, fy, cx, cy as states)")
    parser.add_argument("--out", type=Path, help="write the results as JSON")
    parser.add_argument("--stream-sim-s", type=float, default=0.0,
                        help="also fly this long in the simulator, streaming into the VIO from memory (RSS check)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("skytwin").setLevel(logging.WARNING)
    args.data_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for scenario in args.scenarios:
        for seed in args.seeds:
            dataset = ensure_dataset(args.data_dir, scenario, seed, args.duration, args.rig)
            for mode in args.calibration:
                log.info("VIO (%s calibration) on %s", mode, dataset)
                run = run_vio(dataset, mode)
                est = run["estimates"]
                r = {"scenario": scenario, "seed": seed, "rig": args.rig, "calibration": mode,
                     "duration_s": run["duration"],
                     "frames": run["frames"],
                     "keyframes": len(est), "status": dict(run["stats"].status_counts),
                     "reinits": run["stats"].reinits, "skipped": dict(run["stats"].skipped)}
                r["vio"] = score(dataset, np.array([e.t for e in est]), np.array([e.position_world for e in est]),
                                 np.array([e.quat_wxyz for e in est]))
                r["rtf_memory"] = run["duration"] / run["t_proc"]
                r["rtf_png"] = run["duration"] / (run["t_proc"] + run["t_read"])
                r["ms_per_frame"] = {k: 1000.0 * v / max(run["frames"], 1) for k, v in run["stages"].items()}
                r["rss_mb"] = run["rss"]
                sig = [float(np.sqrt(np.trace(e.covariance[:3, :3]))) for e in est]
                r["final_position_sigma_m"] = sig[-1]
                estimated = ("time_offset", "extrinsic_rotation", "mount_in_smoother")
                if any(CALIBRATION_MODES[mode].get(k) for k in estimated):
                    r["calibration_errors"] = calibration_errors(dataset, run["calibration"])
                    r["intrinsics"] = intrinsics_errors(dataset, run["calibration"])
                if not args.no_baseline and mode == args.calibration[0]:
                    log.info("cv2.Odometry on %s", dataset)
                    base = run_cv_odometry(dataset)
                    poses = base["poses"]
                    quat = Rotation.from_matrix(poses[:, :3, :3]).as_quat()[:, [3, 0, 1, 2]]
                    r["cv_odometry"] = score(dataset, base["t"], poses[:, :3, 3], quat)
                    r["cv_odometry"]["failed_pairs"] = base["fails"]
                    r["cv_odometry"]["pairs"] = base["pairs"]
                    r["cv_odometry"]["ms_per_frame"] = 1000.0 * base["t_proc"] / max(len(base["t"]), 1)
                    r["ratio_vs_cv"] = r["vio"]["ate_aligned_m"] / r["cv_odometry"]["ate_aligned_m"]
                results.append(r)
                log.info("%s", json.dumps({k: v for k, v in r.items() if k != "rss_mb"}, default=str))
    stream = None
    if args.stream_sim_s > 0:
        log.info("streaming %.0f s from the simulator into the VIO", args.stream_sim_s)
        stream = stream_from_simulator(args.stream_sim_s, seed=args.seeds[0])
        log.info("%s", json.dumps(stream, default=str))
    if args.out:
        args.out.write_text(json.dumps({"datasets": results, "stream_from_simulator": stream}, indent=1,
                                       default=str))
    print("| scenario | seed | calibration | path [m] | ATE [m] | ATE % | RPE 1 m | RPE 10 m | yaw drift [°] "
          "| cv2.Odometry ATE [m] (failed pairs) | ratio | RTF memory | RTF PNG |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        v, c = r["vio"], r.get("cv_odometry")
        base = f"{c['ate_aligned_m']:.3f} ({c['failed_pairs']}/{c['pairs']})" if c else "–"
        ratio = f"{r['ratio_vs_cv']:.3f}" if c else "–"
        print(f"| {r['scenario']} | {r['seed']} | {r['calibration']} | {v['path_m']:.0f} | {v['ate_aligned_m']:.3f} | "
              f"{v['ate_percent']:.3f} | {v['rpe_1m']:.3f} | {v['rpe_10m']:.3f} | {v['yaw_drift_deg']:+.2f} | "
              f"{base} | {ratio} | "
              f"{r['rtf_memory']:.2f} | {r['rtf_png']:.2f} |")
    print()
    for r in results:
        stages = ", ".join(f"{k} {v:.1f}" for k, v in r["ms_per_frame"].items())
        rss = r["rss_mb"]
        mem = f"RSS {rss[0][1]:.0f} MB at {rss[0][0]:.0f} s → {rss[-1][1]:.0f} MB at {rss[-1][0]:.0f} s" if rss else ""
        print(f"- {r['scenario']} s{r['seed']} ({r['calibration']}): ms/frame: {stages}; {mem}; status {r['status']}; "
              f"re-inits {r['reinits']}")
        errors = r.get("calibration_errors")
        if errors:
            print("  calibration errors vs truth (δ [ms], rotation [°], translation [mm]): " + "; ".join(
                f"{k} {e['time_offset_ms']:+.2f} ms, {e['rotation_deg']:.3f}°, {e['translation_mm']:.1f} mm"
                for k, e in errors.items()))
        if r.get("intrinsics"):
            print("  intrinsics errors vs truth (fx, fy, cx, cy [px]): " + "; ".join(
                f"{k} {np.round(v, 2).tolist()}" for k, v in r["intrinsics"].items()))
    if stream:
        rss = stream["rss_mb"]
        print(f"- simulator stream {stream['duration_s']:.0f} s: VIO {stream['vio_s']:.0f} s "
              f"(real-time factor {stream['rtf_vio']:.2f}), RSS " + ", ".join(f"{m:.0f} MB @ {t:.0f} s" for t, m in rss)
              + f"; status {stream['status']}")


if __name__ == "__main__":
    main()
