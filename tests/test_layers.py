"""The package's layers depend only downward: sim -> perception -> learning -> behavior -> tasks
-> apps.

Every ``odin_mj`` import in every module (top-level and inside functions) is read from the
source with ``ast``; a module may import its own layer and those below it, never one above.
Behaviors, coordinators and the detector/sonar codification import no MuJoCo, so they can be
tested without a simulator.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "odin_mj"
LAYERS = ("sim", "perception", "learning", "behavior", "tasks", "apps", "cli")
#: Top-level modules and the layer they stand at: ``odin_mj.suite`` re-exports the tasks'
#: dm_control suite (as ``dm_control.suite`` does); ``__init__`` only names entry points.
TOP_LEVEL = {"__init__": LAYERS.index("tasks"), "suite": LAYERS.index("tasks")}
MUJOCO_FREE = (
    "learning",
    "behavior",
    "perception/camera.py",
    "perception/tracker.py",
    "perception/sonar.py",
)


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _layer_of_file(path: Path) -> int:
    rel = path.relative_to(PACKAGE)
    if len(rel.parts) == 1:
        return TOP_LEVEL[rel.stem]
    return LAYERS.index(rel.parts[0])


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
            if node.module == "odin_mj":
                names += [f"odin_mj.{a.name}" for a in node.names]
    return names


def _layer_of_module(name: str) -> int | None:
    parts = name.split(".")
    if parts[0] != "odin_mj" or len(parts) == 1:
        return None
    if parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return TOP_LEVEL.get(parts[1])


def test_every_module_belongs_to_a_layer():
    for path in _modules():
        _layer_of_file(path)  # KeyError / ValueError: a module outside the layers


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down(path):
    own = _layer_of_file(path)
    upward = [
        name
        for name in _imports(path)
        if (layer := _layer_of_module(name)) is not None and layer > own
    ]
    assert not upward, f"{path.relative_to(PACKAGE)} imports up a layer: {upward}"


def test_behaviors_and_codification_import_no_mujoco():
    paths = []
    for entry in MUJOCO_FREE:
        target = PACKAGE / entry
        paths += sorted(target.rglob("*.py")) if target.is_dir() else [target]
    for path in paths:
        heavy = [n for n in _imports(path) if n.split(".")[0] in ("mujoco", "dm_control")]
        heavy += [n for n in _imports(path) if n.startswith("odin_mj.sim.physics")]
        assert not heavy, f"{path.relative_to(PACKAGE)} imports {heavy}"


def test_the_checker_sees_an_upward_import(tmp_path):
    """The rule has teeth: a behavior module importing the tasks layer is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from odin_mj.tasks.mission import MissionConfig\n")
    assert _layer_of_module(_imports(bad)[0]) == LAYERS.index("tasks") > LAYERS.index("behavior")
