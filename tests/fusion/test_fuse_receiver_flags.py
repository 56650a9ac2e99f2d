"""`skytwin fuse --gps-bias-share/--gps-bias-tau` set the receiver model of the robust graph as of `gps_imu`; without
them the graph measures the split on the log."""

from __future__ import annotations

import numpy as np

from skytwin.app import cli
from skytwin.core.measurements import PoseEstimate
from skytwin.io.trajectory import write_tum_estimates
from skytwin.io.truth import TruthReader


def _vio(dataset, out):
    gt = TruthReader(dataset).groundtruth()
    cov = np.diag([0.0025] * 3 + [1e-4] * 3)
    write_tum_estimates(out, [PoseEstimate(float(gt.t[k]), gt.position_world[k], gt.quat_wxyz[k], cov)
                              for k in range(0, len(gt.t), 20)])
    return out


def test_the_graph_takes_the_receiver_flags(nocam_dataset, tmp_path, capsys):
    vio = _vio(nocam_dataset, tmp_path / "vio.txt")
    rc = cli.main(["fuse", "--mode", "gps_vo_imu", "--vio", str(vio), "--out", str(tmp_path / "given.txt"),
                   "--gps-bias-share", "0.5", "--gps-bias-tau", "30", str(nocam_dataset)])
    out = capsys.readouterr().out
    assert rc == 0 and "gps_bias_share=0.5," in out and "gps_bias_tau_s=30.0" in out and "gps_model=fixed" in out
    rc = cli.main(["fuse", "--mode", "gps_vo_imu", "--vio", str(vio), "--out", str(tmp_path / "measured.txt"),
                   str(nocam_dataset)])
    out = capsys.readouterr().out
    share = float(out.split("gps_bias_share=")[1].split(",")[0])
    assert rc == 0 and "gps_model=estimated" in out and 0.05 <= share <= 0.95 and share != 0.75


def test_a_bad_share_names_the_flag(nocam_dataset, tmp_path, capsys):
    vio = _vio(nocam_dataset, tmp_path / "vio.txt")
    rc = cli.main(["fuse", "--mode", "gps_vo_imu", "--vio", str(vio), "--out", str(tmp_path / "o.txt"),
                   "--gps-bias-share", "1.5", str(nocam_dataset)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--gps-bias-share 1.5" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o.txt").exists()
