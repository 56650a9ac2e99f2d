"""Table-driven, seeded fuzz of the readers: damaged CSV/YAML files of a small dataset through `vio`, `fuse`
(every mode) and `eval`, called in-process through the CLI's `main`.

Every case must end in exit 0 with any dropped rows counted in a warning naming the file, or exit 2 with
one error line naming the file. Exit 1 (an exception escaping `main`), a traceback, or exit 0 after the
damage went unmentioned fails. The default run takes every third case of the IMU/GPS table plus a few
camera cases (≤ 60 in all); the full table is under `-m heavy`.
"""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from skytwin.app import cli
from skytwin.core.measurements import PoseEstimate
from skytwin.io.trajectory import write_tum_estimates
from skytwin.io.truth import TruthReader

MUTATIONS = ("truncate", "nan", "inf", "text", "shuffle", "duplicate", "non_utf8")
#: a truncation that keeps at least this share of the bytes may go unmentioned (a shorter, still whole file)
HARMLESS_TRUNCATION = 0.9


# ---- damage ------------------------------------------------------------------------------------------------------
def _data_lines(lines: list[bytes]) -> list[int]:
    return [i for i, line in enumerate(lines) if line.strip() and not line.lstrip().startswith((b"#", b"%"))]


def _replace_cell(line: bytes, rng: np.random.Generator, new: bytes, yaml: bool) -> bytes:
    if yaml:
        if b":" not in line:
            return line.rstrip(b"\n") + b" " + new + b"\n"
        key, _value = line.split(b":", 1)
        return key + b": " + new + b"\n"
    sep = b"," if b"," in line else b" "
    cells = line.rstrip(b"\n").split(sep)
    k = int(rng.integers(1, len(cells))) if len(cells) > 1 else 0
    cells[k] = new
    return sep.join(cells) + b"\n"


def damage(path: Path, mutation: str, rng: np.random.Generator) -> bool:
    """Damage `path` in place; True if the result must be mentioned (a warning or an error naming it)."""
    data = path.read_bytes()
    yaml = path.suffix == ".yaml"
    lines = data.splitlines(keepends=True)
    rows = _data_lines(lines)
    if mutation == "truncate":
        cut = int(rng.integers(1, max(2, len(data))))
        path.write_bytes(data[:cut])
        return cut < HARMLESS_TRUNCATION * len(data)
    if mutation == "non_utf8":
        at = int(rng.integers(0, max(1, len(data))))
        path.write_bytes(data[:at] + b"\xe9\xff\xfe" + data[at:])
        return True
    if not rows:
        return False
    if mutation in ("nan", "inf", "text"):
        new = {"nan": b".nan" if yaml else b"nan", "inf": b".inf" if yaml else b"inf", "text": b"abc"}[mutation]
        k = int(rng.choice(rows))
        lines[k] = _replace_cell(lines[k], rng, new, yaml)
        path.write_bytes(b"".join(lines))
        # a YAML value may be one nobody reads (a comment key); NaN/inf in a .cov.csv means "no covariance"
        return not yaml and not (path.name.endswith(".cov.csv") and mutation != "text")
    if mutation == "shuffle":
        order = list(rows)
        rng.shuffle(order)
        for slot, k in zip(rows, order, strict=True):
            lines[slot] = data.splitlines(keepends=True)[k]
        path.write_bytes(b"".join(lines))
        return not yaml and order != rows
    if mutation == "duplicate":
        k = int(rng.choice(rows))
        lines.insert(k + 1, lines[k] if lines[k].endswith(b"\n") else lines[k] + b"\n")
        if not lines[k].endswith(b"\n"):
            lines[k] += b"\n"
        path.write_bytes(b"".join(lines))
        return not yaml
    raise AssertionError(mutation)


# ---- the table ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    verb: str  #: fuse_<mode>, eval or vio
    target: str  #: the file damaged, relative to the case folder
    mutation: str
    seed: int

    @property
    def id(self) -> str:
        return f"{self.verb}-{self.target.replace('/', '.')}-{self.mutation}-{self.seed}"


DATASET_FILES = {
    "imu": "ds/mav0/imu0/data.csv", "gps": "ds/mav0/gps0/data.csv", "imu_yaml": "ds/mav0/imu0/sensor.yaml",
    "gps_yaml": "ds/mav0/gps0/sensor.yaml", "truth": "ds/mav0/state_groundtruth_estimate0/data.csv",
    "faults": "ds/mav0/gps0/faults.csv", "scenario": "ds/truth/scenario.yaml", "cam": "ds/mav0/cam0/data.csv",
    "cam_yaml": "ds/mav0/cam0/sensor.yaml", "traj": "traj.txt", "traj_cov": "traj.cov.csv",
}
TARGETS = {
    "fuse_gps_imu": ("imu", "gps", "imu_yaml", "gps_yaml"),
    **{f"fuse_{mode}": ("traj", "traj_cov", "gps", "gps_yaml") for mode in ("vo_imu", "gps_vo_imu",
                                                                             "gps_vo_imu_naive")},
    "eval": ("truth", "faults", "scenario", "traj", "traj_cov"),
    "vio": ("cam", "imu", "imu_yaml", "cam_yaml"),
}


