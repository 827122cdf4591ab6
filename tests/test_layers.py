"""The import contracts of pyproject.toml ([tool.importlinter]): fel keeps them, and each of them bites.

import-linter runs in a subprocess (its command line inserts the working directory into sys.path). The second test
copies the package, breaks one contract in the copy and checks that import-linter reports that contract broken (the
real package keeps them all, so the report can only come from the copy).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"


def _lint_imports(cwd: Path, *contracts: str) -> subprocess.CompletedProcess:
    """import-linter with the contracts of pyproject.toml on the ``fel`` package found in ``cwd``."""
    code = (
        "import sys\n"
        "from importlinter.cli import lint_imports\n"
        f"sys.exit(lint_imports(config_filename={str(PYPROJECT)!r}, limit_to_contracts={contracts!r},"
        " no_cache=True, no_logo=True))\n"
    )
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_fel_keeps_its_import_contracts():
    result = _lint_imports(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


# (contract id, module of the copy, line appended to it, what import-linter says)
BREAKS = [
    ("layers", "fel/model/robot.py", "import fel.cli", "fel.model is not allowed to import fel.cli"),
    ("layers", "fel/viewer/scene.py", "import fel.experiment", "fel.viewer is not allowed to import fel.experiment"),
    ("layers", "fel/experiment/base.py", "import fel.runs.plots", "fel.experiment is not allowed to import fel.runs"),
    ("layers", "fel/unplaced.py", "import fel.errors", "fel.unplaced"),  # exhaustive: every module has a layer
    ("results-reads-result", "fel/runs/results.py", "import fel.experiment.base",
     "fel.runs.results is not allowed to import fel.experiment"),
    ("results-standalone", "fel/experiment/result.py", "import fel.errors",
     "fel.runs.results is not allowed to import fel.errors"),
    ("acyclic", "fel/primitive/rhythmic.py", "import fel.primitive.demonstration",
     "No cycles are allowed in fel.primitive."),
    ("acyclic", "fel/config/reader.py", "import fel.config.core", "No cycles are allowed in fel.config."),
    ("acyclic", "fel/check/roles.py", "import fel.check.report", "No cycles are allowed in fel.check."),
    ("acyclic", "fel/walker/contact.py", "import fel.walker.experiment", "No cycles are allowed in fel.walker."),
    ("acyclic", "fel/viewer/errors.py", "import fel.viewer.command", "No cycles are allowed in fel.viewer."),
    ("acyclic", "fel/experiment/divergence.py", "import fel.experiment.fixed_base",
     "No cycles are allowed in fel.experiment."),
    ("acyclic", "fel/plant/engine.py", "import fel.plant.world", "No cycles are allowed in fel.plant."),
]


@pytest.fixture(scope="module")
def package_copy(tmp_path_factory) -> Path:
    """A pristine copy of the fel package (sources only); each test breaks it and restores it."""
    copy = tmp_path_factory.mktemp("layers")
    shutil.copytree(ROOT / "fel", copy / "fel", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return copy


@pytest.mark.parametrize(("contract", "module", "line", "message"), BREAKS, ids=[f"{b[0]}:{b[2]}" for b in BREAKS])
def test_a_broken_contract_is_reported(package_copy, contract, module, line, message):
    path = package_copy / module
    before = path.read_text() if path.exists() else None
    path.write_text((before or "") + f"\n{line}\n")
    try:
        result = _lint_imports(package_copy, contract)
    finally:
        if before is None:
            path.unlink()
        else:
            path.write_text(before)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "BROKEN" in result.stdout and message in result.stdout, result.stdout
