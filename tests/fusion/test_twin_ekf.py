"""Twin EKF: known-answer fault rejection (step, ramp), link loss, the paper's Q and R forms, honesty.

The inputs are synthetic and built here: a circle at 3 m/s; the multi-sensor estimate is the true pose
plus white (and, in one case, Gauss–Markov) noise plus the paper's faults; the twin re-synchronises at
each step to a noisy state and flies a model with a constant acceleration error (the wind it does not
know). The filter sees only these inputs.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skytwin.core.atmosphere import isa_pressure_pa
from skytwin.core.measurements import BaroSample, GroundContact, GroundRange, PoseEstimate
from skytwin.core.twin_ekf_options import MEASUREMENT_PROFILES
from skytwin.fusion.twin_ekf import (
    TwinEkf,
    TwinEkfOptions,
    TwinEkfRecord,
    TwinStep,
    markov_q,
    paper_position_r,
    records_csv_text,
)

RAMP = (50.0, 150.0)  # s: 0.05 m/s east
STEP = (250.0, 350.0)  # s: 10 m east


def truth(t: float):
    w = 3.0 / 15.0
    p = np.array([15 * np.cos(w * t), 15 * np.sin(w * t), 5.0 + np.sin(0.05 * t)])
    v = np.array([-15 * w * np.sin(w * t), 15 * w * np.cos(w * t), 0.05 * np.cos(0.05 * t)])
    return p, v, w * t + np.pi / 2


def quat(yaw: float) -> np.ndarray:
    x, y, z, w = Rotation.from_euler("z", yaw).as_quat()
    return np.array([w, x, y, z])


def fly(seed: int = 0, duration: float = 400.0, rate: float = 5.0, white_m: float = 0.3, gm_m: float = 0.0,
        faults: bool = True, link_loss: tuple[float, float] | None = None, options: TwinEkfOptions | None = None,
        velocity: bool = True, body_velocity: bool = False):
    """Run the filter over the synthetic case; returns times, errors, measurement errors, outputs, filter."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate
    phi = np.exp(-dt / 30.0)
    gm = np.zeros(3)
    r_var = white_m ** 2 + gm_m ** 2
    ekf = TwinEkf(options or TwinEkfOptions())
    ts, err, meas_err, out = [], [], [], []
    for k in range(int(round(duration * rate)) + 1):
        t = k * dt
        p, v, yaw = truth(t)
        gm = phi * gm + gm_m * np.sqrt(1 - phi ** 2) * rng.standard_normal(3)
        offset = np.zeros(3)
        if faults and RAMP[0] <= t < RAMP[1]:
            offset[0] = 0.05 * (t - RAMP[0])
        if faults and STEP[0] <= t < STEP[1]:
            offset[0] = 10.0
        zp = p + gm + white_m * rng.standard_normal(3) + offset
        z = PoseEstimate(t, zp, quat(yaw + 0.005 * rng.standard_normal()), np.diag([r_var] * 3 + [1e-4] * 3),
                         v + 0.05 * rng.standard_normal(3) if velocity else None)
        twin = None
        if k > 0 and not (link_loss is not None and link_loss[0] <= t < link_loss[1]):
            p0, v0, yaw0 = truth(t - dt)
            bp, bv = p0 + 0.05 * rng.standard_normal(3), v0 + 0.05 * rng.standard_normal(3)
            a_err = np.array([0.3, -0.2, 0.1])  # m/s²: what the still-air nominal twin gets wrong
            pred = PoseEstimate(t, bp + (p - p0) + (bv - v0) * dt + 0.5 * a_err * dt ** 2, quat(yaw), np.eye(6) * 0.01,
                                bv + (v - v0) + a_err * dt)
            twin = TwinStep(pred, PoseEstimate(t - dt, bp, quat(yaw0), np.eye(6) * 0.01, bv))
        vb = None
        if body_velocity:  # the VIO's body-frame velocity instead of a world one
            x, y, zq, w = Rotation.from_euler("z", yaw).as_quat()
            vb = Rotation.from_quat([x, y, zq, w]).inv().apply(v + 0.05 * rng.standard_normal(3))
            z = PoseEstimate(z.t, z.position_world, z.quat_wxyz, z.covariance, None)
        out.append(ekf.step(z, twin, velocity_body=vb))
        ts.append(t)
        err.append(float(np.linalg.norm(out[-1].position_world - p)))
        meas_err.append(float(np.linalg.norm(zp - p)))
    return np.array(ts), np.array(err), np.array(meas_err), out, ekf


def window(ts: np.ndarray, w: tuple[float, float]) -> np.ndarray:
    return (ts >= w[0]) & (ts < w[1])


@pytest.fixture(scope="module")
def white_run():
    return fly(seed=1)


def test_rejects_step_known_answer(white_run) -> None:
    ts, err, meas_err, _out, ekf = white_run
    inside = window(ts, (STEP[0] + 1.0, STEP[1]))
    decisions = [r.decision for r, m in zip(ekf.records, inside, strict=True) if m]
    assert "used" not in decisions and "recovered" not in decisions  # not one faulted position let in
    assert meas_err[inside].min() > 9.0
    assert err[window(ts, STEP)].max() < 1.0


