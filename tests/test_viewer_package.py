"""The shape of the fel.viewer package: its layers, its public names, its lazy loading."""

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
    "shared_assets": 1,
    "run_folder": 1,
    "scene": 2,
    "animation": 3,
    "html": 4,
    "server": 4,
    "live": 5,
    "command": 6,
}
# the lower layers of fel; never experiment, walker, runner or cli
ALLOWED_FEL = {"fel.errors", "fel.model.robot", "fel.model.urdf", "fel.model.coordinates"}
# Module and function sizes: tests/test_code_size.py (the whole package); the layers of fel: tests/test_layers.py.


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


def test_public_names_resolve():
    for name in fel.viewer.__all__:
        assert getattr(fel.viewer, name) is not None
    namespace = {}
    exec("from fel.viewer import *", namespace)
    assert set(fel.viewer.__all__) <= set(namespace)
    assert issubclass(fel.viewer.PortBusyError, fel.viewer.ViewerError)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = fel.viewer.nothing


def test_type_checkers_see_the_lazy_names():
    """The ``if TYPE_CHECKING:`` imports of __init__ name the same modules as its lazy _EXPORTS."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and ast.unparse(n.test) == "TYPE_CHECKING")
    declared = {}
    for node in block.body:
        assert isinstance(node, ast.ImportFrom) and node.module.startswith("fel.viewer.")
        for alias in node.names:
            assert alias.asname == alias.name, f"{alias.name}: re-export it as '{alias.name} as {alias.name}'"
            declared[alias.name] = node.module.removeprefix("fel.viewer.")
    assert declared == fel.viewer._EXPORTS  # noqa: SLF001 - the lazy export table is the point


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
