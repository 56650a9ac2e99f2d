"""The pose graph on a synthetic straight line with a known answer (no simulator, no VIO: unit tests).

The vehicle flies east at 3 m/s at 5 m. The "VIO" is that motion seen from a frame yawed by 30° and
shifted (as a real VIO's arbitrary frame); the GPS sees the ENU truth.
"""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from skytwin.core.errors import FusionError
from skytwin.core.measurements import GroundRange, PoseEstimate
from skytwin.fusion.gps import GpsTrack
from skytwin.fusion.options import PoseGraphOptions
from skytwin.fusion.pose_graph import GpsVioGraph, gps_prediction
from skytwin.fusion.vio_track import VioTrack

YAW = np.radians(30.0)
OFFSET = np.array([3.0, -2.0, 0.0])
SPEED = 3.0


def truth(t):
    t = np.asarray(t, float)
    return np.column_stack([10.0 + SPEED * t, 5.0 + 0.0 * t, 5.0 + 0.0 * t])


def make_vio(duration=60.0, drift_per_s=(0.0, 0.0, 0.0), rate_hz=5.0) -> VioTrack:
    t = np.round(np.arange(0.0, duration + 1e-9, 1.0 / rate_hz), 9)
    c, s = np.cos(YAW), np.sin(YAW)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    p_vio = (truth(t) - OFFSET) @ Rz + np.outer(t, np.asarray(drift_per_s))
    q = gtsam.Rot3.Yaw(-YAW).toQuaternion()
    quat = [q.w(), q.x(), q.y(), q.z()]
    cov = np.diag([1e-4] * 3 + [1e-6] * 3)
    est = [PoseEstimate(ti, pi, quat, cov * (1.0 + ti)) for ti, pi in zip(t, p_vio, strict=True)]
    return VioTrack.from_estimates(est)


def make_gps(duration=60.0, sigma=0.5, noise=0.0, seed=0, offsets=None) -> GpsTrack:
    t = np.arange(0.0, duration + 1e-9, 1.0)
    z = truth(t) + np.random.default_rng(seed).normal(0.0, noise, (len(t), 3))
    if offsets is not None:
        z = z + offsets(t)
    return GpsTrack(t, z, np.full((len(t), 3), sigma), {"latitude": 47.0, "longitude": 8.0, "altitude": 400.0}, 0.1)


def errors(estimates):
    t = np.array([e.t for e in estimates])
    return t, np.linalg.norm(np.array([e.position_world for e in estimates]) - truth(t), axis=1)


def test_gps_jacobians_match_numerical_derivatives():
    a = gtsam.Pose3(gtsam.Rot3.Ypr(0.4, 0.02, -0.01), np.array([1.0, 2.0, 3.0]))
    x = gtsam.Pose3(gtsam.Rot3.Ypr(-1.0, 0.1, 0.05), np.array([4.0, -1.0, 2.0]))
    d = gtsam.Pose3(gtsam.Rot3.Yaw(0.1), np.array([0.3, 0.1, 0.0]))
    h, H_a, H_x = gps_prediction(a, x, d)
    for pose, H, which in ((a, H_a, 0), (x, H_x, 1)):
        numeric = np.zeros((3, 6))
        for i in range(6):
            xi = np.zeros(6)
            xi[i] = 1e-6
            moved = pose.retract(xi)
            h2 = gps_prediction(moved, x, d)[0] if which == 0 else gps_prediction(a, moved, d)[0]
            numeric[:, i] = (h2 - h) / 1e-6
        np.testing.assert_allclose(H, numeric, atol=1e-5)


@pytest.mark.parametrize("robust", [True, False])
def test_straight_line_known_answer(robust):
    """Exact GPS, exact VIO: the ENU trajectory is the truth and the alignment is the frame's 30° yaw."""
    graph = GpsVioGraph(make_vio(), make_gps(), PoseGraphOptions(robust=robust))
    result = graph.run()
    t, err = errors(result.smoothed)
    assert err.max() < 0.01
    t, err = errors(result.causal)
    assert err[t > 5.0].max() < 0.01
    a = graph.est.atPose3(gtsam.symbol_shorthand.A(0))
    assert a.rotation().yaw() == pytest.approx(YAW, abs=1e-4)
    np.testing.assert_allclose(a.translation(), OFFSET, atol=0.01)
    assert result.causal[0].status == "aligning" and result.causal[-1].status == "ok"
    assert {r.decision for r in result.fixes} <= {"used", "used_initial", "unmatched"}


