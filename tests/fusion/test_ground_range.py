"""The depth camera's ground plane as a rangefinder, on frames of the real renderer and on built depth images."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skytwin.core.frames import (
    camera_mount_T_body_camera,
    make_transform,
    quat_wxyz_to_rotation,
    rotation_to_quat_wxyz,
)
from skytwin.core.measurements import Intrinsics, RgbdFrame
from skytwin.fusion.ground_range import GroundRanger

MOUNT = camera_mount_T_body_camera(45.0, np.array([0.1, 0.0, 0.0]))  # the shipped rig's: 45° down, 10 cm ahead
PITCH_SURFACE_M = 0.01  #: the pitch's surface above the grass plane (the scene's)


@pytest.fixture(scope="module")
def camera():
    from skytwin.render import RgbdCamera
    from skytwin.render.depth_noise import REALISTIC_DEPTH

    camera = RgbdCamera(effects="default", seed=5, depth_params=REALISTIC_DEPTH)
    yield camera
    camera.close()


def _quat_wxyz(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    return rotation_to_quat_wxyz(Rotation.from_euler("xyz", [roll_deg, pitch_deg, yaw_deg], degrees=True))


def _frame(camera, position, quat_wxyz, t=1.0) -> RgbdFrame:
    T_world_body = make_transform(quat_wxyz_to_rotation(quat_wxyz).as_matrix(), position)
    frame, _truth = camera.render(T_world_body @ MOUNT, t)
    return frame


@pytest.mark.parametrize(("height_m", "roll_deg", "pitch_deg"), [(2.0, 0.0, 0.0), (4.0, 10.0, -8.0), (7.0, -5.0, 12.0)])
def test_the_range_over_the_pitch_is_the_bodys_height(camera, height_m, roll_deg, pitch_deg) -> None:
    """Over the pitch (clear of the goals), level and tilted, with the realistic stereo depth model: the
    range is the body origin's height above the pitch's surface within 6 cm, and its σ covers the error."""
    q = _quat_wxyz(roll_deg, pitch_deg, 30.0)
    frame = _frame(camera, [5.0, -5.0, height_m + PITCH_SURFACE_M], q)
    reading = GroundRanger(MOUNT).measure(frame, q)
    assert reading is not None
    assert reading.range_m == pytest.approx(height_m, abs=0.06)
    assert reading.sigma_m == pytest.approx(0.1 + 0.05 * reading.range_m, rel=0.02)
    assert reading.points > 1000 and reading.t == frame.t


def test_a_tilted_body_needs_its_attitude(camera) -> None:
    """Rolled 25°: with the attitude estimate the plane is found; taken as level, the ground's normal is 25°
    off the expected up and nothing is reported (no range rather than a wrong one)."""
    q = _quat_wxyz(25.0, 0.0, 0.0)
    frame = _frame(camera, [0.0, -10.0, 4.0 + PITCH_SURFACE_M], q)
    assert GroundRanger(MOUNT).measure(frame, q).range_m == pytest.approx(4.0, abs=0.06)
    assert GroundRanger(MOUNT).measure(frame, None) is None


K = Intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)


def _plane_depth(normal_camera: np.ndarray, distance_m: float, max_m: float = 10.0) -> np.ndarray:
    """The z-depth image [mm] of the plane n·X = −d seen from the optical origin (0 where not in front)."""
    v, u = np.mgrid[0:K.height, 0:K.width].astype(float)
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], axis=-1)
    along = rays @ normal_camera
    with np.errstate(divide="ignore"):
        z = np.where(along < -1e-6, -distance_m / along, 0.0)
    z[(z > max_m) | (z < 0.0)] = 0.0
    return np.round(z * 1000.0).astype(np.uint16)


def _up_in_camera() -> np.ndarray:
    return MOUNT[:3, :3].T @ np.array([0.0, 0.0, 1.0])


def test_a_built_ground_plane_with_a_box_on_it() -> None:
    """A 3-m camera height, a third of the image covered by a flat-topped box 1.5 m high: the ground, the larger
    plane, is the one measured."""
    up = _up_in_camera()
    depth = _plane_depth(up, 3.0)
    box = _plane_depth(up, 1.5)
    depth[:, :200] = box[:, :200]
    reading = GroundRanger(MOUNT).measure(RgbdFrame(0.5, np.zeros((480, 640, 3), np.uint8), depth, K))
    body_in_camera = -MOUNT[:3, :3].T @ MOUNT[:3, 3]
    assert reading.range_m == pytest.approx(3.0 + up @ body_in_camera, abs=0.01)


def test_a_wall_or_a_blind_camera_gives_no_range() -> None:
    """A vertical wall filling the view (its normal horizontal), or no valid depth at all: no measurement."""
    ranger = GroundRanger(MOUNT)
    wall_normal = MOUNT[:3, :3].T @ np.array([-1.0, 0.0, 0.0])  # a wall ahead of the body, facing it
    wall = _plane_depth(wall_normal, 2.0)
    rgb = np.zeros((480, 640, 3), np.uint8)
    assert (wall > 0).mean() > 0.9
    assert ranger.measure(RgbdFrame(0.0, rgb, wall, K)) is None
    assert ranger.measure(RgbdFrame(0.0, rgb, np.zeros((480, 640), np.uint16), K)) is None
