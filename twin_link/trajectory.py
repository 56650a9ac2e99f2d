"""An estimate trajectory for replay, as PoseEstimates: TUM (ENU body pose) + `NAME.cov.csv`.

The file formats are `skytwin.io.trajectory`'s (docs/DESIGN.md contracts); this checks the order, pairs each pose
with its covariance row (`skytwin.io.trajectory.match_times`) and says what is missing. Poses without a row, or with no
covariance file at all (logged), get an all-NaN covariance, which goes out on the link as "unknown".
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from skytwin.core.errors import LinkError
from skytwin.core.measurements import PoseEstimate
from skytwin.io.trajectory import covariance_path, read_estimate_track

log = logging.getLogger(__name__)


def read_tum_estimates(path: str | Path, cov_path: str | Path | None = None) -> list[PoseEstimate]:
    """PoseEstimates (t [s], ENU position, FLU→ENU `quat_wxyz`, 6×6 covariance) from a TUM file."""
    path = Path(path)
    if not path.is_file():
        raise LinkError(f"trajectory file {path} does not exist")
    track = read_estimate_track(path, cov_path)
    traj = track.trajectory
    if len(traj.t) > 1 and np.any(np.diff(traj.t) <= 0):
        bad = int(np.argmax(np.diff(traj.t) <= 0)) + 1
        raise LinkError(f"trajectory file {path}: timestamps not increasing at pose {bad} (t={traj.t[bad]!r})")
    if track.covariance_file is None:
        log.info("no covariance file %s: estimates replayed with unknown covariance",
                 covariance_path(path) if cov_path is None else cov_path)
    return track.estimates()
