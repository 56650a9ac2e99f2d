"""`skytwin run`, the main job: one closed-loop flight with every estimator online, evaluation, report.

Stages (each one function call, each with a progress bar):
1. **flight** (`skytwin.flight.closed_loop.fly`): the "real" vehicle (the scenario's parameter errors and wind)
   flies the mission with its controller closed on `gps_vo_imu_twin`, never on truth, while every sensor is
   recorded into `dataset/` (EuRoC + TUM). Online in the loop: the rendered RGB-D frames and the IMU feed
   the VIO; the VIO, the GPS and the magnetometer feed both pose graphs (`gps_vo_imu`, `gps_vo_imu_naive`);
   the `--measurement` (default the raw GPS fixes, with the robust graph's attitude) and the twin's
   prediction (`skytwin twin serve` in its own process, over the signed MAVLink link, lock-step on
   simulation time) feed the twin EKF, whose output the controller flies.
2. **methods**: `vo_imu`, `gps_vo_imu`, `gps_vo_imu_naive`, `gps_vo_imu_twin` are the loop's causal outputs
   (the same code offline gives the same keyframe outputs); `gps_imu` runs over the recorded dataset.
3. **eval** (`skytwin.eval.evaluate`), the predictors' displacement scores (`prediction_scores`: the nominal
   twin run forward from the EKF output, the setpoint change, constant velocity) and **report**
   (`skytwin.flight.report`).

Outputs go to `OUT.partial/` with an `INCOMPLETE` marker; only a finished run is renamed to `OUT` (an older
`OUT` is replaced then). A failed or interrupted run leaves `OUT.partial/INCOMPLETE` saying why; a rerun
deletes it and starts again. `--realtime` paces the flight (and so every online estimator and the link) at
sensor rate, through the same code; only the offline gps_imu stage is not paced.
"""

from __future__ import annotations

import errno
import functools
import json
import logging
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skytwin.core.errors import ConfigError, DatasetError, SkytwinError
from skytwin.core.methods import METHODS as METHOD_TABLE
from skytwin.core.scenario import Scenario, load_scenario
from skytwin.flight.pacing import Pacer, progress_bar
from skytwin.io.marker import check_replaceable, write_marker

log = logging.getLogger(__name__)

#: default simulated duration [s]; None = the scenario's full length (`default`: 125 s, both GPS faults),
#: measured at 126–130 s wall on 2 quiet cores with every estimator online, within 10 min (README, "Main job")
DEFAULT_DURATION_S: float | None = None
METHODS = tuple(METHOD_TABLE)
INCOMPLETE = "INCOMPLETE"
SCORE_AFTER_S = 5.0  #: predictor scores skip the take-off transient [s]
WIND_SCORED_ABOVE_PAD_M = 0.5  #: a wind window is scored if the true height stays this far above the launch pad
FLIGHT_NOTE = ("The vehicle flew closed-loop on gps_vo_imu_twin's causal output (never on truth): the VIO on the "
               "rendered RGB-D frames and the IMU, both GPS/VIO pose graphs, and the twin EKF ran online in the "
               "loop, with the twin (nominal parameters, still air) in its own process over the signed MAVLink "
               "link. vo_imu, gps_vo_imu, gps_vo_imu_naive and gps_vo_imu_twin are the loop's causal outputs; "
               "gps_imu ran afterwards on the recorded sensor streams of the same flight.")


@dataclass
class RunOptions:
    """What `skytwin run` does (see the module docstring)."""

    scenario: str = "default"
    out: Path = Path("out/run")
    duration_s: float | None = DEFAULT_DURATION_S  #: None = the scenario's full length
    seed: int | None = None
    realtime: bool = False
    progress: bool = True
    measurement: str = "gps_fixes"  #: the twin EKF's measurement (gps_fixes, gps_vo_imu_naive as the paper, gps_vo_imu)
    link_guard_s: float = 30.0  #: lock-step wall-clock guard per twin answer [s]
    #: "png": the dataset with its images; "none": no images (trajectories, metrics, figures and the small
    #: sensor CSVs only; the report's sample frames are kept in memory). The same numbers either way.
    dataset: str = "png"
    camera_process: bool = True  #: render in a process of its own (the same numbers; False: in this one)


DATASET_CHOICES = ("png", "none")