def _table() -> tuple[list, list]:
    fast, heavy = [], []
    index = 0
    for verb, targets in TARGETS.items():
        for target in targets:
            for mutation in MUTATIONS:
                case = Case(verb, DATASET_FILES[target], mutation, seed=1000 + index)
                if verb == "vio":
                    chosen = (target, mutation) in (("cam", "shuffle"), ("imu", "nan"), ("imu_yaml", "text"),
                                                    ("cam", "truncate"))
                else:
                    chosen = index % 3 == 0
                (fast if chosen else heavy).append(pytest.param(case, id=case.id))
                index += 1
    return fast, [pytest.param(*p.values, id=p.id, marks=pytest.mark.heavy) for p in heavy]


FAST_CASES, HEAVY_CASES = _table()


def test_the_default_run_stays_small():
    assert 0 < len(FAST_CASES) <= 60 and len(HEAVY_CASES) > len(FAST_CASES)
    verbs = {p.values[0].verb for p in FAST_CASES}
    assert verbs == set(TARGETS), "every verb and fuse mode gets a case in the default run"
    assert {p.values[0].mutation for p in FAST_CASES} == set(MUTATIONS)


# ---- data --------------------------------------------------------------------------------------------------------
def _vio_like(dataset: Path, out: Path) -> Path:
    """A VIO-like trajectory from the truth: 10 Hz body poses with a 0.05 m / 0.01 rad covariance."""
    gt = TruthReader(dataset).groundtruth()
    cov = np.diag([0.0025] * 3 + [1e-4] * 3)
    estimates = [PoseEstimate(float(gt.t[k]), gt.position_world[k], gt.quat_wxyz[k], cov)
                 for k in range(0, len(gt.t), 20)]
    write_tum_estimates(out, estimates)
    return out


@pytest.fixture(scope="module")
def nocam_base(tmp_path_factory) -> Path:
    """12 s of the default scenario, IMU/GPS only, seed 5, plus a VIO-like trajectory."""
    from skytwin.flight.generate import generate

    base = tmp_path_factory.mktemp("fuzz") / "nocam"
    base.mkdir()
    generate("default", base / "ds", duration_s=12.0, seed=5, camera=False, progress=False)
    _vio_like(base / "ds", base / "traj.txt")
    return base


@pytest.fixture(scope="module")
def camera_base(tmp_path_factory) -> Path:
    """3 s of the default scenario with the camera, seed 6 (for `vio`)."""
    from skytwin.flight.generate import generate

    base = tmp_path_factory.mktemp("fuzz") / "camera"
    base.mkdir()
    generate("default", base / "ds", duration_s=3.0, seed=6, progress=False)
    return base


def _argv(case: Case, work: Path) -> list[str]:
    ds, traj = str(work / "ds"), str(work / "traj.txt")
    if case.verb == "eval":
        return ["eval", ds, traj, "--out", str(work / "metrics.json"), "--frame", "traj=enu"]
    if case.verb == "vio":
        return ["vio", ds, "--out", str(work / "vio.txt"), "--no-progress"]
    mode = case.verb.removeprefix("fuse_")
    extra = [] if mode == "gps_imu" else ["--vio", traj]
    return ["fuse", "--mode", mode, *extra, "--out", str(work / "out.txt"), ds]


def run_case(case: Case, base: Path, work: Path, capsys, caplog) -> None:
    shutil.copytree(base, work)
    target = work / case.target
    must_mention = damage(target, case.mutation, np.random.default_rng(case.seed))
    capsys.readouterr()
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        rc = cli.main(_argv(case, work))  # an exception here is the "exit 1 / traceback" failure
    err = capsys.readouterr().err
    said = err + "\n".join(r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING)
    assert "Traceback" not in err
    assert rc in (0, 2), f"exit {rc}: {err}"
    if rc == 2:
        errors = [line for line in err.splitlines() if ": error: " in line]
        assert len(errors) == 1 and err.strip() == errors[0], f"not one error line: {err!r}"
        assert target.name in errors[0], f"the error does not name {target.name}: {errors[0]}"
    elif must_mention:
        assert target.name in said and any(word in said for word in ("skipped", "missing", "duplicate", "defaults")), \
            f"exit 0 but the damage to {target} went unmentioned; log: {said!r}"


@pytest.mark.parametrize("case", FAST_CASES + HEAVY_CASES)
def test_damaged_input_ends_cleanly(case: Case, request, tmp_path, capsys, caplog):
    base = request.getfixturevalue("camera_base" if case.verb == "vio" else "nocam_base")
    run_case(case, base, tmp_path / "case", capsys, caplog)
