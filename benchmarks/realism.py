"""Sensor realism benchmark: do the simulated sensors show the noise figures they are configured with?

    .venv/bin/python benchmarks/realism.py [--imu-hours 2] [--gps-hours 6] [--seed 1000] [--out results.json]

Four parts, each printed with its target and whether it is met, then one markdown table and the wall time
of each part:
- IMU: a static `ImuModel` (the default `ImuConfig`, 100 Hz, `static_batch`) over --imu-hours, overlapping
  Allan deviation (`skytwin.vehicle.sensors.allan.allan_deviation`) per gyro and accel axis.
  At τ = 1 s the Allan deviation is the white-noise density N (within 15 %). The bias instability B follows
  the IEEE-952 Allan-floor convention of the model (`BIAS_INSTABILITY_FLOOR`): the floor is
  √(2 ln 2 / π)·B ≈ 0.664·B. The floor is read on the flat part, τ = 100–3162 s, as the largest value of the
  bias part √(σ²(τ) − N²/τ) (the white line removed); floor / 0.664 must be B within 15 %. The raw minimum
  of the whole curve is printed too (it sits below the floor, where the white line meets the bias hump).
  The rig's extra rate random walk of `sensor_realism: on` is not part of this configured model.
- Depth: the stereo depth model of `RgbdCamera` (default effects) looking straight down on flat ground at
  2 m and 5 m, 4 frames each: σZ against Z²·σ_sub/(f_d·B), f_d = 424 px, B = 0.050 m (within 20 %).
- GPS: the `hover` scenario's receiver with `sensor_realism: on` and faults off, 1-Hz fixes of a still
  vehicle over --gps-hours: mean NEES with Σ = diag(eph², eph², epv²) within [0.8, 1.25] × 3; the range and
  std of the reported eph.
- ORB: rendered frames of the playground (default effects and depth noise, the default 45°-down mount) at
  3, 5 and 8 m: ORB features per frame (`cv2.ORB_create(nfeatures=1000)`) and cells of a 4×4 grid they
  cover; target ≥ 300 features over ≥ 12 of 16 cells in every frame.
Seeds 0–99 are for tuning; report on seeds ≥ 1000.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skytwin.core.gl import select_gl_backend  # noqa: E402  (must run before any GL import)

BACKEND = select_gl_backend()

import cv2  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from skytwin.core.config import validate  # noqa: E402
from skytwin.core.frames import camera_mount_T_body_camera, make_transform  # noqa: E402
from skytwin.core.measurements import BodyState  # noqa: E402
from skytwin.core.scenario import ImuConfig, Scenario, load_scenario, stream_rng  # noqa: E402
from skytwin.vehicle.sensors import SensorSuite  # noqa: E402
from skytwin.vehicle.sensors.allan import allan_deviation  # noqa: E402
from skytwin.vehicle.sensors.gps import fix_to_enu  # noqa: E402
from skytwin.vehicle.sensors.imu import ImuModel  # noqa: E402
from skytwin.vehicle.sensors.processes import BIAS_INSTABILITY_FLOOR  # noqa: E402

AXES = ("x", "y", "z")
NADIR = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # optical z down, x east
#: camera poses for the ORB part: (x, y, yaw [deg]) over the track and the pitch, flown at each height
ORB_SPOTS = {"track": (0.0, -50.0, 90.0), "pitch": (-20.0, -10.0, 30.0)}
ORB_HEIGHTS_M = (3.0, 5.0, 8.0)


def row(quantity: str, measured: str, target: str, met: bool) -> dict:
    """One line of the results table."""
    return {"quantity": quantity, "measured": measured, "target": target, "met": bool(met)}


def imu_part(hours: float, seed: int) -> dict:
    """Allan deviation of a static 100-Hz IMU over `hours` [h]: τ = 1 s against the noise densities
    [rad/s/√Hz, m/s²/√Hz] and the bias-instability floor against the configured B [rad/s, m/s²]."""
    config = ImuConfig()
    imu = ImuModel(config, stream_rng(seed, "imu0"))
    batch = imu.static_batch(int(round(imu.rate_hz * hours * 3600)))
    samples = np.hstack([batch.gyro_rad_s, batch.accel_m_s2])
    density = np.array([config.gyro_noise_density] * 3 + [config.accel_noise_density] * 3)
    instability = np.array([config.gyro_bias_instability] * 3 + [config.accel_bias_instability] * 3)
    _, adev_1s = allan_deviation(samples, imu.rate_hz, np.array([1.0]))
    taus, adev = allan_deviation(samples, imu.rate_hz, np.logspace(2, 3.5, 12))
    bias_part = np.sqrt(np.maximum(adev**2 - density**2 / taus[:, None], 0.0))
    floor = bias_part.max(axis=0)
    taus_all, adev_all = allan_deviation(samples, imu.rate_hz)  # the whole curve, for its raw minimum
    usable = taus_all <= samples.shape[0] / imu.rate_hz / 10.0  # ≥ 10 independent clusters
    i_min = np.argmin(np.where(usable[:, None], adev_all, np.inf), axis=0)
    rows, axes = [], []
    for a in range(6):
        sensor, unit = ("gyro", "rad/s") if a < 3 else ("accel", "m/s²")
        name = f"{sensor} {AXES[a % 3]}"
        ratio_n = adev_1s[0, a] / density[a]
        ratio_b = floor[a] / BIAS_INSTABILITY_FLOOR / instability[a]
        axes.append({"axis": name, "adev_1s": float(adev_1s[0, a]), "noise_density": float(density[a]),
                     "floor": float(floor[a]), "tau_floor_s": float(taus[np.argmax(bias_part[:, a])]),
                     "bias_instability": float(instability[a]),
                     "curve_min": float(adev_all[i_min[a], a]), "tau_curve_min_s": float(taus_all[i_min[a]])})
        rows.append(row(f"IMU {name}: σ_A(1 s) / N", f"{ratio_n:.3f} ({adev_1s[0, a]:.3g} {unit})",
                        "1 ± 0.15", abs(ratio_n - 1.0) <= 0.15))
        rows.append(row(f"IMU {name}: floor / 0.664 / B", f"{ratio_b:.3f} ({floor[a] / BIAS_INSTABILITY_FLOOR:.3g} "
                        f"{unit})", "1 ± 0.15", abs(ratio_b - 1.0) <= 0.15))
    for sensor, cols in (("gyro", slice(0, 3)), ("accel", slice(3, 6))):  # the test's 3-axis RMS
        b = np.sqrt((bias_part[:, cols] ** 2).mean(axis=1)).max() / BIAS_INSTABILITY_FLOOR
        ratio = b / instability[cols][0]
        rows.append(row(f"IMU {sensor}, 3-axis RMS: floor / 0.664 / B", f"{ratio:.3f}", "1 ± 0.15",
                        abs(ratio - 1.0) <= 0.15))
    return {"hours": hours, "samples": int(samples.shape[0]), "rate_hz": imu.rate_hz,
            "convention": "floor = sqrt(2 ln 2 / pi) * B = 0.664 * B (IEEE 952); floor = max over tau in "
                          "[100, 3162] s of sqrt(adev^2 - N^2/tau)",
            "axes": axes, "rows": rows}


def depth_part(seed: int) -> dict:
    """σZ [mm] of the stereo depth model at 2 m and 5 m over flat ground, against Z²·σ_sub/(f_d·B)."""
    from skytwin.render import RgbdCamera
    from skytwin.render.depth_noise import REALISTIC_DEPTH
    from skytwin.scene.playground import build_playground

    p = REALISTIC_DEPTH  # the dataset's `sensor_realism: on` depth: correlated noise, grazing dropout, flying pixels
    camera = RgbdCamera(effects="default", seed=seed, playground=build_playground(0), depth_params=p)
    rows, heights = [], []
    try:
        for height_m in (2.0, 5.0):
            formula_mm = 1000 * height_m**2 * p.subpixel_sigma_px / (p.focal_depth_px * p.baseline_m)
            errors = []
            for k in range(4):  # several frames over flat pitch, away from the markings
                T = make_transform(NADIR, [25.0 + 0.3 * k, 15.0, height_m + 0.01])
                frame, truth = camera.render(T, t=0.05 * k)
                valid = (frame.depth > 0) & (truth.depth_m > 0)
                errors.append(frame.depth[valid] / p.depth_scale - truth.depth_m[valid])
            e = np.concatenate(errors)
            sigma_mm = 1000 * float(np.std(e))
            ratio = sigma_mm / formula_mm
            heights.append({"height_m": height_m, "sigma_mm": sigma_mm, "formula_mm": formula_mm,
                            "pixels": int(e.size), "bias_mm": 1000 * float(np.mean(e))})
            rows.append(row(f"depth σZ at {height_m:g} m", f"{sigma_mm:.1f} mm ({ratio:.3f}×)",
                            f"{formula_mm:.1f} mm ± 20 %", abs(ratio - 1.0) <= 0.20))
    finally:
        camera.close()
    return {"subpixel_sigma_px": p.subpixel_sigma_px, "focal_depth_px": p.focal_depth_px,
            "baseline_m": p.baseline_m, "heights": heights, "rows": rows}


def gps_part(hours: float, seed: int) -> dict:
    """Mean NEES (Σ = diag(eph², eph², epv²)) of 1-Hz fixes of a still receiver over `hours` [h], open sky,
    faults off, `sensor_realism: on`; the reported eph's range and std [m]."""
    data = load_scenario("hover").model_dump()
    data.update(sensor_realism="on", seed=seed)
    data["gps"]["faults"] = []
    s = validate(Scenario, data, "benchmark")
    gps = SensorSuite.from_scenario(s).gps  # open sky: no buildings
    p = np.array([0.0, 0.0, 5.0])
    errors, eph, epv = [], [], []
    for k in range(int(hours * 3600)):
        fix = gps.fix(BodyState(float(k), p, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)))
        if fix is None:
            continue
        errors.append(fix_to_enu(fix, s.origin) - p)
        eph.append(fix.eph_m)
        epv.append(fix.epv_m)
    e, h, v = np.array(errors), np.array(eph), np.array(epv)
    nees = e[:, 0] ** 2 / h**2 + e[:, 1] ** 2 / h**2 + e[:, 2] ** 2 / v**2
    ratio = float(nees.mean() / 3.0)
    rows = [row("GPS mean NEES / 3", f"{ratio:.3f} (NEES {nees.mean():.2f})", "[0.8, 1.25]", 0.8 <= ratio <= 1.25),
            row("GPS reported eph", f"{h.min():.2f}–{h.max():.2f} m, std {h.std():.2f} m", "varies (std / mean > 0.1)",
                h.std() / h.mean() > 0.1)]
    return {"hours": hours, "fixes": int(len(e)), "nees_mean": float(nees.mean()), "nees_over_3": ratio,
            "eph_min_m": float(h.min()), "eph_max_m": float(h.max()), "eph_mean_m": float(h.mean()),
            "eph_std_m": float(h.std()), "epv_mean_m": float(v.mean()), "rows": rows}