def test_white_gps_noise_is_averaged_with_the_bias_model_off():
    vio, gps = make_vio(), make_gps(noise=0.5)
    result = GpsVioGraph(vio, gps, PoseGraphOptions(gps_bias_model=False)).run()
    t, err = errors(result.smoothed)
    assert np.sqrt(np.mean(err ** 2)) < 0.25  # well under the 0.87 m of a single 3-D fix
    sigma = np.sqrt([np.trace(e.covariance[:3, :3]) for e in result.smoothed])
    assert 0.05 < np.median(sigma) < 1.0


def test_gauss_markov_gps_error_gives_a_consistent_covariance():
    """GPS error = Gauss–Markov bias (τ 60 s, 90 % of the variance) + white: mean NEES near 3 over seeds."""
    values = []
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        t = np.arange(0.0, 121.0, 1.0)
        phi, sigma = np.exp(-1.0 / 60.0), 2.0
        bias = np.zeros((len(t), 3))
        bias[0] = rng.normal(0.0, np.sqrt(0.9) * sigma, 3)
        for j in range(1, len(t)):
            bias[j] = phi * bias[j - 1] + rng.normal(0.0, np.sqrt(0.9 * (1 - phi ** 2)) * sigma, 3)
        z = truth(t) + bias + rng.normal(0.0, np.sqrt(0.1) * sigma, (len(t), 3))
        gps = GpsTrack(t, z, np.full((len(t), 3), sigma), {"latitude": 0.0, "longitude": 0.0, "altitude": 0.0})
        result = GpsVioGraph(make_vio(duration=120.0), gps).run()
        tc = np.array([e.t for e in result.causal])
        e = np.array([e.position_world for e in result.causal]) - truth(tc)
        cov = np.array([c.covariance[:3, :3] for c in result.causal])
        nees = np.einsum("ni,nij,nj->n", e, np.linalg.inv(cov), e)
        values.append(nees[tc > 10.0].mean())
    assert 1.0 < np.mean(values) < 6.0


def test_outage_is_bridged_by_the_vio():
    """No fixes for 30 s while the VIO drifts 1 cm/s: the error stays within 1 % of the 90 m flown."""
    vio = make_vio(drift_per_s=np.array([0.01, 0.0, 0.0]))
    gps = make_gps(noise=0.3)
    keep = (gps.t < 20.0) | (gps.t >= 50.0)
    gps = GpsTrack(gps.t[keep], gps.enu[keep], gps.sigma[keep], gps.origin, gps.latency_s)
    result = GpsVioGraph(vio, gps).run()
    t, err = errors(result.causal)
    inside = (t >= 20.0) & (t < 50.0)
    assert err[inside].max() - err[(t > 15) & (t < 20)].mean() < 0.01 * SPEED * 30.0 + 0.3
    assert {e.status for e, i in zip(result.causal, inside, strict=True) if i and e.t > 23.0} == {"no_gps"}


def test_step_fault_is_gated_and_flagged_while_naive_follows_it():
    step = lambda t: np.outer((t >= 30.0) & (t < 40.0), [10.0, 0.0, 0.0])  # noqa: E731
    vio, gps = make_vio(), make_gps(noise=0.3, offsets=step)
    robust = GpsVioGraph(vio, gps, PoseGraphOptions(robust=True)).run()
    naive = GpsVioGraph(vio, gps, PoseGraphOptions(robust=False)).run()
    in_fault = [r for r in robust.fixes if 30.0 <= r.t < 40.0]
    assert all(r.decision in ("gated", "fault_hold", "drift_alarm") for r in in_fault)
    assert any(e.status in ("gps_rejected", "gps_fault") for e in robust.causal if 30.0 < e.t < 40.0)
    t, err_r = errors(robust.causal)
    _, err_n = errors(naive.causal)
    window = (t >= 30.0) & (t < 41.0)
    assert err_r[window].max() < 0.5
    assert err_n[window].max() > 2.0


