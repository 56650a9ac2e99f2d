"""The online side of the pose graph and its inputs: growing tracks stepped one keyframe at a time give exactly
the offline `run()`; fixes are cleaned as `load_gps` cleans them; the magnetometer heading has a known answer."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from skytwin.core.errors import FusionError
from skytwin.core.measurements import GpsFix, PoseEstimate
from skytwin.fusion.gps import GpsTrack, to_enu
from skytwin.fusion.online import OnlineGpsVio, mag_heading_rotation
from skytwin.fusion.options import PoseGraphOptions
from skytwin.fusion.pose_graph import GpsVioGraph
from skytwin.fusion.vio_track import VioTrack
from skytwin.vio.options import VioConfig

from .test_pose_graph import ground_ranges, make_gps, make_vio


def _estimates(vio: VioTrack) -> list[PoseEstimate]:
    out = []
    for k in range(len(vio)):
        q = vio.poses[k].rotation().toQuaternion()
        out.append(PoseEstimate(float(vio.t[k]), vio.poses[k].translation(), [q.w(), q.x(), q.y(), q.z()], vio.cov[k]))
    return out


@pytest.mark.parametrize("robust", [True, False])
def test_online_stepping_equals_the_offline_run(robust) -> None:
    ramp = lambda t: np.column_stack([np.clip(t - 20.0, 0.0, None) * 0.2, 0 * t, 0 * t])  # noqa: E731
    vio, gps = make_vio(40.0, drift_per_s=(0.0, 0.0, 0.02)), make_gps(40.0, noise=0.3, offsets=ramp)
    ranges = ground_ranges(40.0)
    options = PoseGraphOptions(robust=robust)
    offline = GpsVioGraph(vio, gps, options).run(ranges)

    track, fixes = VioTrack.empty(), GpsTrack.empty(gps.origin, gps.latency_s)
    graph = GpsVioGraph(track, fixes, options)
    online, next_fix, next_range = [], 0, 0
    for estimate in _estimates(vio):
        # fixes are pushed as they arrive (t_f + latency ≤ now), the keyframe when the VIO delivers it, and a
        # frame's ground range after that frame (as the closed loop measures it once the VIO has had the frame)
        while next_fix < len(gps) and gps.t[next_fix] + gps.latency_s <= estimate.t:
            fixes.t, fixes.enu, fixes.sigma = gps.t[:next_fix + 1], gps.enu[:next_fix + 1], gps.sigma[:next_fix + 1]
            graph.push_fix(next_fix)
            next_fix += 1
        track.append(estimate)
        out = graph.step_keyframe(len(track) - 1)
        if out is not None:
            online.append(out)
        while next_range < len(ranges) and ranges[next_range].t <= estimate.t + 0.15:  # the frames until the next
            graph.push_range(ranges[next_range])                                      # keyframe, 0.2 s later
            next_range += 1
    while next_fix < len(gps):
        fixes.t, fixes.enu, fixes.sigma = gps.t[:next_fix + 1], gps.enu[:next_fix + 1], gps.sigma[:next_fix + 1]
        graph.push_fix(next_fix)
        next_fix += 1
    final = graph.finish()
    assert len(online) == len(offline.causal) > 100
    for a, b in zip(online, offline.causal, strict=True):
        assert a.t == b.t and np.array_equal(a.position_world, b.position_world), a.t
        assert np.array_equal(a.covariance, b.covariance) and a.status == b.status
    assert [(r.t, r.decision) for r in final.fixes] == [(r.t, r.decision) for r in offline.fixes]
    assert final.stats.get("ground_ranges") == offline.stats.get("ground_ranges")
    assert (final.stats.get("ground_ranges", {}).get("used", 0) > 20) == robust


def test_vio_track_append_refuses_time_going_back() -> None:
    track = VioTrack.empty()
    e = PoseEstimate(1.0, np.zeros(3), [1.0, 0.0, 0.0, 0.0], np.eye(6))
    track.append(e)
    with pytest.raises(FusionError, match="not after"):
        track.append(e)
    assert len(track) == 1 and track.cov.shape == (1, 6, 6)


def test_gps_append_fix_cleans_like_load_gps() -> None:
    origin = {"latitude": 47.0, "longitude": 8.0, "altitude": 400.0}
    track = GpsTrack.empty(origin, 0.1)
    good = GpsFix(1.0, 47.0001, 8.0001, 401.0, 1.5, 2.5, 0.9, 9, 3)
    assert track.append_fix(good) is None
    assert np.allclose(track.enu[0], to_enu([47.0001], [8.0001], [401.0], origin)[0])
    assert np.allclose(track.sigma[0], [1.5, 1.5, 2.5])
    assert "not increasing" in track.append_fix(good)
    assert "fix_type" in track.append_fix(GpsFix(2.0, 47.0, 8.0, 400.0, 1.0, 1.0, 1.0, 4, 1))
    assert "eph" in track.append_fix(GpsFix(3.0, 47.0, 8.0, 400.0, 0.0, 1.0, 1.0, 4, 3))
    two_d = GpsFix(4.0, 47.0, 8.0, 400.0, 1.0, 1.0, 1.0, 5, 2)
    assert track.append_fix(two_d) is None and track.sigma[1, 2] == 1000.0 and len(track) == 2


@pytest.mark.parametrize("vio_yaw_deg", [0.0, 30.0, -120.0])
def test_mag_heading_known_answer(vio_yaw_deg) -> None:
    """A body yawed 50° (ENU, from east) with 10° of roll; the VIO frame is yawed by −vio_yaw from ENU. The
    heading must return R_enu_vio = Yaw(vio_yaw) whatever the declination and inclination."""
    declination, inclination, intensity = 12.0, 63.0, 48.0
    d, i = np.radians(declination), np.radians(inclination)
    field_enu = intensity * np.array([np.cos(i) * np.sin(d), np.cos(i) * np.cos(d), -np.sin(i)])
    R_enu_body = gtsam.Rot3.Ypr(np.radians(50.0), 0.0, np.radians(10.0))
    R_enu_vio = gtsam.Rot3.Yaw(np.radians(vio_yaw_deg))
    R_vio_body = R_enu_vio.inverse().compose(R_enu_body)
    m_body = R_enu_body.unrotate(field_enu)
    got = mag_heading_rotation(m_body, R_vio_body.matrix(), declination)
    assert np.degrees(abs(gtsam.Rot3.Logmap(got.between(R_enu_vio))[2])) < 1e-6


def test_a_graph_that_failed_in_flight_does_not_stop_the_others() -> None:
    """`finish` names the graphs that failed in flight (as `add_frame` records them) and gives them no
    smoothed trajectory or fix decisions, instead of raising: the flight's other methods are still scored."""
    online = OnlineGpsVio(VioConfig(), {"latitude": 45.0, "longitude": 7.0, "altitude": 300.0})
    for name in ("gps_vo_imu", "gps_vo_imu_naive"):
        online.failed[name] = "t=237.56 s: pose graph: ISAM2 update failed"
    result = online.finish()
    assert result.failed == online.failed and result.failed is not online.failed
    assert result.smoothed == {"gps_vo_imu": [], "gps_vo_imu_naive": []}
    assert "gps_vo_imu" not in result.stats  # the reason lives in `failed` only
