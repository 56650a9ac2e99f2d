"""The import rules of the layout (docs/DESIGN.md, "Layout"), checked on the source with `ast`.

- the estimators (vio/, fusion/) never import the simulator (scene/, vehicle/, render/), the twin or the app;
- skytwin/core imports no stage;
- twin_link/ is transport: it knows the `Predictor` interface, never the dynamics twin, the vehicle or MuJoCo;
- nothing imports skytwin.app but skytwin.app itself (the console entry point is `skytwin.app.cli:main`);
- benchmarks use only public library APIs: no skytwin.app, no private (`_name`) imports, no monkeypatching.
The checker checks itself on a forbidden import written to a temporary tree.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("scene", "render", "vehicle", "vio", "fusion", "twin", "twin_link", "io", "eval", "flight", "batch",
          "study", "app")
#: folder (relative to the root) → import prefixes it must never use
RULES: dict[str, tuple[str, ...]] = {
    "vio": ("skytwin.scene", "skytwin.vehicle", "skytwin.render", "skytwin.twin.", "skytwin.twin", "skytwin.app",
            "skytwin.flight", "mujoco", "pyrender"),
    "fusion": ("skytwin.scene", "skytwin.vehicle", "skytwin.render", "skytwin.twin", "skytwin.app",
               "skytwin.flight", "mujoco", "pyrender"),
    "skytwin/core": tuple(f"skytwin.{s}" for s in STAGES),
    "twin_link": ("skytwin.twin", "skytwin.vehicle", "skytwin.scene", "skytwin.render", "skytwin.app",
                  "skytwin.flight", "mujoco"),
}
NO_APP = ("skytwin", "scene", "render", "vehicle", "vio", "fusion", "twin", "twin_link", "benchmarks")


def imported_modules(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, module, names) for every import in `path` (function-level imports included)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, alias.name, []) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module, [alias.name for alias in node.names]))
    return out


def _forbidden(module: str, prefixes: tuple[str, ...]) -> bool:
    # "skytwin.twin" must not match "skytwin.twin_link"
    return any(module == p or module.startswith(p.rstrip(".") + ".") for p in prefixes)


def violations(root: Path) -> list[str]:
    """Every broken rule under `root`, as 'file:line: message'."""
    found = []
    for folder, prefixes in RULES.items():
        for path in sorted((root / folder).rglob("*.py")):
            for line, module, _names in imported_modules(path):
                if _forbidden(module, prefixes):
                    found.append(f"{path.relative_to(root)}:{line}: {folder}/ imports {module}")
    for folder in NO_APP:
        for path in sorted((root / folder).rglob("*.py")):
            if path.is_relative_to(root / "skytwin" / "app"):
                continue
            for line, module, names in imported_modules(path):
                if _forbidden(module, ("skytwin.app",)):
                    found.append(f"{path.relative_to(root)}:{line}: imports {module} (only the CLI may)")
                if folder == "benchmarks" and module.startswith("skytwin"):
                    found.extend(f"{path.relative_to(root)}:{line}: private {module}.{n}" for n in names
                                 if n.startswith("_"))
    for path in sorted((root / "benchmarks").rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if "monkeypatch" in text or "setattr(" in text:
            found.append(f"{path.relative_to(root)}: patches library code instead of using its API")
    return found


def test_the_tree_keeps_the_import_rules() -> None:
    assert violations(ROOT) == []


@pytest.mark.parametrize(("folder", "line"), [
    ("vio", "from skytwin.vehicle.sim import QuadrotorSim"),
    ("fusion", "import skytwin.scene.layout"),
    ("skytwin/core", "from skytwin.io.trajectory import read_tum"),
    ("twin_link", "from skytwin.twin.predictor import MujocoTwinPredictor"),
    ("render", "from skytwin.app.cli import main"),
    ("benchmarks", "from skytwin.flight.rig import _timed"),
])
def test_the_checker_catches_a_forbidden_import(tmp_path: Path, folder: str, line: str) -> None:
    target = tmp_path / folder / "bad.py"
    target.parent.mkdir(parents=True)
    target.write_text(f"def f():\n    {line}\n")
    assert len(violations(tmp_path)) == 1, violations(tmp_path)


def test_twin_is_not_twin_link() -> None:
    assert not _forbidden("skytwin.twin_link.codec", ("skytwin.twin",))
    assert _forbidden("skytwin.twin.loop", ("skytwin.twin",))
