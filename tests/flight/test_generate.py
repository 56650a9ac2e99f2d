"""End-to-end `skytwin generate` (simulator + sensors + camera + writer), kept short."""

import filecmp
import subprocess
import sys

import numpy as np
import pytest
import yaml

from skytwin.core.scenario import load_scenario, scenario_names
from skytwin.flight.generate import generate
from skytwin.flight.rig import build_trajectory
from skytwin.io.euroc import EurocReader
from skytwin.io.truth import TruthReader


def test_every_shipped_trajectory_fits_its_scenario():
    for name in scenario_names():
        s = load_scenario(name)
        t = build_trajectory(s.trajectory, s.duration_s)
        assert t.duration_s <= s.duration_s + 1e-6, name


def test_generate_without_camera(tmp_path):
    result = generate("paper", tmp_path / "run", duration_s=2.0, progress=False, camera=False)
    r = EurocReader(result.out)
    assert r.sensors() == ["imu0", "gps0", "mag0", "baro0", "setpoint0", "actuator0"]
    imu = r.imu()
    assert len(imu) == 201 and imu[0].t == 0.0
    # resting on the ground at t = 0: the IMU reads ≈ +g up
    assert imu[0].accel_m_s2[2] == pytest.approx(9.81, abs=0.1)
    assert [f.t for f in r.gps()] == [0.0, 1.0, 2.0]
    truth = TruthReader(result.out)
    assert [(f.kind, f.t_start_s, f.t_end_s) for f in truth.faults()] == [("ramp", 50, 150), ("step", 250, 350)]
    params = truth.params()
    assert params["true"]["body"]["mass_kg"] != params["nominal"]["body"]["mass_kg"]  # the twin does not know
    assert result.real_time_factor > 0 and set(result.stages) >= {"physics", "render", "encode", "disk"}


def test_same_seed_same_bytes_with_camera(tmp_path):
    a = generate("default", tmp_path / "a", duration_s=0.5, progress=False).out
    b = generate("default", tmp_path / "b", duration_s=0.5, progress=False).out
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len([f for f in files if f.suffix == ".png"]) == 22  # 11 frames × (rgb + depth)
    for rel in files:
        assert filecmp.cmp(a / rel, b / rel, shallow=False), rel
    frame = next(EurocReader(a).frames())
    assert frame.rgb.shape == (480, 640, 3) and frame.depth.dtype == np.uint16  # on the ground: depth < 0.11 m = 0


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "skytwin.app.cli", "generate", *args], capture_output=True,
                          text=True, timeout=120)


def test_cli_errors_are_clear(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"name": "bad", "gps": {"rate_hz": -1}}))
    run = _cli("--scenario", str(bad), "--out", str(tmp_path / "x"))
    assert run.returncode == 2 and "gps.rate_hz" in run.stderr and "-1" in run.stderr
    existing = tmp_path / "exists"
    existing.mkdir()
    run = _cli("--scenario", "hover", "--out", str(existing))
    assert run.returncode == 2 and "already exists" in run.stderr and "--force" in run.stderr
    run = _cli("--scenario", "no-such", "--out", str(tmp_path / "y"))
    assert run.returncode == 2 and "no such scenario" in run.stderr
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
    assert np.all([not p.name.startswith(".") for p in tmp_path.iterdir()])


def test_generated_faults_appear_exactly_in_their_windows(tmp_path):
    """Same seed with and without faults: the GPS differs by exactly the fault offsets, inside the windows."""
    from skytwin.core.config import validate
    from skytwin.core.scenario import Origin, Scenario
    from skytwin.vehicle.sensors.gps import fix_to_enu

    base = load_scenario("hover").model_dump()
    base.update(duration_s=3.0, name="faults")
    base["gps"].update(rate_hz=10.0)
    clean = validate(Scenario, base, "test")
    base["gps"]["faults"] = [{"kind": "ramp", "axis": "north", "t_start_s": 0.5, "t_end_s": 1.5, "magnitude": 2.0},
                             {"kind": "step", "axis": "up", "t_start_s": 2.0, "t_end_s": 2.5, "magnitude": 7.0}]
    faulty = validate(Scenario, base, "test")
    a = EurocReader(generate(clean, tmp_path / "a", progress=False, camera=False).out).gps()
    b = EurocReader(generate(faulty, tmp_path / "b", progress=False, camera=False).out).gps()
    assert [f.t for f in a] == [f.t for f in b] == [k / 10 for k in range(31)]
    origin = Origin(**EurocReader(tmp_path / "b").origin)
    for fa, fb in zip(a, b, strict=True):
        delta = fix_to_enu(fb, origin) - fix_to_enu(fa, origin)
        t = fb.t
        expected = [0.0, 2.0 * (t - 0.5) if 0.5 <= t < 1.5 else 0.0, 7.0 if 2.0 <= t < 2.5 else 0.0]
        np.testing.assert_allclose(delta, expected, atol=1e-6, err_msg=f"t={t}")
        assert fa.eph_m == fb.eph_m and fa.epv_m == fb.epv_m
    assert (tmp_path / "b/mav0/gps0/faults.csv").read_text().splitlines()[1:] == [
        "0.5,1.5,ramp,north,2.0", "2.0,2.5,step,up,7.0"]
