"""What the twin is re-synchronised to, offline: the multi-sensor estimate (as flown) or the twin EKF's own output.

For each `skytwin run` folder (a study's cells: STUDY/cells/*/seed_*/run), the MuJoCo twin (nominal, still
air) and the twin EKF run again side by side over the flight's recorded streams: the dataset's `imu0` and
`setpoint0` for the twin, `trajectories/gps_vo_imu_twin.inputs.npz` for the EKF's measurements, body velocity
and barometer samples. Only what the twin is sent changes:

- `measurement`: the robust graph's estimate (`gps_vo_imu`), as the flight sends it. The flight sends the
  graph's estimate carried to each step; offline it is rebuilt from `gps_vo_imu.txt` (the last pose at or
  before the step, carried at the pose's finite-difference velocity), so this row is close to the flight's,
  not equal to it;
- `filter`: the EKF's own last output carried to the step (`TwinEkfOptions.twin_resync: filter`);
- `filter+`: the same, with `--set` overrides (default: the attitude process noise the twin's increments
  need, `q_attitude_sigma_rad: 0.25`, and the barometer bias's Markov share, `baro_bias_sigma_m: 1.0`);
- `height`, `height+`: the graph's estimate at the EKF's own height and vertical velocity
  (`twin_resync: measurement_filter_height`), without and with the overrides.

`--modes` picks the rows (default: all five). `--twin FIELD=VALUE` sets a `TwinPredictorOptions` field of the
replayed twin (e.g. `trim_to_attitude=true`: its cascade trimmed to the re-synced tilt at each re-sync).

Scored with skytwin's own evaluation against the run's truth, with each step's velocity NIS (3 dof) gate
failure share. The vehicle flew on the flight's own EKF, so this is the filter on the same inputs, not the
closed loop with the change.

And the twin's own step increments, which are what the EKF propagates with: over each step with a fresh twin
prediction after the first 5 s, the RMS [m/s] of the twin's velocity increment v_twin(t₁) − v_base against the
true velocity change over the same interval, beside the RMS of that true change (what a constant-velocity model
errs by), and the median rotation increment [°] against the true one. `--flown` prints these for the increments
the flight itself recorded (no replay). `--truth` re-synchronises the twin to the TRUE state every 0.1 s instead
(a `hard` re-sync: the state is taken as it is) and scores the same increments: what the twin's own re-sync and
controller do when the state it is handed is exact (a diagnostic of the twin, never an estimator's input).

    .venv/bin/python benchmarks/twin_resync.py RUN_OR_STUDY [--set FIELD=VALUE ...] [--twin FIELD=VALUE ...]
        [--modes ROWS] [--flown | --truth]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from skytwin.core.measurements import ImuSample, PoseEstimate
from skytwin.core.twin_ekf_options import TwinEkfOptions
from skytwin.eval.evaluate import evaluate
from skytwin.fusion.twin_ekf import TwinEkf, records_csv_text
from skytwin.io.ekf_inputs import read_ekf_inputs
from skytwin.io.euroc import EurocReader
from skytwin.io.trajectory import read_estimates, write_tum_estimates
from skytwin.twin.loop import TwinLoop
from skytwin.twin.predictor import MujocoTwinPredictor
from skytwin.twin_link.vehicle import merge_streams

DEFAULT_PLUS = {"q_attitude_sigma_rad": 0.25, "baro_bias_sigma_m": 1.0}
#: row label → `twin_resync`; a trailing `+` on a label adds the overrides
MODES = {"measurement": "measurement", "filter": "filter", "height": "measurement_filter_height"}
ROWS = ("measurement", "filter", "filter+", "height", "height+")
GATE3 = 16.27  # χ²₃ at 0.999, the EKF's velocity gate


def _truth_table(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """The run's `state_groundtruth_estimate0` rows (EuRoC columns) and their times [s]."""
    truth = np.loadtxt(run / "dataset" / "mav0" / "state_groundtruth_estimate0" / "data.csv", delimiter=",",
                       ndmin=2)
    return truth, truth[:, 0] * 1e-9


