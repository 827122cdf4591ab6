"""Size limits for the whole fel package: no module over 400 lines, no function (or method) over 80 lines, and at most
8 modules directly in ``fel/`` (the public face; the rest lives in the subpackages named after the method's flow)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fel"
MODULES = sorted(PACKAGE.rglob("*.py"))
MAX_MODULE_LINES = 400
MAX_TOP_MODULES = 8  # __init__, __main__, api, cli, cli_tables, controller, errors, signals
FLOW_PACKAGES = ("config", "model", "primitive", "control", "learning", "plant", "experiment", "walker", "check",
                 "runs", "sweeps", "viewer")
MAX_FUNCTION_LINES = 80  # from the first decorator to the last line of the body


def _name(path: Path) -> str:
    return path.relative_to(PACKAGE.parent).as_posix()


def test_the_package_is_found():
    assert PACKAGE / "__init__.py" in MODULES and PACKAGE / "viewer" / "__init__.py" in MODULES


def test_the_top_level_is_the_public_face_and_the_flow_its_subpackages():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= MAX_TOP_MODULES, f"{len(top)} modules directly in fel/ (at most {MAX_TOP_MODULES}): {top}"
    for name in FLOW_PACKAGES:
        assert (PACKAGE / name / "__init__.py").is_file(), f"fel/{name}/ is not a package"
    packages = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))
    assert packages == sorted(FLOW_PACKAGES), f"fel's subpackages {packages}: name a new one in FLOW_PACKAGES"


@pytest.mark.parametrize("path", MODULES, ids=_name)
def test_module_and_its_functions_stay_small(path):
    text = path.read_text()
    lines = text.count("\n")
    assert lines <= MAX_MODULE_LINES, f"{_name(path)} has {lines} lines (at most {MAX_MODULE_LINES})"
    too_long = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            length = node.end_lineno - first + 1
            if length > MAX_FUNCTION_LINES:
                too_long.append(f"{_name(path)}:{node.lineno} {node.name} has {length} lines")
    assert not too_long, f"functions over {MAX_FUNCTION_LINES} lines: " + "; ".join(too_long)
