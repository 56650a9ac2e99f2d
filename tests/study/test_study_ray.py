"""`skytwin study smoke` on a real loopback Ray cluster and on local processes: the same aggregates.

Heavy (two smoke studies, about 5 min on 2 cores): `pytest -m heavy tests/study/test_study_ray.py`.
"""

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("ray", reason="ray is not installed (pip install 'skytwin[ray]'; it is in the dev extra)")

from skytwin.batch.ray_cluster import LoopbackRayCluster  # noqa: E402


@pytest.mark.heavy
def test_same_aggregates_on_ray_and_local(tmp_path) -> None:
    results = {}
    with LoopbackRayCluster(num_cpus=2) as cluster:
        env = {**os.environ, **cluster.env}
        ray = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "study", "smoke", "--out", str(tmp_path / "ray"),
                              "--executor", "ray", "--address", cluster.address, "--no-progress"],
                             capture_output=True, text=True, timeout=900, env=env)
    assert ray.returncode == 0, ray.stderr[-3000:]
    local = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "study", "smoke", "--out", str(tmp_path / "local"),
                            "--no-progress"], capture_output=True, text=True, timeout=900)
    assert local.returncode == 0, local.stderr[-3000:]
    for name in ("ray", "local"):
        results[name] = json.loads((tmp_path / name / "study.json").read_text())
    manifest = json.loads((tmp_path / "ray" / "manifest.json").read_text())
    assert manifest["runs"][-1]["executor"] == "ray"
    assert results["ray"]["aggregates"] == results["local"]["aggregates"]
    assert results["ray"]["paired"] == results["local"]["paired"]
