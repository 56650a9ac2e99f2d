"""metrics.json `camera_fault_windows`: the `ate_m` error's max and RMSE over the union of the dataset's
`mav0/cam0/faults.csv` windows, with known answers, in ENU and in a VIO's gauge, and None without windows."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skytwin.core.errors import SkytwinError
from skytwin.core.measurements import PoseEstimate
from skytwin.eval.evaluate import evaluate
from skytwin.eval.metrics import window_mask
from skytwin.io.trajectory import write_tum_estimates
from skytwin.io.truth import TruthReader

# Edges half a 10-Hz pose period off the pose times, so which poses fall inside is not a rounding question:
# [5.05, 8.05) holds the 30 poses 5.1 … 8.0 s, [20.05, 22.05) the 20 poses 20.1 … 22.0 s.
WINDOWS = [(5.05, 8.05, "blackout", 1.0), (20.05, 22.05, "featureless", 0.6)]
OFFSETS_M = (3.0, 4.0)  # the estimate's east error inside each window; exact truth elsewhere


def _with_camera_faults(dataset, tmp_path, rows):
    """A copy of the dataset whose mav0/cam0/faults.csv holds `rows` (the writer's documented format)."""
    copy = tmp_path / "with_camera_faults"
    shutil.copytree(dataset, copy)
    (copy / "mav0" / "cam0").mkdir(parents=True, exist_ok=True)
    (copy / "mav0" / "cam0" / "faults.csv").write_text(
        "#t_start [s],t_end [s],kind,magnitude\n" + "".join(f"{a},{b},{k},{m}\n" for a, b, k, m in rows))
    return copy


def make_estimate(dataset, path, *, yaw_deg=0.0, offset=(0.0, 0.0, 0.0), noise=0.0, fault_offset=None):
    """A 10-Hz estimate from the truth: rotated by `yaw_deg` and shifted by `offset` (a gauge), plus seeded
    noise [m] and `fault_offset(t)` [m, ENU]."""
    truth = TruthReader(dataset).groundtruth()
    rng = np.random.default_rng(0)
    step = max(int(round(0.1 / np.median(np.diff(truth.t)))), 1)
    R = Rotation.from_euler("z", yaw_deg, degrees=True)
    estimates = []
    for i in range(0, len(truth.t), step):
        p = truth.position_world[i] + (fault_offset(truth.t[i]) if fault_offset else 0.0)
        p = R.apply(p) + np.asarray(offset) + rng.normal(0.0, noise, 3)
        x, y, z, w = (R * Rotation.from_quat(truth.quat_wxyz[i][[1, 2, 3, 0]])).as_quat()
        estimates.append(PoseEstimate(float(truth.t[i]), p, [w, x, y, z], np.diag([0.01] * 3 + [1e-4] * 3)))
    write_tum_estimates(path, estimates)
    return path


def _offset_in_windows(t: float) -> np.ndarray:
    for (start, end, _kind, _m), offset in zip(WINDOWS, OFFSETS_M, strict=True):
        if start <= t < end:
            return np.array([offset, 0.0, 0.0])
    return np.zeros(3)


def test_camera_fault_windows_know_the_answer_in_enu(dataset, tmp_path):
    data = _with_camera_faults(dataset, tmp_path, WINDOWS)
    path = make_estimate(data, tmp_path / "gps_cam.txt", noise=0.0, fault_offset=_offset_in_windows)
    document, _ = evaluate(data, [path], {"gps_cam": "enu"})
    m = document["methods"]["gps_cam"]
    assert m["camera_fault_windows"]["max_m"] == pytest.approx(4.0, abs=1e-6)  # both windows are in the union
    # 30 poses at 3 m and 20 at 4 m, and nothing from outside (zero error there would pull the RMSE down)
    assert m["camera_fault_windows"]["rmse_m"] == pytest.approx(np.sqrt((30 * 9.0 + 20 * 16.0) / 50), abs=1e-6)
    assert document["scenario"]["camera_faults"] == [list(w) for w in WINDOWS]
    # the GPS fault windows are scored on their own, as before: the default scenario's ramp at 15-45 s
    assert m["fault_windows"] is not None and m["fault_windows"]["max_m"] == pytest.approx(4.0, abs=1e-6)


def test_camera_fault_windows_use_the_gauge_error_for_a_vio(dataset, tmp_path):
    data = _with_camera_faults(dataset, tmp_path, WINDOWS)
    path = make_estimate(data, tmp_path / "vo_cam.txt", yaw_deg=30.0, offset=(4.0, -2.0, 1.0), noise=0.05,
                         fault_offset=_offset_in_windows)
    document, results = evaluate(data, [path], {"vo_cam": "gauge"})
    m, result = document["methods"]["vo_cam"], results[0]
    assert result.aligned
    norms = np.linalg.norm(result.error, axis=1)[window_mask(result.t, [w[:2] for w in WINDOWS])]
    assert len(norms) == 50
    assert m["camera_fault_windows"]["max_m"] == pytest.approx(float(norms.max()), abs=1e-6)
    assert m["camera_fault_windows"]["rmse_m"] == pytest.approx(float(np.sqrt(np.mean(norms ** 2))), abs=1e-6)
    # aligned, not raw: the 30° yaw and the 4.5-m shift of the gauge would otherwise dominate
    assert m["camera_fault_windows"]["max_m"] < 5.0


@pytest.mark.parametrize("rows", [None, [], [(100.0, 110.0, "blackout", 1.0)]],
                         ids=["no file", "header only", "after the flight"])
def test_camera_fault_windows_are_none_without_windows(dataset, tmp_path, rows):
    data = dataset if rows is None else _with_camera_faults(dataset, tmp_path, rows)
    assert rows is not None or not (data / "mav0" / "cam0" / "faults.csv").exists()
    path = make_estimate(data, tmp_path / "gps_none.txt", noise=0.1)
    m = evaluate(data, [path], {"gps_none": "enu"})[0]["methods"]["gps_none"]
    assert "camera_fault_windows" in m and m["camera_fault_windows"] is None


def test_a_malformed_camera_faults_file_is_one_error_naming_it(dataset, tmp_path, cli):
    data = _with_camera_faults(dataset, tmp_path, [(5.0, 8.0, "smoke", 1.0)])
    path = make_estimate(data, tmp_path / "gps_bad.txt", noise=0.1)
    with pytest.raises(SkytwinError, match=r"cam0/faults\.csv:2"):
        evaluate(data, [path], {"gps_bad": "enu"})
    result = cli("eval", str(data), str(path), "--frame", "gps_bad=enu", "--out", str(tmp_path / "m.json"))
    err = result.stderr.strip()
    assert result.returncode == 2 and "cam0/faults.csv:2" in err and "smoke" in err, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
