"""Which learner a config's ``learning`` section asks for: the one place that knows every rule.

``learning.method: ilc`` gives the ILC baseline (:mod:`fel.ilc`), a learned feedforward torque. Otherwise
``learning.step.rule`` picks the rule: ``gauss_newton`` (:mod:`fel.gauss_newton`, per cycle), or Eq. 10 with the
``normalized`` or ``constant`` step (:mod:`fel.learner`), applied per cycle or ``online`` (``learning.update``).
"""

from __future__ import annotations

import numpy as np

from fel.config import LearningConfig
from fel.gauss_newton import GaussNewtonLearner, OnlineGaussNewtonLearner
from fel.ilc import IlcLearner
from fel.learner import FeedbackErrorLearner, Learner, OnlineLearner, PerCycleLearner

SCHEDULES: dict[str, type[Learner]] = {"per_cycle": PerCycleLearner, "online": OnlineLearner}


def build_learner(learning: LearningConfig, learn_dofs: np.ndarray, projection: np.ndarray, n_seeds: int,
                  cycles: int, target_stiffness: np.ndarray | None = None, period: float | None = None) -> Learner:
    """The learner for ``n_seeds`` seeds and ``cycles`` cycles. ``target_stiffness`` (n_stab,) [N m/rad]: the
    ``Kp`` of the stabilizing roles, which scales the prior of the second-order rule; ``period`` [s]: the cycle's,
    for the ILC baseline's filter (``learning.method: ilc``, :mod:`fel.ilc`)."""
    if learning.method == "ilc":
        return IlcLearner(learning.ilc, projection, period, learning.skip_cycles, n_seeds, cycles)
    rule = FeedbackErrorLearner(learning.step, learn_dofs, projection)
    if learning.step.rule == "gauss_newton":
        weights = None if target_stiffness is None else learning.target_weight * np.asarray(target_stiffness)
        kind = GaussNewtonLearner if learning.update == "per_cycle" else OnlineGaussNewtonLearner
        return kind(rule, learning.skip_cycles, n_seeds, cycles, weights)
    return SCHEDULES[learning.update](rule, learning.skip_cycles, n_seeds, cycles)
