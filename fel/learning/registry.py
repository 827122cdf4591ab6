"""Which learner a config's ``learning`` section asks for: the one place that knows every rule.

``learning.method: ilc`` gives the ILC baseline (:mod:`fel.learning.ilc`), a learned feedforward torque. Otherwise
``learning.step.rule`` picks the rule: ``gauss_newton`` (:mod:`fel.learning.gauss_newton`, per cycle), or Eq. 10 with
the
``normalized`` or ``constant`` step (:mod:`fel.learning.learner`), per cycle or ``online`` (``learning.update``).
"""

from __future__ import annotations

import numpy as np

from fel.config.core import LearningConfig
from fel.learning.gauss_newton import GaussNewtonLearner, OnlineGaussNewtonLearner
from fel.learning.ilc import IlcLearner
from fel.learning.learner import FeedbackErrorLearner, Learner, OnlineLearner, PerCycleLearner

SCHEDULES: dict[str, type[Learner]] = {"per_cycle": PerCycleLearner, "online": OnlineLearner}


def build_learner(learning: LearningConfig, learn_dofs: np.ndarray, projection: np.ndarray, n_seeds: int,
                  cycles: int, target_stiffness: np.ndarray | None = None, period: float | None = None) -> Learner:
    """The learner for ``n_seeds`` seeds and ``cycles`` cycles. ``target_stiffness`` (n_stab,) [N m/rad]: the
    ``Kp`` of the stabilizing roles, which scales the prior of the second-order rule; ``period`` [s]: the cycle's,
    for the ILC baseline's filter (``learning.method: ilc``, :mod:`fel.learning.ilc`)."""
    if learning.method == "ilc":
        return IlcLearner(learning.ilc, projection, period, learning.skip_cycles, n_seeds, cycles)
    rule = FeedbackErrorLearner(learning.step, learn_dofs, projection)
    if learning.step.rule == "gauss_newton":
        weights = None if target_stiffness is None else learning.target_weight * np.asarray(target_stiffness)
        if learning.update != "per_cycle":
            return OnlineGaussNewtonLearner(rule, learning.skip_cycles, n_seeds, cycles, weights)
        start = None  # the prior starts strong and fades (fel.learning.gauss_newton); off with the paper's cost
        if weights is not None and learning.target_weight > 0 and learning.target_weight_start > learning.target_weight:
            start = learning.target_weight_start * np.asarray(target_stiffness)
        return GaussNewtonLearner(rule, learning.skip_cycles, n_seeds, cycles, weights, start,
                                  learning.target_weight_halflife)
    return SCHEDULES[learning.update](rule, learning.skip_cycles, n_seeds, cycles)
