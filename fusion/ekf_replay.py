"""The twin EKF again, over a flight's recorded inputs (`skytwin.io.ekf_inputs`), with the same or other options.

The recording holds what the filter was given at each step, so with the flight's own options the replay
reproduces its output exactly (tested). With other options it answers "what would this filter have done on
these inputs": the twin's predictions and the measurements stay as they were, although in the flight the
twin was re-synchronised on the filter's own fault flags, and the vehicle flew on the filter's output.
"""

from __future__ import annotations

from skytwin.core.measurements import PoseEstimate
from skytwin.core.twin_ekf_options import TwinEkfOptions
from skytwin.fusion.twin_ekf import TwinEkf, TwinEkfRecord, TwinStep


def replay_twin_ekf(steps: list[tuple], options: TwinEkfOptions) -> tuple[list[PoseEstimate], list[TwinEkfRecord]]:
    """Each recorded step (`skytwin.io.ekf_inputs.Step`, as read) through a new `TwinEkf`: its outputs and records."""
    ekf = TwinEkf(options)
    outputs = []
    for z, twin, t, velocity_body, baro in steps:
        step = TwinStep(*twin) if twin is not None else None
        outputs.append(ekf.step(z, step, t=t, velocity_body=velocity_body, baro=baro))
    return outputs, ekf.records
