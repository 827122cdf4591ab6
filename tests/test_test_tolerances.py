"""Every float comparison in tests/ states both of its tolerances.

``np.allclose``, ``np.isclose`` (defaults ``rtol=1e-5``, ``atol=1e-8``), ``np.testing.assert_allclose`` (``rtol=1e-7``,
``atol=0``), ``pytest.approx`` (``rel=1e-6``, ``abs=1e-12``) and ``math.isclose`` (``rel_tol=1e-9``, ``abs_tol=0``)
each pass when either of two bounds holds. A test that states one and leaves the other to the default is not the
test it says: ``np.allclose(x, y, atol=1e-12)`` also accepts a relative error of 1e-5, so a torque of 1e3 N m may be
off by 1e-2. So each call states both, ``rtol=0`` (``rel=0``, ``rel_tol=0``) where an absolute bound is meant and
``atol=0`` (``abs=0``, ``abs_tol=0``) where a relative one is. This file parses tests/**/*.py and names every call
that does not (a keyword set to None counts as not stated; ``**name`` counts when ``name`` is a dict literal assigned
at the module's top level).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent

# the comparison's name -> its relative and absolute tolerance keywords and their positions among the arguments
# (None: keyword-only)
_NUMPY = ("rtol", "atol", 2, 3)
COMPARISONS: dict[str, tuple[str, str, int | None, int | None]] = {
    "allclose": _NUMPY, "isclose": _NUMPY, "assert_allclose": _NUMPY,
    "approx": ("rel", "abs", 1, 2),
}
MATH_ISCLOSE = ("rel_tol", "abs_tol", None, None)


def _module_dicts(tree: ast.Module) -> dict[str, set[str]]:
    """The string keys of each dict literal (or ``dict(...)`` of keywords) assigned to a name at the top level."""
    out: dict[str, set[str]] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            value = node.value
            if isinstance(value, ast.Dict) and all(isinstance(k, ast.Constant) for k in value.keys):
                out[node.targets[0].id] = {k.value for k in value.keys if isinstance(k, ast.Constant)}
            elif (isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "dict"
                  and not value.args):
                out[node.targets[0].id] = {k.arg for k in value.keywords if k.arg is not None}
    return out


def _math_names(tree: ast.Module) -> set[str]:
    """The local names of ``math.isclose`` (``from math import isclose [as name]``)."""
    return {alias.asname or alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
            and node.module == "math" for alias in node.names if alias.name == "isclose"}


def _spec(func: ast.expr, math_names: set[str]) -> tuple[str, tuple[str, str, int | None, int | None]] | None:
    """The comparison a call's ``func`` names (``np.allclose``, ``pytest.approx``, a bare ``approx``, ...), or None."""
    if isinstance(func, ast.Attribute):
        if func.attr == "isclose" and isinstance(func.value, ast.Name) and func.value.id == "math":
            return "math.isclose", MATH_ISCLOSE
        return (func.attr, COMPARISONS[func.attr]) if func.attr in COMPARISONS else None
    if isinstance(func, ast.Name):
        if func.id in math_names:
            return "math.isclose", MATH_ISCLOSE
        return (func.id, COMPARISONS[func.id]) if func.id in COMPARISONS else None
    return None


def missing_tolerances(source: str, filename: str = "<string>") -> list[str]:
    """``file:line: name(...) does not state rtol`` (or atol, or which keyword it lacks) for every comparison in
    ``source`` that leaves one of its two tolerances to the default."""
    tree = ast.parse(source, filename)
    dicts, math_names = _module_dicts(tree), _math_names(tree)
    problems = []
    for node in sorted((n for n in ast.walk(tree) if isinstance(n, ast.Call)), key=lambda n: (n.lineno, n.col_offset)):
        found = _spec(node.func, math_names)
        if found is None:
            continue
        name, (relative, absolute, rel_position, abs_position) = found
        stated = {k.arg for k in node.keywords
                  if k.arg is not None and not (isinstance(k.value, ast.Constant) and k.value.value is None)}
        for k in node.keywords:
            if k.arg is None:  # **name
                if isinstance(k.value, ast.Name) and k.value.id in dicts:
                    stated |= dicts[k.value.id]
                else:
                    problems.append(f"{filename}:{node.lineno}: {name}(...) takes tolerances from "
                                    f"**{ast.unparse(k.value)}, which is not a dict literal of this module")
        for keyword, position in ((relative, rel_position), (absolute, abs_position)):
            if keyword not in stated and not (position is not None and len(node.args) > position):
                problems.append(f"{filename}:{node.lineno}: {name}(...) does not state {keyword}")
    return problems


def test_every_comparison_in_the_tests_states_both_tolerances():
    problems = []
    for path in sorted(TESTS.rglob("*.py")):
        problems += missing_tolerances(path.read_text(), str(path.relative_to(TESTS.parent)))
    assert not problems, ("comparisons that leave a tolerance to its default (state it: rtol=0 / atol=0 where only "
                          "the other is meant):\n" + "\n".join(problems))


BAD = """
import math
from math import isclose as close
import numpy as np
import pytest
from pytest import approx

LOOSE = {"atol": 1e-9}
np.allclose(a, b)
np.isclose(a, b, atol=1e-12)
np.testing.assert_allclose(a, b, rtol=1e-9)
assert x == pytest.approx(1.0, abs=1e-12)
assert x == approx(1.0, rel=None, abs=1e-12)
math.isclose(a, b, rel_tol=1e-9)
close(a, b, abs_tol=1e-9)
np.allclose(a, b, **LOOSE)
np.allclose(a, b, **tolerances())
"""

GOOD = """
import math
import numpy as np
import pytest

BOTH = {"rtol": 1e-12, "atol": 1e-12}
np.allclose(a, b, rtol=0, atol=1e-12)
np.isclose(a, b, 1e-9, 0.0)
np.testing.assert_allclose(a, b, 1e-9, atol=0)
assert x == pytest.approx(1.0, rel=0, abs=1e-12)
assert x == pytest.approx(1.0, 1e-6, 0)
math.isclose(a, b, rel_tol=0, abs_tol=1e-9)
np.allclose(a, b, **BOTH)
np.array_equal(a, b)
"""


def test_the_check_names_each_comparison_missing_a_tolerance():
    assert missing_tolerances(BAD, "bad.py") == [
        "bad.py:9: allclose(...) does not state rtol", "bad.py:9: allclose(...) does not state atol",
        "bad.py:10: isclose(...) does not state rtol",
        "bad.py:11: assert_allclose(...) does not state atol",
        "bad.py:12: approx(...) does not state rel",
        "bad.py:13: approx(...) does not state rel",
        "bad.py:14: math.isclose(...) does not state abs_tol",
        "bad.py:15: math.isclose(...) does not state rel_tol",
        "bad.py:16: allclose(...) does not state rtol",
        "bad.py:17: allclose(...) takes tolerances from **tolerances(), which is not a dict literal of this module",
        "bad.py:17: allclose(...) does not state rtol", "bad.py:17: allclose(...) does not state atol",
    ]
    assert missing_tolerances(GOOD, "good.py") == []


@pytest.mark.parametrize("snippet", ["np.allclose(a, b)", "assert y == pytest.approx(2.0)"])
def test_a_bare_comparison_fails_the_check(snippet):
    assert missing_tolerances(snippet)
