"""The wind filter (`skytwin.fusion.wind`): the drag model and its Jacobian, and synthetic flights where the
specific force is known, so the wind and its variance must come out right."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skytwin.core.errors import FusionError
from skytwin.core.measurements import ImuSample
from skytwin.fusion.wind import WindFilter, WindFilterOptions, drag_jacobian, drag_specific_force

C = 0.0366  #: drag per mass [1/m], the nominal quad's order
DENSITY = 4e-3  #: accelerometer white noise [m/s²/√Hz]
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


def _quat(yaw: float, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    x, y, z, w = Rotation.from_euler("xyz", [roll, pitch, yaw]).as_quat()
    return np.array([w, x, y, z])


def test_hover_in_a_wind_is_pushed_downwind_in_the_body_frame() -> None:
    # hovering level, facing east, in 3 m/s from the west (air moving east): drag pushes east = body +x
    f = drag_specific_force([3.0, 0.0, 0.0], [0.0, 0.0, 0.0], LEVEL, C)
    assert f == pytest.approx([C * 9.0, 0.0, 0.0])
    # facing north (yaw 90°), the same push is along body −y (FLU: y is left = west)
    f = drag_specific_force([3.0, 0.0, 0.0], [0.0, 0.0, 0.0], _quat(np.pi / 2), C)
    assert f == pytest.approx([0.0, -C * 9.0, 0.0], abs=1e-12)


def test_jacobian_matches_finite_differences() -> None:
    wind, v, q = np.array([1.5, -2.0, 0.3]), np.array([3.0, 1.0, -0.5]), _quat(0.7, 0.1, -0.2)
    J = drag_jacobian(wind, v, q, C)
    eps = 1e-6
    numeric = np.column_stack([(drag_specific_force(wind + eps * e, v, q, C)
                                - drag_specific_force(wind - eps * e, v, q, C)) / (2 * eps) for e in np.eye(3)])
    assert J == pytest.approx(numeric, abs=1e-8)
    assert not drag_jacobian(v, v, q, C).any()  # zero airspeed: quadratic drag has no slope


def _flight(n: int = 600, dt: float = 0.1, speed: float = 4.0):
    """Circles at `speed` [m/s], yawing with the track and banked a little: (t, v, quat) per step."""
    t = dt * np.arange(1, n + 1)
    heading = 2 * np.pi * t / 20.0
    v = np.column_stack([speed * np.cos(heading), speed * np.sin(heading), 0.2 * np.sin(t)])
    q = [_quat(h, 0.05 * np.sin(h), -0.08) for h in heading]
    return t, v, q


def _fly(wind, noise_sigma: float, rng=None, options=None, airborne=True):
    t, v, q = _flight()
    flt = WindFilter(C, DENSITY, options or WindFilterOptions())
    out = []
    for tk, vk, qk in zip(t, v, q, strict=True):
        f = drag_specific_force(wind, vk, qk, C)
        if rng is not None:
            f = f + noise_sigma * rng.standard_normal(3)
        flt.add_imu(ImuSample(tk, np.zeros(3), f))
        out.append(flt.step(tk, vk, np.zeros((3, 3)), qk, airborne))
    return flt, out, t, v, q


def test_known_specific_force_gives_the_wind_and_the_information_form_variance() -> None:
    """Noise-free specific force from a known wind; a slow wind model (τ huge) so the posterior is the
    information sum: P⁻¹ = P₀⁻¹ + Σ Hᵀ R⁻¹ H at the true wind (H by finite differences here)."""
    wind = np.array([-2.0, 3.0, 0.0])
    options = WindFilterOptions(tau_s=1e9, drag_relative_sigma=0.0)
    flt, out, t, v, q = _fly(wind, 0.0, options=options)
    assert out[-1].wind_world == pytest.approx(wind, abs=1e-3)
    r = DENSITY ** 2 / 0.1 + options.accel_floor_m_s2 ** 2
    info = np.diag(1.0 / np.array([options.horizontal_sigma_m_s] * 2 + [options.vertical_sigma_m_s]) ** 2)
    eps = 1e-6
    for vk, qk in zip(v[1:], q[1:], strict=True):  # the first step has no interval to average over
        H = np.column_stack([(drag_specific_force(wind + eps * e, vk, qk, C)
                              - drag_specific_force(wind - eps * e, vk, qk, C)) / (2 * eps) for e in np.eye(3)])[:2]
        H[:, 2] = 0.0  # the vertical wind is held at its prior
        info += H.T @ H / r
    # within the linearisation: the first updates are taken at an estimate still far from the truth
    assert out[-1].covariance == pytest.approx(np.linalg.inv(info), rel=0.06)


def test_noisy_flight_is_consistent_and_the_vertical_stays_uncertain() -> None:
    rng = np.random.default_rng(7)
    wind = np.array([2.5, -1.0, 0.0])
    sigma = float(np.sqrt(DENSITY ** 2 / 0.1 + WindFilterOptions().accel_floor_m_s2 ** 2))
    flt, out, t, _v, _q = _fly(wind, sigma, rng=rng, options=WindFilterOptions(drag_relative_sigma=0.0))
    late = [e for e in out if e.t > 20.0]
    err = np.array([e.wind_world - wind for e in late])
    var = np.array([e.variance for e in late])
    nees_h = float(np.mean(err[:, 0] ** 2 / var[:, 0] + err[:, 1] ** 2 / var[:, 1]))
    assert 0.8 < nees_h < 4.0  # 2 expected for two honest axes
    assert np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1))) < 0.3
    assert np.median(var[:, 2]) > 5 * np.median(var[:, :2])  # body z is the thrust axis: up is barely seen
    assert flt.stats["updates"] == len(out) - 1 and flt.stats["gated"] == 0


def _climbing_laps(true_c: float, vertical_wind: str, seconds: float = 100.0, dt: float = 0.1):
    """Laps at 3 m/s, pitched 0.1 rad, climbing and sinking at up to 0.5 m/s, with 0.03 m/s² of force noise,
    in a 2.5 m/s wind; the filter has the nominal C, the vehicle `true_c`: the estimates after 20 s."""
    rng = np.random.default_rng(1)
    wind = np.array([2.0, -1.5, 0.0])
    flt = WindFilter(C, DENSITY, WindFilterOptions(vertical_wind=vertical_wind))
    errors = []
    for tk in dt * np.arange(1, round(seconds / dt) + 1):
        heading = 2 * np.pi * tk / 20.0
        v = np.array([3.0 * np.cos(heading), 3.0 * np.sin(heading), 0.5 * np.sin(0.5 * tk)])
        q = _quat(heading, 0.0, 0.1)
        f = drag_specific_force(wind, v, q, true_c) + 0.03 * rng.standard_normal(3)
        flt.add_imu(ImuSample(tk, np.zeros(3), f))
        estimate = flt.step(tk, v, np.zeros((3, 3)), q, True)
        if tk > 20.0:
            errors.append(estimate.wind_world - wind)
    return np.array(errors)


def test_a_drag_scale_error_does_not_become_a_vertical_wind() -> None:
    """The vehicle's drag 10 % below the nominal model's. Held at its prior, the vertical wind stays 0 and the
    horizontal error is the drag error's (the airspeed about 5 % off). Let f_xy move it, and the tilt's share of
    the vertical drag lets it run to several m/s, taking the horizontal estimate with it."""
    held = _climbing_laps(0.9 * C, "prior")
    free = _climbing_laps(0.9 * C, "estimated")
    assert np.abs(held[:, 2]).max() == 0.0
    assert np.sqrt(np.mean(np.sum(held[:, :2] ** 2, axis=1))) < 0.45
    assert np.abs(free[:, 2]).max() > 3.0
    assert np.sqrt(np.mean(np.sum(free[:, :2] ** 2, axis=1))) > 0.8


def test_reported_covariance_adds_the_velocity_and_the_drag_model_error() -> None:
    flt = WindFilter(C, DENSITY, WindFilterOptions(drag_relative_sigma=0.2))
    pv = np.diag([0.01, 0.02, 0.03])
    v = np.array([4.0, 0.0, 0.0])
    got = flt.reported_covariance(v, pv)
    air = v - flt.w
    assert got == pytest.approx(flt.P + pv + 0.01 * np.outer(air, air))  # (½·0.2)² = 0.01


def test_on_the_ground_nothing_is_learned_and_bad_input_is_refused() -> None:
    flt, out, *_ = _fly(np.array([3.0, 0.0, 0.0]), 0.0, airborne=False)
    assert out[-1].wind_world == pytest.approx(np.zeros(3)) and flt.stats["updates"] == 0
    with pytest.raises(FusionError, match="time went backwards"):
        flt.step(1.0, np.zeros(3), np.zeros((3, 3)), LEVEL, True)
    with pytest.raises(FusionError, match="c > 0"):
        WindFilter(0.0, DENSITY)
