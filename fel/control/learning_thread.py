"""The worker thread of :class:`fel.Controller`: how its jobs run beside the control thread, and what the two
threads hand each other (the learned torque, the learned model) at the cycle boundaries (docs/real-robot.md).

The control thread and the worker never share a Pinocchio ``Data``: the worker has its own robot
(:func:`with_own_robot_data`) and, when the model learns, its own model copies, whose parameters reach the control
thread's copy at a boundary (:class:`ModelHandoff`).
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from fel.control.seed_models import SeedModels

__all__ = ["SWITCH_INTERVAL", "FeedforwardOffset", "ModelHandoff", "on_worker", "same_offset", "with_own_robot_data"]

# [s] Python's GIL switch interval while an update computes (default 5e-3): how long the control thread can wait for
# the interpreter when it calls command() during an update
SWITCH_INTERVAL = 1e-4


def on_worker(function: Callable[..., Any], *args: Any) -> Any:
    """Run a job of the worker thread with Python's GIL switch interval at most ``SWITCH_INTERVAL``, so that a
    ``command`` call waits that long at most for the interpreter while the worker computes."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(min(interval, SWITCH_INTERVAL))
    try:
        return function(*args)
    finally:
        sys.setswitchinterval(interval)


def same_offset(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def with_own_robot_data(experiment: Any) -> Any:
    """The experiment with its own Pinocchio ``Data`` (and RNEA pool), for the worker thread: the control thread's
    RNEA at a cycle boundary and the worker's linearization must not write into the same ``Data``. The model and
    everything else (read-only) are shared."""
    twin = copy.copy(experiment)
    twin.robot = experiment.robot.with_own_data()
    return twin


class FeedforwardOffset:
    """What the rollout asks of its learner on the control path: ``online``, and the learned torque of the current
    weights (ILC), fixed at the cycle boundary where they were applied, so the worker never races the reader."""

    def __init__(self, learner: Any):
        self.online = learner.online
        self.offset: np.ndarray | None = learner.feedforward_offset()

    def feedforward_offset(self) -> np.ndarray | None:
        return self.offset


class ModelHandoff:
    """``learning.model.learn`` in the controller: the model learner (:mod:`fel.learning.model`) of the rollout, or
    None. Asynchronous, it runs on the worker on the rollout's model copies (``worker_dynamics``, with which the
    worker also linearizes and plans), and the control thread gets copies of its own (``rollout.dynamics``, for a
    cycle it plans itself), which take the worker's latest parameters at the next boundary (:meth:`sync`).
    Synchronous, there is one set of copies, learned in the boundary call as in ``fel run``."""

    def __init__(self, rollout: Any, worker_robot: Any, asynchronous: bool):
        self.learner = rollout.model_learner
        self.worker_dynamics: Any = worker_robot  # what the worker linearizes the closed cycles with
        self.plan_dynamics: Any = None  # what the worker plans with (None: the experiment's robot, its own Data)
        self.published: tuple | None = None  # (cycle, parameters, friction) of the worker's latest model
        self.synced = -1
        if self.learner is not None and asynchronous:
            self.learner.models.reference = worker_robot
            self.worker_dynamics = self.plan_dynamics = rollout.dynamics
            rollout.dynamics = SeedModels(worker_robot, 1)  # the control thread's (Robot.copy: their own Data)

    def learn(self, experiment: Any, rollout: Any, cycle: int) -> None:
        """The model learns from the closed cycle (the experiment's ``learn_model``) and is published."""
        experiment.learn_model(rollout, cycle)
        models = self.learner.models
        self.published = (cycle, models.parameters()[0], models.friction[0])

    def sync(self, rollout: Any) -> None:
        """At a boundary (control thread): the rollout's model takes the worker's latest parameters."""
        published = self.published
        if published is not None and published[0] != self.synced:
            self.synced, parameters, friction = published
            rollout.dynamics.set_parameters(0, parameters)
            rollout.dynamics.friction[0] = friction