def test_rejects_ramp_known_answer(white_run) -> None:
    ts, err, meas_err, _out, ekf = white_run
    alarms = [r.t for r in ekf.records if r.decision == "drift_alarm" and RAMP[0] <= r.t < RAMP[1]]
    assert alarms and alarms[0] < RAMP[0] + 40.0  # detected while the offset is below 2 m
    assert not [r.t for r in ekf.records if r.decision == "drift_alarm" and r.t < RAMP[0]]  # no false alarm
    inside = window(ts, RAMP)
    assert meas_err[inside].max() > 4.5
    assert err[inside].max() < 1.5
    late = window(ts, (alarms[0] + 1.0, RAMP[1]))
    assert all(r.decision != "used" for r, m in zip(ekf.records, late, strict=True) if m)


def test_recovers_after_the_faults(white_run) -> None:
    ts, err, _meas_err, out, ekf = white_run
    after = window(ts, (STEP[1] + 20.0, 400.1))
    assert all(r.decision == "used" for r, m in zip(ekf.records, after, strict=True) if m)
    assert all(o.status == "ok" for o, m in zip(out, after, strict=True) if m)
    assert err[after].max() < 0.6
    calm = ~(window(ts, (RAMP[0], RAMP[1] + 20)) | window(ts, (STEP[0], STEP[1] + 20)))
    assert np.sqrt(np.mean(err[calm] ** 2)) < 0.3  # better than the 0.52 m RMS of the measurement


def test_output_flags_and_csv(white_run) -> None:
    ts, _err, _meas_err, out, ekf = white_run
    inside = window(ts, (STEP[0] + 1.0, STEP[1]))
    assert {o.status for o, m in zip(out, inside, strict=True) if m} <= {"position_fault", "position_rejected"}
    text = records_csv_text(ekf.records)
    assert text.startswith("#timestamp [ns],decision,nis_position")
    assert len(text.splitlines()) == len(ekf.records) + 1
    assert all(np.isfinite(o.covariance).all() for o in out)


def test_correlated_measurement_error() -> None:
    """GPS-like Gauss–Markov error (σ 0.6 m, τ 30 s) in the estimate: the faults still barely show."""
    ts, err, meas_err, _out, _ekf = fly(seed=0, white_m=0.1, gm_m=0.6)
    for w in (RAMP, STEP):
        inside = window(ts, w)
        assert err[inside].max() <= 0.5 * meas_err[inside].max()


def test_link_loss_degrades_and_recovers() -> None:
    loss = (180.0, 190.0)
    ts, err, _meas_err, out, ekf = fly(seed=2, faults=False, link_loss=loss)
    lost = window(ts, (loss[0] + 0.1, loss[1]))
    assert {o.status for o, m in zip(out, lost, strict=True) if m} == {"twin_stale"}
    assert not any(r.twin_fresh for r, m in zip(ekf.records, lost, strict=True) if m)
    i0, i1 = int(np.argmax(ts >= loss[0])), int(np.argmax(ts >= loss[1])) - 1
    trace = [np.trace(o.covariance[:3, :3]) for o in out]
    assert trace[i1] > 2.0 * trace[i0 - 1]  # the covariance grows without the twin
    assert err[lost].max() < 1.0  # degraded to the multi-sensor estimate, not lost
    back = window(ts, (loss[1] + 0.5, loss[1] + 10.0))
    assert all(r.twin_fresh for r, m in zip(ekf.records, back, strict=True) if m)
    assert all(o.status == "ok" for o, m in zip(out, back, strict=True) if m)
    assert trace[int(np.argmax(ts >= loss[1] + 10.0))] < 0.7 * trace[i1]  # re-converged
    assert err[window(ts, (loss[1] + 10.0, 400.1))].max() < 0.6


def test_paper_r_eq22_23() -> None:
    R0 = paper_position_r(2.0, 1.0, 3.0, 0.0)
    np.testing.assert_allclose(R0, np.diag([4.0, 1.0, 9.0]))
    R90 = paper_position_r(2.0, 1.0, 3.0, np.pi / 2)
    np.testing.assert_allclose(R90, np.diag([1.0, 4.0, 9.0]), atol=1e-12)
    R = paper_position_r(2.0, 1.0, 3.0, 0.6)
    np.testing.assert_allclose(R, R.T)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(R[:2, :2])), [1.0, 4.0])  # a rotation of diag(σx², σy²)
    c, s = np.cos(0.6), np.sin(0.6)
    assert R[0, 1] == pytest.approx((4.0 - 1.0) * c * s)


def test_markov_q_eq19() -> None:
    assert markov_q(2.0, 0.5, 1.0) == pytest.approx(4.0 * (1.0 - np.exp(-1.0)))
    assert markov_q(1.0, 0.1, 0.0) == 0.0
    assert markov_q(1.0, 0.1, 1e6) == pytest.approx(1.0)  # the stationary variance


def test_deterministic() -> None:
    a = fly(seed=3, duration=30.0)[3]
    b = fly(seed=3, duration=30.0)[3]
    assert all(np.array_equal(x.position_world, y.position_world) and x.status == y.status for x, y in zip(a, b,
                                                                                                        strict=True))


