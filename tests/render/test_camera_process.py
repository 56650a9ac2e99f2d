"""The camera in a process of its own gives the in-process camera's frames, in order, and fails in one line."""

import numpy as np
import pytest

from skytwin.core.errors import CheckError, RenderError
from skytwin.core.frames import look_at_T_world_camera
from skytwin.core.measurements import D435_COLOR_640x480
from skytwin.render import CameraMotion, RgbdCamera
from skytwin.render.camera_process import CameraProcess
from skytwin.render.depth_noise import REALISTIC_DEPTH

POSES = [look_at_T_world_camera([0.5 * k, -50.0, 4.0], [0.0, -30.0, 0.0]) for k in range(4)]
MOTION = CameraMotion(np.array([3.0, 0.0, 0.0]), np.array([0.0, 0.5, 0.1]))
#: every effect (the distortion remap, the rolling shutter, the auto-exposure state) and the realistic depth
SETTINGS = {"effects": "all", "seed": 5, "depth_params": REALISTIC_DEPTH}


def _bytes(result) -> bytes:
    frame, truth = result
    return (frame.rgb.tobytes() + frame.depth.tobytes() + truth.depth_m.tobytes() + truth.rgb_clean.tobytes()
            + np.float64(frame.t).tobytes() + np.float64(truth.exposure_s).tobytes())


def test_the_process_gives_the_in_process_frames(playground):
    with RgbdCamera(playground=playground, **SETTINGS) as local:
        expected = [_bytes(local.render(T, 0.05 * k, MOTION)) for k, T in enumerate(POSES)]
    with CameraProcess(D435_COLOR_640x480, playground=playground, **SETTINGS) as remote:
        assert remote.intrinsics.distortion_model == "radtan"  # known before the process has started
        # the closed loop's pattern: ask for frame k, then collect frame k-1
        tickets, got = [], []
        for k, T in enumerate(POSES):
            tickets.append(remote.render_async(T, 0.05 * k, MOTION))
            if k > 0:
                got.append(_bytes(tickets[k - 1].result()))
        got.append(_bytes(tickets[-1].result()))
        # more frames asked for than there are slots: the oldest is collected first, nothing is overwritten
        burst = [remote.render_async(T, 0.05 * k, MOTION) for k, T in enumerate(POSES)]
        assert [t.done() for t in burst[:2]] == [True, True]
        assert all(len(_bytes(t.result())) == len(expected[0]) for t in burst)
    assert got == expected


def test_bad_input_a_failed_render_and_a_dead_process_are_one_line_errors(playground):
    with CameraProcess(D435_COLOR_640x480, effects="none", playground=playground) as camera:
        with pytest.raises(CheckError, match="T_world_camera"):
            camera.render_async(np.eye(4) * 2.0, 0.0)
        camera.render(POSES[0], 0.0)
        camera._process.kill()
        with pytest.raises(RenderError, match="died while rendering"):
            camera.render(POSES[1], 0.05)
    with CameraProcess(D435_COLOR_640x480, effects="none", playground="not a playground") as camera:
        with pytest.raises(RenderError, match="camera process failed: .*Error"):
            camera.render(POSES[0], 0.0)
    with pytest.raises(RenderError, match="closed"):
        camera.render(POSES[0], 0.0)
    with pytest.raises(RenderError, match="unknown camera effect"):
        CameraProcess(D435_COLOR_640x480, effects=["sepia"])
