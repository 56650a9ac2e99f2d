import numpy as np
import pytest

from skytwin.core.measurements import PoseEstimate
from skytwin.core.seeding import stream_rng
from skytwin.vehicle.controller import CascadeController, ControllerOptions
from skytwin.vehicle.driver import FlightDriver
from skytwin.vehicle.params import load_nominal_params
from skytwin.vehicle.patterns import hover, mission, waypoint_path
from skytwin.vehicle.sim import QuadrotorSim
from skytwin.vehicle.state_source import EstimateSource


def _driver(trajectory, rate_hz=400.0, source=None):
    params = load_nominal_params()
    sim = QuadrotorSim(params)
    controller = CascadeController(params, ControllerOptions(rate_hz=rate_hz))
    return FlightDriver(sim, controller, trajectory, source)


def test_hooks_fire_exactly_on_physics_steps():
    driver = _driver(hover(duration_s=2.0))
    seen: dict[int, list[float]] = {r: [] for r in (400, 200, 100, 20, 1)}
    for rate in seen:
        driver.add_hook(rate, lambda t, d, rate=rate: seen[rate].append(t))
    driver.run_until(2.0)
    for rate, times in seen.items():
        expected = np.arange(0, 2 * rate + 1) / rate
        np.testing.assert_allclose(times, expected, atol=1e-12)
        ks = np.array(times) / driver.sim.dt
        np.testing.assert_allclose(ks, np.round(ks), atol=1e-9)


def test_state_in_a_hook_is_at_the_hook_time_and_acceleration_is_consistent():
    driver = _driver(hover(duration_s=3.0))
    states = []
    driver.add_hook(400, lambda t, d: states.append((t, d.sim.state())))
    driver.run_until(3.0)
    assert all(abs(s.t - t) < 1e-12 for t, s in states)
    # acceleration_world is (v(t) − v(t − dt))/dt of the step that ended at t
    sim = driver.sim
    v0 = sim.state().velocity_world.copy()
    driver.step()
    s1 = sim.state()
    np.testing.assert_allclose((s1.velocity_world - v0) / sim.dt, s1.acceleration_world, atol=1e-9)


@pytest.mark.parametrize("rate_hz", [800.0, 400.0, 200.0])
def test_controller_rates_fly_and_log(rate_hz):
    trajectory = hover((1.0, 2.0, 4.0), duration_s=4.0)
    driver = _driver(trajectory, rate_hz)
    driver.run_until(6.0)
    t_u, u = driver.actuator_log()
    log = driver.setpoint_log()
    assert len(t_u) == len(log) == round(6.0 * rate_hz)
    np.testing.assert_allclose(np.diff(t_u), 1.0 / rate_hz, atol=1e-12)
    assert ((u >= 0) & (u <= 1)).all()
    assert np.linalg.norm(driver.state().position_world - [1.0, 2.0, 4.0]) < 0.05
    commands, setpoints = driver.actuator_commands(), driver.setpoints()
    assert commands[-1].u.shape == (4,) and setpoints[-1].position_world.tolist() == pytest.approx([1.0, 2.0, 4.0])


def test_mission_takes_off_and_lands_with_motors_off():
    path = waypoint_path(np.array([[0.0, 0.0, 3.0], [8.0, 0.0, 3.5], [8.0, 6.0, 4.0]]))
    trajectory = mission(path, speed_m_s=2.0, home_m=(-2.0, -1.0))
    driver = _driver(trajectory)
    start = driver.state()
    assert start.position_world[2] < 0.03 and driver.sim.in_contact()
    heights = []
    driver.add_hook(20, lambda t, d: heights.append(d.sim.data.qpos[2]))
    driver.run(1.0)
    end = driver.state()
    assert max(heights) > 3.4
    assert np.linalg.norm(end.position_world[:2] - [-2.0, -1.0]) < 0.15
    assert end.position_world[2] < 0.03 and np.abs(end.velocity_world).max() < 0.05
    assert driver.sim.in_contact()
    assert (driver.actuator_log()[1][-10:] == 0).all()


