"""The per-cycle second-order rule for an LQR-stabilized walker (``learning.update: per_cycle`` with
``walker.stabilizer: {kind: lqr, gradient: closed_loop}``; fel/walker/cycle_model.py ``lqr_closed_loop``): its model of
the cycle is the sensitivity carried through the LQR's linearized closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from fel.config.core import load_config
from fel.errors import ConfigError
from fel.walker.experiment import WalkerExperiment

PER_CYCLE = ["learning.update=per_cycle", "walker.stabilizer.identify_slope=null",
             "walker.stabilizer.friction_limit=null"]


def test_the_hip_only_walker_learns_per_cycle_through_its_lqr(root):
    """configs/biped_hip_only.yaml on level ground, per cycle: the feedback of cycle 4 is below 5 % of the first
    cycle's (measured 2.7 % and 4.4 % for seeds 0 and 1; online, the shipped rule, leaves 17 % and 12 % there), and
    the Gauss-Newton model predicts the cost's fall: each cycle's feedback below the one before."""
    config = load_config(root / "configs" / "biped_hip_only.yaml", PER_CYCLE)
    result = WalkerExperiment(config).run(seeds=[0], cycles=4)
    feedback = result.feedback_per_cycle[0]
    assert not result.diverged[0]
    assert feedback[3] < 0.05 * feedback[0]
    assert np.all(np.diff(feedback[1:]) < 0.0)


def test_per_cycle_needs_the_lqrs_closed_loop_gradient(root):
    """The quasi-static gradient has no model of the closed loop: per cycle is refused naming learning.update."""
    config = load_config(root / "configs" / "biped_hip_only.yaml",
                         PER_CYCLE + ["walker.stabilizer.gradient=quasi_static"])
    with pytest.raises(ConfigError, match="learning.update"):
        WalkerExperiment(config)
