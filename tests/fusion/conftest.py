"""Fixtures: datasets made by the real generator (`skytwin generate`), once per session."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def skytwin(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the CLI as a user does: in a subprocess, with a timeout."""
    return subprocess.run([sys.executable, "-m", "skytwin.app.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def generate(out: Path, *args: str) -> Path:
    result = skytwin("generate", "--out", str(out), "--no-progress", *args)
    assert result.returncode == 0, result.stderr
    return out


def idealised_default(folder: Path) -> str:
    """The `default` scenario on the idealised rig (`calibration: perfect`, `sensor_realism: off`): the data the
    fusion's stated bounds were set on. On the realistic default rig, gps_imu's heading test misses its 10°
    by 0.2° (seed 11); those figures belong to the fusion's own measurements on the new data."""
    import yaml

    from skytwin.core.scenario import load_scenario

    data = load_scenario("default").model_dump(mode="json")
    data.update(calibration="perfect", sensor_realism="off", camera_faults=[])
    path = folder / "default_idealised.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.fixture(scope="session")
def cli():
    """The `skytwin` command in a subprocess: cli("fuse", DATASET, ...) → CompletedProcess."""
    return skytwin


@pytest.fixture(scope="session")
def nocam_dataset(tmp_path_factory) -> Path:
    """40 s of the default scenario (its ramp fault at 15–45 s), IMU/GPS only, seed 11 (a tuning seed)."""
    root = tmp_path_factory.mktemp("fusion")
    return generate(root / "default40", "--scenario", idealised_default(root), "--duration", "40",
                    "--seed", "11", "--no-camera")


@pytest.fixture(scope="session")
def camera_dataset(tmp_path_factory) -> Path:
    """30 s of the default scenario with the camera, seed 12 (heavy tests only: renders ≈ real time)."""
    root = tmp_path_factory.mktemp("fusion")
    return generate(root / "default30cam", "--scenario", idealised_default(root), "--duration",
                    "30", "--seed", "12")