def test_controller_closes_on_a_stream_of_estimates():
    """The loop closed on noisy 50 Hz pose estimates (gyro for the rate loop) still holds the hover."""
    trajectory = hover((0.0, 0.0, 5.0), duration_s=10.0, takeoff=False)
    params = load_nominal_params()
    sim = QuadrotorSim(params)
    source = EstimateSource(lambda: sim.data.qvel[3:6].copy())
    driver = FlightDriver(sim, CascadeController(params), trajectory, source)
    rng = stream_rng(0, "test.estimates")

    def estimate(t, d):
        s = d.sim.state()
        noisy = s.position_world + rng.normal(0.0, 0.02, 3)
        source.push(PoseEstimate(t, noisy, s.quat_wxyz, velocity_world=s.velocity_world + rng.normal(0, 0.02, 3)))

    driver.add_hook(50, estimate)
    driver.run_until(10.0)
    assert np.linalg.norm(driver.state().position_world - [0.0, 0.0, 5.0]) < 0.1


def test_live_setpoints_drive_the_twin_style_loop():
    from skytwin.core.measurements import Setpoint
    from skytwin.vehicle.trajectory import LiveSetpoints

    live = LiveSetpoints(Setpoint(0.0, np.array([0.0, 0.0, 5.0]), np.zeros(3), 0.0))
    driver = _driver(live)
    driver.add_hook(10, lambda t, d: live.push(Setpoint(t, np.array([0.5 * t, 0.0, 5.0]), np.array([0.5, 0, 0]), 0.0)))
    driver.run_until(8.0)
    assert driver.state().position_world == pytest.approx([4.0, 0.0, 5.0], abs=0.1)
    log = driver.setpoint_log()
    assert len(log) == 8 * 400 and log.position[-1][0] == pytest.approx(0.5 * (8.0 - 0.0025), abs=1e-6)


def test_iter_states_yields_on_the_grid():
    driver = _driver(hover(duration_s=2.0))
    times = [s.t for s in driver.iter_states(200, 1.0)]
    np.testing.assert_allclose(times, np.arange(0, 201) / 200, atol=1e-12)


def test_flies_on_late_noisy_20_hz_estimates_in_wind():
    """VIO-like estimates (20 Hz, 3 cm / 5 cm/s noise, delivered 50 ms late) close the loop on the real vehicle."""
    import collections

    from skytwin.vehicle.patterns import figure_eight
    from skytwin.vehicle.truth import draw_truth

    truth = draw_truth(1000)
    sim = QuadrotorSim(truth.params, truth.make_wind())
    source = EstimateSource(lambda: sim.data.qvel[3:6].copy())
    trajectory = figure_eight()
    driver = FlightDriver(sim, CascadeController(load_nominal_params()), trajectory, source)
    rng = stream_rng(1, "test.estimates")
    pending: collections.deque = collections.deque()
    s0 = sim.state()
    source.push(PoseEstimate(0.0, s0.position_world, s0.quat_wxyz, velocity_world=s0.velocity_world))

    def estimate(t, d):
        s = d.sim.state()
        pending.append(PoseEstimate(t, s.position_world + rng.normal(0, 0.03, 3), s.quat_wxyz,
                                    velocity_world=s.velocity_world + rng.normal(0, 0.05, 3)))
        while pending and pending[0].t <= t - 0.05 + 1e-9:
            source.push(pending.popleft())

    driver.add_hook(20, estimate)
    samples = []
    driver.add_hook(100, lambda t, d: samples.append((t, *d.sim.data.qpos[:3])))
    driver.run_until(30.0)
    samples = np.array(samples)
    err = np.linalg.norm(samples[:, 1:] - trajectory.sample(samples[:, 0]).position, axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.3


def test_hover_with_landing():
    driver = _driver(hover((2.0, 1.0, 3.0), duration_s=3.0, land=True))
    driver.run(0.5)
    end = driver.state()
    assert end.position_world == pytest.approx([2.0, 1.0, 0.02], abs=0.05) and driver.sim.in_contact()
