"""Golden outputs: three results that refactors must leave unchanged.

- a 6-s `skytwin generate` dataset (rendered camera included) of the default scenario;
- `metrics.json` less `timing` of a 20-s `skytwin run` whose GPS steps at 8-14 s (so the twin EKF's
  fault path runs);
- `skytwin twin-fuse` over that run's dataset and its `gps_vo_imu_naive` trajectory.

Why fingerprints and not one byte hash: the rendered pixels depend on the Mesa build and the CPU that
llvmpipe compiles its rasteriser for (AVX2 and AVX-512 machines differ in the last bits of edge pixels), and
the closed loop flies on the VIO, so those few pixels move every later number of a `run` a little. So:

- every non-image file of the open-loop dataset (physics, sensors, truth, calibration files, indexes) must
  match its recorded fingerprint to 1e-9 (its text exactly, its numbers to round-off);
- every image stream must keep its frame count, shape and dtype, and each frame's mean and spread must stay
  within a small fraction of a grey level or a per-mille of the depth;
- the closed-loop metrics keep their keys, texts, booleans and nulls exactly and their numbers within
  20 % + 0.05 (a rendering-build change moves them by under 8 %; a real change of the pipeline moves them far
  more), and the twin-fuse trajectory stays within 0.4 m RMS of the recorded one.

The output-folder marker (`skytwin-output.json`) records the command line and version, not data, so it is
left out. A change that alters an output on purpose re-records the goldens in the same commit
(`SKYTWIN_GOLDEN_RECORD=1 pytest tests/golden`) and says why.

Both scenarios say `calibration: perfect` and `sensor_realism: off`: the older, idealised rig, which must stay
unchanged (no new truth files either).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

HERE = Path(__file__).parent
MARKER = "skytwin-output.json"
RECORD = os.environ.get("SKYTWIN_GOLDEN_RECORD") == "1"
NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^[-+]?(nan|inf)$", re.IGNORECASE)
SEPARATORS = re.compile(r"[\s,\[\]{}:;=\"']+")
METRIC_RTOL, METRIC_ATOL = 0.20, 0.05
TWIN_FUSE_RMS_M = 0.4


def _golden(name: str, value):
    """The recorded golden `name`, or record `value` as it when SKYTWIN_GOLDEN_RECORD=1."""
    path = HERE / name
    if RECORD:
        path.write_text(json.dumps(value, indent=1, sort_keys=True) + "\n")
    if not path.exists():
        pytest.fail(f"{path} is missing: record it with SKYTWIN_GOLDEN_RECORD=1")
    return json.loads(path.read_text())


def text_fingerprint(data: bytes) -> dict:
    """A file's words hashed exactly and its numbers summarised (count, sum, |sum|, position-weighted sum)."""
    words, numbers = [], []
    for token in SEPARATORS.split(data.decode("utf-8", errors="replace")):
        if not token:
            continue
        if NUMBER.match(token):
            numbers.append(float(token))
        else:
            words.append(token)
    values = np.nan_to_num(np.array(numbers, dtype=float), nan=7.0, posinf=11.0, neginf=-11.0)
    weights = np.arange(1, len(values) + 1) / max(len(values), 1)
    return {
        "words": hashlib.sha256("\0".join(words).encode()).hexdigest(),
        "count": len(values),
        "sum": float(values.sum()),
        "abs_sum": float(np.abs(values).sum()),
        "weighted_sum": float((weights * values).sum()),
    }


def image_fingerprint(paths: list[Path]) -> dict:
    """A frame stream's count, shape, dtype and each frame's mean and standard deviation."""
    frames = [cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in paths]
    return {
        "count": len(frames),
        "shape": list(frames[0].shape),
        "dtype": str(frames[0].dtype),
        "mean": [round(float(f.mean()), 4) for f in frames],
        "std": [round(float(f.std()), 4) for f in frames],
    }


def dataset_fingerprint(root: Path) -> dict:
    files = sorted(p for p in root.rglob("*") if p.is_file() and p.name != MARKER)
    streams: dict[str, list[Path]] = {}
    result: dict[str, dict] = {}
    for path in files:
        rel = path.relative_to(root).as_posix()
        if path.suffix == ".png":
            streams.setdefault(path.parent.relative_to(root).as_posix(), []).append(path)
        else:
            result[rel] = text_fingerprint(path.read_bytes())
    for folder, paths in streams.items():
        result[folder + "/*.png"] = image_fingerprint(paths)
    return result