@dataclass
class RunResult:
    out: Path
    metrics: dict
    report_md: Path
    report_html: Path
    timing: dict[str, float] = field(default_factory=dict)


# ---- stage 2: the methods' trajectories -------------------------------------------------------------------------
def collect_methods(dataset: Path, flight, scenario: Scenario, progress: bool = True) -> dict:
    """{name: FusionResult} for every method of the flight: `vo_imu`, `gps_vo_imu`, `gps_vo_imu_naive` and
    `gps_vo_imu_twin` as they ran online in the loop; `gps_imu` over the recorded dataset (coverage checked),
    both with the scenario's estimator options."""
    from skytwin.core.errors import FusionError
    from skytwin.flight.closed_loop import gps_imu_options, pose_graph_options
    from skytwin.fusion import run as fr
    from skytwin.fusion.vio_track import VioTrack

    online = flight.online
    vio_track = VioTrack.from_estimates(online.vio_keyframes)
    bar = progress_bar(progress, "2/3 gps_imu + vo_imu", 2, "methods")
    try:
        out = {"gps_imu": fr.fuse_gps_imu(dataset, gps_imu_options(scenario))}
        bar.update(1)
        out["vo_imu"] = fr.vo_imu_in_enu(dataset, vio_track, pose_graph_options(scenario))
        bar.update(1)
    finally:
        bar.close()
    for name in ("gps_vo_imu", "gps_vo_imu_naive"):
        out[name] = fr.FusionResult(name, online.causal[name], online.smoothed[name], online.fixes[name],
                                    dict(online.stats.get(name, {})))
    out["gps_vo_imu_twin"] = fr.FusionResult("gps_vo_imu_twin", flight.twin_estimates, [], [], {})
    t0, t1 = float(vio_track.t[0]), float(vio_track.t[-1])
    for name, result in out.items():
        if name in online.failed:  # scored on what it estimated before it failed, and marked so
            log.error("%s failed in flight at %s; it is scored on its estimates up to then and marked failed",
                      name, online.failed[name])
            if not result.causal:
                raise FusionError(f"{name} failed in flight before its first estimate ({online.failed[name]})")
            continue
        fr.check_coverage(result, t0, t1)
    return out


# ---- the job ---------------------------------------------------------------------------------------------------
def _check_writable(out: Path) -> None:
    parent = out.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        probe = parent / f".skytwin-write-test-{os.getpid()}"
        probe.write_text("x")
        probe.unlink()
    except OSError as error:
        raise DatasetError(f"--out {out}: cannot write in {parent} ({error.strerror})") from None
    if out.exists() and not out.is_dir():
        raise DatasetError(f"--out {out}: exists and is not a folder")
    check_replaceable(out)  # only an empty folder or one carrying skytwin's marker is replaced


def _mark(partial: Path, text: str) -> None:
    try:
        (partial / INCOMPLETE).write_text(text + "\n")
    except OSError:
        log.error("could not write %s", partial / INCOMPLETE)


def load_run_scenario(name: str, duration_s: float | None, seed: int | None) -> Scenario:
    """The scenario, truncated/reseeded; a clear ConfigError for unknown names, bad YAML or bad values."""
    if duration_s is not None and not duration_s > 0:
        raise ConfigError(f"--duration {duration_s}: must be > 0")
    scenario = load_scenario(name)
    if duration_s is not None and duration_s > scenario.duration_s:
        log.warning("--duration %.1f s is longer than scenario %r (%.1f s); flying %.1f s", duration_s,
                    scenario.name, scenario.duration_s, scenario.duration_s)
        duration_s = scenario.duration_s
    scenario = scenario.with_overrides(duration_s=duration_s, seed=seed)
    from skytwin.flight.closed_loop import check_estimator_options

    check_estimator_options(scenario)  # a bad estimator option fails here, before anything flies
    return scenario


