"""Knee'd walkers by URDF and YAML only: RABBIT (configs/rabbit.yaml) and a walker of this suite's own
(tests/support/kneed_walker.urdf, .yaml) walk on a floor of friction 0.8 with their legs switched at each touchdown,
and learn their torso's primitive (issue 27's acceptance; docs/biped.md, "Walkers with knees")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fel.config.core import load_config
from fel.runs.runner import run_seeds

ROOT = Path(__file__).resolve().parent.parent
RABBIT = ROOT / "configs" / "rabbit.yaml"
KNEED = ROOT / "tests" / "support" / "kneed_walker.yaml"


def _walks(result, seeds: int, cycles: int) -> dict:
    """The walk's common acceptance: none falls, slips, lifts off or scuffs, every step lands by touchdown (two per
    cycle), the stance foot pushes within the cone (friction 0.8) at every control step from the first, the swing
    foot above the ground at every control step's end between lift-off and touchdown."""
    summary = result.extras.summary_per_seed
    assert not any(summary["fell"]), summary["fall_reason"]
    assert summary["contact_failure"] == [None] * seeds
    assert summary["touchdowns"] == [2 * cycles] * seeds
    assert max(summary["max_friction_ratio"]) <= 0.8 and min(summary["min_normal_force_N"]) > 0.0
    assert min(summary["min_swing_clearance_m"]) > 0.0
    return summary


@pytest.mark.slow
def test_rabbit_acceptance_20_seeds():
    """configs/rabbit.yaml as shipped, 20 seeds x 60 s: walks (:func:`_walks`); every seed's feedback over cycles
    18-20 at most 5 % of its first two cycles'; the torso's forward trajectory within 0.02 rad of its reference (the
    orbit). Measured: 2.4-4.1 %, friction ratio <= 0.321, normal force >= 194.5 N, swing clearance >= 0.51 mm,
    0.0021-0.0026 rad, touchdowns 2.65-3.12 ms before the gait clock's half cycles."""
    config = load_config(RABBIT)
    assert config.walker.friction == 0.8 and config.walker.switch == "touchdown"
    result = run_seeds(config, list(range(20)), 60, jobs=2)
    summary = _walks(result, 20, 60)
    feedback = result.feedback_per_cycle
    assert np.all(feedback[:, 17:20].mean(axis=1) <= 0.05 * feedback[:, :2].mean(axis=1))
    assert np.all(result.target_error <= 0.02), result.target_error.max()
    assert max(summary["max_touchdown_offset_steps"]) < 1.0  # inside the last control step of each step


@pytest.mark.slow
def test_a_kneed_walker_of_our_own_walks_and_learns():
    """tests/support/kneed_walker.urdf (torso 8 kg 0.5 m, thigh 4 kg 0.45 m, shank 2 kg 0.45 m, links named thigh and
    shank) by its YAML alone, 2 seeds x 20 cycles: walks (:func:`_walks`), feedback over cycles 18-20 at most 5 % of
    the first two's (measured 2.1-2.4 %), the torso within 0.02 rad of its orbit (0.0031)."""
    config = load_config(KNEED)
    assert Path(config.robot.urdf).name == "kneed_walker.urdf"
    result = run_seeds(config, [0, 1], 20, jobs=1)
    _walks(result, 2, 20)
    feedback = result.feedback_per_cycle
    assert np.all(feedback[:, 17:20].mean(axis=1) <= 0.05 * feedback[:, :2].mean(axis=1))
    assert np.all(result.target_error <= 0.02)

