"""Benchmark: `skytwin fuse --mode gps_imu` against GTSAM's own KITTI GPS/IMU example, on the same fixes.

Run:  .venv/bin/python benchmarks/kitti_gps_imu.py [--gps-every 10] [--work DIR] [--skip-reference]

The development log is the real KITTI IMU (100 Hz) and GPS shipped in the gtsam wheel
(`gtsam/Data/KittiEquivBiasedImu.txt`, `KittiGps_converted.txt`).

- Reference: `gtsam/examples/IMUKittiExampleGPS.py`, imported from the installed wheel and run through
  its own `loadKittiData` and `optimize`, with every `gps_every`-th fix given (its `gps_skip`). The one
  change: a rotation precision of 1e-2 (instead of 0) on its initial-pose and GPS priors. As shipped
  (precision 0), gtsam 4.3.0 stops with an indeterminate system. Nothing else is changed, and its
  code is not copied here. Its estimate is the final ISAM2 state at every fix (smoothed).
- skytwin: `tools/kitti_to_euroc.py` writes the given fixes (i % gps_every == 0) and the whole IMU
  as EuRoC, and `skytwin fuse --mode gps_imu --out causal --smoothed-out smoothed` runs on it.
- Score: 3-D position RMSE and max [m] at the fixes the estimators did not get (i % gps_every ≠ 0,
  i ≥ 1, the reference's first pose). Trajectories are linearly interpolated to those times (both
  skytwin outputs are ≥ 10 Hz). skytwin starts at its first usable fix (fix 0 sits before the log's
  1.9-s IMU gap, so the first used one is fix 10), while the reference starts at fix 1 with a 1-m prior
  on its position. So the ratios compare both on the held-out fixes inside skytwin's span. The
  reference on all of them is printed as well. The causal output's mean position NEES at those
  fixes is printed too (from its `.cov.csv`, the fix's own σ² added).

Prints a table and writes `kitti_gps_imu.json` in the work folder.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tools.kitti_to_euroc import REFERENCE_GPS_SIGMA_M, convert  # noqa: E402

#: the reference's one change: rotation precision on its priors (as shipped 0 = indeterminate)
REFERENCE_ROTATION_PRECISION = 1e-2


def run_reference(gps_every: int) -> tuple[np.ndarray, np.ndarray]:
    """(t, xyz) of the reference's final estimate at fixes first_gps_pose.. (see the module docstring)."""
    from gtsam import noiseModel
    from gtsam.examples import IMUKittiExampleGPS as ex
    from gtsam.symbol_shorthand import X

    with contextlib.redirect_stdout(io.StringIO()):
        calibration, imu, gps = ex.loadKittiData()
        first_gps_pose = 1
        rot = [REFERENCE_ROTATION_PRECISION] * 3
        noise_model_gps = noiseModel.Diagonal.Precisions(np.asarray(rot + [1.0 / 0.07] * 3))
        sigma_init_x = noiseModel.Diagonal.Precisions(np.asarray(rot + [1, 1, 1]))
        sigma_init_v = noiseModel.Diagonal.Sigmas(np.ones(3) * 1000.0)
        sigma_init_b = noiseModel.Diagonal.Sigmas(np.asarray([0.1] * 3 + [5.00e-05] * 3))
        isam = ex.optimize(gps, imu, sigma_init_x, sigma_init_v, sigma_init_b, noise_model_gps, calibration,
                           first_gps_pose, gps_every)
        est = isam.calculateEstimate()
    idx = range(first_gps_pose, len(gps))
    t = np.array([gps[i].time for i in idx])
    xyz = np.array([est.atPose3(X(i)).translation() for i in idx])
    return t, xyz


def read_tum(path: Path) -> tuple[np.ndarray, np.ndarray]:
    data = np.loadtxt(path, comments="#", ndmin=2)
    return data[:, 0], data[:, 1:4]


def score(t_est: np.ndarray, xyz_est: np.ndarray, t_ref: np.ndarray, xyz_ref: np.ndarray) -> dict:
    """RMSE / max / n of ‖est(t) − ref(t)‖ at the reference times inside the estimate's span."""
    inside = (t_ref >= t_est[0]) & (t_ref <= t_est[-1])
    interp = np.column_stack([np.interp(t_ref[inside], t_est, xyz_est[:, k]) for k in range(3)])
    err = np.linalg.norm(interp - xyz_ref[inside], axis=1)
    return {"rmse_m": float(np.sqrt(np.mean(err ** 2))), "max_m": float(err.max()), "n": int(inside.sum()),
            "n_outside": int((~inside).sum()), "first20s_rmse_m": float(np.sqrt(np.mean(
                err[t_ref[inside] < t_ref[0] + 20.0] ** 2)))}


