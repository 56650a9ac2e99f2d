"""`generate_batch` on local processes: outputs and manifest, determinism, resume, retries, adoption."""

import json
import shutil
import subprocess
import sys

import pytest
import yaml
from batch_helpers import assert_same_tree, sequence_folders, write_spec

from skytwin.batch.checksums import verify_checksums
from skytwin.batch.runner import generate_batch
from skytwin.core.errors import BatchError
from skytwin.core.scenario import Scenario

NAMES = ["seq_00000", "seq_00001"]


def _manifest(out):
    return json.loads((out / "manifest.json").read_text())


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """Two 1.5-s camera sequences, every knob on, 2 local worker processes (written once per module)."""
    root = tmp_path_factory.mktemp("batch")
    spec = write_spec(root)
    result = generate_batch(spec, root / "a", workers=2, progress=False)
    return root, spec, result


def test_one_dataset_folder_per_sequence_and_a_manifest(first_run):
    root, _, result = first_run
    out = root / "a"
    assert sorted(result.generated) == NAMES and not result.failed and not result.skipped
    assert sequence_folders(out) == NAMES and not (out / ".work").exists()
    manifest = _manifest(out)
    assert manifest["format"] == "skytwin-batch/1" and manifest["spec"]["count"] == 2
    assert manifest["runs"][-1]["generated"] == 2 and manifest["runs"][-1]["completed"] is True
    for i, name in enumerate(NAMES):
        record = manifest["sequences"][name]
        assert record["status"] == "finished" and record["seed"] == 1000 + i and record["duration_s"] == 1.5
        assert record["timing"]["attempts"] == 1 and record["timing"]["wall_s"] > 0
        verify_checksums(out / name, record["checksum"])
        folder = out / name
        assert len(list((folder / "mav0" / "cam0" / "data").glob("*.png"))) == 31  # 1.5 s at 20 Hz, t = 0 too
        scenario = Scenario.model_validate(yaml.safe_load((folder / "truth" / "scenario.yaml").read_text()))
        assert scenario.model_dump(mode="json") == record["plan"]["scenario"]
        variation = yaml.safe_load((folder / "truth" / "variation.yaml").read_text())
        assert variation["knobs"] == record["plan"]["knobs"] and variation["scene"] == record["plan"]["scene"]
        assert set(variation["knobs"]) == {"time_of_day", "layout", "appearance", "wind", "vehicle", "gps", "imu",
                                           "camera", "trajectory"}
    a, b = (manifest["sequences"][n]["plan"] for n in NAMES)
    assert a["scene"]["sun_azimuth_deg"] != b["scene"]["sun_azimuth_deg"]
    assert a["scenario"]["wind"] != b["scenario"]["wind"]


def test_same_spec_and_seed_give_identical_bytes(first_run):
    root, spec, _ = first_run
    generate_batch(spec, root / "b", workers=1, progress=False)  # another worker count, same bytes
    ma, mb = _manifest(root / "a"), _manifest(root / "b")
    for name in NAMES:
        assert ma["sequences"][name]["plan"] == mb["sequences"][name]["plan"]
        assert ma["sequences"][name]["checksum"] == mb["sequences"][name]["checksum"]
        assert_same_tree(root / "a" / name, root / "b" / name)


def test_rerun_skips_finished_verifies_and_never_overwrites(first_run):
    root, spec, _ = first_run
    out = root / "c"
    shutil.copytree(root / "a", out)
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.parent != out}
    again = generate_batch(spec, out, progress=False)
    assert again.generated == [] and sorted(again.skipped) == NAMES
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # nothing rewritten
    tampered = out / "seq_00001" / "mav0" / "imu0" / "data.csv"
    original = tampered.read_bytes()
    tampered.write_bytes(original + b"0,0,0,0,0,0,0\n")
    with pytest.raises(BatchError, match="mav0/imu0/data.csv"):
        generate_batch(spec, out, progress=False)
    assert tampered.read_bytes().endswith(b"0,0,0,0,0,0,0\n")  # refused, not repaired behind the user's back
    tampered.write_bytes(original)
    grown = generate_batch(write_spec(root, count=3), out, workers=1, progress=False)  # count grows: only the new one
    assert grown.generated == ["seq_00002"] and sorted(grown.skipped) == NAMES
    with pytest.raises(BatchError, match="different plan"):
        changed = write_spec(root, variation={**yaml.safe_load(spec.read_text())["variation"], "wind": {
            "mean_speed_m_s": [6.0, 7.0]}})
        generate_batch(changed, out, progress=False)


def test_failed_sequence_is_retried_reported_and_leaves_nothing_finished_looking(tmp_path):
    spec = write_spec(tmp_path, camera=False, count=3, duration_s=2.0)
    out = tmp_path / "out"
    # seq 1 fails once (then succeeds on its retry); seq 2 fails on every attempt
    result = generate_batch(spec, out, workers=2, progress=False, fail_attempts={1: 1, 2: 99})
    assert sorted(result.generated) == ["seq_00000", "seq_00001"] and result.retried == 2
    assert list(result.failed) == ["seq_00002"] and "deliberate failure" in result.failed["seq_00002"]
    assert "FAILED seq_00002" in result.summary()
    assert sequence_folders(out) == ["seq_00000", "seq_00001"] and not (out / ".work").exists()
    manifest = _manifest(out)
    assert manifest["sequences"]["seq_00001"]["timing"]["attempts"] == 2
    assert manifest["sequences"]["seq_00002"]["status"] == "failed"
    assert manifest["sequences"]["seq_00002"]["attempts"] == 2
    retry = generate_batch(spec, out, workers=2, progress=False)  # a plain rerun generates the failed one only
    assert retry.generated == ["seq_00002"] and sorted(retry.skipped) == ["seq_00000", "seq_00001"]
    assert _manifest(out)["sequences"]["seq_00002"]["status"] == "finished"

    # the driver died after a worker committed seq 0 but before the manifest said so: adopted, not regenerated
    manifest = _manifest(out)
    del manifest["sequences"]["seq_00000"]
    # ... and seq 1's folder is damaged and unrecorded: moved aside (never deleted) and generated again
    del manifest["sequences"]["seq_00001"]
    (out / "manifest.json").write_text(json.dumps(manifest))
    (out / "seq_00001" / "truth" / "params.yaml").write_text("damaged\n")
    resumed = generate_batch(spec, out, workers=1, progress=False)
    assert resumed.generated == ["seq_00001"] and sorted(resumed.skipped) == ["seq_00000", "seq_00002"]
    assert (out / ".stale" / "seq_00001.0" / "truth" / "params.yaml").read_text() == "damaged\n"
    verify_checksums(out / "seq_00001", _manifest(out)["sequences"]["seq_00001"]["checksum"])


def test_cli_bad_spec_exit_code_and_message(tmp_path):
    bad = write_spec(tmp_path, variation={"gps": {"num_satellites": [2, 50]}})
    run = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "generate-batch", str(bad), "--out",
                          str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert "variation.gps.num_satellites" in run.stderr and "[2, 50]" in run.stderr
    assert not (tmp_path / "out").exists()