def increment_skill(steps: list[tuple], run: Path, after_s: float = 5.0) -> dict[str, float]:
    """The twin's step increments against the truth (module docstring), over `steps` as a `TwinEkf` records them
    ((z, (prediction, base) or TwinStep, t, velocity_body, baro) per step)."""
    from scipy.spatial.transform import Rotation, Slerp

    truth, t_truth = _truth_table(run)
    attitude = Slerp(t_truth, Rotation.from_quat(truth[:, [5, 6, 7, 4]]))

    def velocity(t: float) -> np.ndarray:
        return np.array([np.interp(t, t_truth, truth[:, 8 + k]) for k in range(3)])

    def rotation(q: np.ndarray) -> Rotation:
        return Rotation.from_quat([q[1], q[2], q[3], q[0]])

    errors, changes, turns, true_turns = [], [], [], []
    for _z, twin, _t, _vb, _baro in steps:
        prediction, base = (twin.prediction, twin.base) if hasattr(twin, "prediction") else (twin or (None, None))
        if base is None or prediction is None or base.velocity_world is None or prediction.velocity_world is None:
            continue
        if base.t < after_s or not 0.0 < prediction.t - base.t <= 0.5 or prediction.t > t_truth[-1]:
            continue
        change = velocity(prediction.t) - velocity(base.t)
        errors.append(np.asarray(prediction.velocity_world) - np.asarray(base.velocity_world) - change)
        changes.append(change)
        turns.append((rotation(base.quat_wxyz).inv() * rotation(prediction.quat_wxyz)).magnitude())
        true_turns.append((attitude([base.t])[0].inv() * attitude([prediction.t])[0]).magnitude())
    if not errors:
        return {"dv_error_m_s": float("nan"), "dv_true_m_s": float("nan"), "turn_deg": float("nan"),
                "true_turn_deg": float("nan")}
    return {"dv_error_m_s": float(np.sqrt(np.mean(np.sum(np.square(errors), axis=1)))),
            "dv_true_m_s": float(np.sqrt(np.mean(np.sum(np.square(changes), axis=1)))),
            "turn_deg": float(np.degrees(np.median(turns))), "true_turn_deg": float(np.degrees(np.median(true_turns)))}


def truth_resync(run: Path, every_s: float = 0.1, twin_options: dict | None = None) -> list[tuple]:
    """The twin over the run's recorded IMU and setpoints, re-synchronised (hard: the state taken as it is) every
    `every_s` to the dataset's true state: per interval (None, (prediction, base), None, None, ()), the step shape
    `increment_skill` reads."""
    from skytwin.twin.predictor import TwinPredictorOptions

    truth, t_truth = _truth_table(run)
    reader = EurocReader(run / "dataset")
    twin = MujocoTwinPredictor(TwinPredictorOptions(**{**(twin_options or {}), "resync_mode": "hard"}))
    marks = [PoseEstimate(float(t), np.zeros(3), np.array([1.0, 0, 0, 0]))
             for t in np.arange(every_s, t_truth[-1] - every_s, every_s)]
    steps, base = [], None
    for item in merge_streams(reader.imu(), reader.setpoints(), marks):
        if isinstance(item, ImuSample):
            twin.update_imu(item)
        elif isinstance(item, PoseEstimate):
            prediction = twin.predict(item.t)
            if base is not None and prediction is not None:
                steps.append((None, (prediction, base), None, None, ()))
            row = truth[min(int(np.searchsorted(t_truth, item.t)), len(truth) - 1)]
            twin.update_estimate(PoseEstimate(item.t, row[1:4], row[4:8], np.eye(6) * 1e-4, row[8:11], status="ok"))
            b = twin.base
            base = PoseEstimate(b.t, b.position_world, b.quat_wxyz, np.eye(6), b.velocity_world)
        else:
            twin.update_setpoint(item)
    return steps


def graph_estimates(run: Path):
    """The robust graph's estimate at any t [s] from its trajectory file (last pose ≤ t, carried)."""
    poses = read_estimates(str(run / "trajectories" / "gps_vo_imu.txt"))
    t = np.array([p.t for p in poses])
    velocity = np.gradient(np.array([p.position_world for p in poses]), t, axis=0)

    def at(time: float) -> PoseEstimate | None:
        i = int(np.searchsorted(t, time, side="right")) - 1
        if i < 0:
            return None
        p = poses[i]
        return PoseEstimate(time, p.position_world + velocity[i] * (time - p.t), p.quat_wxyz, p.covariance,
                            velocity[i], status="ok")

    return at


def recorded_winds(run: Path) -> dict:
    """The flight's wind estimates (`trajectories/wind.csv`) by their time in tenths of a second."""
    from skytwin.core.measurements import WindEstimate

    path = run / "trajectories" / "wind.csv"
    if not path.is_file():
        return {}
    rows = np.atleast_2d(np.loadtxt(path, delimiter=",", comments="#"))
    return {round(r[0] * 1e-8): WindEstimate(r[0] * 1e-9, r[1:4], np.diag(r[4:7])) for r in rows}


def replay(run: Path, options: TwinEkfOptions, twin_options: dict | None = None) -> tuple[list[PoseEstimate], list]:
    """The twin and the EKF over the run's recorded streams; the EKF's outputs and records."""
    steps, _recorded = read_ekf_inputs(run / "trajectories" / "gps_vo_imu_twin.inputs.npz")
    reader = EurocReader(run / "dataset")
    graph = graph_estimates(run)
    marks = [PoseEstimate(s[0].t if s[0] is not None else s[2], np.zeros(3), np.array([1.0, 0, 0, 0]))
             for s in steps]
    from skytwin.twin.predictor import TwinPredictorOptions

    twin = MujocoTwinPredictor(TwinPredictorOptions(**(twin_options or {})))
    winds = recorded_winds(run)
    loop = TwinLoop({"twin": twin}, TwinEkf(options, record_inputs=True))
    outputs, k = [], 0
    for item in merge_streams(reader.imu(), reader.setpoints(), marks):
        if isinstance(item, ImuSample):
            twin.update_imu(item)
        elif isinstance(item, PoseEstimate):
            measured, _twin, _t, velocity_body, baro = steps[k]
            k += 1
            sent = graph(item.t)
            if measured is None or sent is None:
                outputs.append(loop.coast(item.t, baro).output)
            else:
                outputs.append(loop.step(sent, measured=measured, velocity_body=velocity_body, baro=baro).output)
            wind = winds.get(round(item.t * 10))
            if wind is not None and abs(item.t - round(item.t)) < 1e-6:  # WIND_COV once a second, as flown
                twin.update_wind(wind)
        else:
            twin.update_setpoint(item)
    return outputs, loop.ekf.records, loop.ekf.inputs


