"""The paper's arm experiments reproduced in full (20 seeds x 500 cycles each, about 20 s apiece on 2 cores).

Marked slow: `pytest -m slow` runs them (CI does). The criteria are the acceptance of the arm issue: for every seed
the mean absolute stabilizing feedback over the last 10 cycles is at most 5 % of the first cycle's, the first cycle's
is at least 1 N m, no seed diverges, and over the last cycle the learned forward trajectory keeps the upper link
vertical (q1_d + q2_d = pi/2) within 0.02 rad.
"""

import numpy as np
import pytest

from fel.config import load_config
from fel.runner import default_jobs, run_seeds


@pytest.mark.slow
@pytest.mark.parametrize("name", ["arm", "arm_heavy"])
def test_arm_reproduction(root, name):
    config = load_config(root / "configs" / f"{name}.yaml")
    seeds = list(range(config.run.seeds))
    assert len(seeds) == 20 and config.run.cycles == 500
    result = run_seeds(config, seeds, config.run.cycles, default_jobs(len(seeds)))
    feedback = result.feedback_per_cycle
    first = feedback[:, 0]
    last10 = feedback[:, -10:].mean(axis=1)
    assert not result.diverged.any()
    assert np.all(first >= 1.0)
    assert np.all(last10 <= 0.05 * first), (last10 / first).max()
    assert np.all(result.target_error <= 0.02), result.target_error.max()
