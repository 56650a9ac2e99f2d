"""`skytwin run` (the main job): a short end-to-end run through the CLI in a subprocess, its outputs parsed and
checked (report, metrics schema, trajectories read by evo, loose ordering), and bad input / interruption."""

from __future__ import annotations

import errno
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skytwin.core.errors import ConfigError, DatasetError
from skytwin.flight.run import INCOMPLETE, METHODS, RunOptions, run

DURATION_S = 12.0  # short, but enough travel for every method to initialise (GPS heading needs 8 m)


@pytest.fixture(scope="module")
def run_out(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("run") / "out"
    proc = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "run", "--duration", str(DURATION_S),
                           "--seed", "0", "--out", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc


def test_outputs_exist_and_look_complete(run_out) -> None:
    out, proc = run_out
    assert not (out / INCOMPLETE).exists() and not out.with_name(out.name + ".partial").exists()
    for name in ("report.md", "report.html", "metrics.json", "trajectories/groundtruth.txt",
                 "dataset/mav0/imu0/data.csv", "dataset/mav0/cam0/data.csv", "dataset/tum/rgb.txt"):
        assert (out / name).is_file(), name
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 6 and "src=\"figures/" not in html  # self-contained
    md = (out / "report.md").read_text()
    for needle in ("Fig. 13", "Fig. 14", "Fig. 15", "Fig. 16", "playground", "RGB and depth", "Settings",
                   "online", "scored on displacement"):
        assert needle in md, needle
    for line in md.splitlines():
        if line.startswith("![") and "figures/" in line:
            assert (out / line.split("(")[1].rstrip(")")).is_file()
    assert "report:" in proc.stdout and "gps_vo_imu_twin" in proc.stdout  # summary table and where it is


def test_metrics_schema_and_loose_ordering(run_out) -> None:
    out, _ = run_out
    m = json.loads((out / "metrics.json").read_text())
    assert set(m) == {"scenario", "methods", "prediction", "wind", "vio_calibration", "timing"}
    # the realistic rig's written calibration against its truth; the VIO estimates nothing by default
    assert m["vio_calibration"]["estimated"] == {"time_offset": False, "extrinsic_rotation": False}
    errors = m["vio_calibration"]["errors"]
    assert set(errors) == {"prior"} and errors["prior"]["rotation_deg"] > 0
    assert not (out / "trajectories" / "vo_imu.calibration.csv").exists()
    assert m["wind"] == {"rmse_h_10s_m_s": None, "n_windows": 0}  # scored from 30 s: nothing in 12 s
    assert set(m["prediction"]) == {"0.1", "1.0", "3.0"}
    for h, row in m["prediction"].items():  # 12 s: scored from 5 s, every 1 s, while t + h fits in the flight
        assert set(row) == {"twin", "setpoint", "constant_velocity"}, h
        assert all(v is not None and 0.0 <= v < 10.0 for v in row.values()), (h, row)
    assert m["prediction"]["0.1"]["twin"] < m["prediction"]["3.0"]["twin"]  # errors grow with the horizon
    assert set(m["methods"]) == set(METHODS)
    keys = {"ate_m", "ate_aligned_m", "rpe_1m", "rpe_10m", "nees_mean", "nees_outside_faults_mean", "fault_windows",
            "outside_faults_rmse_m", "camera_fault_windows", "poses_matched", "trajectory_coverage", "truth_coverage"}
    keys |= {"after_faults_rmse_m"} if m["scenario"]["faults"] else set()  # the scenario has windows
    for name, entry in m["methods"].items():
        assert set(entry) == keys | ({"lifecycle"} if name == "gps_vo_imu_twin" else set()), name
        assert entry["ate_m"] is not None and 0 <= entry["ate_m"] < 20.0, (name, entry["ate_m"])
    assert m["scenario"]["seed"] == 0 and m["scenario"]["duration_s"] == DURATION_S
    assert m["scenario"]["flight"]["control"] == "gps_vo_imu_twin"
    assert m["scenario"]["flight"]["armed_at_s"] < 1.0  # the online estimator was ready within a second
    ate = {k: v["ate_m"] for k, v in m["methods"].items()}
    # loosely the paper's order: fusing vision helps over GPS/IMU alone, and the twin does not wreck it
    assert ate["gps_vo_imu"] < ate["gps_imu"] * 1.5
    assert ate["vo_imu"] < ate["gps_imu"]  # SE(3)-aligned VIO over a short flight: centimetres, GPS: metres
    assert ate["gps_vo_imu_twin"] < ate["gps_vo_imu"] * 2.0 + 1.0


def test_evo_reads_every_trajectory(run_out) -> None:
    from evo.tools import file_interface

    out, _ = run_out
    for name in (*METHODS, "groundtruth"):
        traj = file_interface.read_tum_trajectory_file(str(out / "trajectories" / f"{name}.txt"))
        assert traj.num_poses >= 3, name
        if name != "groundtruth":
            assert (out / "trajectories" / f"{name}.cov.csv").is_file()
    t = file_interface.read_tum_trajectory_file(str(out / "trajectories" / "gps_vo_imu_twin.txt")).timestamps
    assert t[-1] > DURATION_S - 2.0  # covers the run end to end


def test_fault_flags_and_nis_are_written(run_out) -> None:
    out, _ = run_out
    rows = (out / "trajectories" / "gps_vo_imu_twin.decisions.csv").read_text().splitlines()
    assert rows[0].startswith("#timestamp [ns],decision,nis_position") and len(rows) > 50
    for name in ("gps_vo_imu", "gps_vo_imu_naive"):
        assert (out / "trajectories" / f"{name}.fixes.csv").read_text().startswith("#timestamp [ns],decision")


def test_wind_csv_is_written_well_formed_and_follows_the_truth(run_out) -> None:
    """The same short run: trajectories/wind.csv has its contract's header, one finite row per EKF output
    (10 Hz) with positive variances, and, once airborne, it is near the generator's truth/wind.csv."""
    from skytwin.io.truth import TruthReader
    from skytwin.io.wind_csv import read_wind_csv

    out, _ = run_out
    path = out / "trajectories" / "wind.csv"
    assert path.read_text().splitlines()[0] == ("#timestamp [ns],w_x [m s^-1],w_y [m s^-1],w_z [m s^-1],"
                                                "var_x,var_y,var_z")
    est = read_wind_csv(path)
    assert len(est.t) >= 10 * (DURATION_S - 1.0) and np.allclose(np.diff(est.t), 0.1, atol=1e-6)
    assert np.isfinite(est.wind_world).all() and (est.variance > 0).all()
    truth = TruthReader(out / "dataset").wind()
    late = est.t >= DURATION_S - 4.0
    true = np.column_stack([np.interp(est.t[late], truth.t, truth.wind_world[:, k]) for k in range(2)])
    assert np.abs(true).max() > 0.5  # the default scenario has wind
    assert np.sqrt(np.mean(np.sum((est.wind_world[late, :2] - true) ** 2, axis=1))) < 1.5
    assert "Wind from the twin" in (out / "report.md").read_text() and (out / "figures" / "wind.png").is_file()


def test_dataset_none_gives_the_same_numbers_without_images(run_out, tmp_path) -> None:
    out, _ = run_out
    lean = tmp_path / "lean"
    proc = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "run", "--duration", str(DURATION_S),
                           "--seed", "0", "--out", str(lean), "--no-progress", "--dataset", "none"],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    full, small = (json.loads((o / "metrics.json").read_text()) for o in (out, lean))
    full.pop("timing"), small.pop("timing")
    assert full == small
    for path in sorted((out / "trajectories").iterdir()):
        assert (lean / "trajectories" / path.name).read_bytes() == path.read_bytes(), path.name
    assert not list((lean / "dataset").rglob("*.png"))
    assert (lean / "dataset" / "mav0" / "imu0" / "data.csv").is_file()
    assert (lean / "dataset" / "mav0" / "cam0" / "sensor.yaml").is_file()
    # the report still shows the same sample frames, kept in memory during the flight
    assert (lean / "figures" / "frames.png").read_bytes() == (out / "figures" / "frames.png").read_bytes()
    # the control logs at the twin's 50-Hz setpoint rate: every 8th row of the 400-Hz log, the header kept
    for log in ("setpoint0", "actuator0"):
        rows = (out / "dataset" / "mav0" / log / "data.csv").read_text().splitlines()
        assert (lean / "dataset" / "mav0" / log / "data.csv").read_text().splitlines() == rows[:1] + rows[1::8]
    assert not (lean / "dataset" / "tum" / "groundtruth.txt").exists()
    assert (out / "dataset" / "tum" / "groundtruth.txt").is_file()
    # and a replay of the twin reads the same setpoints from either
    replayed = []
    for o in (out, lean):
        target = tmp_path / f"{o.name}.twin.txt"
        proc = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "twin-fuse", "--dataset", str(o / "dataset"),
                               "--measurement", str(o / "trajectories" / "gps_vo_imu_naive.txt"), "--out",
                               str(target)], capture_output=True, text=True, timeout=240)
        assert proc.returncode == 0, proc.stderr[-3000:]
        replayed.append(target.read_bytes())
    assert replayed[0] == replayed[1]


