"""The estimator methods: one table that `fuse`, `run`, `eval` and the report read.

Each method declares its inputs (dataset streams, or `twin` for the twin's predictions over the link),
the frame its output is expressed in, and the files it writes beside its trajectory `NAME.txt`:
- `enu`: world ENU at the dataset's geodetic origin (anything that uses the GPS); scored unaligned;
- `gauge`: the estimator's own gauge (VIO alone: position and yaw unobservable); scored after an SE(3) fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from skytwin.core.errors import ConfigError

Frame = Literal["enu", "gauge"]
FRAMES: tuple[str, ...] = ("enu", "gauge")


@dataclass(frozen=True)
class Method:
    """One estimator method (module docstring)."""

    name: str
    inputs: tuple[str, ...]
    frame: Frame
    outputs: tuple[str, ...]  #: files beside NAME.txt, as NAME.<suffix>
    description: str
    color: str  #: the report's colour for it (matplotlib name)

    @property
    def aligned(self) -> bool:
        """Whether its ATE is scored after an SE(3) fit (its frame is its own gauge, not ENU)."""
        return self.frame == "gauge"


_VISION = ("imu0", "cam0", "depth0")
METHODS: dict[str, Method] = {m.name: m for m in (
    Method("vo_imu", _VISION, "gauge", ("cov.csv",),
           "tightly coupled visual-inertial odometry (ORB features, IMU preintegration, GTSAM smoother)", "tab:orange"),
    Method("gps_imu", ("imu0", "gps0"), "enu", ("cov.csv",),
           "GPS/IMU fusion (IMU preintegration and GPS factors)", "tab:green"),
    Method("gps_vo_imu", (*_VISION, "gps0", "mag0"), "enu", ("cov.csv", "fixes.csv"),
           "VIO + GPS pose graph with fix gating and drift detection", "tab:blue"),
    Method("gps_vo_imu_naive", (*_VISION, "gps0", "mag0"), "enu", ("cov.csv", "fixes.csv"),
           "VIO + GPS pose graph without fault rejection (the paper's multimodal baseline)", "tab:purple"),
    Method("gps_vo_imu_twin", (*_VISION, "gps0", "mag0", "twin"), "enu", ("cov.csv", "decisions.csv", "inputs.npz"),
           "twin EKF: the multi-sensor estimate fused with the twin's predictions", "tab:red"),
)}
#: the methods `skytwin fuse --mode` runs on a dataset (the twin EKF is `twin-fuse`)
FUSE_MODES: tuple[str, ...] = ("gps_imu", "vo_imu", "gps_vo_imu", "gps_vo_imu_naive")


def method(name: str) -> Method | None:
    """The method called `name`, or None for a trajectory that is not one of ours."""
    return METHODS.get(name)


def parse_frames(items: list[str] | None, source: str = "--frame") -> dict[str, Frame]:
    """`NAME=enu|gauge` items (a trajectory's declared frame) as {name: frame}; ConfigError naming a bad one."""
    out: dict[str, Frame] = {}
    for item in items or []:
        name, sep, frame = item.partition("=")
        if not sep or not name or frame not in FRAMES:
            raise ConfigError(f"{source} {item!r}: expected NAME=enu or NAME=gauge")
        out[name] = frame  # type: ignore[assignment]
    return out