def run(options: RunOptions) -> RunResult:
    """The main job (module docstring). Raises SkytwinError subclasses with a clear message."""
    scenario = load_run_scenario(options.scenario, options.duration_s, options.seed)
    out = Path(options.out)
    _check_writable(out)
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        if not (partial / INCOMPLETE).is_file():
            check_replaceable(partial)
        log.info("removing %s left by an earlier incomplete run", partial)
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    write_marker(partial, "run")
    _mark(partial, f"skytwin run in progress (pid {os.getpid()}); not a complete output")
    try:
        result = _run_stages(scenario, options, partial)
    except KeyboardInterrupt:
        _mark(partial, "INTERRUPTED (Ctrl-C): partial output, not complete; rerun `skytwin run` to start again")
        raise
    except OSError as error:
        reason = "the disk is full" if error.errno == errno.ENOSPC else (error.strerror or str(error))
        _mark(partial, f"FAILED: {reason}")
        raise DatasetError(f"{partial}: {reason} ({error}); partial output left marked {INCOMPLETE}") from None
    except SkytwinError as error:
        _mark(partial, f"FAILED: {error}")
        if "No space left" in str(error):
            raise DatasetError(f"the disk is full ({error}); partial output in {partial} marked {INCOMPLETE}") \
                from None
        raise
    except BaseException as error:
        _mark(partial, f"FAILED: {error!r}")
        raise
    (partial / INCOMPLETE).unlink()
    if out.exists():
        old = out.with_name(out.name + ".old")
        if old.exists():
            shutil.rmtree(old)
        out.rename(old)
        partial.rename(out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        partial.rename(out)
    result.out = out
    result.report_md, result.report_html = out / "report.md", out / "report.html"
    return result


def _run_stages(scenario: Scenario, options: RunOptions, work: Path) -> RunResult:
    from skytwin.eval.evaluate import evaluate
    from skytwin.flight.closed_loop import LoopOptions, fly
    from skytwin.flight.report import write_report

    timing: dict[str, float] = {}
    wall0 = time.perf_counter()
    pacer = Pacer(options.realtime, "flight")

    def lap(name: str, t0: float) -> None:
        timing[f"{name}_s"] = round(time.perf_counter() - t0, 3)

    t0 = time.perf_counter()
    loop = LoopOptions(measurement=options.measurement, link_guard_s=options.link_guard_s,
                       images=options.dataset == "png", camera_process=options.camera_process)
    flight = fly(scenario, work / "dataset", work, loop, progress=options.progress, pacer=pacer)
    lap("flight", t0)
    t0 = time.perf_counter()
    fused = collect_methods(flight.dataset, flight, scenario, options.progress)
    lap("methods", t0)
    t0 = time.perf_counter()
    bar = progress_bar(options.progress, "3/3 eval + report", 2, "steps")
    metrics, results = evaluate(flight.dataset, write_trajectories(work / "trajectories", fused, flight))
    for name, why in flight.online.failed.items():  # metrics.json names a method that failed in flight
        metrics["methods"][name]["failed"] = why
    lap("eval", t0)
    bar.update(1)
    t0 = time.perf_counter()
    metrics["prediction"] = prediction_scores(flight, scenario, loop.setpoint_rate_hz)
    lap("prediction", t0)
    metrics["wind"] = wind_score(work / "trajectories" / "wind.csv", flight.dataset)
    metrics["vio_calibration"] = vio_calibration_score(flight)
    t0 = time.perf_counter()
    settings, metrics["scenario"]["flight"] = flight_summary(flight, scenario, options)
    if options.realtime:  # how far the paced flight fell behind sensor time (0 = kept real time)
        timing["realtime_lag_flight_s"] = round(pacer.max_lag_s, 3)
    metrics["timing"] = {**metrics.get("timing", {}), **timing, "total_s": round(time.perf_counter() - wall0, 3)}
    write_report(work, scenario, metrics, results, flight, settings, FLIGHT_NOTE)
    lap("report", t0)
    bar.update(1)
    bar.close()
    metrics["timing"]["report_s"] = timing["report_s"]
    metrics["timing"]["total_s"] = round(time.perf_counter() - wall0, 3)
    (work / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=False) + "\n")
    return RunResult(work, metrics, work / "report.md", work / "report.html", metrics["timing"])


def wind_score(wind_csv: Path, dataset: Path) -> dict:
    """metrics.json `wind`: the estimate's horizontal RMSE over 10-s window means after 30 s against the dataset's
    truth/wind.csv, over the windows flown throughout (`skytwin.eval.wind`; the truth's first height is the launch
    pad's; None and 0 windows where the dataset has no wind truth)."""
    from skytwin.io.wind_csv import read_wind_csv

    est = read_wind_csv(wind_csv)
    return wind_truth_score(est.t, est.wind_world, dataset)