def test_bad_twin_ekf_field_in_the_scenario(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration_s: 5\ntwin_ekf: {gate_p: 2.0}\n")
    with pytest.raises(ConfigError, match="twin_ekf.*gate_p"):
        run(RunOptions(scenario=str(bad), out=tmp_path / "o"))
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.partial").exists()


def test_unknown_scenario_and_bad_yaml(tmp_path) -> None:
    with pytest.raises(ConfigError, match="no such scenario"):
        run(RunOptions(scenario="no-such-scenario", out=tmp_path / "o"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nduration_s: [oops\n")
    with pytest.raises(ConfigError):
        run(RunOptions(scenario=str(bad), out=tmp_path / "o"))
    with pytest.raises(ConfigError, match="duration"):
        run(RunOptions(duration_s=-1.0, out=tmp_path / "o"))
    assert not (tmp_path / "o").exists()


def test_unwritable_out(tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(DatasetError, match="cannot write|not a folder"):
        run(RunOptions(out=blocker / "sub"))
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "precious.txt").write_text("keep")
    with pytest.raises(DatasetError, match="refusing"):
        run(RunOptions(out=foreign))
    assert (foreign / "precious.txt").read_text() == "keep"


@pytest.mark.parametrize("error", [KeyboardInterrupt(), OSError(errno.ENOSPC, "No space left on device")])
def test_interrupted_or_full_disk_is_marked_and_rerun_restarts(tmp_path, monkeypatch, error) -> None:
    import skytwin.flight.closed_loop as closed_loop

    def boom(*args, **kwargs):
        (tmp_path / "o.partial" / "half-written").write_text("x")
        raise error

    monkeypatch.setattr(closed_loop, "fly", boom)
    with pytest.raises((KeyboardInterrupt, DatasetError)) as info:
        run(RunOptions(out=tmp_path / "o", duration_s=5.0))
    if isinstance(error, OSError):
        assert "disk is full" in str(info.value)
    partial = tmp_path / "o.partial"
    assert not (tmp_path / "o").exists()
    marker = (partial / INCOMPLETE).read_text()
    assert ("INTERRUPTED" if isinstance(error, KeyboardInterrupt) else "disk is full") in marker

    def boom_again(*args, **kwargs):
        assert not (partial / "half-written").exists()  # the rerun started from a clean folder
        raise KeyboardInterrupt

    monkeypatch.setattr(closed_loop, "fly", boom_again)
    with pytest.raises(KeyboardInterrupt):
        run(RunOptions(out=tmp_path / "o", duration_s=5.0))


def test_cli_reports_errors_cleanly(tmp_path) -> None:
    proc = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "run", "--scenario", "nope", "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "no such scenario" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.heavy
def test_same_seed_same_metrics(run_out, tmp_path) -> None:
    out, _ = run_out
    out2 = tmp_path / "again"
    subprocess.run([sys.executable, "-m", "skytwin.app.cli", "run", "--duration", str(DURATION_S), "--seed", "0",
                    "--out", str(out2), "--no-progress"], check=True, capture_output=True, timeout=300)
    a, b = (json.loads((p / "metrics.json").read_text()) for p in (out, out2))
    a.pop("timing"), b.pop("timing")
    assert a == b


def test_pacer_paces_at_sensor_rate_and_reports_lag() -> None:
    import time

    from skytwin.flight.pacing import Pacer

    pacer = Pacer(True, "test")
    t0 = time.monotonic()
    for t in (5.0, 5.1, 5.2, 5.3):
        pacer.wait(t)
    assert 0.28 <= time.monotonic() - t0 < 1.0
    time.sleep(0.2)
    pacer.wait(5.35)
    assert pacer.max_lag_s > 0.1
    off = Pacer(False)
    t0 = time.monotonic()
    off.wait(0.0), off.wait(100.0)
    assert time.monotonic() - t0 < 0.05


def test_ctrl_c_mid_run_leaves_an_incomplete_marker(tmp_path) -> None:
    import signal
    import time

    out = tmp_path / "o"
    # as from a terminal: a runner started in the background of a non-interactive shell passes SIGINT on ignored
    proc = subprocess.Popen([sys.executable, "-m", "skytwin.app.cli", "run", "--duration", "12", "--out", str(out),
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while not (tmp_path / "o.partial").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(6.0)  # set-up done, mid-flight
    proc.send_signal(signal.SIGINT)
    t_int = time.monotonic()
    _, stderr = proc.communicate(timeout=120)
    # stops, well before the 120-s wait above: usually in 2-4 s, but an interrupt that lands inside a native call
    # is seen only when it returns, and one such run took 22 s on a quiet machine (a bound on a hang, not a speed)
    assert time.monotonic() - t_int < 60.0
    # 130; or, when the interrupt landed inside some native extension's call during the set-up (about 3 s in,
    # intermittently), CPython ends the process by SIGINT once the clean-up has run: a shell reports 130 either way
    assert proc.returncode in (130, -signal.SIGINT), stderr[-2000:]
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert not out.exists()
    assert "INTERRUPTED" in (tmp_path / "o.partial" / INCOMPLETE).read_text()


def test_twin_ekf_on_raw_fixes_holds_and_recovers(tmp_path) -> None:
    """`--measurement gps_fixes` through a 10 m GPS step at 8-14 s of 32 s: the twin EKF raises an alarm, says why,
    and uses the fixes again within 15 s of the step's end; the lifecycle is in metrics.json and the report."""
    out = tmp_path / "fixes"
    golden = Path(__file__).parents[1] / "golden" / "step_8_14.yaml"
    scenario = tmp_path / "step_8_14_32s.yaml"  # long enough for ten fixes after the step
    scenario.write_text(golden.read_text().replace("duration_s: 20.0", "duration_s: 32.0"))
    proc = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "run", "--scenario", str(scenario),
                           "--measurement", "gps_fixes", "--dataset", "none", "--out", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    twin = m["methods"]["gps_vo_imu_twin"]
    assert m["scenario"]["flight"]["ekf_measurement"] == "gps_fixes"
    life = twin["lifecycle"]
    assert life["alarms"] >= 1 and life["accepted_after_s"][0] is not None and life["accepted_after_s"][0] <= 15.0
    assert twin["fault_windows"]["max_m"] < m["methods"]["gps_vo_imu_naive"]["fault_windows"]["max_m"]
    rows = (out / "trajectories" / "gps_vo_imu_twin.decisions.csv").read_text().splitlines()
    alarms = [r.split(",") for r in rows[1:] if ",drift_alarm," in r]
    assert alarms and all(r[9] for r in alarms)
    assert "Fault lifecycle: gps_vo_imu_twin" in (out / "report.md").read_text()


def test_the_summary_names_a_method_that_failed_in_flight() -> None:
    from skytwin.flight.report import metrics_table
    from skytwin.flight.run import summary_table

    row = {"ate_m": 1.0, "ate_aligned_m": 0.5, "rpe_1m": 0.1, "rpe_10m": 0.2, "nees_mean": 3.0,
           "outside_faults_rmse_m": 1.0, "trajectory_coverage": 1.0, "truth_coverage": 0.6}
    metrics = {"methods": {"gps_vo_imu": {**row, "failed": "t=237.56 s: pose graph: ISAM2 update failed"},
                           "gps_vo_imu_twin": dict(row, truth_coverage=1.0)}}
    text = summary_table(metrics)
    assert "gps_vo_imu FAILED in flight at t=237.56 s: pose graph: ISAM2 update failed" in text
    assert "gps_vo_imu_twin FAILED" not in text
    table = metrics_table(metrics)
    assert "gps_vo_imu (PARTIAL" in table and "FAILED in flight at t=237.56 s)" in table


def test_twin_replay_reproduces_the_flight_and_takes_overrides(run_out, tmp_path) -> None:
    """`skytwin twin replay` on the flight's recorded EKF inputs: with its own options, the same trajectory and
    covariance byte for byte; with an override, a filter that really changed; bad overrides, one line, exit 2."""
    out, _ = run_out
    cli = [sys.executable, "-m", "skytwin.app.cli", "twin", "replay", str(out)]
    same = subprocess.run([*cli, "--out", str(tmp_path / "same")], capture_output=True, text=True, timeout=240)
    assert same.returncode == 0, same.stderr[-3000:]
    for suffix in (".txt", ".cov.csv"):
        name = f"gps_vo_imu_twin{suffix}"
        assert (tmp_path / "same" / name).read_bytes() == (out / "trajectories" / name).read_bytes(), name
    assert "| ATE [m] |" in same.stdout
    changed = subprocess.run([*cli, "--out", str(tmp_path / "changed"), "--set", "q_attitude_sigma_rad=0.2",
                              "--set", "baro_bias_sigma_m=1.0"], capture_output=True, text=True, timeout=240)
    assert changed.returncode == 0, changed.stderr[-3000:]
    assert (tmp_path / "changed" / "gps_vo_imu_twin.cov.csv").read_bytes() != \
        (out / "trajectories" / "gps_vo_imu_twin.cov.csv").read_bytes()
    replayed = json.loads((tmp_path / "changed" / "metrics.json").read_text())
    assert replayed["replay"]["overrides"] == {"q_attitude_sigma_rad": 0.2, "baro_bias_sigma_m": 1.0}
    for bad, needle in ((["--set", "gate_p=2"], "gate_p"), (["--set", "no_such_option=1"], "no_such_option"),
                        (["--set", "gate_p"], "FIELD=VALUE")):
        proc = subprocess.run([*cli, "--out", str(tmp_path / "bad"), *bad], capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 2 and needle in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
        assert "Traceback" not in proc.stderr and not (tmp_path / "bad").exists()
    again = subprocess.run([*cli, "--out", str(tmp_path / "same")], capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "already exists" in again.stderr
