"""`generate-batch --executor ray` on a real Ray cluster started on loopback inside the test.

The cluster (`skytwin.batch.ray_cluster.LoopbackRayCluster`) is `ray start --head
--node-ip-address=127.0.0.1 --port=<free> --num-cpus=2 --include-dashboard=false` with
RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 (Ray's single-machine switch, which keeps every socket on
127.0.0.1), in its own process group; it is stopped by signalling that group (the processes the test
started, by id) rather than `ray stop`, which would stop every Ray process on the machine.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from batch_helpers import write_spec

pytest.importorskip("ray", reason="ray is not installed (pip install 'skytwin[ray]'; it is in the dev extra)")

from skytwin.batch.ray_cluster import LoopbackRayCluster  # noqa: E402
from skytwin.batch.runner import generate_batch  # noqa: E402

LOOPBACK_HEX = {"0100007F", "00000000000000000000000001000000", "0000000000000000FFFF00000100007F"}


def _session_dir(pids: list[int]) -> Path:
    """The Ray session folder of the cluster (from its GCS server's command line)."""
    for pid in pids:
        try:
            args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for arg in args:
            if arg.startswith(b"--session-dir="):
                return Path(arg.split(b"=", 1)[1].decode())
    raise AssertionError("no Ray GCS process with --session-dir in the cluster's process group")


def _listening_addresses(pids: list[int]) -> list[str]:
    """Local addresses (hex, as /proc/net shows them) of TCP listeners and UDP sockets owned by `pids`."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    found = []
    for table, listening in (("tcp", "0A"), ("tcp6", "0A"), ("udp", None), ("udp6", None)):
        try:
            lines = Path(f"/proc/net/{table}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if cols[9] in inodes and (listening is None or cols[3] == listening):
                found.append(cols[1].split(":")[0])
    return found


@pytest.fixture(scope="module")
def ray_cluster():
    with LoopbackRayCluster(num_cpus=2) as cluster:
        yield cluster


def test_batch_through_a_loopback_ray_cluster(ray_cluster, tmp_path):
    address = ray_cluster.address
    spec = write_spec(tmp_path, count=3, duration_s=1.0)
    out = tmp_path / "ray"
    # the cluster's token; the loopback switch is left out on purpose: the CLI sets it for a loopback address
    env = {**os.environ, **{k: v for k, v in ray_cluster.env.items() if k != "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"}}
    env.pop("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", None)
    run = subprocess.run([sys.executable, "-m", "skytwin.app.cli", "generate-batch", str(spec), "--out", str(out),
                          "--executor", "ray", "--address", address, "--no-progress"],
                         capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "3 generated" in run.stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["runs"][-1]["executor"] == "ray" and manifest["runs"][-1]["address"] == address
    records = manifest["sequences"]
    assert sorted(records) == ["seq_00000", "seq_00001", "seq_00002"]
    assert {r["status"] for r in records.values()} == {"finished"}
    cluster = ray_cluster.members()
    logs = _session_dir(cluster) / "logs"
    worker_pids = {int(r["timing"]["worker"].rsplit(":", 1)[1]) for r in records.values()}
    for pid in worker_pids:  # the sequences ran in this cluster's Ray worker processes
        assert list(logs.glob(f"python-core-worker-*_{pid}.log")), (pid, sorted(p.name for p in logs.iterdir()))
    addresses = _listening_addresses(cluster + sorted(worker_pids))
    assert addresses and set(addresses) <= LOOPBACK_HEX, addresses  # every Ray socket is on loopback

    local = generate_batch(spec, tmp_path / "local", workers=2, progress=False)  # same spec, local processes
    assert sorted(local.generated) == sorted(records)
    local_records = json.loads((tmp_path / "local" / "manifest.json").read_text())["sequences"]
    for name, record in records.items():
        assert record["checksum"] == local_records[name]["checksum"], name  # identical bytes on either executor


@pytest.fixture
def clean_ray_env():
    """The executor sets the loopback switch and a token for a new local cluster: undo that afterwards."""
    keys = ("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")
    saved = {k: os.environ.pop(k) for k in keys if k in os.environ}
    yield
    for k in keys:
        os.environ.pop(k, None)
    os.environ.update(saved)


def test_new_local_ray_cluster_when_no_address(tmp_path, clean_ray_env):
    spec = write_spec(tmp_path, camera=False, count=2, duration_s=2.0)
    result = generate_batch(spec, tmp_path / "out", executor="ray", workers=2, progress=False)
    assert os.environ["RAY_AUTH_MODE"] == "token" and not (Path.home() / ".ray" / "auth_token").exists()
    assert sorted(result.generated) == ["seq_00000", "seq_00001"] and "new local cluster" in result.executor
    generate_batch(spec, tmp_path / "local", workers=1, progress=False)
    ray_records = json.loads((tmp_path / "out" / "manifest.json").read_text())["sequences"]
    local_records = json.loads((tmp_path / "local" / "manifest.json").read_text())["sequences"]
    assert {k: r["checksum"] for k, r in ray_records.items()} == {k: r["checksum"] for k, r in local_records.items()}
