"""Task functions: a dataset folder (and optionally a VIO trajectory) → a `FusionResult` per method.

Method names are the contracts': `gps_imu`, `vo_imu`, `gps_vo_imu`, `gps_vo_imu_naive`. Only
`mav0/imu0`, `mav0/gps0` (and the VIO's output) are read, through `EurocReader`, which never opens truth.
Running the VIO itself is the caller's job (skytwin.app); here a VIO track comes in as a `VioTrack`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import gtsam
import numpy as np

from skytwin.core.errors import FusionError
from skytwin.core.measurements import PoseEstimate
from skytwin.core.methods import FUSE_MODES
from skytwin.fusion.align import fit_yaw_translation
from skytwin.fusion.covariance import tangent_to_world, world_to_tangent
from skytwin.fusion.gps import GpsReport, GpsTrack, load_gps
from skytwin.fusion.gps_imu import GpsImuFuser
from skytwin.fusion.imu import ImuArrays, ImuNoise
from skytwin.fusion.options import GpsImuOptions, PoseGraphOptions
from skytwin.fusion.pose_graph import FixRecord, GpsVioGraph
from skytwin.fusion.vio_track import VioTrack
from skytwin.io.csvio import seconds_to_ns
from skytwin.io.euroc import EurocReader

log = logging.getLogger(__name__)
MODES = FUSE_MODES


@dataclass
class FusionResult:
    """Causal and smoothed ENU body estimates, per-fix decisions (pose graph only) and a report dict."""

    mode: str
    causal: list[PoseEstimate]
    smoothed: list[PoseEstimate]
    fixes: list[FixRecord] = field(default_factory=list)
    report: dict = field(default_factory=dict)


def _gps_report_dict(report: GpsReport | None) -> dict:
    if report is None:
        return {}
    return {"gps_read": report.read, "gps_used": report.used, "gps_skipped": report.counts(),
            "origin": report.origin_source}


def fuse_gps_imu(dataset: str | Path, options: GpsImuOptions | None = None) -> FusionResult:
    """`gps_imu` on a dataset with mav0/imu0 and mav0/gps0."""
    reader = EurocReader(dataset)
    if not reader.has("imu0"):
        raise FusionError(f"{reader.root}: gps_imu needs imu0/data.csv")
    gps, report = load_gps(reader)
    imu = ImuArrays.from_samples(EurocReader(dataset, t0_ns=reader.t0_ns, on_error="skip").imu())
    result = GpsImuFuser(imu, gps, ImuNoise.from_yaml(reader.sensor_yaml("imu0")), options).run()
    return FusionResult("gps_imu", result.causal, result.smoothed, [], {**_gps_report_dict(report), **result.stats})


def fuse_pose_graph(dataset: str | Path, vio: VioTrack, robust: bool = True,
                    options: PoseGraphOptions | None = None) -> FusionResult:
    """`gps_vo_imu` (robust=True) or `gps_vo_imu_naive` over a VIO track of the dataset."""
    reader = EurocReader(dataset)
    gps, report = load_gps(reader)
    options = (options or PoseGraphOptions()).model_copy(update={"robust": robust})
    result = GpsVioGraph(vio, gps, options).run()
    mode = "gps_vo_imu" if robust else "gps_vo_imu_naive"
    return FusionResult(mode, result.causal, result.smoothed, result.fixes, {**_gps_report_dict(report),
                                                                             **result.stats})


def vo_imu_in_enu(dataset: str | Path, vio: VioTrack, options: PoseGraphOptions | None = None) -> FusionResult:
    """`vo_imu`: the VIO's own estimates. If the dataset has usable GPS, re-expressed in ENU by one 4-DoF
    (yaw + translation) fit over the fixes up to the first `align_min_baseline_m` of travel (a rigid
    change of frame: the trajectory's shape is the VIO's; it is scored SE(3)-aligned anyway). Otherwise
    written in the VIO's frame unchanged."""
    o = options or PoseGraphOptions()
    estimates = [_estimate(vio, k, gtsam.Pose3()) for k in range(len(vio))]
    reader = EurocReader(dataset)
    if not reader.has("gps0"):
        return FusionResult("vo_imu", estimates, [], [], {"frame": "vio"})
    try:
        gps, report = load_gps(reader)
    except FusionError as error:
        log.warning("vo_imu: no ENU frame (%s); written in the VIO frame", error)
        return FusionResult("vo_imu", estimates, [], [], {"frame": "vio"})
    pairs_p, pairs_z, weights = [], [], []
    for fix in range(len(gps)):
        match = vio.bracket(float(gps.t[fix]), o.match_max_gap_s)
        if match is None:
            continue
        k, alpha = match
        pairs_p.append(vio.poses[k].transformFrom(vio.relative(k, alpha).translation()))
        pairs_z.append(gps.enu[fix])
        weights.append(1.0 / gps.sigma[fix, 0] ** 2)
        z = np.array(pairs_z)
        if len(z) >= o.align_min_fixes and np.linalg.norm((z - z[0])[:, :2], axis=1).max() >= o.align_min_baseline_m:
            yaw, t = fit_yaw_translation(np.array(pairs_p), z, np.array(weights))
            a = gtsam.Pose3(gtsam.Rot3.Yaw(yaw), t)
            return FusionResult("vo_imu", [_estimate(vio, k, a) for k in range(len(vio))], [], [],
                                {"frame": "enu", "aligned_on_fixes": len(z), **_gps_report_dict(report)})
    log.warning("vo_imu: the GPS never moved far enough to fix the ENU frame; written in the VIO frame")
    return FusionResult("vo_imu", estimates, [], [], {"frame": "vio"})


def _estimate(vio: VioTrack, k: int, a: gtsam.Pose3) -> PoseEstimate:
    pose = a.compose(vio.poses[k])
    cov = vio.cov[k]
    if np.isfinite(cov).all():
        tangent = world_to_tangent(cov, vio.poses[k].rotation().matrix())
        cov = tangent_to_world(tangent, pose.rotation().matrix())
    q = pose.rotation().toQuaternion()
    return PoseEstimate(float(vio.t[k]), pose.translation(), np.array([q.w(), q.x(), q.y(), q.z()]), cov)


def fixes_csv_text(fixes: list[FixRecord]) -> str:
    """The per-fix decisions as CSV: `#timestamp [ns],decision,chi2,cusum`."""
    lines = ["#timestamp [ns],decision,chi2,cusum\n"]
    for r in fixes:
        lines.append(f"{seconds_to_ns(r.t)},{r.decision},{r.chi2!r},{r.cusum!r}\n")
    return "".join(lines)


def check_coverage(result: FusionResult, t_start: float, t_end: float, slack_s: float = 2.0) -> None:
    """The contract: `--out` covers the run end to end, or the command fails."""
    if not result.causal:
        raise FusionError(f"{result.mode}: no estimates at all")
    first, last = result.causal[0].t, result.causal[-1].t
    if first > t_start + slack_s or last < t_end - slack_s:
        raise FusionError(f"{result.mode}: estimates cover [{first:.2f}, {last:.2f}] s of the run's "
                          f"[{t_start:.2f}, {t_end:.2f}] s")


def gps_track(dataset: str | Path) -> GpsTrack:
    return load_gps(EurocReader(dataset))[0]
