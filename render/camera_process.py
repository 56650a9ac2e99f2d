"""`CameraProcess`: an `RgbdCamera` in a process of its own, beside the flight's main thread.

A closed-loop flight's main thread runs the physics, the VIO, the pose graphs and the twin link in Python;
pyrender's per-draw Python holds the GIL, so a render thread cannot overlap them (measured: no gain). A
process can: the flight hands the camera pose for frame k to the process, goes on with the physics and the
VIO on frame k-1, and collects frame k one camera period later.

One camera in the process serves the requests strictly in the order they were made, with the seed and
parameters it was built with, so every frame is identical to the in-process camera's. The images come
back through shared memory (a few MB per frame would otherwise cost milliseconds of pickling on both
sides); a pipe carries the requests and the small rest.

    camera = CameraProcess(intrinsics, effects="default", seed=7, playground=playground)
    ticket = camera.render_async(T_world_camera, t=0.05)    # returns at once
    frame, truth = ticket.result()                           # (RgbdFrame, RenderTruth), as `RgbdCamera`'s
    camera.close()

The process is spawned (a clean interpreter), so a script that builds one must guard its entry point with
`if __name__ == "__main__":`, as `multiprocessing` requires.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections import deque
from dataclasses import fields

import numpy as np

from skytwin.core.checks import check_finite, check_pose
from skytwin.core.errors import RenderError

__all__ = ["CameraProcess"]

#: how long the process may take to build its camera (imports, the playground's GL scene) [s]
START_TIMEOUT_S = 120.0
#: how long one frame may take before the process counts as hung [s]
FRAME_TIMEOUT_S = 60.0
#: frames that may be requested and not yet collected (each has its shared-memory slot)
SLOTS = 2
#: bytes per pixel of one frame's images: colour (3), depth (2), truth depth float32 (4), clean colour (3)
_BYTES_PER_PIXEL = 12
#: the images that travel through shared memory: (object, field) of (RgbdFrame, RenderTruth)
_IMAGES = ((0, "rgb"), (0, "depth"), (1, "depth_m"), (1, "rgb_clean"))


def _pack(result: tuple, slot: np.ndarray) -> tuple:
    """(RgbdFrame, RenderTruth) → ("shared", classes, their fields with each image replaced by its place
    (offset, shape, dtype) in `slot`, where it was copied); a result too large for the slot goes whole."""
    sizes = [getattr(result[i], name).nbytes for i, name in _IMAGES]
    if sum(sizes) > slot.nbytes:
        return ("whole", result)
    parts = [{f.name: getattr(obj, f.name) for f in fields(obj)} for obj in result]
    offset = 0
    for (i, name), size in zip(_IMAGES, sizes, strict=True):
        image = np.ascontiguousarray(parts[i][name])
        slot[offset:offset + size] = image.reshape(-1).view(np.uint8)
        parts[i][name] = (offset, image.shape, image.dtype.str)
        offset += size
    return ("shared", tuple(type(obj) for obj in result), parts)


def _unpack(packed: tuple, slot: np.ndarray) -> tuple:
    if packed[0] == "whole":
        return packed[1]
    _, classes, parts = packed
    for i, name in _IMAGES:
        offset, shape, dtype = parts[i][name]
        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        parts[i][name] = slot[offset:offset + size].view(dtype).reshape(shape).copy()
    return tuple(cls(**values) for cls, values in zip(classes, parts, strict=True))


def _serve(conn, camera_kwargs: dict, shared) -> None:
    """The process's loop: build the camera, then render each request in order until told to stop."""
    # Ctrl-C reaches the whole process group: the flight handles it and closes this process
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from skytwin.render.camera import RgbdCamera

        camera = RgbdCamera(**camera_kwargs)
        conn.send(("ready", None))
    except Exception as error:  # noqa: BLE001 - every failure goes back to the flight as one line
        conn.send(("error", f"{type(error).__name__}: {error}"))
        return
    slots = np.frombuffer(shared, np.uint8).reshape(SLOTS, -1)
    with camera:
        while True:
            try:
                request = conn.recv()
            except EOFError:  # the flight went away
                return
            if request is None:
                return
            index, T_world_camera, t, motion = request
            try:
                conn.send(("frame", _pack(camera.render(T_world_camera, t, motion), slots[index % SLOTS])))
            except Exception as error:  # noqa: BLE001
                conn.send(("error", f"{type(error).__name__}: {error}"))


