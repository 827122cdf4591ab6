"""The shape of the fel.viewer package: its layers, its limits, its public names, its lazy loading."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import fel.viewer

PACKAGE = Path(fel.viewer.__file__).resolve().parent

# Each module may import only modules of a lower layer (and no layer may import the package facade, __init__).
LAYERS = {
    "errors": 0,
    "_meshcat": 0,
    "run_folder": 1,
    "scene": 2,
    "animation": 3,
    "html": 4,
    "server": 4,
    "live": 5,
    "command": 6,
}
ALLOWED_FEL = {"fel.errors", "fel.robot"}  # the lower layers of fel; never experiment, walker, runner or cli
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def _fel_imports(path: Path) -> set[str]:
    """Every absolute ``fel`` module imported anywhere in the file (inside functions too)."""
    modules = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            modules |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path.name}: relative import of {node.module}"
            modules.add(node.module)
    return {m for m in modules if m == "fel" or m.startswith("fel.")}


def test_every_module_has_a_layer():
    assert {p.stem for p in PACKAGE.glob("*.py")} - {"__init__"} == set(LAYERS)


@pytest.mark.parametrize("name", sorted(LAYERS))
def test_modules_import_only_lower_layers(name):
    for module in _fel_imports(PACKAGE / f"{name}.py"):
        if module.startswith("fel.viewer."):
            other = module.split(".")[2]
            assert LAYERS[other] < LAYERS[name], f"{name} (layer {LAYERS[name]}) imports {other} ({LAYERS[other]})"
        else:
            assert module in ALLOWED_FEL, f"{name} imports {module}"


def test_modules_and_functions_stay_small():
    for path in sorted(PACKAGE.glob("*.py")):
        text = path.read_text()
        assert text.count("\n") <= MAX_MODULE_LINES, f"{path.name} has {text.count(chr(10))} lines"
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                length = node.end_lineno - first + 1
                assert length <= MAX_FUNCTION_LINES, f"{path.name}:{node.lineno} {node.name} has {length} lines"


def test_public_names_resolve():
    for name in fel.viewer.__all__:
        assert getattr(fel.viewer, name) is not None
    namespace = {}
    exec("from fel.viewer import *", namespace)
    assert set(fel.viewer.__all__) <= set(namespace)
    assert issubclass(fel.viewer.PortBusyError, fel.viewer.ViewerError)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = fel.viewer.nothing


def test_errors_are_fel_errors():
    from fel.errors import FelError

    assert issubclass(fel.viewer.ViewerError, FelError)


def test_the_cli_parser_loads_neither_pinocchio_nor_meshcat():
    code = (
        "import sys, fel.cli, fel.viewer\n"
        "fel.cli._parser()\n"
        "print(sorted(m for m in ('pinocchio', 'meshcat') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