def occupied_cells(keypoints, width: int, height: int, grid: int = 4) -> int:
    """How many cells of a grid×grid split of a width×height [px] image hold at least one keypoint."""
    return len({(int(k.pt[0] * grid / width), int(k.pt[1] * grid / height)) for k in keypoints})


def orb_part(seed: int) -> dict:
    """ORB features per rendered frame and 4×4 grid cells covered, at 3–8 m over the playground."""
    from skytwin.render import RgbdCamera
    from skytwin.scene.playground import build_playground

    T_body_camera = camera_mount_T_body_camera(45.0)  # the default mount: forward, pitched down 45°
    camera = RgbdCamera(effects="default", seed=seed, playground=build_playground(0))
    orb = cv2.ORB_create(nfeatures=1000)
    frames = []
    try:
        k = camera.intrinsics
        for height_m in ORB_HEIGHTS_M:
            for spot, (x, y, yaw) in ORB_SPOTS.items():
                T_world_body = make_transform(Rotation.from_euler("z", yaw, degrees=True).as_matrix(), [x, y, height_m])
                frame, _ = camera.render(T_world_body @ T_body_camera, t=0.05 * len(frames))
                keypoints = orb.detect(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY), None)
                frames.append({"spot": spot, "height_m": height_m, "features": len(keypoints),
                               "cells": occupied_cells(keypoints, k.width, k.height)})
    finally:
        camera.close()
    features = [f["features"] for f in frames]
    cells = [f["cells"] for f in frames]
    rows = [row(f"ORB features per frame ({len(frames)} frames, 3–8 m)",
                f"min {min(features)}, median {int(np.median(features))}", "≥ 300", min(features) >= 300),
            row("ORB 4×4 grid cells covered", f"min {min(cells)}, median {int(np.median(cells))} of 16", "≥ 12",
                min(cells) >= 12)]
    return {"frames": frames, "rows": rows}