def wind_truth_score(t: np.ndarray, wind_world: np.ndarray, dataset: Path) -> dict:
    """`wind_score` of an estimate series (t [s], N×3 ENU [m/s]) against the dataset's truth."""
    from skytwin.eval.wind import wind_rmse_h
    from skytwin.io.truth import TruthReader

    truth = TruthReader(dataset).wind()
    if truth is None:
        return {"rmse_h_10s_m_s": None, "n_windows": 0}
    return wind_rmse_h(t, wind_world, truth.t, truth.wind_world, in_flight=truth_in_flight(dataset))


def wind_scored_spans(t: np.ndarray, wind_world: np.ndarray, dataset: Path) -> list[tuple[float, float]]:
    """The (start, end) spans [s] `wind_truth_score` scores ([] without wind truth), for the report's figure."""
    from skytwin.eval.wind import scored_spans, scored_windows
    from skytwin.io.truth import TruthReader

    truth = TruthReader(dataset).wind()
    if truth is None:
        return []
    return scored_spans(*scored_windows(t, wind_world, truth.t, truth.wind_world, in_flight=truth_in_flight(dataset)))


def truth_in_flight(dataset: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], flags): the truth's height WIND_SCORED_ABOVE_PAD_M above its first (the launch pad's)."""
    from skytwin.io.truth import TruthReader

    state = TruthReader(dataset).groundtruth()
    height = state.position_world[:, 2]
    return state.t, height - height[0] >= WIND_SCORED_ABOVE_PAD_M


def vio_calibration_score(flight) -> dict:
    """metrics.json `vio_calibration`: which calibration states the online VIO estimated, and the written
    prior's and (when estimated) the estimate's errors against the rig's truth (`skytwin.eval.calibration`;
    `errors` None where the dataset has no camera truth)."""
    from skytwin.eval.calibration import calibration_errors
    from skytwin.vio.calibration import calibration_table

    calibration = flight.online.calibration
    o = calibration.options if calibration is not None else None
    estimated = {"time_offset": bool(o and o.time_offset),  # the mount from frame pairs or as a smoother state
                 "extrinsic_rotation": bool(o and (o.extrinsic_rotation or o.mount_in_smoother))}
    table = calibration_table(calibration) if calibration is not None and calibration.enabled \
        else (np.zeros(0), np.zeros((0, 7)), np.zeros((0, 7)))
    return {"estimated": estimated, "errors": calibration_errors(flight.dataset, *table)}


def write_trajectories(folder: Path, fused: dict, flight) -> list[Path]:
    """Every method's causal trajectory + covariance and the files its table entry lists (the pose graphs'
    per-fix decisions, the twin EKF's per-step records), the wind estimate (`wind.csv`) and the body's ground
    truth; the trajectory paths."""
    from skytwin.fusion.run import fixes_csv_text
    from skytwin.fusion.twin_ekf import records_csv_text
    from skytwin.io.ekf_inputs import write_ekf_inputs
    from skytwin.io.trajectory import write_tum, write_tum_estimates
    from skytwin.io.truth import TruthReader
    from skytwin.io.wind_csv import write_wind_csv

    folder.mkdir()
    paths = []
    for name, entry in METHOD_TABLE.items():
        path = folder / f"{name}.txt"
        write_tum_estimates(path, fused[name].causal)
        paths.append(path)
        if "fixes.csv" in entry.outputs:  # each GPS fix's decision, as `skytwin fuse` writes them
            (folder / f"{name}.fixes.csv").write_text(fixes_csv_text(fused[name].fixes))
        if "decisions.csv" in entry.outputs:  # the twin EKF's NIS, CUSUM and fault flags, one row per step
            (folder / f"{name}.decisions.csv").write_text(records_csv_text(flight.ekf_records))
        if "inputs.npz" in entry.outputs:  # what the twin EKF was given, for `skytwin twin replay`
            write_ekf_inputs(folder / f"{name}.inputs.npz", flight.ekf_inputs, flight.ekf_options_json)
    write_wind_csv(folder / "wind.csv", flight.wind_estimates)
    calibration = flight.online.calibration
    if calibration is not None and calibration.enabled:  # the VIO's online calibration, as `skytwin vio` writes it
        from skytwin.io.calibration_csv import calibration_path, write_calibration_csv
        from skytwin.vio.calibration import calibration_table

        write_calibration_csv(calibration_path(folder / "vo_imu.txt"), *calibration_table(calibration))
    gt = TruthReader(flight.dataset).groundtruth()
    write_tum(folder / "groundtruth.txt", gt.t, gt.position_world, gt.quat_wxyz)
    return paths


def flight_summary(flight, scenario: Scenario, options: RunOptions) -> tuple[dict, dict]:
    """(the report's settings, metrics.json's `scenario.flight`): how the loop was closed and how it went."""
    link = flight.link
    scored = flight.t >= SCORE_AFTER_S
    predictors = {name: _rms_finite(pred[scored] - flight.truth[scored])
                  for name, pred in (("twin", flight.twin_prediction), ("setpoint", flight.setpoint_prediction))}
    graph_ranges = flight.online.stats.get("gps_vo_imu", {}).get("ground_ranges", {})
    ranges = {"measured": int(flight.ground_ranges), "used": sum(r.range_used for r in flight.ekf_records),
              "gps_vo_imu_used": int(graph_ranges.get("used", 0))}
    settings = {"scenario": scenario.name, "seed": scenario.seed, "duration_s": scenario.duration_s,
                "realtime": options.realtime, "ekf_measurement": options.measurement,
                "wind_mean_m_s": round(flight.wind_mean_m_s, 3),
                "twin_parameters_differ_from_truth": flight.truth_params_differ,
                "flight_control": f"gps_vo_imu_twin (twin EKF on the online {options.measurement} + the twin)",
                "armed_at_s": round(float(flight.armed_at_s), 3),
                "twin_link": (f"MAVLink 2, signed, lock-step, twin in its own process; {link.get('sent_estimates')} "
                              f"estimates sent, {link.get('predictions')} predictions back, "
                              f"{link.get('no_prediction')} answered without a prediction"),
                "flight_control_rmse_m": round(_rms_finite(flight.control - flight.truth), 3),
                "flight_measurement_rmse_m": round(_rms_finite(flight.measurement - flight.truth), 3),
                "twin_prediction_rmse_m": round(predictors["twin"], 3),
                "setpoint_prediction_rmse_m": round(predictors["setpoint"], 3),
                "vio_keyframes": len(flight.online.vio_keyframes), "dataset": options.dataset,
                "ground_strikes": "; ".join(f"{g.t:.1f} s (an IMU shock of {g.shock_m_s2:.0f} m/s², the twin EKF "
                                            f"{g.ekf_height_m:.1f} m above the pad)"
                                            for g in flight.ground_strikes) or "none",
                "ground_ranges": (f"{ranges['measured']} from the depth camera's ground plane, {ranges['used']} "
                                  f"inside the twin EKF's height gate, {ranges['gps_vo_imu_used']} in the robust "
                                  "pose graph (one every 0.5 s at most)"),
                "gps_vo_imu_receiver_model": _receiver_model(flight.online.stats.get("gps_vo_imu", {}))}
    summary = {"control": "gps_vo_imu_twin", "ekf_measurement": options.measurement,
               "armed_at_s": round(float(flight.armed_at_s), 3),
               "predictor_rmse_m": {k: round(v, 4) for k, v in predictors.items()}, "note": FLIGHT_NOTE,
               "ground_strikes": [{"t_s": round(g.t, 3), "shock_m_s2": round(g.shock_m_s2, 1),
                                   "ekf_height_above_pad_m": round(g.ekf_height_m, 2)} for g in flight.ground_strikes],
               "ground_ranges": ranges}
    return settings, summary


def _receiver_model(graph_stats: dict) -> str:
    """The robust graph's GPS error split, as it ended the flight: measured on the fixes, or the given one."""
    share = graph_stats.get("gps_bias_share")
    if share is None:
        return "no bias model"
    how = ("measured on the fixes against the VIO" if graph_stats.get("gps_model") == "estimated" else
           "as given (too few fix-to-fix changes to measure it)")
    return f"slow share {share:.2f} of eph²/epv², {how}; τ {graph_stats.get('gps_bias_tau_s'):g} s"