def test_twin_ekf_reads_no_truth() -> None:
    """fusion/twin_ekf.py imports no simulator, scene, twin-link or truth reader."""
    source = Path(__file__).parents[2] / "fusion" / "twin_ekf.py"
    tree = ast.parse(source.read_text())
    names = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)] + \
        [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert not [m for m in names if m and any(bad in m for bad in ("vehicle", "scene", "twin_link", "io.truth",
                                                                     "render"))]


def test_unaided_fault_is_bounded_in_time() -> None:
    """Without any velocity measurement the drift detector is off and a gated position is taken back after
    `max_fault_unaided_s` (the trap of BENCHMARKS.md: unaided dead reckoning has no bound)."""
    ts, _err, _meas_err, out, ekf = fly(seed=1, velocity=False, options=TwinEkfOptions(max_fault_unaided_s=20.0))
    assert not [r for r in ekf.records if r.decision == "drift_alarm"]
    assert [r.t for r in ekf.records if r.decision == "position_reset" and STEP[0] < r.t <= STEP[1]]
    longest, start = 0.0, None
    for r in ekf.records:
        if r.decision == "gated" and start is None:
            start = r.t
        elif r.decision != "gated" and start is not None:
            longest, start = max(longest, r.t - start), None
    assert longest <= 20.0 + 0.5
    assert "position_reset" in {o.status for o in out}


def test_body_frame_velocity_measurement() -> None:
    """A body-frame velocity (Rᵀv, as a VIO gives it in any yaw frame) works as the world one does."""
    ts, err, meas_err, _out, ekf = fly(seed=1, body_velocity=True)
    assert all(np.isfinite(r.nis_velocity) for r in ekf.records[2:])
    assert err[window(ts, STEP)].max() < 1.0
    assert err[window(ts, RAMP)].max() < 1.5


def fly_fixes(seed: int, faults: bool = True, duration: float = 400.0, eph: float = 2.12, epv: float = 3.6,
              slow_share: float = 0.9, tau_s: float = 60.0, step_end: float = STEP[1], step_start: float = STEP[0],
              vertical_velocity_bias: float = 0.0, baro_origin_m: float | None = None,
              velocity_error: tuple[float, float, tuple] | None = None,
              baro_ramp: tuple[float, float, float] | None = None, contact_at: float | None = None,
              ranges: tuple[float, float, float] | None = None, **overrides):
    """The raw-fixes measurement (`gps_fixes`): steps at 10 Hz with the VIO's body velocity and attitude, a
    GPS fix every 10th step with the receiver's σ; the receiver's error is a Gauss–Markov process (its own
    share and τ, not the filter's defaults) plus white noise plus the paper's faults. With `baro_origin_m`, five
    barometer samples per step at that site altitude: ISA pressure with its own drift (1.3 m, τ 300 s) and
    white noise (0.1 m), not the filter's figures. `velocity_error` (t_start, t_end, ENU m/s) adds a velocity
    error to the VIO's over that span (a failing VIO). `baro_ramp` (t_start, t_end, metres) adds a barometer
    error growing to that over the span (a drift beyond the filter's model); `contact_at` [s] hands the filter a
    `GroundContact` at the true height then (a ground strike, where the body is on the ground). `ranges`
    (t_start, t_end, metres) hands it a `GroundRange` every step (0.05 s old, 3 cm of noise, σ as the ranger
    says) from 5 s on, shorter by that many metres over the span (a roof under the camera)."""
    rng = np.random.default_rng(seed)
    rate, dt = 10.0, 0.1
    phi = np.exp(-1.0 / tau_s)
    sig = np.array([eph, eph, epv])
    gm = sig * np.sqrt(slow_share) * rng.standard_normal(3)
    profile = {**MEASUREMENT_PROFILES["gps_fixes"], **overrides}
    ekf = TwinEkf(TwinEkfOptions(measurement="gps_fixes", q_velocity_sigma_m_s=0.5, **profile))
    ekf.height_errors, ekf.height_vars = [], []
    ts, err, fix_err = [], [], []
    baro_drift = 1.3 * rng.standard_normal() if baro_origin_m is not None else 0.0
    baro_phi = np.exp(-0.02 / 300.0)
    for k in range(int(round(duration * rate)) + 1):
        t = k * dt
        p, v, yaw = truth(t)
        baro = []
        if baro_origin_m is not None:
            for j in range(4, -1, -1):
                baro_drift = baro_phi * baro_drift + 1.3 * np.sqrt(1 - baro_phi ** 2) * rng.standard_normal()
                height = truth(t - 0.02 * j)[0][2] + baro_drift + 0.1 * rng.standard_normal()
                if baro_ramp is not None:
                    height += baro_ramp[2] * float(np.clip((t - 0.02 * j - baro_ramp[0])
                                                           / (baro_ramp[1] - baro_ramp[0]), 0.0, 1.0))
                baro.append(BaroSample(t - 0.02 * j, float(isa_pressure_pa(baro_origin_m + height))))
        position, cov = np.full(3, np.nan), np.full((6, 6), np.nan)
        cov[3:, 3:] = np.eye(3) * 1e-4
        if k % 10 == 0:
            gm = phi * gm + sig * np.sqrt(slow_share * (1 - phi ** 2)) * rng.standard_normal(3)
            offset = np.zeros(3)
            if faults and RAMP[0] <= t < RAMP[1]:
                offset[0] = 0.05 * (t - RAMP[0])
            if faults and step_start <= t < step_end:
                offset[0] = 10.0
            position = p + gm + sig * np.sqrt(1 - slow_share) * rng.standard_normal(3) + offset
            cov[:3, :3] = np.diag(sig ** 2)
            cov[:3, 3:] = cov[3:, :3] = 0.0
            fix_err.append((t, float(np.linalg.norm(position - p))))
        z = PoseEstimate(t, position, quat(yaw + 0.005 * rng.standard_normal()), cov, None)
        twin = None
        if k > 0:
            p0, v0, yaw0 = truth(t - dt)
            bp, bv = p0 + 0.5 * rng.standard_normal(3), v0 + 0.05 * rng.standard_normal(3)
            a_err = np.array([0.3, -0.2, 0.1])
            pred = PoseEstimate(t, bp + (p - p0) + (bv - v0) * dt + 0.5 * a_err * dt ** 2, quat(yaw), np.eye(6) * 0.01,
                                bv + (v - v0) + a_err * dt)
            twin = TwinStep(pred, PoseEstimate(t - dt, bp, quat(yaw0), np.eye(6) * 0.01, bv))
        wrong = np.zeros(3)
        if velocity_error is not None and velocity_error[0] <= t < velocity_error[1]:
            wrong = np.asarray(velocity_error[2], dtype=float)
        vb = Rotation.from_euler("z", yaw).inv().apply(v + 0.05 * rng.standard_normal(3) + wrong
                                                       + [0.0, 0.0, vertical_velocity_bias])
        if contact_at is not None and abs(t - contact_at) < 0.5 * dt:
            baro.append(GroundContact(t - 0.03, float(truth(t - 0.03)[0][2])))
        if ranges is not None and t >= 5.0:
            above = float(truth(t - 0.05)[0][2]) + 0.03 * rng.standard_normal()
            above -= ranges[2] if ranges[0] <= t < ranges[1] else 0.0
            baro.append(GroundRange(t - 0.05, above, 0.1 + 0.05 * above, 3000))
        out = ekf.step(z, twin, velocity_body=vb, baro=tuple(baro))
        ts.append(t)
        err.append(float(np.linalg.norm(out.position_world - p)))
        ekf.height_errors.append(float(out.position_world[2] - p[2]))
        ekf.height_vars.append(float(out.covariance[2, 2]))
    return np.array(ts), np.array(err), np.array(fix_err), ekf


@pytest.fixture(scope="module")
def fixes_run():
    return fly_fixes(seed=0)


def test_raw_fixes_carry_a_receiver_bias_state(fixes_run) -> None:
    ts, err, fix_err, ekf = fixes_run
    assert ekf.n == 15 and ekf.P.shape == (15, 15)
    assert {r.decision for r in ekf.records} >= {"used", "no_fix", "drift_alarm", "recovered"}
    calm = ts < RAMP[0]
    fixes_calm = fix_err[fix_err[:, 0] < RAMP[0], 1]
    assert np.sqrt(np.mean(err[calm][100:] ** 2)) < np.sqrt(np.mean(fixes_calm ** 2))


def test_raw_fixes_lifecycle_ends(fixes_run) -> None:
    """Detect, hold, recover: the step is held out, and each window is followed within 15 s by accepted
    fixes; every transition says why."""
    ts, err, fix_err, ekf = fixes_run
    inside_step = window(ts, (STEP[0] + 2.0, STEP[1]))
    assert err[inside_step].max() < 5.0  # the 10 m step is not followed
    for _start, end in (RAMP, STEP):
        used = [r.t for r in ekf.records if r.decision in ("used", "recovered") and r.t >= end]
        assert used and used[0] - end <= 15.0
    transitions = [r for r in ekf.records if r.decision in ("drift_alarm", "recovered", "position_reset")]
    assert transitions and all(r.reason and "," not in r.reason for r in transitions)
    assert ",reason" in records_csv_text(ekf.records).splitlines()[0]


def test_raw_fixes_fault_free_no_long_hold() -> None:
    ts, _err, _fix_err, ekf = fly_fixes(seed=5, faults=False)
    alarms = [r.t for r in ekf.records if r.decision == "drift_alarm"]
    assert len(alarms) <= 1
    held = np.array([r.fault for r in ekf.records])
    assert held.sum() * 0.1 <= 10.0


def test_raw_fixes_hold_is_bounded() -> None:
    """A step that never ends is held `max_hold_s` at most, then taken (the lifecycle always ends)."""
    ts, _err, _fix_err, ekf = fly_fixes(seed=0, step_end=1e9, max_hold_s=60.0)
    resets = [r for r in ekf.records if r.decision == "position_reset" and r.t > STEP[0]]
    assert resets and resets[0].t - STEP[0] <= 60.0 + 5.0 and "max_hold_s" in resets[0].reason



@pytest.mark.parametrize("seed", [2, 7])
def test_a_hold_does_not_recover_onto_the_stepped_fixes(seed: int) -> None:
    """During the step's long hold the receiver-bias state's variance returns towards its stationary value and the
    receiver's own slow error can cancel part of the step (seed 2: the stepped fixes pass the gate from 341 s on).
    The hold opened with a 10-m jump, so it waits for the jump back and recovers within 15 s of it."""
    ts, _err, _fix_err, ekf = fly_fixes(seed=seed)
    recovered = [r for r in ekf.records if r.decision == "recovered"]
    assert not [r.t for r in recovered if STEP[0] < r.t < STEP[1]], [(r.t, r.reason) for r in recovered]
    after_step = [r for r in recovered if r.t >= STEP[1]]
    assert after_step and after_step[0].t - STEP[1] <= 15.0 and "the jump was undone at 350.0 s" in after_step[0].reason
    alarms = [r for r in ekf.records if r.decision == "drift_alarm"]
    assert "recovery waits for that to be undone" in next(r.reason for r in alarms if STEP[0] <= r.t < STEP[0] + 10.0)
    assert not [r for r in ekf.records if r.decision == "position_reset" and STEP[0] <= r.t < STEP[1]]


def test_a_slow_faults_end_is_taken_at_once() -> None:
    """Seed 7: the filter followed the 5-m ramp, whose end (measured 7.4 m from one fix) alarms. The fixes jumped
    back to where they were before the ramp, so the hold ends on them within a few fixes instead of waiting for
    its innovations to look consistent."""
    ts, err, _fix_err, ekf = fly_fixes(seed=7)
    alarm = next(r for r in ekf.records if r.decision == "drift_alarm" and RAMP[1] <= r.t < RAMP[1] + 10.0)
    assert "the end of a slow fault the filter had followed" in alarm.reason
    reset = next(r for r in ekf.records if r.decision == "position_reset" and r.t >= alarm.t)
    assert reset.t - RAMP[1] <= 6.0 and "the fault ended at 150.0 s" in reset.reason
    assert err[window(ts, (RAMP[1] + 10.0, STEP[0]))].max() < 5.0


def test_a_step_taken_for_a_slow_faults_end_ends_with_its_jump_back() -> None:
    """Seed 4: the receiver's own slow error wandered 7 m in the 90 s before the step, so the step's start looked
    like the end of a slow fault and the hold took the stepped fixes (the residual risk of telling the two apart).
    When the fixes jump back at the step's end, that undoes the jump taken: the hold ends on the fixes again at
    once, so the step's error does not outlast the step."""
    _assert_the_step_ends_at_its_jump_back(*fly_fixes(seed=4), "that was a step fault")


def _assert_the_step_ends_at_its_jump_back(ts, err, _fix_err, ekf, why: str) -> None:
    """The alarm at the step's end says `why`, the hold ends on the fixes within 6 s, and the error stays small."""
    alarm = next(r for r in ekf.records if r.decision == "drift_alarm" and r.t >= STEP[1])
    assert why in alarm.reason
    reset = next(r for r in ekf.records if r.decision == "position_reset" and r.t >= alarm.t)
    assert reset.t - STEP[1] <= 6.0
    assert err[window(ts, (STEP[1] + 10.0, 400.0))].max() < 5.0


def test_a_step_a_recovery_took_in_ends_with_its_jump_back() -> None:
    """Seed 2 with a step under the jump threshold (`jump_sigma` 8 × the eph's slow σ: 16 m): the step's hold is
    not told a step's start and recovers onto the stepped fixes at 341 s. The jump it ended on is carried; the jump
    back at the step's end undoes it and ends that fault within a few fixes, instead of being read as a new step's
    start (which would wait for an undo that never comes)."""
    flight = fly_fixes(seed=2, jump_sigma=8.0, jump_scale="eph")
    assert any(r.decision == "recovered" and STEP[0] < r.t < STEP[1] for r in flight[3].records)
    _assert_the_step_ends_at_its_jump_back(*flight, "that a hold ended on")


@pytest.mark.parametrize("seed", [0, 3])
def test_a_step_under_the_eph_threshold_is_told_by_the_fixes_own_scatter(seed: int) -> None:
    """A receiver with a larger eph (2.8 m): 4 × its slow σ is 10.6 m, over the 10-m step, so with `jump_scale`
    "eph" (the default) the alarm does not call the step's start a jump (seed 0 recovers onto the stepped fixes at
    272 s; seed 3 takes the jump back at 350 s for a new step's and never recovers). With `jump_scale` "fixes"
    (5 × the shift's own robust σ, measured on the fixes, about 1 m) the jump is told (seed 0: at the step's
    alarm; seed 3: inside the hold its ramp's end opened, then carried by the hold's end), no hold recovers onto
    the stepped fixes, and the fixes are used again within 15 s of the jump back."""
    ts, err, _fix_err, ekf = fly_fixes(seed=seed, eph=2.8, jump_scale="fixes", jump_sigma=5.0)
    assert not [r for r in ekf.records if r.decision == "recovered" and STEP[0] < r.t < STEP[1]]
    back = next(r for r in ekf.records if r.decision in ("recovered", "position_reset") and r.t >= STEP[1])
    assert back.t - STEP[1] <= 15.0
    assert err[window(ts, (STEP[1] + 15.0, 400.0))].max() < 3.0


def test_a_step_read_as_the_undo_of_a_ramps_end_ends_with_its_own_jump_back() -> None:
    """Seed 14, eph 2.8 m, jumps against the fixes' scatter: the ramp's end (7.2 m back, to the fixes' level of
    120 s before) is a slow fault's end; the step's start 100 s later, 9.3 m the other way, sums with it to 2.1 m,
    within two shifts' noise, and is read as its undo (the hold ends on the stepped fixes: the two readings fit the
    fixes alike). The jump that hold ended on is carried, so the jump back at the step's end ends that fault
    within a few fixes."""
    ts, err, fix_err, ekf = fly_fixes(seed=14, eph=2.8, jump_scale="fixes", jump_sigma=5.0)
    alarm = next(r for r in ekf.records if r.decision == "drift_alarm" and r.t >= STEP[1])
    assert "that a hold ended on" in alarm.reason
    reset = next(r for r in ekf.records if r.decision == "position_reset" and r.t >= alarm.t)
    assert reset.t - STEP[1] <= 6.0
    # after it the error is the receiver's own (its slow error is 4-5 m there), not the step's
    fixes_after = np.median([e for t, e in fix_err if t >= STEP[1] + 10.0])
    assert err[window(ts, (STEP[1] + 10.0, 400.0))].max() < fixes_after + 1.0, fixes_after


def test_a_slow_faults_end_is_not_undone_by_a_larger_step() -> None:
    """Seed 7 with `jump_sigma` 6: the ramp's end (5.2 m back) is taken as a slow fault's end; the 10-m step of the
    other sign 100 s later is not its undo (their sum is 5 m, over 30 % of the step), so the step is held."""
    ts, err, _fix_err, ekf = fly_fixes(seed=7, jump_sigma=6.0)
    assert not [r for r in ekf.records if r.decision == "position_reset" and STEP[0] <= r.t < STEP[1]]
    assert err[window(ts, (STEP[0] + 2.0, STEP[1]))].max() < 5.0


def test_raw_fixes_take_the_launch_pad_height() -> None:
    """With the pad's height known, the first fix's vertical error goes into the receiver-bias state."""
    ekf = TwinEkf(TwinEkfOptions(measurement="gps_fixes", takeoff_height_m=0.1))
    cov = np.full((6, 6), np.nan)
    cov[:3, :3] = np.diag([2.12, 2.12, 3.6]) ** 2
    cov[3:, 3:] = np.eye(3) * 1e-4
    ekf.step(PoseEstimate(0.0, np.array([1.0, 2.0, 4.1]), quat(0.0), cov, None), None)
    assert ekf.p[2] == pytest.approx(0.1) and ekf.bg[2] == pytest.approx(4.0)
    assert ekf.P[2, 2] == pytest.approx(0.01)


def test_a_hold_ends_when_the_estimate_runs_away() -> None:
    """In the step fault's hold the VIO's velocity goes 4 m/s wrong (a failing VIO): the innovation then moves
    at flying speed, which no receiver fault does, and the hold ends with the position from the fixes within
    about two test windows (the VIO staying wrong, it runs away again and is reset again: only the VIO's own
    failure flag stops that); the paper's own faults (a 0.05 m/s ramp, a 10 m step on and off) never trip it."""
    ts, err, _fix_err, ekf = fly_fixes(seed=0, duration=330.0, velocity_error=(280.0, 330.0, (0.0, 4.0, 0.0)))
    resets = [r for r in ekf.records if r.decision == "position_reset" and r.t > STEP[0]]  # not the ramp's end
    assert resets and "running away" in resets[0].reason and 285.0 < resets[0].t < 295.0, \
        [(r.t, r.reason) for r in resets]
    after = err[np.searchsorted(ts, resets[0].t)]
    assert after < 15.0  # the fixes' position (the 10 m step fault included), not the 30 m the hold had reached


def test_the_paper_faults_do_not_look_like_a_runaway(fixes_run) -> None:
    assert not [r for r in fixes_run[3].records if "running away" in r.reason]


def test_raw_fixes_keep_the_height_through_a_horizontal_hold() -> None:
    """The faults the lifecycle watches are horizontal: while the horizontal position is held out, a fix's
    height still enters (through its own gate), so the height does not ride on the VIO's vertical velocity
    alone. A VIO 5 cm/s off vertically over the 400-s flight with the ramp's and the step's holds: the height
    error stays smaller than with the height dropped during holds (BENCHMARKS: the closed loop climbed)."""
    ekf = TwinEkf(TwinEkfOptions(measurement="gps_fixes", takeoff_height_m=0.1))
    cov = np.full((6, 6), np.nan)
    cov[:3, :3] = np.diag([2.12, 2.12, 3.6]) ** 2
    cov[3:, 3:] = np.eye(3) * 1e-4
    ekf.step(PoseEstimate(0.0, np.array([1.0, 2.0, 0.1]), quat(0.0), cov, None), None)
    ekf.fault, ekf.fault_since = True, 0.0  # a horizontal hold, as after a drift alarm
    p0, predicted0 = ekf.p.copy(), ekf.p + ekf.bg
    ekf.step(PoseEstimate(0.1, np.array([6.0, 2.0, 2.1]), quat(0.0), cov, None), None, t=0.1)
    assert ekf.records[-1].decision == "fault_hold"
    # the fix's predicted height (position + receiver bias) moved toward the fix's, 2 m up
    assert (ekf.p + ekf.bg)[2] - predicted0[2] > 0.5
    assert abs(ekf.p[0] - p0[0]) < 0.05  # the held east did not follow the 5-m jump
    ts, _err, _fix_err, flight = fly_fixes(seed=0, vertical_velocity_bias=0.05)
    assert np.array([r.fault for r in flight.records]).sum() * 0.1 > 30.0  # the holds happened
    height = np.abs(np.array(flight.height_errors))
    assert height.max() < 12.0  # 18 m with the height dropped during holds


def test_the_barometer_holds_the_height() -> None:
    """The barometer is the height's reference (a bias state zeroed where the filter stands at its first
    sample): with the same 5 cm/s vertical VIO error and the paper's holds, the height stays within a few
    metres over 400 s, and the state gained one entry; without samples the filter keeps its 15 states."""
    _ts, _err, _fix_err, flight = fly_fixes(seed=4, vertical_velocity_bias=0.05, baro_origin_m=312.0,
                                            takeoff_height_m=5.0)  # where the synthetic flight starts
    assert flight.n == 17 and (flight.ib, flight.iv) == (15, 16)
    assert np.array([r.fault for r in flight.records]).sum() * 0.1 > 30.0  # the holds happened
    height = np.abs(np.array(flight.height_errors))
    assert height.max() < 4.0 and np.sqrt(np.mean(height ** 2)) < 1.5  # 17 m and 10.5 m on the fixes alone
    assert flight.bvz == pytest.approx(0.05, abs=0.02)  # the VIO's vertical error, found
    assert np.isfinite([r.nis_baro for r in flight.records[20:]]).all()
    _ts, _err, _fix_err, alone = fly_fixes(seed=4, vertical_velocity_bias=0.05, baro_origin_m=312.0,
                                           takeoff_height_m=5.0, baro=False)
    assert alone.n == 15 and alone.ib is None
    assert np.abs(np.array(alone.height_errors)).max() > 3.0 * height.max()


def test_a_markov_barometer_bias_makes_the_height_consistent() -> None:
    """The barometer drifts (1.3 m, τ 300 s in this simulation): a bias that barely walks claims a height known
    to a few cm and is wrong by a metre (height NEES ≈ 100); a first-order Markov bias about the pad value
    (1 m, τ 600 s: smaller and slower than the simulation's drift, as a filter's guess is) brings it down
    more than tenfold, without a worse height."""
    nees, rms = {}, {}
    for name, options in (("walk", {"baro_bias_sigma_m": None}), ("markov", {"baro_bias_sigma_m": 1.0})):
        errors, ratios = [], []
        for seed in (11, 12, 13, 14):
            flight = fly_fixes(seed=seed, faults=False, duration=150.0, baro_origin_m=312.0, takeoff_height_m=5.0,
                               **options)[3]
            e, var = np.array(flight.height_errors[50:]), np.array(flight.height_vars[50:])
            errors.append(e)
            ratios.append(e ** 2 / var)
        nees[name], rms[name] = float(np.mean(ratios)), float(np.sqrt(np.mean(np.square(errors))))
    assert nees["walk"] > 30.0 and nees["markov"] < nees["walk"] / 10.0 and nees["markov"] > 0.5, nees
    assert rms["markov"] < 1.1 * rms["walk"], rms


def test_the_barometer_bias_restarts_after_a_jump() -> None:
    """A pressure jump (weather front, 30 m worth) fails the baro gate; after `baro_reset_s` the bias is
    started again from the height the filter has, and the samples are used again."""
    ekf = TwinEkf(TwinEkfOptions(measurement="gps_fixes", takeoff_height_m=0.0))
    cov = np.full((6, 6), np.nan)
    cov[:3, :3] = np.diag([2.0, 2.0, 3.0]) ** 2
    cov[3:, 3:] = np.eye(3) * 1e-4
    ekf.step(PoseEstimate(0.0, np.zeros(3), quat(0.0), cov, None), None)
    for k in range(1, 400):
        t = 0.1 * k
        jump = 30.0 if t > 10.0 else 0.0
        baro = (BaroSample(t, float(isa_pressure_pa(100.0 + jump))),)
        ekf.step(None, None, t=t, velocity_body=np.zeros(3), baro=baro)
    reasons = [r.reason for r in ekf.records if "baro" in r.reason]
    assert len(reasons) == 1 and "bias started again" in reasons[0]
    assert ekf.records[-1].nis_baro < 1.0 and abs(ekf.p[2]) < 1.0


def test_a_ground_strike_takes_the_barometers_drift_out_of_the_height() -> None:
    """The barometer drifts (its own 1.3-m process, and 3 m more over 60-160 s, beyond the filter's model; the
    receiver's vertical is too poor to tell): the height follows it, 3 m high before the strike at 180 s. The
    strike says where the body is; the height returns, and stays, since the barometer's bias takes the
    correction too. Ignored (None), the height stays about 3 m off."""
    kwargs = dict(seed=3, faults=False, duration=240.0, baro_origin_m=312.0, baro_ramp=(60.0, 160.0, 3.0),
                  contact_at=180.0)
    ts, _err, _fix_err, ekf = fly_fixes(**kwargs)
    _ts, _err2, _fix_err2, ignored = fly_fixes(**kwargs, ground_contact_sigma_m=None)
    height = np.array(ekf.height_errors)
    before = height[(ts > 170.0) & (ts < 180.0)]
    assert before.mean() > 2.0 and np.array(ignored.height_errors)[ts > 200.0].mean() > 2.0
    assert np.abs(height[(ts > 181.0) & (ts < 190.0)]).max() < 0.8
    assert np.abs(height[ts > 200.0]).mean() < 0.8  # the barometer does not pull it back
    assert any("ground strike at 179.97 s" in r.reason for r in ekf.records)


def test_ground_ranges_keep_the_barometers_drift_out_of_the_height() -> None:
    """The same drifting barometer, with the depth camera's ground ranges from 5 s: the height never follows
    the drift; without them (`ground_range` False) it is about 3 m off before 180 s."""
    kwargs = dict(seed=3, faults=False, duration=200.0, baro_origin_m=312.0, baro_ramp=(60.0, 160.0, 3.0),
                  ranges=(0.0, 0.0, 0.0))
    ts, _err, _fix_err, ekf = fly_fixes(**kwargs)
    _ts, _err2, _fix_err2, ignored = fly_fixes(**kwargs, ground_range=False)
    assert np.array(ignored.height_errors)[(ts > 170.0) & (ts < 180.0)].mean() > 2.0
    assert np.abs(np.array(ekf.height_errors)[ts > 10.0]).max() < 0.5
    used = np.array([r.range_used for r in ekf.records])
    assert used[ts > 10.0].mean() > 0.95


def test_a_plane_that_is_not_the_ground_fails_the_height_gate() -> None:
    """For 10 s the camera's plane is a roof 2.5 m above the ground: those ranges fail the height's gate and
    the height stays; the ground's ranges pass again after it."""
    ts, _err, _fix_err, ekf = fly_fixes(seed=4, faults=False, duration=160.0, baro_origin_m=312.0,
                                        ranges=(100.0, 110.0, 2.5))
    used = np.array([r.range_used for r in ekf.records])
    roof = (ts >= 100.0) & (ts < 110.0)
    assert not used[roof].any() and used[(ts > 112.0)].mean() > 0.95
    assert np.abs(np.array(ekf.height_errors)[roof]).max() < 0.5


def _holding_filter(fixes: int = 100, since: float = 0.0) -> TwinEkf:
    """A raw-fixes filter in a hold since an alarm at t = `since` [s] (the shifts before it are the alarm's), its
    fix track flat over `fixes` fixes (1 Hz) from t = 0."""
    ekf = TwinEkf(TwinEkfOptions(measurement="gps_fixes", **MEASUREMENT_PROFILES["gps_fixes"]))
    ekf.fault, ekf.fault_since = True, since
    for k in range(fixes):
        index = ekf.fix_jumps.add(float(k), None if k == 0 else np.zeros(2))
        if k <= since:
            ekf.reviewed_jump = index
    return ekf


def test_a_step_that_starts_inside_a_hold_is_measured_before_the_hold_may_end() -> None:
    """A long hold's wide gate lets a step's first fixes pass: while the shift is measured (its span of fixes)
    no recovery may rest on them, and, measured larger than the jump threshold and not back to an earlier
    level, it is a step: recovery waits for it to be undone, and the hold's clock starts again at it."""
    ekf = _holding_filter()
    step = 3.0 * ekf._jump_threshold()
    answers = []
    for k in range(100, 100 + ekf.fix_jumps.span):
        index = ekf.fix_jumps.add(float(k), np.array([step, 0.0]) if k == 100 else np.zeros(2))
        rec = TwinEkfRecord(float(k), "fault_hold")
        answers.append((ekf._review_hold_jump(index, rec), ekf.open_jump, rec.reason))
    assert [a[0] for a in answers] == [True] * ekf.fix_jumps.span
    assert answers[-1][1] == 100 and "inside the hold" in answers[-1][2]
    assert ekf.fault_since == 100.0 and ekf.ok_run == 0


def test_a_small_shift_or_a_return_inside_a_hold_opens_nothing() -> None:
    """A shift under the jump threshold, or one taking the fixes back to their level of 30 s before (a slow
    fault's end: the track stood 3 thresholds off from 70 s), is measured and let go: no jump opens, and the
    next fix may end the hold."""
    for size, fault_from in ((0.7, None), (3.0, 70.0)):
        ekf = _holding_filter()
        threshold = ekf._jump_threshold()
        change = np.array([size * threshold, 0.0])
        if fault_from is not None:
            ekf.fix_jumps.track = type(ekf.fix_jumps.track)(
                ((i, t, y + (change if t >= fault_from else 0.0)) for i, t, y in ekf.fix_jumps.track),
                maxlen=ekf.fix_jumps.track.maxlen)
            ekf.reviewed_jump = 99  # the fault's start is the alarm's
            change = -change
        for k in range(100, 100 + ekf.fix_jumps.span + 1):
            index = ekf.fix_jumps.add(float(k), change if k == 100 else np.zeros(2))
            measuring = ekf._review_hold_jump(index, TwinEkfRecord(float(k), "fault_hold"))
        assert not measuring and ekf.open_jump is None and ekf.fault_since == 0.0


def test_the_end_of_a_step_the_alarm_missed_opens_nothing() -> None:
    """The fixes stepped 3 thresholds 3 s before the hold's alarm (its onset not classified: nothing opened) and
    jump back 133 s later, beyond every lookback of `FixJumps.returned`: the jump takes them back towards their
    level before the hold, so it ends the step rather than opening one, and the hold may end."""
    ekf = _holding_filter(fixes=180, since=50.0)
    threshold = ekf._jump_threshold()
    offset = np.array([3.0 * threshold, 0.0])
    track = ekf.fix_jumps.track
    ekf.fix_jumps.track = type(track)(((i, t, y + (offset if t >= 47.0 else 0.0)) for i, t, y in track),
                                      maxlen=track.maxlen)
    for k in range(180, 180 + ekf.fix_jumps.span + 1):
        index = ekf.fix_jumps.add(float(k), -offset if k == 180 else np.zeros(2))
        measuring = ekf._review_hold_jump(index, TwinEkfRecord(float(k), "fault_hold"))
    assert not measuring and ekf.open_jump is None and ekf.fault_since == 50.0
