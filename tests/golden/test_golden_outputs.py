"""Golden hashes: three outputs that refactors must leave byte-identical.

- a 6-s `skytwin generate` dataset (rendered camera included) of the default scenario;
- `metrics.json` less `timing` of a 20-s `skytwin run` whose GPS steps at 8-14 s (so the twin EKF's
  fault path runs);
- `skytwin twin-fuse` over that run's dataset and its `gps_vo_imu_naive` trajectory.

Each hash is SHA-256 over the sorted relative paths and the bytes of every file. The output-folder marker
(`skytwin-output.json`) records the command line and version, not data, so it is left out. A change that
alters an output on purpose updates the hash here in the same commit and says why.

Both scenarios say `calibration: perfect` and `sensor_realism: off`: the older, idealised rig, which must stay
byte-identical (no new truth files either).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

HERE = Path(__file__).parent
MARKER = "skytwin-output.json"
GOLDEN = {
    "generate_6s": "058c6e133b8e4cc1cbb44f53f4411da0c1e7dfa829cdc94ddddc8c7cbb3f9e03",
    "run_20s_metrics": "853208cb786ab295be81e954b5fe0ca163d6b8d1804e97053cf9281aa07eb2e5",
    "twin_fuse": "04cbf392e109735cd9d08ddfd09836aaf01e64beb1a4b1dcff6e60f610b16083",
}


def tree_hash(root: Path) -> str:
    """SHA-256 over sorted relative paths + bytes (the marker file left out)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and p.name != MARKER):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def metrics_hash(metrics_file: Path) -> str:
    metrics = json.loads(metrics_file.read_text())
    metrics.pop("timing", None)
    return hashlib.sha256(json.dumps(metrics, sort_keys=True).encode()).hexdigest()


def _cli(*args: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "skytwin.app.cli", *args], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]


@pytest.fixture(scope="module")
def run_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("golden") / "run"
    _cli("run", "--scenario", str(HERE / "step_8_14.yaml"), "--out", str(out), "--no-progress")
    return out


def legacy_scenario(name: str, folder: Path) -> Path:
    """The shipped scenario `name` with `calibration: perfect` and `sensor_realism: off` (the older data)."""
    from skytwin.core.config import resolve_shipped

    data = yaml.safe_load(resolve_shipped(name, "scenarios", "scenario")[0].read_text())
    data.update(calibration="perfect", sensor_realism="off")
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_generate_6s_dataset(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    _cli("generate", "--scenario", str(legacy_scenario("default", tmp_path)), "--out", str(out), "--duration", "6",
         "--seed", "1000", "--no-progress")
    assert tree_hash(out) == GOLDEN["generate_6s"]


def test_run_20s_metrics(run_out: Path) -> None:
    metrics = json.loads((run_out / "metrics.json").read_text())
    assert [f[:3] for f in metrics["scenario"]["faults"]] == [[8.0, 14.0, "step"]]  # the fault path ran
    assert metrics_hash(run_out / "metrics.json") == GOLDEN["run_20s_metrics"]


def test_twin_fuse(run_out: Path, tmp_path: Path) -> None:
    out = tmp_path / "twin" / "gps_vo_imu_twin.txt"
    _cli("twin-fuse", "--dataset", str(run_out / "dataset"), "--measurement",
         str(run_out / "trajectories" / "gps_vo_imu_naive.txt"), "--out", str(out))
    assert tree_hash(out.parent) == GOLDEN["twin_fuse"]
