"""`eval` says what a score rests on: poses matched and the fraction of trajectory and truth covered; below 90 %
it fails unless --allow-partial. A plot folder that cannot be made fails before anything is written."""

from __future__ import annotations

import json
from pathlib import Path

from skytwin.app import cli
from skytwin.io.trajectory import write_tum
from skytwin.io.truth import TruthReader


def _truth_track(dataset: Path, out: Path, keep=slice(None), shift_s: float = 0.0) -> Path:
    gt = TruthReader(dataset).groundtruth()
    write_tum(out, gt.t[keep][::10] + shift_s, gt.position_world[keep][::10], gt.quat_wxyz[keep][::10])
    return out


def test_full_coverage_is_recorded(dataset, tmp_path):
    traj = _truth_track(dataset, tmp_path / "vo_imu.txt")
    assert cli.main(["eval", str(dataset), str(traj), "--out", str(tmp_path / "m.json")]) == 0
    m = json.loads((tmp_path / "m.json").read_text())["methods"]["vo_imu"]
    assert m["trajectory_coverage"] == 1.0 and m["truth_coverage"] > 0.99 and m["poses_matched"] > 300


def test_short_truth_or_a_half_outside_trajectory_is_an_error(dataset, tmp_path, capsys):
    half = _truth_track(dataset, tmp_path / "vo_imu.txt", shift_s=20.0)  # half of it after the truth ends
    rc = cli.main(["eval", str(dataset), str(half), "--out", str(tmp_path / "m.json")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "vo_imu.txt: only 50% of its poses" in err
    assert "--allow-partial" in err and not (tmp_path / "m.json").exists()

    part = _truth_track(dataset, tmp_path / "gps_imu.txt", keep=slice(0, 1500))  # 15 s of a 40 s truth
    rc = cli.main(["eval", str(dataset), str(part), "--out", str(tmp_path / "m.json")])
    assert rc == 2 and "of the truth's time span" in capsys.readouterr().err


def test_allow_partial_scores_and_flags_it(dataset, tmp_path, capsys):
    half = _truth_track(dataset, tmp_path / "vo_imu.txt", shift_s=20.0)
    rc = cli.main(["eval", str(dataset), str(half), "--out", str(tmp_path / "m.json"), "--allow-partial"])
    assert rc == 0 and "PARTIAL" in capsys.readouterr().out
    document = json.loads((tmp_path / "m.json").read_text())
    m = document["methods"]["vo_imu"]
    assert 0.45 < m["trajectory_coverage"] < 0.55 and 0.45 < m["truth_coverage"] < 0.55
    assert document["partial_methods"] == ["vo_imu"]


def test_an_unmakeable_plot_folder_fails_before_metrics_are_written(dataset, tmp_path, capsys):
    traj = _truth_track(dataset, tmp_path / "vo_imu.txt")
    (tmp_path / "notes.txt").write_text("a file, not a folder\n")
    rc = cli.main(["eval", str(dataset), str(traj), "--out", str(tmp_path / "m.json"),
                   "--plot", str(tmp_path / "notes.txt" / "plots")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--plot" in err and "notes.txt/plots" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "m.json").exists()


def test_the_run_report_flags_a_partial_method():
    from skytwin.flight.report import metrics_table

    base = {"ate_m": 1.0, "ate_aligned_m": 1.0, "rpe_1m": None, "rpe_10m": None, "nees_mean": None,
            "outside_faults_rmse_m": None}
    table = metrics_table({"methods": {
        "vo_imu": {**base, "poses_matched": 10, "trajectory_coverage": 0.5, "truth_coverage": 0.5},
        "gps_imu": {**base, "poses_matched": 20, "trajectory_coverage": 1.0, "truth_coverage": 0.98}}})
    assert "| vo_imu (PARTIAL: 50% of its poses, 50% of the truth) |" in table and "| gps_imu |" in table
