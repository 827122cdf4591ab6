"""The robots added with the coupled gain check learn to the learner issue's standard (slow: `pytest -m slow`).

configs/three_link_arm.yaml and configs/panda.yaml, 20 seeds each with the default rule: every seed's feedback falls
below 1 % of its first cycle's within the cycles given, no seed diverges or is otherwise not ``ok``, and the forward
trajectory of the stabilized coordinates ends within 0.02 rad of its target. Measured (cycles counted from 1): the
Panda's first 4 seeds below 1 % in cycle 5, the three-link arm's 20 seeds in cycles 6-13.
"""

import numpy as np
import pytest

from fel.config.core import load_config
from fel.experiment.result import seed_status
from fel.runs.runner import default_jobs, run_seeds


@pytest.mark.slow
@pytest.mark.parametrize("name, within", [("three_link_arm", 20), ("panda", 10)])
def test_new_robots_learn_to_one_percent_in_tens_of_cycles(root, name, within):
    config = load_config(root / "configs" / f"{name}.yaml")
    seeds = list(range(20))
    result = run_seeds(config, seeds, within + 5, default_jobs(len(seeds)))
    assert seed_status(result)[0] == ["ok"] * len(seeds)
    below = result.feedback_per_cycle / result.feedback_per_cycle[:, :1] < 0.01
    assert below.any(axis=1).all()
    assert (below.argmax(axis=1) + 1).max() <= within
    assert np.all(result.target_error <= 0.02), result.target_error.max()
