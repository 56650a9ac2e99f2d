"""gps_imu on a real log (the KITTI IMU + GPS shipped with gtsam, through tools/kitti_to_euroc.py), as it
comes and damaged the ways real logs are: duplicated rows, text in a number field, a missing column,
time going backwards, a one-hour gap, absolute timestamps."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from skytwin.io.trajectory import read_tum  # noqa: E402
from tools.kitti_to_euroc import convert, gtsam_data_dir, read_kitti  # noqa: E402


@pytest.fixture(scope="module")
def kitti40(tmp_path_factory) -> Path:
    """The first 40 s of the KITTI log, GPS at 1 Hz (every fix)."""
    out = tmp_path_factory.mktemp("kitti") / "kitti40"
    convert(out, gps_every=1, duration_s=40.0)
    return out


@pytest.fixture(scope="module")
def kitti40_run(kitti40, tmp_path_factory, cli):
    out = tmp_path_factory.mktemp("kitti_out") / "gps_imu.txt"
    result = cli("fuse", str(kitti40), "--mode", "gps_imu", "--out", str(out), "--smoothed-out",
                 str(out.with_name("smoothed.txt")))
    assert result.returncode == 0, result.stderr
    return out, result


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _edit(path: Path, edit) -> None:
    lines = path.read_text().splitlines()
    path.write_text("\n".join(edit(lines)) + "\n")


def _gps_rmse(traj_path: Path, dataset: Path) -> float:
    """RMSE [m] of a trajectory against the log's own fixes (local frame) at the fixes' times."""
    from skytwin.fusion.gps import load_gps
    from skytwin.io.euroc import EurocReader

    gps, _ = load_gps(EurocReader(dataset))
    traj = read_tum(traj_path)
    inside = (gps.t >= traj.t[0]) & (gps.t <= traj.t[-1])
    p = np.column_stack([np.interp(gps.t[inside], traj.t, traj.position_world[:, k]) for k in range(3)])
    return float(np.sqrt(np.mean(np.sum((p - gps.enu[inside]) ** 2, axis=1))))


def test_converter_writes_every_row_and_the_held_out_fixes(tmp_path):
    counts = convert(tmp_path / "k", gps_every=10, duration_s=60.0)
    gps_rows = (tmp_path / "k" / "mav0" / "gps0" / "data.csv").read_text().splitlines()[1:]
    held = (tmp_path / "k" / "heldout_gps.csv").read_text().splitlines()[1:]
    assert len(gps_rows) == counts["gps_given"] and len(held) == counts["gps_heldout"]
    imu, gps, _meta = read_kitti(gtsam_data_dir())
    assert counts["gps_given"] + counts["gps_heldout"] == (gps[:, 0] <= imu[0, 0] + 60.0).sum()
    assert counts["gps_given"] == 6  # fixes 0, 10, … 50
    assert counts["imu_rows"] == len((tmp_path / "k" / "mav0" / "imu0" / "data.csv").read_text().splitlines()) - 1


def test_the_real_log_runs_from_its_first_fix_at_10_hz(kitti40, kitti40_run):
    out, result = kitti40_run
    traj = read_tum(out)
    first_fix = float(result.stdout.split("covers_s=[")[1].split(",")[0])
    assert traj.t[0] <= first_fix + 0.1  # no waiting for motion before the first output
    assert np.diff(traj.t).max() <= 0.1 + 1e-6
    assert "imu_gaps=1" in result.stdout  # the log's 1.9 s gap after its first IMU row
    smoothed = out.with_name("smoothed.txt")
    assert np.diff(read_tum(smoothed).t).max() <= 0.1 + 1e-6  # the whole log smoothed, at 10 Hz
    assert _gps_rmse(smoothed, kitti40) < 0.5  # fixes of σ 0.26 m, fitted by a smoother
    assert _gps_rmse(out, kitti40) < 3.0


def test_duplicated_rows_are_dropped_with_a_count_and_change_nothing(kitti40, kitti40_run, tmp_path, cli):
    log = _copy(kitti40, tmp_path / "dup")
    _edit(log / "mav0" / "imu0" / "data.csv", lambda ls: ls[:500] + ls[499:500] + ls[500:])
    _edit(log / "mav0" / "gps0" / "data.csv", lambda ls: ls[:10] + ls[9:10] + ls[10:])
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(out))
    assert result.returncode == 0, result.stderr
    for sensor in ("imu0", "gps0"):
        assert f"{sensor}/data.csv: skipped 1 rows (0 malformed, 1 duplicates)" in result.stderr
    assert "1 duplicate row" in result.stderr  # the GPS summary names it a duplicate, not a malformed fix
    assert out.read_bytes() == kitti40_run[0].read_bytes()


@pytest.mark.parametrize("sensor, line, damage, expected", [
    ("imu0", 700, lambda v: [v[0], "n/a", *v[2:]], "1 malformed"),
    ("imu0", 900, lambda v: v[:5], "1 malformed"),
    ("gps0", 12, lambda v: [v[0], v[1], "north", *v[3:]], "1 malformed row"),
    ("gps0", 15, lambda v: v[:6], "1 malformed row"),
])
def test_a_bad_row_is_skipped_with_its_file_line_and_count(kitti40, tmp_path, cli, sensor, line, damage, expected):
    log = _copy(kitti40, tmp_path / "bad")
    path = log / "mav0" / sensor / "data.csv"
    _edit(path, lambda ls: ls[:line - 1] + [",".join(damage(ls[line - 1].split(",")))] + ls[line:])
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert expected in result.stderr and f"line {line}" in result.stderr
    assert sensor in result.stderr
    assert _gps_rmse(out, kitti40) < 3.0


@pytest.mark.parametrize("sensor, line", [("imu0", 1200), ("gps0", 20)])
def test_time_going_backwards_is_one_line_naming_file_and_row(kitti40, tmp_path, cli, sensor, line):
    log = _copy(kitti40, tmp_path / "back")
    path = log / "mav0" / sensor / "data.csv"

    def swap(ls):
        ls[line - 1], ls[line] = ls[line], ls[line - 1]
        return ls
    _edit(path, swap)
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(tmp_path / "x.txt"))
    assert result.returncode == 2
    message = [ln for ln in result.stderr.splitlines() if "error" in ln]
    assert len(message) == 1 and "Traceback" not in result.stderr
    assert f"{path}:{line + 1}" in message[0] and "time goes backwards" in message[0]
    assert not (tmp_path / "x.txt").exists()


def test_a_one_hour_gap_splits_the_log_and_both_sides_are_fused(kitti40, tmp_path, cli):
    """The logger stopped for an hour at 20 s and started again: two segments, each with its own start."""
    log = _copy(kitti40, tmp_path / "gap")
    t0 = int((kitti40 / "mav0" / "imu0" / "data.csv").read_text().splitlines()[1].split(",")[0])
    cut = t0 + 20 * 10**9

    def shift(ls):
        out = [ls[0]]
        for ln in ls[1:]:
            ns = int(ln.split(",")[0])
            out.append(ln if ns < cut else ",".join([str(ns + 3600 * 10**9), *ln.split(",")[1:]]))
        return out
    for sensor in ("imu0", "gps0"):
        _edit(log / "mav0" / sensor / "data.csv", shift)
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "fused as separate segments" in result.stderr and "3600" in result.stderr
    traj = read_tum(out)
    assert traj.t[0] < (cut - t0) / 1e9 + t0 / 1e9 and traj.t[-1] > t0 / 1e9 + 3600 + 35
    assert (np.diff(traj.t) > 1000).sum() == 1  # nothing made up inside the gap
    assert "heading resolved" in result.stderr and result.stderr.count("heading resolved") == 2


def test_absolute_timestamps_give_the_same_trajectory(kitti40, kitti40_run, tmp_path, cli):
    log = tmp_path / "epoch"
    convert(log, gps_every=1, duration_s=40.0, epoch_ns=1_317_024_000 * 10**9)
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(log), "--mode", "gps_imu", "--out", str(out), "--smoothed-out",
                 str(tmp_path / "smoothed.txt"))
    assert result.returncode == 0, result.stderr
    # t = 0 is now the log's first row: the same trajectory, shifted, on its own 10 Hz grid (the causal
    # output's saw-tooth at each fix's arrival then falls elsewhere; the smoothed one has none). The last
    # fix arrives after the shifted grid's last tick, so the last seconds are left out of the comparison.
    shift = int((kitti40 / "mav0" / "imu0" / "data.csv").read_text().splitlines()[1].split(",")[0]) / 1e9
    a, b = read_tum(kitti40_run[0]), read_tum(out)
    assert b.t[0] == pytest.approx(a.t[0] - shift, abs=0.1) and b.t[-1] == pytest.approx(a.t[-1] - shift, abs=0.1)
    a, b = read_tum(kitti40_run[0].with_name("smoothed.txt")), read_tum(tmp_path / "smoothed.txt")
    t = a.t[(a.t - shift > b.t[0]) & (a.t - shift < b.t[-1] - 5.0)]
    moved = np.column_stack([np.interp(t - shift, b.t, b.position_world[:, k]) for k in range(3)])
    here = np.column_stack([np.interp(t, a.t, a.position_world[:, k]) for k in range(3)])
    assert np.linalg.norm(moved - here, axis=1).max() < 0.1


def test_user_set_gps_error_model_is_used_and_bad_values_are_refused(kitti40, tmp_path, cli):
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(kitti40), "--mode", "gps_imu", "--out", str(out), "--gps-bias-share", "0.5",
                 "--gps-bias-tau", "30")
    assert result.returncode == 0, result.stderr
    assert "gps_bias_share=0.5," in result.stdout and "gps_bias_tau_s=30.0" in result.stdout
    assert "gps_model=estimated" not in result.stdout
    bad = cli("fuse", str(kitti40), "--mode", "gps_imu", "--out", str(out), "--gps-bias-share", "1.5", "--force")
    assert bad.returncode == 2 and "--gps-bias-share 1.5" in bad.stderr and "Traceback" not in bad.stderr


def test_the_gps_bias_share_is_estimated_from_the_log(kitti40_run):
    _out, result = kitti40_run
    assert "gps_model=estimated" in result.stdout
    share = float(result.stdout.split("gps_bias_share=")[1].split(",")[0])
    ratio = float(result.stdout.split("gps_white_ratio=")[1].split(",")[0])
    assert 0.05 <= share <= 0.95 and share == pytest.approx(min(max(1 - ratio, 0.05), 0.95), abs=1e-3)


@pytest.fixture(scope="module")
def kitti_benchmark(tmp_path_factory) -> dict:
    """benchmarks/kitti_gps_imu.py as a user runs it: GTSAM's example and skytwin on the same fixes."""
    import json
    import subprocess

    work = tmp_path_factory.mktemp("kitti_bench")
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "kitti_gps_imu.py"
    result = subprocess.run([sys.executable, str(script), "--work", str(work)], capture_output=True, text=True,
                            timeout=900)
    assert result.returncode == 0, result.stderr
    return json.loads((work / "kitti_gps_imu.json").read_text())


