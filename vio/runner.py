"""Offline driver: run `Vio` over a dataset folder through the streaming API (the same code path).

Reads only mav0/imu0, cam0 and depth0 through `skytwin.io.euroc.EurocReader` (which never opens truth).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from skytwin.core.errors import VioError
from skytwin.core.measurements import ImuSample, PoseEstimate
from skytwin.vio.calibration import OnlineCalibration
from skytwin.vio.estimator import Vio, VioStats
from skytwin.vio.options import VioConfig


@dataclass
class VioRun:
    """Causal keyframe estimates, the final smoothed poses, the stats and the wall time [s]
    (`time_s["decode"]` includes the PNG reading; `duration_s` is the data's span)."""

    estimates: list[PoseEstimate]
    smoothed: list[tuple]
    stats: VioStats
    wall_s: float
    duration_s: float
    timing: dict[str, float] = field(default_factory=dict)
    calibration: OnlineCalibration | None = None  #: the online calibration, its `history` in time order

    @property
    def real_time_factor(self) -> float:
        return self.duration_s / self.wall_s if self.wall_s > 0 else float("inf")


def run_stream(vio: Vio, measurements, progress=None, last_frame_t: float | None = None) -> list[PoseEstimate]:
    """Feed time-ordered ImuSamples and RgbdFrames into `vio`; the keyframe estimates in order.

    The frame at `last_frame_t` [s] (if given) is made a keyframe, so the estimate reaches the run's end."""
    out = []
    for m in measurements:
        if isinstance(m, ImuSample):
            vio.add_imu(m)
        else:
            est = vio.add_frame(m, force_keyframe=last_frame_t is not None and m.t >= last_frame_t)
            if progress is not None:
                progress.update(1)
            if est is not None:
                out.append(est)
    return out


def run_dataset(path: str | Path, config: VioConfig | None = None, mode: str | None = None,
                progress: bool = False) -> VioRun:
    """Run the VIO over a dataset folder (EuRoC-style with cam0, depth0 and imu0)."""
    from tqdm import tqdm

    from skytwin.io.euroc import EurocReader

    reader = EurocReader(path)
    for sensor in ("cam0", "imu0"):
        if not reader.has(sensor):
            raise VioError(f"{reader.root}: needs {sensor}/data.csv for VIO")
    if config is None:
        config = VioConfig.from_euroc(reader, **({"mode": mode} if mode else {}))
    vio = Vio(config)
    index = reader.frame_index("cam0")
    n_frames = len(index)
    if not n_frames:
        raise VioError(f"{reader.root}: cam0 has no frames")
    shift = reader.timeshift_cam_imu  # frames come on the IMU's clock
    last_frame_t = (index[-1][0] - reader.t0_ns) / 1e9 + shift
    wall0 = time.perf_counter()
    t_read = 0.0
    stream = reader.stream(include=("imu0", "cam0"))

    def timed():
        nonlocal t_read
        while True:
            t0 = time.perf_counter()
            try:
                m = next(stream)
            except StopIteration:
                return
            t_read += time.perf_counter() - t0
            yield m

    with tqdm(total=n_frames, unit="frame", disable=not progress, desc="vio") as bar:
        estimates = run_stream(vio, timed(), bar, last_frame_t)
    wall = time.perf_counter() - wall0
    first_frame_t = (index[0][0] - reader.t0_ns) / 1e9 + shift
    if not estimates or estimates[0].t > first_frame_t + 2.0 or estimates[-1].t < last_frame_t - 1e-9:
        span_est = f"{estimates[0].t:.3f}–{estimates[-1].t:.3f} s" if estimates else "nothing"
        raise VioError(f"{reader.root}: the estimate covers {span_est}, the frames {first_frame_t:.3f}–"
                       f"{last_frame_t:.3f} s (no IMU before the frames, or every frame rejected)")
    imu = reader.imu()
    span = (imu[-1].t - imu[0].t) if imu else 0.0
    timing = dict(vio.stats.time_s)
    timing["read_png"] = t_read
    return VioRun(estimates, vio.smoothed(), vio.stats, wall, span, timing, vio.calibration)
