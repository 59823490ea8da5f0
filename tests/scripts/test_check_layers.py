"""scripts/check_layers.py: the tree has no upward import and no import cycle; made-up violations are caught."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "check_layers.py"
_spec = importlib.util.spec_from_file_location("check_layers", _SCRIPT)
check_layers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check_layers)


def test_the_package_has_no_upward_import_and_no_cycle():
    upward, cycles, n = check_layers.check()
    assert n > 100  # it did read the package
    assert upward == [] and cycles == []


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    pkg = tmp_path / "nsman"
    for rel, text in {"__init__.py": "", **files}.items():
        p = pkg / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return pkg


def test_upward_imports_are_found_also_inside_functions(tmp_path):
    pkg = _package(tmp_path, {
        "checkpoint.py": "",
        "dsl/__init__.py": "",
        "dsl/executor.py": "from nsman.scene.graph import SceneGraph\nfrom nsman import checkpoint\n",
        "dsl/neural.py": "def f():\n    from nsman.models.grounders import G\n",
        "scene/__init__.py": "", "scene/graph.py": "",
        "models/__init__.py": "", "models/grounders.py": "from ..dsl import executor\n",
    })
    upward, cycles, _ = check_layers.check(pkg)
    assert len(upward) == 1 and "nsman/dsl/neural.py:2: dsl imports nsman.models.grounders" in upward[0]
    assert cycles == []


def test_cycles_within_a_layer_are_found(tmp_path):
    pkg = _package(tmp_path, {
        "world/__init__.py": "",
        "world/card.py": "from nsman.world.dataset import VERSION\n",
        "world/dataset.py": "def write():\n    from nsman.world.card import write_card\n",
    })
    upward, cycles, _ = check_layers.check(pkg)
    assert upward == [] and cycles == ["nsman.world.card <-> nsman.world.dataset"]


def test_a_package_outside_the_layers_is_an_error(tmp_path):
    pkg = _package(tmp_path, {"utils/__init__.py": "", "utils/misc.py": "x = 1\n"})
    try:
        check_layers.check(pkg)
    except ValueError as e:
        assert "nsman.utils: not a layer" in str(e)
    else:
        raise AssertionError("an unknown package must be reported")
