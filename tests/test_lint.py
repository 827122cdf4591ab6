"""The static checks of pyproject.toml, so that ``pytest`` runs them too: ruff ([tool.ruff]) and mypy ([tool.mypy])."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_ruff():
    result = _run("ruff", "check", "--no-cache", "fel", "tests", "benchmarks")
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.slow  # 24 s on a cold cache; CI also runs mypy as a step of its own
def test_mypy():
    result = _run("mypy")  # the files and options of [tool.mypy]
    assert result.returncode == 0, result.stdout + result.stderr