def causal_nees(path: Path, t_ref: np.ndarray, xyz_ref: np.ndarray) -> dict:
    """Mean position NEES (3 dof; consistent ≈ 3) of the causal output at the held-out fixes inside its
    span, from the `.cov.csv` beside it. The tick at or before each fix is taken (what was output
    then), and the fix's own variance (eph² = 0.07 m²) is added: the reference is a fix, not truth."""
    from skytwin.io.trajectory import covariance_path, read_covariance_csv

    t_est, xyz_est = read_tum(path)
    t_cov, cov = read_covariance_csv(covariance_path(path))
    inside = (t_ref >= t_est[0]) & (t_ref <= t_est[-1])
    idx = np.clip(np.searchsorted(t_est, t_ref[inside] + 1e-6) - 1, 0, len(t_est) - 1)
    err = xyz_est[idx] - xyz_ref[inside]
    jdx = np.clip(np.searchsorted(t_cov, t_est[idx] - 1e-6), 0, len(t_cov) - 1)
    fix_var = np.eye(3) * REFERENCE_GPS_SIGMA_M ** 2
    values = np.array([e @ np.linalg.solve(c[:3, :3] + fix_var, e) for e, c in zip(err, cov[jdx], strict=True)])
    first = t_ref[inside] < t_ref[inside][0] + 10.0
    return {"nees_mean": float(values.mean()), "nees_median": float(np.median(values)),
            "nees_after_10s_mean": float(values[~first].mean())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--gps-every", type=int, default=10)
    parser.add_argument("--work", type=Path, help="work folder (default: a temporary one)")
    parser.add_argument("--skip-reference", action="store_true")
    parser.add_argument("--nonholonomic-sigma", type=float, metavar="M_S",
                        help="pass `skytwin fuse` the car's non-holonomic constraint (the reference has none)")
    parser.add_argument("--skytwin", default=str(Path(sys.executable).with_name("skytwin")))
    args = parser.parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="kitti_gps_imu_"))
    work.mkdir(parents=True, exist_ok=True)
    dataset = work / "kitti"
    convert(dataset, args.gps_every, 0)
    held = np.loadtxt(dataset / "heldout_gps.csv", delimiter=",", comments="#", ndmin=2)
    t_held, xyz_held = held[:, 0], held[:, 1:4]
    # the reference starts at fix 1: score both at the same held-out fixes
    from tools.kitti_to_euroc import gtsam_data_dir

    all_t = np.loadtxt(gtsam_data_dir() / "KittiGps_converted.txt", skiprows=1, delimiter=",")[:, 0]
    keep = t_held >= all_t[1] - 1e-6
    t_held, xyz_held = t_held[keep], xyz_held[keep]
    results: dict = {"gps_every": args.gps_every, "heldout_fixes": len(t_held)}
    if not args.skip_reference:
        start = time.perf_counter()
        try:
            t_ref, xyz_ref = run_reference(args.gps_every)
            results["reference"] = {**score(t_ref, xyz_ref, t_held, xyz_held), "wall_s": time.perf_counter() - start}
        except RuntimeError as error:  # e.g. gtsam's IndeterminateSystemException with sparse fixes
            results["reference_failed"] = str(error).strip().splitlines()[0]
            print(f"reference failed: {results['reference_failed']}")
    causal, smoothed = work / "causal.txt", work / "smoothed.txt"
    start = time.perf_counter()
    proc = subprocess.run([args.skytwin, "fuse", str(dataset), "--mode", "gps_imu", "--out", str(causal),
                           "--smoothed-out", str(smoothed), "--force",
                           *(["--nonholonomic-sigma", str(args.nonholonomic_sigma)] if args.nonholonomic_sigma
                             else [])],
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        print(proc.stderr, file=sys.stderr)
        return 1
    results["skytwin_wall_s"] = wall
    for name, path in (("smoothed", smoothed), ("causal", causal)):
        results[name] = score(*read_tum(path), t_held, xyz_held)
    results["causal"].update(causal_nees(causal, t_held, xyz_held))
    if "reference" in results:  # the ratio is taken on the fixes both cover (skytwin starts at its first fix)
        t_s = read_tum(smoothed)[0]
        common = (t_held >= t_s[0]) & (t_held <= t_s[-1])
        results["reference_all"] = results["reference"]
        results["reference"] = score(t_ref, xyz_ref, t_held[common], xyz_held[common])
    ref = results.get("reference", {}).get("rmse_m")
    print(f"KITTI GPS/IMU, every {args.gps_every}th fix given, {len(t_held)} held-out fixes")
    if "reference_all" in results:
        r = results["reference_all"]
        print(f"gtsam example on all {r['n']} of them: RMSE {r['rmse_m']:.3f} m, max {r['max_m']:.2f} m; below, "
              f"every row is scored on the {results['reference']['n']} inside skytwin's span")
    print(f"{'estimate':<22}{'RMSE [m]':>10}{'max [m]':>10}{'first 20 s':>12}{'× ref':>8}")
    for name in ("reference", "smoothed", "causal"):
        if name in results:
            r = results[name]
            ratio = f"{r['rmse_m'] / ref:.2f}" if ref else "-"
            label = "gtsam example" if name == "reference" else f"skytwin {name}"
            print(f"{label:<22}{r['rmse_m']:>10.3f}{r['max_m']:>10.2f}{r['first20s_rmse_m']:>12.2f}{ratio:>8}")
    if "smoothed" in results:
        print(f"causal / smoothed = {results['causal']['rmse_m'] / results['smoothed']['rmse_m']:.2f}")
    c = results["causal"]
    print(f"causal NEES (3 dof, consistent ≈ 3): mean {c['nees_mean']:.2f}, median {c['nees_median']:.2f}, "
          f"after the first 10 s {c['nees_after_10s_mean']:.2f}")
    (work / "kitti_gps_imu.json").write_text(json.dumps(results, indent=2))
    print(f"→ {work / 'kitti_gps_imu.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