def timed(wall: dict, name: str, part, *args):
    """Run one part, its wall time [s] into `wall[name]`."""
    t0 = time.perf_counter()
    out = part(*args)
    wall[name] = time.perf_counter() - t0
    return out


def print_rows(rows: list[dict]) -> None:
    for r in rows:
        print(f"  {r['quantity']}: {r['measured']} (target {r['target']}: {'met' if r['met'] else 'not met'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--imu-hours", type=float, default=2.0, help="static IMU log length [h] (≥ 2 for the floor)")
    parser.add_argument("--gps-hours", type=float, default=6.0, help="GPS-only simulation length [h]")
    parser.add_argument("--seed", type=int, default=1000, help="report seeds are ≥ 1000")
    parser.add_argument("--out", type=Path, help="write the results as JSON")
    args = parser.parse_args()
    results: dict = {"seed": args.seed, "gl_backend": BACKEND}
    wall: dict[str, float] = {}

    imu = results["imu"] = timed(wall, "imu", imu_part, args.imu_hours, args.seed)
    print(f"IMU: {imu['hours']:g} h static at {imu['rate_hz']:g} Hz ({imu['samples']} samples), {wall['imu']:.1f} s")
    print(f"  convention: {imu['convention']}")
    for a in imu["axes"]:
        print(f"  {a['axis']:8s} σ_A(1 s) {a['adev_1s']:.4g} (N {a['noise_density']:.4g}); floor {a['floor']:.4g} "
              f"at τ {a['tau_floor_s']:.0f} s → B {a['floor'] / BIAS_INSTABILITY_FLOOR:.4g} "
              f"(configured {a['bias_instability']:.4g}); raw curve minimum {a['curve_min']:.4g} "
              f"at τ {a['tau_curve_min_s']:.0f} s")
    print_rows(imu["rows"])

    depth = results["depth"] = timed(wall, "depth", depth_part, args.seed)
    print(f"Depth: σ_sub {depth['subpixel_sigma_px']} px, f_d {depth['focal_depth_px']:g} px, "
          f"B {depth['baseline_m']} m, {wall['depth']:.1f} s")
    for h, r in zip(depth["heights"], depth["rows"], strict=True):
        print(f"  {h['height_m']:g} m: σZ {h['sigma_mm']:.2f} mm against {h['formula_mm']:.2f} mm "
              f"(mean error {h['bias_mm']:+.2f} mm, {h['pixels']} pixels): {'met' if r['met'] else 'not met'}")

    gps = results["gps"] = timed(wall, "gps", gps_part, args.gps_hours, args.seed)
    print(f"GPS: {gps['hours']:g} h, {gps['fixes']} fixes, {wall['gps']:.1f} s")
    print(f"  mean NEES {gps['nees_mean']:.3f} = {gps['nees_over_3']:.3f} × 3; eph {gps['eph_min_m']:.2f}–"
          f"{gps['eph_max_m']:.2f} m (mean {gps['eph_mean_m']:.2f}, std {gps['eph_std_m']:.2f}); "
          f"epv mean {gps['epv_mean_m']:.2f} m")
    print_rows(gps["rows"])

    orb = results["orb"] = timed(wall, "orb", orb_part, args.seed)
    print(f"ORB: {len(orb['frames'])} frames, {wall['orb']:.1f} s")
    for f in orb["frames"]:
        print(f"  {f['spot']} at {f['height_m']:g} m: {f['features']} features over {f['cells']} of 16 cells")

    results["wall_s"] = wall
    rows = imu["rows"] + depth["rows"] + gps["rows"] + orb["rows"]
    if args.out:
        args.out.write_text(json.dumps(results, indent=1, default=str))
    print()
    print("| quantity | measured | target | met |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['quantity']} | {r['measured']} | {r['target']} | {'met' if r['met'] else '**not met**'} |")
    print()
    print(f"{sum(r['met'] for r in rows)} of {len(rows)} met. Wall time: " + ", ".join(
        f"{k} {v:.1f} s" for k, v in wall.items()) + f", total {sum(wall.values()):.1f} s")


if __name__ == "__main__":
    main()