PREDICTION_EVERY_S = 1.0  #: start times of the displacement scores, subsampled (each twin run costs ≈ 3 s of physics)


def prediction_scores(flight, scenario: Scenario, setpoint_rate_hz: float,
                      every_s: float = PREDICTION_EVERY_S) -> dict[str, dict[str, float]]:
    """metrics.json's `prediction[h][predictor]` = RMS [m] of the 3-D error of the predicted displacement
    against the true p(t+h) − p(t), at the EKF's estimate times t ≥ SCORE_AFTER_S on an `every_s` grid
    (subsampled: one nominal-twin forward run per start time) with t + h ≤ the flight's end. Predictors,
    from what was known at t: `twin` (`skytwin.twin.forward`, from the EKF output at t, flying the mission's
    setpoints), `setpoint` sp(t+h) − sp(t), `constant_velocity` v̂(t)·h with v̂ the EKF velocity. The truth
    (the flight's per-estimate true positions) is read only here, for scoring."""
    from skytwin.eval.prediction import HORIZONS_S, horizon_key, score_displacements, true_displacements
    from skytwin.flight.rig import build_trajectory
    from skytwin.twin.forward import twin_displacements
    from skytwin.twin.predictor import still_air_sim
    from skytwin.vehicle.params import load_nominal_params

    trajectory = build_trajectory(scenario.trajectory, scenario.duration_s)
    # the start times' forward runs overlap (each flies max(horizons) of setpoints from a start every
    # `every_s`), so each setpoint time is sampled once; a Setpoint is immutable, so sharing it is safe
    setpoint_at = functools.cache(trajectory.setpoint)
    params = load_nominal_params()
    sim = still_air_sim(params)  # one simulator for every forward run: each resets it at its start
    t_end = float(flight.t[-1])
    starts = [e for e in flight.twin_estimates
              if e.t >= SCORE_AFTER_S - 1e-9 and abs(e.t / every_s - round(e.t / every_s)) < 1e-6
              and e.velocity_world is not None and np.isfinite(e.velocity_world).all()
              and np.isfinite(e.position_world).all()]
    h = np.asarray(HORIZONS_S)
    t = np.array([e.t for e in starts])
    v0 = np.array([e.velocity_world for e in starts]).reshape(-1, 3)
    twin = np.full((len(starts), len(h), 3), np.nan)
    for i, e in enumerate(starts):
        reach = h[e.t + h <= t_end + 1e-9]
        if reach.size:
            twin[i, :reach.size] = twin_displacements(e, setpoint_at, reach, setpoint_rate_hz, params, sim=sim)
    out: dict[str, dict[str, float]] = {}
    for j, hj in enumerate(h):
        true = true_displacements(flight.t, flight.truth, t, float(hj))
        sp = np.array([setpoint_at(tk + hj).position_world - setpoint_at(tk).position_world
                       for tk in t]).reshape(-1, 3)
        sp[t + hj > t_end + 1e-9] = np.nan
        cv = v0 * hj
        cv[t + hj > t_end + 1e-9] = np.nan
        scores = score_displacements({"twin": twin[:, j], "setpoint": sp, "constant_velocity": cv}, true)
        out[horizon_key(hj)] = {k: round(v, 4) if np.isfinite(v) else None for k, v in scores.items()}
    return out


def _rms_finite(err: np.ndarray) -> float:
    from skytwin.eval.metrics import rmse

    return rmse(err[np.isfinite(err).all(axis=1)])


def summary_table(metrics: dict) -> str:
    """A plain-text table of the methods' main metrics."""
    head = f"{'method':<18} {'ATE [m]':>8} {'aligned':>8} {'RPE 1m':>8} {'RPE 10m':>8} {'NEES':>7} {'fault max':>10}"
    lines = [head, "-" * len(head)]

    def f(v, w=8):
        return f"{v:>{w}.3f}" if isinstance(v, int | float) else f"{'-':>{w}}"

    for name, m in metrics["methods"].items():
        fw = m.get("fault_windows") or {}
        lines.append(f"{name:<18} {f(m['ate_m'])} {f(m['ate_aligned_m'])} {f(m['rpe_1m'])} {f(m['rpe_10m'])} "
                     f"{f(m['nees_mean'], 7)} {f(fw.get('max_m'), 10)}")
    for name, m in metrics["methods"].items():
        if m.get("failed"):
            lines.append(f"{name} FAILED in flight at {m['failed']}: scored on its estimates up to then")
    return "\n".join(lines)