def test_slow_ramp_inside_the_gate_raises_a_drift_alarm():
    ramp = lambda t: np.outer(np.where((t >= 20.0) & (t < 50.0), 0.3 * (t - 20.0), 0.0), [1.0, 0.0, 0.0])  # noqa: E731
    vio, gps = make_vio(), make_gps(sigma=1.0, noise=0.2, offsets=ramp)
    result = GpsVioGraph(vio, gps).run()
    decisions = {r.decision for r in result.fixes if 20.0 <= r.t < 50.0}
    assert "drift_alarm" in decisions
    t, err = errors(result.smoothed)
    _, err_naive = errors(GpsVioGraph(vio, gps, PoseGraphOptions(robust=False)).run().smoothed)
    window = (t >= 20.0) & (t < 50.0)
    assert err[window].max() < 0.6 * err_naive[window].max()


def test_a_fault_right_after_the_alignment_never_removes_the_fixes_the_heading_rests_on():
    """A ramp from 2 s after the alignment: the drift detector waits for the heading (yaw σ ≤ 5°), the fixes
    before that stay in the graph, and over seeds the worst error is smaller than with an immediate CUSUM."""
    ramp = lambda t: np.outer(np.where((t >= 4.0) & (t < 20.0), 0.4 * (t - 4.0), 0.0), [1.0, 0.0, 0.0])  # noqa: E731
    worst = {}
    for arm_deg in (5.0, 180.0):
        worst[arm_deg] = []
        for seed in range(5):
            gps = make_gps(sigma=2.0, noise=1.0, offsets=ramp, seed=seed)
            result = GpsVioGraph(make_vio(), gps, PoseGraphOptions(drift_arm_yaw_sigma_deg=arm_deg)).run()
            armed = result.stats["drift_detection_from_s"]
            assert armed is not None
            removed = [r.t for r in result.fixes if r.decision == "removed"]
            assert removed and min(removed) >= armed
            t, err = errors(result.causal)
            worst[arm_deg].append(err[t > 5.0].max())
            assert err[t > 30.0].max() < 1.5  # the fault state ends once the ramp does
    assert max(worst[180.0]) > 5.0  # without waiting, the early alarm takes the heading with it
    assert np.mean(worst[5.0]) < 0.8 * np.mean(worst[180.0])


def test_gps_that_never_moves_cannot_align():
    vio = make_vio(duration=10.0)
    t = np.arange(0.0, 10.0, 1.0)
    gps = GpsTrack(t, np.zeros((len(t), 3)), np.ones((len(t), 3)), {"latitude": 0, "longitude": 0, "altitude": 0})
    with pytest.raises(FusionError, match="never moved far enough"):
        GpsVioGraph(vio, gps).run()


def test_a_long_step_is_held_until_the_fixes_jump_back():
    """An 8-m step for 80 s in fixes with 1 m of white noise: the gate alone lets the stepped fixes in once its
    hold has grown the uncertainty; read as a step's start (the fixes against the VIO's dead reckoning jump and
    do not come back), the GPS is held until the jump back, and the graph rides the VIO through it."""
    step = lambda t: np.outer((t >= 60.0) & (t < 140.0), [8.0, 0.0, 0.0])  # noqa: E731
    vio, gps = make_vio(200.0, drift_per_s=(0.01, 0.0, 0.0)), make_gps(200.0, sigma=2.0, noise=1.0, offsets=step,
                                                                          seed=2)
    held = GpsVioGraph(vio, gps).run()
    gate_only = GpsVioGraph(vio, gps, PoseGraphOptions(step_jump_sigma=None)).run()
    assert {r.decision for r in held.fixes if 64.0 <= r.t < 140.0} == {"fault_hold"}
    assert {"used", "removed"} & {r.decision for r in gate_only.fixes if 64.0 <= r.t < 140.0}  # taken in, for a while
    assert [r.decision for r in held.fixes if 143.0 <= r.t < 150.0] == ["used"] * 7  # back on the fixes at once
    t, err_held = errors(held.causal)
    _, err_gate = errors(gate_only.causal)
    window = (t >= 60.0) & (t < 140.0)
    assert err_held[window].max() < 1.6
    assert err_gate[window].max() > 2.4