class _Ticket:
    """A frame requested from the process; `result()` waits for it (and for the frames before it)."""

    def __init__(self, owner: CameraProcess, index: int) -> None:
        self._owner, self.index = owner, index
        self._value = None
        self._done = False

    def done(self) -> bool:
        return self._done

    def result(self):
        while not self._done:
            self._owner._collect_next()
        return self._value


class CameraProcess:
    """`RgbdCamera`'s `render`/`render_async` with the camera in a spawned process (module docstring).

    The arguments are `RgbdCamera`'s. `intrinsics`, `effects`, `effect_params` and `depth_scale` are the
    camera's own (`CameraSpec`), known at once; the process starts in the background, and a failure to
    start is raised by the first `render_async`.
    """

    def __init__(self, intrinsics, effects="default", seed: int = 0, playground=None, effect_params=None,
                 depth_params=None, depth_noise: bool = True) -> None:
        from skytwin.render.camera import CameraSpec

        spec = CameraSpec.of(intrinsics, effects, effect_params, depth_params)  # bad arguments fail here
        self.intrinsics, self.effects = spec.intrinsics, spec.effects
        self.effect_params, self.depth_scale = spec.effect_params, spec.depth_scale
        self.seed = seed
        context = multiprocessing.get_context("spawn")  # a clean interpreter: no inherited GL state or threads
        self._conn, child = context.Pipe()
        kwargs = {"intrinsics": intrinsics, "effects": effects, "seed": seed, "playground": playground,
                  "effect_params": effect_params, "depth_params": depth_params, "depth_noise": depth_noise}
        shared = context.RawArray("B", SLOTS * _BYTES_PER_PIXEL * int(intrinsics.width) * int(intrinsics.height))
        self._slots = np.frombuffer(shared, np.uint8).reshape(SLOTS, -1)
        self._process = context.Process(target=_serve, args=(child, kwargs, shared), name="rgbd-camera",
                                        daemon=True)
        self._process.start()  # it builds its camera while the caller goes on; the first frame waits for it
        child.close()
        self._started = False
        self._waiting: deque[_Ticket] = deque()
        self._requested = 0

    def _wait_started(self) -> None:
        if self._started:
            return
        kind, payload = self._receive(START_TIMEOUT_S, "starting")
        if kind != "ready":
            self._stop()
            raise RenderError(f"the camera process could not start: {payload}")
        self._started = True

    def render_async(self, T_world_camera: np.ndarray, t: float, motion=None) -> _Ticket:
        """Ask for the frame at time `t` [s] from the optical-frame pose `T_world_camera` (world ENU); returns
        at once with a ticket whose `result()` is (RgbdFrame, RenderTruth). Bad input fails here, not later.
        With `SLOTS` frames already uncollected, the oldest is collected first (its slot is reused)."""
        if self._process is None:
            raise RenderError("the camera process is closed")
        T = np.array(T_world_camera, float)
        check_pose(T, "T_world_camera", tol=1e-5)
        check_finite(t, "render time t")
        if motion is not None:
            check_finite(np.asarray(motion.linear_velocity, float), "motion.linear_velocity")
            check_finite(np.asarray(motion.angular_velocity, float), "motion.angular_velocity")
        self._wait_started()
        while len(self._waiting) >= SLOTS:
            self._collect_next()
        ticket = _Ticket(self, self._requested)
        self._conn.send((ticket.index, T, float(t), motion))
        self._requested += 1
        self._waiting.append(ticket)
        return ticket

    def render(self, T_world_camera: np.ndarray, t: float, motion=None):
        """One frame, waiting for it: (RgbdFrame, RenderTruth)."""
        return self.render_async(T_world_camera, t, motion).result()

    def _collect_next(self) -> None:
        ticket = self._waiting.popleft()
        kind, payload = self._receive(FRAME_TIMEOUT_S, "rendering")
        if kind != "frame":
            raise RenderError(f"the camera process failed: {payload}")
        ticket._value, ticket._done = _unpack(payload, self._slots[ticket.index % SLOTS]), True

    def _receive(self, timeout_s: float, doing: str):
        try:
            if not self._conn.poll(timeout_s):
                raise RenderError(f"the camera process answered nothing for {timeout_s:.0f} s while {doing}")
            return self._conn.recv()
        except (EOFError, ConnectionError, OSError):
            self._process.join(timeout=5.0)
            raise RenderError(f"the camera process died while {doing} "
                              f"(exit code {self._process.exitcode})") from None

    def _stop(self) -> None:
        if self._process is None:
            return
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout=10.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        self._conn.close()
        self._process = None

    def close(self) -> None:
        """Stop the process (frames not yet collected are dropped)."""
        self._stop()

    def __enter__(self) -> CameraProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
