"""The twin and the twin EKF over a recorded dataset, offline and deterministic (`skytwin twin-fuse`)."""

from __future__ import annotations

from dataclasses import dataclass

from skytwin.core.measurements import ImuSample, PoseEstimate


@dataclass
class TwinReplayResult:
    """`gps_vo_imu_twin` replayed over a dataset: the causal output, the per-estimate records, twin stats."""

    causal: list[PoseEstimate]
    records: list
    twin_stats: dict


def _every_nth_setpoint(setpoints: list, rate_hz: float) -> int:
    """The decimation that brings the recorded setpoints to about `rate_hz`."""
    if len(setpoints) < 2:
        return 1
    recorded_hz = len(setpoints) / max(1e-9, setpoints[-1].t - setpoints[0].t)
    return max(1, round(recorded_hz / rate_hz))


def twin_replay(dataset, measurement: list[PoseEstimate], setpoint_rate_hz: float = 50.0, twin_options=None,
                ekf_options=None) -> TwinReplayResult:
    """Run the twin loop (`skytwin.twin.loop.TwinLoop`) over a dataset.

    Reads only what the vehicle has: `mav0/imu0` and `mav0/setpoint0` through `EurocReader` (never the
    truth folders or faults.csv); `measurement` is the multi-sensor estimate (e.g. `skytwin fuse` output).
    Inputs go to the twin in `TwinServer`'s order (IMU, setpoints, then for each estimate: predict, ingest).
    Without the VIO's velocity in the measurement the EKF has no velocity update.
    """
    from skytwin.fusion.twin_ekf import TwinEkf
    from skytwin.io.euroc import EurocReader
    from skytwin.twin.loop import TwinLoop
    from skytwin.twin.predictor import MujocoTwinPredictor
    from skytwin.twin_link.vehicle import merge_streams

    reader = EurocReader(dataset)
    imu = reader.imu() if reader.has("imu0") else []
    setpoints = reader.setpoints() if reader.has("setpoint0") else []
    twin = MujocoTwinPredictor(twin_options)
    loop = TwinLoop({"twin": twin}, TwinEkf(ekf_options))
    causal: list[PoseEstimate] = []
    for item in merge_streams(imu, setpoints[::_every_nth_setpoint(setpoints, setpoint_rate_hz)], measurement):
        if isinstance(item, ImuSample):
            twin.update_imu(item)
        elif isinstance(item, PoseEstimate):
            causal.append(loop.step(item).output)
        else:
            twin.update_setpoint(item)
    return TwinReplayResult(causal, loop.ekf.records, dict(twin.stats))
