"""Study spec: scenarios × seeds × options, and the cells it plans.

    name: paper-quick
    scenarios: [paper, default]        # shipped names or YAML paths (relative to the spec), or
                                       # {label: gate-999, scenario: paper, options: {...}}
    seeds: ["1000-1004"]               # integers or "A-B" ranges (skytwin.study.seeds)
    options:                           # for every scenario; a scenario's own options win
      twin_ekf.gate_p: 0.999           # a dotted path into the scenario (skytwin.core.scenario.Scenario)
      dataset: none                    # or one of `skytwin run`'s flags: duration, measurement, dataset
    max_attempts: 2

Every override is validated by the scenario's pydantic model (`twin_ekf.*` by TwinEkfOptions, and `vio.*`,
`pose_graph.*`, `gps_imu.*` by their estimators' options) when the cells are planned, so a bad value fails
before anything runs, with a ConfigError naming the field path.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field, ValidationError

from skytwin.core.config import StrictModel, load_yaml, resolve_shipped, shipped_names, validate
from skytwin.core.errors import ConfigError
from skytwin.core.scenario import Scenario, load_scenario
from skytwin.study.seeds import parse_seeds

#: option keys that are `skytwin run` flags, not scenario fields
RUN_FLAGS = ("duration", "measurement", "dataset")
LABEL_PATTERN = r"^[A-Za-z0-9_.-]+$"


class ScenarioEntry(StrictModel):
    """One scenario of the study: a shipped name or a YAML path, its label (default: the name) and options."""

    scenario: str = Field(min_length=1)
    label: str | None = Field(None, min_length=1, max_length=64, pattern=LABEL_PATTERN)
    options: dict[str, Any] = Field(default_factory=dict)


class StudySpec(StrictModel):
    """A study: each scenario × each seed is one cell; a failed cell is tried up to `max_attempts` times;
    `cell_timeout_s` bounds one attempt's wall time (None = no bound)."""

    name: str = Field(min_length=1, max_length=64, pattern=LABEL_PATTERN)
    description: str = ""
    scenarios: list[str | ScenarioEntry] = Field(min_length=1)
    seeds: int | str | list[int | str]
    options: dict[str, Any] = Field(default_factory=dict)
    max_attempts: int = Field(2, ge=1, le=10)
    cell_timeout_s: float | None = Field(None, gt=0.0)


class RunFlags(StrictModel):
    """`skytwin run` flags of a cell (None = run's default)."""

    duration: float | None = Field(None, gt=0.0, le=86400.0)
    measurement: Literal["gps_vo_imu_naive", "gps_vo_imu", "gps_fixes"] | None = None
    dataset: Literal["png", "none"] | None = None

    def argv(self) -> list[str]:
        out: list[str] = []
        if self.duration is not None:
            out += ["--duration", f"{self.duration:g}"]
        if self.measurement is not None:
            out += ["--measurement", self.measurement]
        if self.dataset is not None:
            out += ["--dataset", self.dataset]
        return out


class CellPlan(BaseModel):
    """One cell: `label`/seed_N, the scenario after overrides (a JSON dump) and the run flags."""

    label: str
    seed: int
    scenario: dict[str, Any]
    flags: RunFlags

    @property
    def name(self) -> str:
        return f"{self.label}/seed_{self.seed}"

    def digest(self) -> str:
        """A hash of what the cell runs, so a resumed study can tell a cell planned differently."""
        text = json.dumps(self.model_dump(mode="json"), sort_keys=True)
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def study_spec_names() -> list[str]:
    """The study specs shipped in skytwin.assets/studies."""
    return shipped_names("studies")


def resolve_study_path(name_or_path: str | Path) -> Path:
    """A YAML path as given, or a shipped study spec by name (`smoke`)."""
    return resolve_shipped(name_or_path, "studies", "study spec")[0]


def load_study_spec(name_or_path: str | Path) -> tuple[StudySpec, Path, str]:
    """Validate a study spec YAML; returns the spec, the folder relative paths start from, and its source name."""
    path = resolve_study_path(name_or_path)
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return validate(StudySpec, data, str(path)), path.parent.absolute(), str(path)


def _entries(spec: StudySpec) -> list[ScenarioEntry]:
    entries = [ScenarioEntry(scenario=e) if isinstance(e, str) else e for e in spec.scenarios]
    labels = [e.label or Path(e.scenario).stem for e in entries]
    for label in labels:
        if labels.count(label) > 1:
            raise ConfigError(f"scenarios: label {label!r} appears twice; give each entry its own `label`")
    return [e.model_copy(update={"label": label}) for e, label in zip(entries, labels, strict=True)]


def set_dotted(data: dict[str, Any], path: str, value: Any, source: str) -> None:
    """Set `data[a][b][c] = value` for path "a.b.c"; ConfigError when a step is not a mapping."""
    keys = path.split(".")
    if not all(keys):
        raise ConfigError(f"{source}: option {path!r} is not a dotted field path")
    node = data
    for i, key in enumerate(keys[:-1]):
        child = node.setdefault(key, {})
        if not isinstance(child, dict):
            raise ConfigError(f"{source}: option {path!r}: {'.'.join(keys[: i + 1])} is "
                              f"{type(child).__name__} {child!r}, not a section")
        node = child
    node[keys[-1]] = value


def _check_twin_ekf(scenario: Scenario, source: str) -> None:
    from skytwin.fusion.twin_ekf import TwinEkfOptions

    try:
        TwinEkfOptions.model_validate(scenario.twin_ekf)
    except ValidationError as error:
        lines = [f"{source}: invalid configuration"]
        for item in error.errors():
            path = ".".join(["twin_ekf", *(str(p) for p in item["loc"])])
            lines.append(f"  {path}: {item['msg']} (got {item.get('input')!r})")
        raise ConfigError("\n".join(lines)) from None


def apply_options(base: Scenario, options: dict[str, Any], source: str) -> tuple[Scenario, RunFlags]:
    """The scenario with the dotted overrides applied, and the run flags; ConfigError naming the field path."""
    data = base.model_dump(mode="json")
    flags = {k: options[k] for k in RUN_FLAGS if k in options}
    for path, value in options.items():
        if path not in RUN_FLAGS:
            set_dotted(data, path, value, source)
    scenario = validate(Scenario, data, source)
    _check_twin_ekf(scenario, source)
    from skytwin.flight.closed_loop import check_estimator_options

    try:  # the vio, pose_graph and gps_imu sections, as `skytwin run` checks them before flying
        check_estimator_options(scenario)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    return scenario, validate(RunFlags, flags, f"{source} (run flags)")


def plan_cells(spec: StudySpec, base_dir: Path) -> list[CellPlan]:
    """Every cell of the study, scenario by scenario, seeds ascending (validates every override)."""
    seeds = parse_seeds(spec.seeds, "seeds")
    cells: list[CellPlan] = []
    for entry in _entries(spec):
        name = entry.scenario
        if name.endswith((".yaml", ".yml")) and not Path(name).is_absolute():
            name = str(base_dir / name)
        base = load_scenario(name)
        options = {**spec.options, **entry.options}
        scenario, flags = apply_options(base, options, f"scenario {entry.label!r} options")
        for seed in seeds:
            seeded = scenario.with_overrides(seed=seed)
            cells.append(CellPlan(label=entry.label, seed=seed, scenario=seeded.model_dump(mode="json"),
                                  flags=flags))
    return cells