def assert_dataset_matches(got: dict, want: dict) -> None:
    assert sorted(got) == sorted(want), "the dataset's files changed"
    for name, expected in want.items():
        actual = got[name]
        if name.endswith("*.png"):
            assert {k: actual[k] for k in ("count", "shape", "dtype")} == {
                k: expected[k] for k in ("count", "shape", "dtype")
            }, name
            # grey levels for colour; the depth's units (mm) for depth, to 0.5 % of the scene's depth
            scale = 0.5 if expected["dtype"] == "uint8" else 2.0 + 0.005 * float(np.mean(expected["mean"]))
            for key in ("mean", "std"):
                worst = float(np.max(np.abs(np.subtract(actual[key], expected[key]))))
                assert worst <= scale, f"{name}: frame {key} moved by {worst:.3f} (allowed {scale:.3f})"
        else:
            assert actual["words"] == expected["words"] and actual["count"] == expected["count"], name
            for key in ("sum", "abs_sum", "weighted_sum"):
                assert actual[key] == pytest.approx(expected[key], rel=1e-9, abs=1e-9), f"{name}: {key}"


def assert_metrics_match(got, want, where: str = "metrics") -> None:
    """Same keys, texts, booleans and nulls; numbers within METRIC_RTOL + METRIC_ATOL."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and sorted(got) == sorted(want), f"{where}: keys changed"
        for key in want:
            assert_metrics_match(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: length changed"
        for index, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_metrics_match(g, w, f"{where}[{index}]")
    elif isinstance(want, bool) or want is None or isinstance(want, str):
        assert got == want, f"{where}: {got!r} != {want!r}"
    else:
        assert isinstance(got, (int, float)) and not isinstance(got, bool), f"{where}: {got!r} is not a number"
        assert abs(got - want) <= METRIC_ATOL + METRIC_RTOL * abs(want), f"{where}: {got} vs golden {want}"


def _cli(*args: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "skytwin.app.cli", *args], capture_output=True, text=True, timeout=900)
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
    _cli(
        "generate",
        "--scenario",
        str(legacy_scenario("default", tmp_path)),
        "--out",
        str(out),
        "--duration",
        "6",
        "--seed",
        "1000",
        "--no-progress",
    )
    got = dataset_fingerprint(out)
    assert_dataset_matches(got, _golden("generate_6s.json", got))


def test_run_20s_metrics(run_out: Path) -> None:
    metrics = json.loads((run_out / "metrics.json").read_text())
    assert [f[:3] for f in metrics["scenario"]["faults"]] == [[8.0, 14.0, "step"]]  # the fault path ran
    metrics.pop("timing", None)
    assert_metrics_match(metrics, _golden("run_20s_metrics.json", metrics))


def test_twin_fuse(run_out: Path, tmp_path: Path) -> None:
    out = tmp_path / "twin" / "gps_vo_imu_twin.txt"
    _cli(
        "twin-fuse",
        "--dataset",
        str(run_out / "dataset"),
        "--measurement",
        str(run_out / "trajectories" / "gps_vo_imu_naive.txt"),
        "--out",
        str(out),
    )
    rows = np.loadtxt(out)
    want = np.array(_golden("twin_fuse.json", {"trajectory": rows[:, :4].round(4).tolist()})["trajectory"])
    assert abs(len(rows) - len(want)) <= 3, f"{len(rows)} poses vs golden {len(want)}"
    positions = np.column_stack([np.interp(want[:, 0], rows[:, 0], rows[:, k]) for k in (1, 2, 3)])
    rms = float(np.sqrt(np.mean(np.sum((positions - want[:, 1:4]) ** 2, axis=1))))
    assert rms <= TWIN_FUSE_RMS_M, f"twin-fuse trajectory moved {rms:.3f} m RMS from the golden"
    decisions = (out.parent / "gps_vo_imu_twin.decisions.csv").read_text().splitlines()[1:]
    assert len(decisions) == len(rows) and all(line.split(",")[1] for line in decisions)
