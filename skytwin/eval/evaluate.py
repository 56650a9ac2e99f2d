"""`skytwin eval` task: score trajectory files against a dataset's truth; build `metrics.json`.

Per trajectory (method name = file stem, e.g. `gps_vo_imu.txt` → `gps_vo_imu`):
- `ate_m`: evo APE translation RMSE — unaligned for a method whose declared frame is ENU, SE(3)-aligned for
  one in its own gauge (VIO/VO alone: their world frame is not ENU); the frame comes from the method table
  (`skytwin.core.methods`) or, for a trajectory that is not one of ours, from the caller (`--frame`);
- `ate_aligned_m`: SE(3)-aligned ATE, for every method;
- `rpe_1m`, `rpe_10m`: evo RPE translation RMSE over 1 m and 10 m of path (None if shorter);
- `nees_mean`: mean position NEES (3 dof) from the `.cov.csv` beside the trajectory, in the method's
  declared frame: on the `ate_m` error in ENU; in its own gauge for a VIO (anchored at its first pose by
  yaw and translation, where its covariance starts, not after a whole-trajectory fit that the covariance
  does not describe); None without a cov file;
- `nees_outside_faults_mean`: the same mean over the poses outside the GPS fault windows: a fault makes any
  estimator that takes it in inconsistent by design, so this is the covariance's own consistency;
- `fault_windows`: max and RMSE of the `ate_m` error inside `gps0/faults.csv` windows (None if none);
- `camera_fault_windows`: the same inside the union of `cam0/faults.csv` windows (the scenario's camera
  faults, in true exposure time [s]; None without any, or where no pose falls inside one);
- `outside_faults_rmse_m`: its RMSE outside them;
- `after_faults_rmse_m`: its RMSE over [end + 30 s, end + 60 s) after each window, outside every window (None
  if the flight ends before); `lifecycle`: the fault lifecycle from a `.decisions.csv` beside the trajectory
  (`skytwin.eval.lifecycle`), for a method that writes one;
- `poses_matched`, `trajectory_coverage`, `truth_coverage`: what the scores rest on (skytwin.eval.coverage).
Everything except `timing` is deterministic.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.core.errors import DatasetError, EvalError, SkytwinError
from skytwin.eval.coverage import coverage, require_coverage
from skytwin.eval.lifecycle import after_windows, lifecycle_metrics, read_decisions
from skytwin.eval.metrics import (
    anchor_at_first_pose,
    associate,
    nees,
    rmse,
    rpe_translation_rmse,
    translation_errors,
    umeyama_se3,
    window_mask,
)
from skytwin.io.trajectory import read_estimate_track
from skytwin.io.truth import TruthReader

NEES_DOF = 3
MAX_DIFF_S = 0.01  # association tolerance [s] (evo's default)


log = logging.getLogger(__name__)


@dataclass
class MethodResult:
    """One scored trajectory: the metrics dict plus the series the plots need."""

    name: str
    metrics: dict[str, Any]
    t: np.ndarray
    error: np.ndarray  # N×3, the ate_m error vectors [m]
    sigma: np.ndarray | None  # N×3 position 1-σ [m], or None
    aligned: bool
    #: N×3, the error the covariance describes [m]: `error` in ENU; a VIO's in its gauge (anchored at its first
    #: pose), where its `sigma` is given and its NEES scored
    covariance_error: np.ndarray | None = None


def declared_frame(name: str, frames: dict[str, str] | None = None, source: str | Path | None = None) -> str:
    """The frame trajectory `name` is expressed in: the caller's, else the method table's; EvalError if
    neither says."""
    from skytwin.core.methods import METHODS, method

    if frames and name in frames:
        return frames[name]
    known = method(name)
    if known is None:
        raise EvalError(f"{source or 'trajectory'}: {name!r} is not a known method ({', '.join(METHODS)}); "
                        f"declare its frame with --frame {name}=enu (world ENU) or --frame {name}=gauge (its own "
                        "gauge)")
    return known.frame


def _finite_or_none(value: float | None) -> float | None:
    return None if value is None or not np.isfinite(value) else round(float(value), 6)


def _mean_or_none(values: np.ndarray | None) -> float | None:
    """The mean of the finite `values`, or None when there are none."""
    if values is None or not np.isfinite(values).any():
        return None
    return _finite_or_none(float(np.nanmean(values)))


def _window_stats(norms: np.ndarray, inside: np.ndarray) -> dict[str, float | None] | None:
    """`{max_m, rmse_m}` of the error norms [m] where `inside` holds; None where it holds nowhere."""
    if not inside.any():
        return None
    return {"max_m": _finite_or_none(norms[inside].max()), "rmse_m": _finite_or_none(rmse(norms[inside]))}


def score_trajectory(path: str | Path, truth, windows: list[tuple[float, float]], name: str | None = None,
                     frame: str | None = None,
                     camera_windows: list[tuple[float, float]] | None = None) -> MethodResult:
    """Score one TUM trajectory (and its `.cov.csv` if present) against ground truth arrays.

    `windows` are the GPS fault windows, `camera_windows` the camera fault windows ([start, end) [s])."""
    path = Path(path)
    name = name or path.stem
    try:
        track = read_estimate_track(path)
    except DatasetError as error:
        raise EvalError(f"{path}: {error}") from None
    traj = track.trajectory
    if len(traj.t) < 3:
        raise EvalError(f"{path}: needs at least 3 poses, has {len(traj.t)}")
    assoc = associate(traj.t, truth.t, MAX_DIFF_S)
    t = traj.t[assoc.i_est]
    p_est, q_est = traj.position_world[assoc.i_est], traj.quat_wxyz[assoc.i_est]
    p_ref, q_ref = truth.position_world[assoc.i_ref], truth.quat_wxyz[assoc.i_ref]
    R, tr = umeyama_se3(p_est, p_ref)
    p_aligned = p_est @ R.T + tr
    err_unaligned = translation_errors(p_est, p_ref)
    err_aligned = translation_errors(p_aligned, p_ref)
    aligned = (frame or declared_frame(name)) == "gauge"
    err = err_aligned if aligned else err_unaligned
    from scipy.spatial.transform import Rotation

    q_for_rpe = q_est
    if aligned:
        rot = Rotation.from_matrix(R) * Rotation.from_quat(q_est[:, [1, 2, 3, 0]])
        q_for_rpe = rot.as_quat()[:, [3, 0, 1, 2]]
    p_for_rpe = p_aligned if aligned else p_est
    sigma, covariance_error, nees_values = None, None, None
    if track.covariance_rows:
        matched = track.matched[assoc.i_est]
        if matched.all():
            nees_err, nees_cov = err, track.covariance[assoc.i_est][:, :3, :3]
            if aligned:  # in the method's own gauge: anchored at its first pose, where its covariance starts
                Ra, ta = anchor_at_first_pose(p_est[0], q_est[0], p_ref[0], q_ref[0])
                nees_err = translation_errors(p_est @ Ra.T + ta, p_ref)
                nees_cov = Ra @ nees_cov @ Ra.T
            sigma = np.sqrt(np.clip(np.einsum("nii->ni", nees_cov), 0, None))
            covariance_error = nees_err
            nees_values = nees(nees_err, nees_cov)
        else:
            raise EvalError(f"{track.covariance_file}: {int(np.sum(~matched))} trajectory poses have no "
                            "covariance row")
    inside = window_mask(t, windows)
    norms = np.linalg.norm(err, axis=1)
    metrics = {
        "ate_m": _finite_or_none(rmse(err)),
        "ate_aligned_m": _finite_or_none(rmse(err_aligned)),
        "rpe_1m": _finite_or_none(rpe_translation_rmse(t, p_ref, q_ref, p_for_rpe, q_for_rpe, 1.0)),
        "rpe_10m": _finite_or_none(rpe_translation_rmse(t, p_ref, q_ref, p_for_rpe, q_for_rpe, 10.0)),
        "nees_mean": _mean_or_none(nees_values),
        "nees_outside_faults_mean": _mean_or_none(None if nees_values is None else nees_values[~inside]),
        "fault_windows": _window_stats(norms, inside),
        "outside_faults_rmse_m": _finite_or_none(rmse(norms[~inside])) if (~inside).any() else None,
        **_after_faults(t, norms, inside, windows, path),
        "camera_fault_windows": _window_stats(norms, window_mask(t, camera_windows or [])),
        **coverage(traj.t, t, truth.t),
    }
    return MethodResult(name, metrics, t, err, sigma, aligned, covariance_error)


def _after_faults(t: np.ndarray, norms: np.ndarray, inside: np.ndarray, windows: list[tuple[float, float]],
                  path: Path) -> dict[str, Any]:
    """`after_faults_rmse_m`, and `lifecycle` when the method wrote its decisions (module docstring)."""
    out: dict[str, Any] = {}
    if windows:
        after = window_mask(t, after_windows(windows)) & ~inside
        out["after_faults_rmse_m"] = _finite_or_none(rmse(norms[after])) if after.any() else None
    decisions = path.with_name(path.stem + ".decisions.csv")
    if decisions.is_file():
        out["lifecycle"] = lifecycle_metrics(*read_decisions(decisions), windows)
    return out


def truth_scenario_gaps(scenario: dict[str, Any]) -> list[str]:
    """The top-level keys every `Scenario.truth_dump` writes that `scenario` lacks."""
    from skytwin.core.scenario import TRUTH_OPTIONAL, Scenario

    return [k for k in Scenario.model_fields if k not in TRUTH_OPTIONAL and k not in scenario]


def scenario_info(truth_reader: TruthReader) -> dict[str, Any]:
    info: dict[str, Any] = {"dataset": truth_reader.root.name}
    scenario: dict[str, Any] = {}
    if (truth_reader.root / "truth" / "scenario.yaml").is_file():  # foreign datasets have none
        try:
            scenario = truth_reader.scenario() or {}
        except SkytwinError as error:
            raise EvalError(f"{truth_reader.root}/truth/scenario.yaml: {error}") from None
        missing = truth_scenario_gaps(scenario)
        if missing:  # a whole truth_dump has every key: this one was cut short or edited
            log.warning("%s/truth/scenario.yaml: missing %s (a truncated file?); scored without them",
                        truth_reader.root, ", ".join(missing))
    for key in ("name", "seed", "duration_s"):
        if key in scenario:
            info[key] = scenario[key]
    info["faults"] = [[f.t_start_s, f.t_end_s, f.kind, f.axis, f.magnitude] for f in truth_reader.faults()]
    if (truth_reader.root / "mav0" / "cam0" / "faults.csv").is_file():  # older data has none
        info["camera_faults"] = [[f.t_start_s, f.t_end_s, f.kind, f.magnitude] for f in truth_reader.camera_faults()]
    calibration = truth_reader.calibration()
    if calibration is not None and "cam0" in calibration:  # older data has no truth calibration
        from skytwin.eval.reprojection import calibration_reprojection_px
        from skytwin.io.sensor_yaml import read_yaml

        cam0 = truth_reader.root / "mav0" / "cam0" / "sensor.yaml"
        try:
            info["calibration_reprojection"] = calibration_reprojection_px(read_yaml(cam0), calibration["cam0"],
                                                                           str(cam0))
        except (KeyError, TypeError, ValueError) as error:
            raise EvalError(f"{truth_reader.root}/truth/calibration.yaml or {cam0}: malformed ({error})") from None
    info["nees_dof"] = NEES_DOF
    info["association_max_diff_s"] = MAX_DIFF_S
    return info


def evaluate(dataset: str | Path, trajectories: list[str | Path], frames: dict[str, str] | None = None,
             min_coverage: float | None = None) -> tuple[dict[str, Any], list[MethodResult]]:
    """Score each trajectory against the dataset's truth; returns (metrics.json dict, per-method series).

    `frames` declares the frame (enu or gauge) of trajectories that are not in the method table.
    `min_coverage` (a fraction): an EvalError for a trajectory whose poses or truth span are covered less;
    None scores whatever matches (the coverage is recorded in each method's metrics either way).
    """
    for path in trajectories:
        declared_frame(Path(path).stem, frames, path)  # an undeclared frame fails before any work
    start = time.perf_counter()
    reader = TruthReader(dataset)
    try:
        truth = reader.groundtruth()
        faults = reader.faults()
        camera_faults = reader.camera_faults()
    except DatasetError as error:
        raise EvalError(f"{dataset}: cannot read the truth ({error})") from None
    windows = [(f.t_start_s, f.t_end_s) for f in faults]
    camera_windows = [(f.t_start_s, f.t_end_s) for f in camera_faults]
    results: list[MethodResult] = []
    for path in trajectories:
        result = score_trajectory(path, truth, windows, frame=declared_frame(Path(path).stem, frames),
                                  camera_windows=camera_windows)
        if min_coverage is not None:
            require_coverage(path, result.metrics, f"{reader.root}/mav0/state_groundtruth_estimate0", min_coverage)
        if any(r.name == result.name for r in results):
            raise EvalError(f"two trajectories are named {result.name!r}; method names come from file stems")
        results.append(result)
    document = {"scenario": scenario_info(reader), "methods": {r.name: r.metrics for r in results},
                "timing": {"eval_s": round(time.perf_counter() - start, 3)}}
    return document, results