def ground_ranges(duration=60.0, roof=None, sigma=0.1):
    """Ranges at 10 Hz of the true height above flat ground at 0 m; `roof(t)` adds what a roof takes off."""
    t = np.round(np.arange(0.0, duration + 1e-9, 0.1), 9)
    height = truth(t)[:, 2] - (roof(t) if roof is not None else 0.0)
    return [GroundRange(float(ti), float(h), sigma, 500) for ti, h in zip(t, height, strict=True)]


def height_errors(estimates):
    t = np.array([e.t for e in estimates])
    return t, np.abs(np.array([e.position_world[2] for e in estimates]) - truth(t)[:, 2])


def test_ground_ranges_hold_the_height_against_a_climbing_vio():
    """A VIO climbing 5 cm/s and fixes with a 3-m vertical offset: without ranges the height follows them (and the
    climb between); with the ranges it stays on the ground's reading. The naive graph takes no ranges."""
    vio = make_vio(drift_per_s=(0.0, 0.0, 0.05))
    gps = make_gps(sigma=1.0, noise=0.3, offsets=lambda t: np.outer(np.ones_like(t), [0.0, 0.0, -3.0]))
    ranges = ground_ranges()
    with_ranges = GpsVioGraph(vio, gps).run(ranges)
    without = GpsVioGraph(vio, gps, PoseGraphOptions(ground_range=False)).run(ranges)
    naive = GpsVioGraph(vio, gps, PoseGraphOptions(robust=False)).run(ranges)
    t, err = height_errors(with_ranges.causal)
    late = t > 15.0
    assert err[late].max() < 0.15
    assert height_errors(without.causal)[1][late].mean() > 1.0
    assert "ground_ranges" not in naive.stats and "ground_ranges" not in without.stats
    decisions = with_ranges.stats["ground_ranges"]
    assert decisions["used"] >= 100 and decisions["skipped"] > decisions["used"]  # one per `ground_range_period_s`


def test_a_range_to_a_roof_fails_its_gate():
    """Over a 2.5-m roof for 10 s the ranges are 2.5 m short: the gate refuses them and the height stays."""
    roof = lambda t: np.where((t >= 30.0) & (t < 40.0), 2.5, 0.0)  # noqa: E731
    vio, gps = make_vio(), make_gps(sigma=1.0, noise=0.3)
    result = GpsVioGraph(vio, gps).run(ground_ranges(roof=roof))
    assert result.stats["ground_ranges"]["gated"] >= 18  # 2 Hz for 10 s, the first few may pass a wide gate
    t, err = height_errors(result.causal)
    assert err[(t >= 30.0) & (t < 42.0)].max() < 0.3


@pytest.mark.parametrize("white_share", [0.1, 0.5])
def test_the_robust_graph_measures_the_receivers_slow_share(white_share):
    """The split of eph² into slow and white is learned on the fixes against the VIO, not taken as given."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 121.0, 1.0)
    phi, sigma = np.exp(-1.0 / 60.0), 2.0
    slow = np.zeros((len(t), 3))
    slow[0] = rng.normal(0.0, sigma, 3)
    for j in range(1, len(t)):
        slow[j] = phi * slow[j - 1] + rng.normal(0.0, np.sqrt(1 - phi ** 2) * sigma, 3)
    z = truth(t) + np.sqrt(1.0 - white_share) * slow + rng.normal(0.0, np.sqrt(white_share) * sigma, (len(t), 3))
    gps = GpsTrack(t, z, np.full((len(t), 3), sigma), {"latitude": 0.0, "longitude": 0.0, "altitude": 0.0})
    measured = GpsVioGraph(make_vio(duration=120.0), gps).run().stats
    assert measured["gps_model"] == "estimated"
    assert measured["gps_bias_share"] == pytest.approx(1.0 - white_share, abs=0.12)
    given = GpsVioGraph(make_vio(duration=120.0), gps, PoseGraphOptions(gps_error_model="fixed")).run().stats
    assert given["gps_model"] == "fixed" and given["gps_bias_share"] == PoseGraphOptions().gps_bias_fraction
