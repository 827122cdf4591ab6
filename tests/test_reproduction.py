"""The shipped experiments reproduced in full, against the acceptance of the learner issue (20 seeds each).

Marked slow: `pytest -m slow` runs them (CI does). With the default rule (Levenberg-Marquardt on the closed-loop
model), every seed's feedback falls below 1 % of its first cycle's within 20 cycles on the arm and within 30 on the
heavy arm and the UR5, no seed diverges, and the forward trajectory ends within 0.02 rad of its target (the stabilized
coordinates of q_d: the arm's q1_d + q2_d = pi/2, the UR5's wrists). Measured numbers: docs/learning-speed.md.
"""

import numpy as np
import pytest

from fel.config.core import load_config
from fel.runs.runner import default_jobs, run_seeds


def cycles_to(feedback: np.ndarray, fraction: float) -> np.ndarray:
    """Per seed, the first cycle (1-based) below ``fraction`` of the first cycle's feedback; 10**9 if none."""
    below = feedback / feedback[:, :1] < fraction
    return np.where(below.any(axis=1), below.argmax(axis=1) + 1, 10**9)


@pytest.mark.slow
@pytest.mark.parametrize("name, within", [("arm", 20), ("arm_heavy", 30), ("ur5", 30)])
def test_learns_to_one_percent_in_tens_of_cycles(root, name, within):
    config = load_config(root / "configs" / f"{name}.yaml")
    seeds = list(range(20))
    result = run_seeds(config, seeds, within + 10, default_jobs(len(seeds)))
    assert not result.diverged.any()
    assert np.all(result.feedback_per_cycle[:, 0] >= 1.0)
    worst = cycles_to(result.feedback_per_cycle, 0.01).max()
    assert worst <= within, worst
    assert np.all(result.target_error <= 0.02), result.target_error.max()
    assert result.status == ["ok"] * len(seeds), result.status_reason  # "ok" is converged: the same two thresholds


@pytest.mark.slow
def test_paper_rule_as_written_still_runs_and_learns_some(root):
    """configs/arm_paper.yaml (Eq. 10 as written): it runs, no seed diverges, and the feedback falls (median of the
    last 10 cycles below 20 % of the first); it does not reach "nil" (docs/method.md says by how much)."""
    config = load_config(root / "configs" / "arm_paper.yaml")
    result = run_seeds(config, list(range(20)), 200, default_jobs(20))
    assert not result.diverged.any()
    ratio = result.feedback_per_cycle[:, -10:].mean(axis=1) / result.feedback_per_cycle[:, 0]
    assert np.median(ratio) < 0.2
    assert "ok" not in result.status  # not converged: at 2-4 % (stalled) or off its target
