"""Task functions: a dataset folder (and optionally a VIO trajectory) → a `FusionResult` per method.

Method names are the contracts': `gps_imu`, `vo_imu`, `gps_vo_imu`, `gps_vo_imu_naive`. Only
`mav0/imu0`, `mav0/gps0` (and the VIO's output) are read, through `EurocReader`, which never opens truth.
Running the VIO itself is the caller's job (skytwin.app); here a VIO track comes in as a `VioTrack`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import gtsam
import numpy as np

from skytwin.core.errors import FusionError
from skytwin.core.measurements import GroundRange, PoseEstimate
from skytwin.core.methods import FUSE_MODES
from skytwin.fusion.align import fit_yaw_translation
from skytwin.fusion.covariance import tangent_to_world, world_to_tangent
from skytwin.fusion.gps import GpsReport, GpsTrack, GpsUnreadableError, load_gps
from skytwin.fusion.gps_imu import GpsImuFuser, estimate_gps_bias_share
from skytwin.fusion.imu import ImuArrays, ImuNoise, split_at_gaps
from skytwin.fusion.options import GpsImuOptions, PoseGraphOptions
from skytwin.fusion.overlap import require_overlap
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
    """`gps_imu` on a dataset with mav0/imu0 and mav0/gps0.

    The IMU is cut at gaps longer than `imu_max_gap_s` and each segment fused on its own (a segment
    without a fix is skipped); the segments' outputs follow each other. Gaps and skips are logged
    with their count and returned in the report."""
    o = options or GpsImuOptions()
    reader = EurocReader(dataset)
    if not reader.has("imu0"):
        raise FusionError(f"{reader.root}: gps_imu needs imu0/data.csv")
    gps, report = load_gps(reader)
    imu_path = reader.root / "imu0" / "data.csv"
    imu = ImuArrays.from_samples(EurocReader(dataset, t0_ns=reader.t0_ns, on_error="skip").imu())
    require_overlap(imu.t, gps.t, f"{imu_path}", "the GPS fixes")
    noise = ImuNoise.from_yaml(reader.sensor_yaml("imu0"), str(reader.root / "imu0" / "sensor.yaml"))
    segments, gaps = split_at_gaps(imu, o.imu_max_gap_s)
    if gaps:
        log.warning("%s: %d gap(s) longer than %.2f s (longest %.1f s at t=%.3f s); fused as separate segments",
                    imu_path, len(gaps), o.imu_max_gap_s, max(b - a for a, b in gaps),
                    max(gaps, key=lambda g: g[1] - g[0])[0])
    causal, smoothed, stats, skipped, span = [], [], {}, 0, []
    fused = [seg for seg in segments if ((gps.t >= seg.t[0]) & (gps.t <= seg.t[-1])).any()]
    if o.gps_bias_model and o.gps_error_model == "estimate" and fused:
        share, model = estimate_gps_bias_share(fused[0], gps, noise, o)
        stats.update(model)
        if share is not None:
            o = o.model_copy(update={"gps_bias_fraction": share})
            log.info("gps_imu: GPS bias share %.2f of eph²/epv² estimated from the first %d fixes (τ %.0f s)",
                     share, model["gps_model_fixes"], o.gps_bias_tau_s)
    for segment in segments:
        inside = (gps.t >= segment.t[0]) & (gps.t <= segment.t[-1])
        if not inside.any():
            skipped += 1
            continue
        span.append((float(gps.t[inside][0] + gps.latency_s), float(segment.t[-1])))
        result = GpsImuFuser(segment, gps, noise, o).run()
        causal += [e for e in result.causal if not causal or e.t > causal[-1].t]
        smoothed += [e for e in result.smoothed if not smoothed or e.t > smoothed[-1].t]
        for key, value in result.stats.items():
            if isinstance(value, int | float) and not isinstance(value, bool) and key in stats and key != \
                    "heading_resolved_t":
                stats[key] += value
            else:
                stats.setdefault(key, value)
    if not causal:
        raise FusionError(f"{imu_path}: no IMU segment holds a GPS fix")
    if skipped:
        log.warning("%s: %d IMU segment(s) without a GPS fix skipped", imu_path, skipped)
    # what --out must cover: from the first fix's arrival (nothing is known before it) to the IMU's end
    stats["covers_s"] = [round(span[0][0], 6), round(span[-1][1], 6)]
    stats.update({"imu_gaps": len(gaps), "imu_segments_skipped": skipped, "gps_bias_share": o.gps_bias_fraction,
                  "gps_bias_tau_s": o.gps_bias_tau_s})
    return FusionResult("gps_imu", causal, smoothed, [], {**_gps_report_dict(report), **stats})


def fuse_pose_graph(dataset: str | Path, vio: VioTrack, robust: bool = True,
                    options: PoseGraphOptions | None = None,
                    ranges: Sequence[GroundRange] = ()) -> FusionResult:
    """`gps_vo_imu` (robust=True) or `gps_vo_imu_naive` over a VIO track of the dataset, with the depth camera's
    ground ranges if the caller has them (a dataset does not hold them: they are measured in flight)."""
    reader = EurocReader(dataset)
    gps, report = load_gps(reader)
    require_overlap(vio.t, gps.t, vio.source, "the GPS fixes")
    options = (options or PoseGraphOptions()).model_copy(update={"robust": robust})
    result = GpsVioGraph(vio, gps, options).run(ranges)
    mode = "gps_vo_imu" if robust else "gps_vo_imu_naive"
    return FusionResult(mode, result.causal, result.smoothed, result.fixes, {**_gps_report_dict(report),
                                                                             **result.stats})


def vo_imu_in_enu(dataset: str | Path, vio: VioTrack, options: PoseGraphOptions | None = None) -> FusionResult:
    """`vo_imu`: the VIO's own estimates. If the dataset has usable GPS, re-expressed in ENU by one 4-DoF
    (yaw + translation) fit over the fixes up to the first `align_min_baseline_m` of travel (a rigid
    change of frame: the trajectory's shape is the VIO's; it is scored SE(3)-aligned anyway). Otherwise
    written in the VIO's frame unchanged. The covariance is the VIO's marginal plus the drift its calibration
    error allows (`calibration_drift_variance`)."""
    o = options or PoseGraphOptions()
    drift = calibration_drift_variance(vio, o)
    estimates = [_estimate(vio, k, gtsam.Pose3(), drift[k]) for k in range(len(vio))]
    reader = EurocReader(dataset)
    if not reader.has("gps0"):
        return FusionResult("vo_imu", estimates, [], [], {"frame": "vio"})
    try:
        gps, report = load_gps(reader)
    except GpsUnreadableError:
        raise  # a damaged file is the user's to fix, not a reason to drop the ENU frame quietly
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
            return FusionResult("vo_imu", [_estimate(vio, k, a, drift[k]) for k in range(len(vio))], [], [],
                                {"frame": "enu", "aligned_on_fixes": len(z), **_gps_report_dict(report)})
    log.warning("vo_imu: the GPS never moved far enough to fix the ENU frame; written in the VIO frame")
    return FusionResult("vo_imu", estimates, [], [], {"frame": "vio"})


def calibration_drift_variance(vio: VioTrack, options: PoseGraphOptions) -> np.ndarray:
    """N×3 variances [m²] (x, y, z; yaw-invariant, so the same in the VIO's frame and in ENU) that `vo_imu`
    adds to the VIO's marginals: the drift its calibration error allows, from zero at its first pose (its
    gauge) growing with the path the VIO itself reports: σ_z = `vo_imu_climb_per_m` × the horizontal
    path, σ_x = σ_y = `vo_imu_horizontal_drift_per_m` × the 3-D path. Only the `vo_imu` output carries it;
    the pose graphs read the VIO's own marginals (`without_calibration_drift` takes it off a written track)."""
    positions = np.array([pose.translation() for pose in vio.poses]).reshape(-1, 3)
    steps = np.diff(positions, axis=0)
    path = np.r_[0.0, np.cumsum(np.linalg.norm(steps, axis=1))]
    path_horizontal = np.r_[0.0, np.cumsum(np.linalg.norm(steps[:, :2], axis=1))]
    sigma_h = options.vo_imu_horizontal_drift_per_m * path
    sigma_z = options.vo_imu_climb_per_m * path_horizontal
    return np.column_stack([sigma_h ** 2, sigma_h ** 2, sigma_z ** 2])


def without_calibration_drift(vio: VioTrack, options: PoseGraphOptions | None = None) -> VioTrack:
    """A `vo_imu` track as written by `skytwin run` (`trajectories/vo_imu.txt`) back to the VIO's own marginals,
    the input the pose graphs had in flight: `calibration_drift_variance` taken off again."""
    cov = vio.cov.copy()
    cov[:, [0, 1, 2], [0, 1, 2]] -= calibration_drift_variance(vio, options or PoseGraphOptions())
    return VioTrack(vio.t.copy(), list(vio.poses), cov, vio.source)


def _estimate(vio: VioTrack, k: int, a: gtsam.Pose3, drift_var: np.ndarray) -> PoseEstimate:
    pose = a.compose(vio.poses[k])
    cov = vio.cov[k]
    if np.isfinite(cov).all():
        cov = cov.copy()
        cov[[0, 1, 2], [0, 1, 2]] += drift_var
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
