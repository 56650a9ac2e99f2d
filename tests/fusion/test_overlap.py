"""Inputs cut short or shifted in time are blamed by name: a truncated or shuffled imu0 is not "the GPS never
moved", and a `--vio` file with shifted times is not a GPS problem."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from skytwin.app import cli
from skytwin.core.errors import DatasetError, FusionError
from skytwin.core.measurements import PoseEstimate
from skytwin.fusion.overlap import overlap_fraction, require_overlap
from skytwin.fusion.run import fuse_gps_imu
from skytwin.io.trajectory import write_tum_estimates
from skytwin.io.truth import TruthReader


@pytest.fixture
def copy(nocam_dataset, tmp_path):
    out = tmp_path / "ds"
    shutil.copytree(nocam_dataset, out)
    return out


def _vio_like(dataset, out, shift_s: float = 0.0):
    gt = TruthReader(dataset).groundtruth()
    cov = np.diag([0.0025] * 3 + [1e-4] * 3)
    write_tum_estimates(out, [PoseEstimate(float(gt.t[k]) + shift_s, gt.position_world[k], gt.quat_wxyz[k], cov)
                              for k in range(0, len(gt.t), 20)])
    return out


def test_overlap_fraction():
    assert overlap_fraction([0.0, 10.0], [0.0, 100.0]) == pytest.approx(0.14)
    assert overlap_fraction([0.0, 99.0], [0.0, 100.0]) == 1.0
    assert overlap_fraction([], [0.0, 1.0]) == 0.0
    with pytest.raises(FusionError, match=r"imu0/data.csv: its times \[0.00, 10.00\] s cover 14% of the GPS"):
        require_overlap([0.0, 10.0], [0.0, 100.0], "imu0/data.csv", "the GPS fixes")


def test_a_truncated_imu_is_blamed_not_the_gps(copy):
    imu = copy / "mav0" / "imu0" / "data.csv"
    lines = imu.read_text().splitlines(keepends=True)
    imu.write_text("".join(lines[: len(lines) // 4]) + lines[len(lines) // 4][:9])
    with pytest.raises(FusionError, match=r"imu0/data\.csv: its times .* cover \d+% of the GPS fixes"):
        fuse_gps_imu(copy)


def test_a_shuffled_imu_is_refused_naming_the_row(copy):
    imu = copy / "mav0" / "imu0" / "data.csv"
    lines = imu.read_text().splitlines(keepends=True)
    body = lines[1:]
    np.random.default_rng(3).shuffle(body)
    imu.write_text(lines[0] + "".join(body))
    with pytest.raises(DatasetError, match=r"imu0/data\.csv:\d+: time goes backwards"):
        fuse_gps_imu(copy)


def test_fuse_vio_with_shifted_times_names_the_vio_file(copy, tmp_path, capsys):
    vio = _vio_like(copy, tmp_path / "vio.txt", shift_s=1000.0)
    rc = cli.main(["fuse", "--mode", "gps_vo_imu", "--vio", str(vio), "--out", str(tmp_path / "o.txt"), str(copy)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and f"--vio {vio}" in err and "shifted" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o.txt").exists()


def test_fuse_with_a_gps_cut_short_names_the_gps_file(copy, tmp_path, capsys):
    vio = _vio_like(copy, tmp_path / "vio.txt")
    gps = copy / "mav0" / "gps0" / "data.csv"
    lines = gps.read_text().splitlines(keepends=True)
    gps.write_text("".join(lines[:8]))
    rc = cli.main(["fuse", "--mode", "gps_vo_imu_naive", "--vio", str(vio), "--out", str(tmp_path / "o.txt"),
                   str(copy)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "gps0/data.csv: its times" in err and "of the VIO track" in err
