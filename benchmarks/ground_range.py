"""The depth camera as a rangefinder: the RANSAC ground plane against a plain least-squares plane.

    .venv/bin/python benchmarks/ground_range.py [--frames 200] [--seed 1000] [--out results.json]

Renders `--frames` RGB-D frames of the playground (default colour effects, the realistic stereo depth model
`REALISTIC_DEPTH`, the shipped 45°-down mount 10 cm ahead of the body) from random body poses over the
missions' area (x ±40 m, y ±30 m around the pitch's centre, 1–9 m above the ground, any heading, roll and
pitch within ±15°), and measures each one's height above the ground two ways, at the pose's true attitude:
- `GroundRanger.measure` (`skytwin.fusion.ground_range`): RANSAC over every 8th pixel, a plane facing up
  within 15° of the attitude's up, refined by least squares;
- the baseline: one least-squares (SVD) plane through every valid depth point of the same grid, what a
  rangefinder that assumes the view is all ground would report.
The truth is the body's height (the grass is at 0; the pitch's surface 1 cm above it, within the noise).
Printed: found share, mean and σ of the error, its 95th percentile, the share more than 0.3 m off (a wrong
plane, or the far field's noise), and the CPU time per frame of each, then markdown tables, overall and by
height.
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

from scipy.spatial.transform import Rotation  # noqa: E402

from skytwin.core.frames import camera_mount_T_body_camera, make_transform, rotation_to_quat_wxyz  # noqa: E402
from skytwin.core.scenario import stream_rng  # noqa: E402
from skytwin.fusion.ground_range import GroundRanger  # noqa: E402

MOUNT = camera_mount_T_body_camera(45.0, np.array([0.1, 0.0, 0.0]))
WRONG_M = 0.3  #: an error beyond this is a wrong plane, not noise
BANDS_M = ((1.0, 4.0), (4.0, 7.0), (7.0, 9.0))  #: body heights [m] the results are split by


def least_squares_height(ranger: GroundRanger, frame) -> float | None:
    """The body's height above one SVD plane through every valid grid point (no outlier rejection)."""
    points = ranger.points(frame)
    if len(points) < ranger.options.min_points:
        return None
    centre = points.mean(axis=0)
    normal = np.linalg.svd(points - centre, full_matrices=False)[2][2]
    normal = normal if normal @ -centre >= 0.0 else -normal  # towards the camera
    return float(normal @ (ranger.body_origin_camera - centre))


def summary(errors: list[float | None], seconds: list[float]) -> dict:
    found = np.array([e for e in errors if e is not None])
    return {"found_share": len(found) / len(errors), "mean_m": float(found.mean()), "std_m": float(found.std()),
            "p95_abs_m": float(np.percentile(np.abs(found), 95)),
            "wrong_share": float(np.mean(np.abs(found) > WRONG_M)),
            "ms_per_frame": 1e3 * float(np.median(seconds))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    from skytwin.render import RgbdCamera
    from skytwin.render.depth_noise import REALISTIC_DEPTH

    rng = stream_rng(args.seed, "ground_range_benchmark")
    ranger = GroundRanger(MOUNT, seed=args.seed)
    errors: dict[str, list] = {"ransac": [], "least_squares": []}
    seconds: dict[str, list] = {"ransac": [], "least_squares": []}
    heights: list[float] = []
    wall0 = time.perf_counter()
    with RgbdCamera(effects="default", seed=args.seed, depth_params=REALISTIC_DEPTH) as camera:
        for k in range(args.frames):
            height = rng.uniform(1.0, 9.0)
            heights.append(height)
            position = [rng.uniform(-40.0, 40.0), rng.uniform(-30.0, 30.0), height]
            roll, pitch = rng.uniform(-15.0, 15.0, size=2)
            attitude = Rotation.from_euler("xyz", [roll, pitch, rng.uniform(0.0, 360.0)], degrees=True)
            frame, _truth = camera.render(make_transform(attitude.as_matrix(), position) @ MOUNT, 0.05 * k)
            t0 = time.process_time()
            reading = ranger.measure(frame, rotation_to_quat_wxyz(attitude))
            t1 = time.process_time()
            plain = least_squares_height(ranger, frame)
            t2 = time.process_time()
            errors["ransac"].append(None if reading is None else reading.range_m - height)
            errors["least_squares"].append(None if plain is None else plain - height)
            seconds["ransac"].append(t1 - t0)
            seconds["least_squares"].append(t2 - t1)
    results = {name: summary(errors[name], seconds[name]) for name in errors}
    results["frames"], results["seed"], results["wall_s"] = args.frames, args.seed, time.perf_counter() - wall0
    bands = {}
    for low, high in BANDS_M:
        chosen = [i for i, h in enumerate(heights) if low <= h < high]
        bands[f"{low:g}-{high:g} m"] = {name: summary([errors[name][i] for i in chosen],
                                                      [seconds[name][i] for i in chosen]) for name in errors}
    results["by_height"] = bands
    print(json.dumps(results, indent=1))
    print("\n| method | found | mean error [m] | σ [m] | 95 % of abs error [m] | > 0.3 m off | CPU ms / frame |")
    print("|---|---|---|---|---|---|---|")
    for name, label in (("ransac", "RANSAC ground plane (ours)"), ("least_squares", "least-squares plane, all points")):
        r = results[name]
        print(f"| {label} | {100 * r['found_share']:.0f} % | {r['mean_m']:+.3f} | {r['std_m']:.3f} | "
              f"{r['p95_abs_m']:.3f} | {100 * r['wrong_share']:.1f} % | {r['ms_per_frame']:.1f} |")
    print("\n| height | RANSAC: found | mean [m] | σ [m] | > 0.3 m off | least squares: mean [m] | σ [m] "
          "| > 0.3 m off |")
    print("|---|---|---|---|---|---|---|---|")
    for band, r in bands.items():
        a, b = r["ransac"], r["least_squares"]
        print(f"| {band} | {100 * a['found_share']:.0f} % | {a['mean_m']:+.3f} | {a['std_m']:.3f} | "
              f"{100 * a['wrong_share']:.1f} % | {b['mean_m']:+.3f} | {b['std_m']:.3f} | "
              f"{100 * b['wrong_share']:.1f} % |")
    if args.out:
        args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
