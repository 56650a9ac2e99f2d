"""The camera model (kornia) against OpenCV, and the parts that use it: renderer tables, VIO, evaluation."""

import cv2
import numpy as np
import pytest

from skytwin.core.camera_model import CameraModel
from skytwin.core.measurements import Intrinsics

#: a D435-class colour camera with a clearly visible Brown–Conrady distortion (k1 k2 p1 p2 k3)
LENS = Intrinsics(612.4, 610.6, 314.3, 237.8, 640, 480, "radtan", (-0.055, 0.065, 0.0005, -0.0003, -0.02))
TOL_PX = 1e-3


def _points(n: int = 400, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-1, 1, (n, 2)) * [0.55, 0.42]  # to the image corners and a bit beyond
    z = rng.uniform(0.5, 12.0, (n, 1))
    return np.c_[xy, np.ones(n)] * z


@pytest.mark.parametrize("intrinsics", [LENS, Intrinsics(600.0, 600.0, 320.0, 240.0, 640, 480)])
def test_project_matches_cv2_project_points(intrinsics):
    model = CameraModel(intrinsics)
    points = _points()
    ours = model.project(points)
    theirs = cv2.projectPoints(points, np.zeros(3), np.zeros(3), intrinsics.K, model.dist)[0].reshape(-1, 2)
    assert np.abs(ours - theirs).max() < TOL_PX


def test_undistort_rectify_map_matches_opencv():
    model = CameraModel(LENS)
    new_K = LENS.K.copy()
    new_K[:2, :2] *= 0.9  # a wider pinhole view, as the renderer uses
    for K in (None, new_K):
        ours = model.undistort_rectify_map(K)
        theirs = cv2.initUndistortRectifyMap(LENS.K, model.dist, None, LENS.K if K is None else K, (640, 480),
                                             cv2.CV_32FC1)
        assert max(np.abs(ours[0] - theirs[0]).max(), np.abs(ours[1] - theirs[1]).max()) < TOL_PX


def test_undistort_inverts_distort_and_matches_opencv():
    model = CameraModel(LENS)
    points = _points(seed=1)
    uv = model.project(points)
    theirs = cv2.undistortPoints(uv.reshape(-1, 1, 2), LENS.K, model.dist, P=LENS.K,
                                 criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)).reshape(-1, 2)
    assert np.abs(model.undistort(uv) - theirs).max() < TOL_PX
    np.testing.assert_allclose(model.unproject(uv, points[:, 2]), points, atol=1e-6)
    # the renderer's table is the inverse map over every pixel
    map_x, map_y = model.distortion_map(LENS.K)
    grid = model.pixel_grid().reshape(-1, 2)[::97]
    dense = model.undistort(grid)
    assert np.abs(map_x.reshape(-1)[::97] - dense[:, 0]).max() < TOL_PX
    assert np.abs(map_y.reshape(-1)[::97] - dense[:, 1]).max() < TOL_PX
    inside = uv[(uv[:, 0] >= 0) & (uv[:, 0] <= 639) & (uv[:, 1] >= 0) & (uv[:, 1] <= 479)]
    assert np.abs(model.undistort_keypoints(inside) - model.undistort(inside)).max() < TOL_PX


def test_a_wrong_model_is_caught():
    """The checks can fail: a 1 % focal error is pixels off at the edge."""
    model = CameraModel(LENS)
    wrong = CameraModel(Intrinsics(LENS.fx * 1.01, LENS.fy, LENS.cx, LENS.cy, 640, 480, "radtan",
                                   LENS.distortion_coefficients))
    assert wrong.reprojection_error_px(model, _points()).max() > 1.0


def test_reprojection_check_of_a_written_calibration():
    from skytwin.eval.reprojection import calibration_reprojection_px

    T = {"cols": 4, "rows": 4, "data": np.eye(4).reshape(-1).tolist()}
    written = {"resolution": [640, 480], "intrinsics": [612.4, 610.6, 314.3, 237.8], "distortion_model": "radtan",
               "distortion_coefficients": list(LENS.distortion_coefficients), "T_BS": T}
    same = calibration_reprojection_px(written, dict(written), "test")
    assert same["max_px"] < 1e-6
    shifted = {**written, "intrinsics": [612.4, 610.6, 315.8, 237.8]}  # cx 1.5 px off
    assert calibration_reprojection_px(written, shifted, "test")["median_px"] == pytest.approx(1.5, abs=0.05)


def test_vio_undistorts_keypoints_through_the_model():
    from skytwin.vio.estimator import Vio
    from skytwin.vio.frontend import TrackSet
    from skytwin.vio.options import VioConfig

    vio = Vio(VioConfig())
    vio._camera = CameraModel(LENS)
    uv_pinhole = np.array([[20.0, 30.0], [600.0, 450.0], [320.0, 240.0]])
    tracks = TrackSet(np.arange(3), CameraModel(LENS).distort(uv_pinhole).astype(np.float32))
    np.testing.assert_allclose(vio._pinhole(tracks).uv, uv_pinhole, atol=2e-3)  # float32 pixels
    vio._camera = CameraModel(Intrinsics(600.0, 600.0, 320.0, 240.0, 640, 480))
    assert vio._pinhole(tracks) is tracks  # no distortion: untouched, no torch call