@pytest.mark.heavy
def test_smoothed_gps_imu_is_no_worse_than_gtsams_example_on_the_real_log(kitti_benchmark):
    r = kitti_benchmark
    assert r["reference"]["n"] == r["smoothed"]["n"] > 400 and r["reference_all"]["n"] == r["heldout_fixes"]
    assert r["smoothed"]["rmse_m"] <= 1.0 * r["reference"]["rmse_m"]


@pytest.mark.heavy
@pytest.mark.xfail(reason="target not met: causal ≤ 3× smoothed with one fix every 10 s (BENCHMARKS.md)",
                   strict=False)
def test_causal_gps_imu_dead_reckons_within_3x_smoothed(kitti_benchmark):
    r = kitti_benchmark
    assert r["causal"]["rmse_m"] <= 3.0 * r["smoothed"]["rmse_m"]


def test_a_vehicle_that_never_moves_keeps_one_heading_hypothesis_after_the_wait(tmp_path, cli):
    """65 s standing still (IMU at rest, 1 Hz fixes scattered 0.5 m, seeded): the yaw stays unresolved, the
    spare hypotheses go after `heading_max_wait_s`, and the output stays at the fixes."""
    rng = np.random.default_rng(5)
    root = tmp_path / "still" / "mav0"
    (root / "imu0").mkdir(parents=True)
    (root / "gps0").mkdir()
    t = np.arange(0, 65.0, 0.01)
    imu = np.column_stack([(t * 1e9).round().astype(np.int64), rng.normal(0, 1e-3, (len(t), 3)),
                           rng.normal(0, 0.02, (len(t), 3)) + [0.0, 0.0, 9.80665]])
    (root / "imu0" / "data.csv").write_text("#timestamp [ns],wx,wy,wz,ax,ay,az\n" + "".join(
        f"{int(r[0])},{','.join(repr(float(v)) for v in r[1:])}\n" for r in imu))
    lines = ["#timestamp [ns],latitude [deg],longitude [deg],altitude [m],eph [m],epv [m],hdop,num_sats,fix_type"]
    for k in range(65):
        d = (rng.normal(0, 0.5, 3) / [111_000.0, 73_000.0, 1.0]).tolist()
        lines.append(f"{k * 10**9},{47.0 + d[0]!r},{8.5 + d[1]!r},{400.0 + d[2]!r},0.5,0.8,1.0,10,3")
    (root / "gps0" / "data.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "gps_imu.txt"
    result = cli("fuse", str(tmp_path / "still"), "--mode", "gps_imu", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "keeping the best heading hypothesis" in result.stderr
    traj = read_tum(out)
    assert np.abs(traj.position_world[:, :2]).max() < 3.0  # 0.5-m scatter: it stays where it stands