def score(run: Path, outputs, records, inputs) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "gps_vo_imu_twin.txt"
        write_tum_estimates(path, outputs)
        path.with_name("gps_vo_imu_twin.decisions.csv").write_text(records_csv_text(records))
        metrics = evaluate(run / "dataset", [path])[0]["methods"]["gps_vo_imu_twin"]
    truth = np.loadtxt(run / "trajectories" / "groundtruth.txt")
    airborne = [o for o in outputs if o.t > 5.0]
    height_error = np.array([o.position_world[2] for o in airborne]) - np.interp([o.t for o in airborne],
                                                                                  truth[:, 0], truth[:, 3])
    metrics["height_nees"] = float(np.mean(height_error ** 2 / np.array([o.covariance[2, 2] for o in airborne])))
    nis = np.array([r.nis_velocity for r in records if r.t > 5.0])
    nis = nis[np.isfinite(nis)]
    metrics["velocity_gate_failures"] = float(np.mean(nis > GATE3)) if nis.size else float("nan")
    metrics["increments"] = increment_skill(inputs, run)
    return metrics


def _increments(m: dict) -> str:
    return f"{m['dv_error_m_s']:.3f} / {m['dv_true_m_s']:.3f} | {m['turn_deg']:.1f}° / {m['true_turn_deg']:.1f}°"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("path", type=Path, help="a `skytwin run` folder or a `skytwin study` folder")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                        help="the `filter+` overrides (default: q_attitude_sigma_rad=0.25, baro_bias_sigma_m=1.0)")
    parser.add_argument("--twin", action="append", default=[], metavar="FIELD=VALUE",
                        help="a TwinPredictorOptions field of the replayed twin (e.g. trim_to_attitude=true)")
    parser.add_argument("--modes", default=",".join(ROWS), help=f"rows to run (default: {','.join(ROWS)})")
    parser.add_argument("--flown", action="store_true", help="only the twin's increments as the flights recorded "
                        "them (no replay)")
    parser.add_argument("--truth", action="store_true", help="only the twin's increments when it is re-synchronised "
                        "to the true state every 0.1 s")
    args = parser.parse_args()
    import yaml

    plus = {k: yaml.safe_load(v) for k, _, v in (o.partition("=") for o in args.overrides)} or DEFAULT_PLUS
    twin_set = {k: yaml.safe_load(v) for k, _, v in (o.partition("=") for o in args.twin)}
    runs = [args.path] if (args.path / "trajectories").is_dir() else sorted(args.path.glob("cells/*/seed_*/run"))
    runs = [r for r in runs if (r / "trajectories" / "gps_vo_imu_twin.inputs.npz").is_file()]
    if not runs:
        print(f"{args.path}: no run with trajectories/gps_vo_imu_twin.inputs.npz", file=sys.stderr)
        return 2
    if args.flown or args.truth:
        print("| flight | twin re-synchronised to | twin Δv error / true Δv per step [m/s] | twin / true rotation per "
              "step (median) |")
        print("|---|---|---|---|")
        for run in runs:
            name = "/".join(run.parts[-3:-1]) if run.name == "run" else run.name
            if args.flown:
                steps, _recorded = read_ekf_inputs(run / "trajectories" / "gps_vo_imu_twin.inputs.npz")
                print(f"| {name} | as flown | {_increments(increment_skill(steps, run))} |", flush=True)
                continue
            skill = increment_skill(truth_resync(run, twin_options=twin_set), run)
            print(f"| {name} | the truth | {_increments(skill)} |", flush=True)
        return 0
    print("| flight | twin sent | ATE [m] | RMSE outside [m] | max in windows [m] | NEES (3 dof) | height NEES "
          "| velocity gate failures | twin Δv error / true Δv [m/s] | twin / true rotation |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for run in runs:
        _steps, recorded = read_ekf_inputs(run / "trajectories" / "gps_vo_imu_twin.inputs.npz")
        name = "/".join(run.parts[-3:-1]) if run.name == "run" else run.name
        for label in args.modes.split(","):
            extra = {"twin_resync": MODES[label.rstrip("+")], **(plus if label.endswith("+") else {})}
            m = score(run, *replay(run, TwinEkfOptions.model_validate({**recorded, **extra}), twin_set))
            print(f"| {name} | {label} | {m['ate_m']:.2f} | {m['outside_faults_rmse_m']:.2f} | "
                  f"{m['fault_windows']['max_m']:.2f} | {m['nees_mean']:.1f} | {m['height_nees']:.1f} | "
                  f"{m['velocity_gate_failures']:.2f} | {_increments(m['increments'])} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
