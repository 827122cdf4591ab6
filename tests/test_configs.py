"""Every config shipped in configs/ validates (`fel check`) and runs a few cycles (`fel run`) without diverging."""

import json
from pathlib import Path

import pytest

from fel.cli import main

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))


def test_there_are_configs():
    assert len(CONFIGS) >= 3


# fel check builds a walker's orbit and LQR as fel run does: RABBIT's (13-16 s) is checked here in the slow run only,
# its orbit built in the default run by test_config_runs_a_few_cycles below.
SLOW_TO_CHECK = {"rabbit"}


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.stem in SLOW_TO_CHECK else p
                                  for p in CONFIGS], ids=lambda p: p.stem)
def test_config_checks(path, capsys):
    assert main(["check", str(path)]) == 0
    assert "ok" in capsys.readouterr().out


# Configs that exist to show a failure (none at present: configs/biped_hip_only.yaml walks with its LQR on its floor,
# mu = 0.8; its PD form, which falls, is run by tests/test_walker.py with walker.stabilizer: pd).
EXPECTED_TO_FALL: set[str] = set()


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_config_runs_a_few_cycles(path, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(path), "--seeds", "2", "--cycles", "3", "--out", str(out), "--jobs", "1",
                 "--no-progress"])
    summary = json.loads((out / "summary.json").read_text())
    if path.stem in EXPECTED_TO_FALL:  # runs to the end, records the falls (or slips), exits with 1
        assert code == 1 and summary["diverged"] == [True, True]
        return
    assert code == 0, capsys.readouterr().err
    assert summary["diverged"] == [False, False]
    assert all(f is not None and f > 0 for f in summary["first_cycle_feedback"])
