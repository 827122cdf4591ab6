"""Feedback error learning of the primitive weights (paper Sec. II-E, Eq. 10), and when it is applied.

Symbols (per seed; the code carries a leading seed axis S):
    theta   primitive weights, (n_dof, n_basis); only the rows of learning DoFs change
    e_k     the learning error of control step k [N m], (nv,): the feedback through the actuators
            (see :mod:`fel.control.feedback`)
    J_k     ``df/dtheta`` at step k, (nv, n_learn, n_basis) (see :mod:`fel.control.feedforward`)

The rule, once per cycle ``h`` (or online: the same sum spread over the cycle's control steps)::

    theta_{h+1} = theta_h + alpha_h sum_k J_k^T e_k                                        (Eq. 10)

Step size ``alpha_h``: rule ``constant`` uses ``alpha``; rule ``normalized`` uses ``eta / lambda_max(H)`` with
``H = sum_k J_k^T P J_k`` (P projects onto the error's torque directions), the curvature the cost
``1/2 sum_k |e_k|^2`` would have if the feedback absorbed every feedforward change. It makes ``eta`` dimensionless and
the same for a 1 kg and a 40 kg arm (the raw gradient scales with ``M^2``). Either is divided by ``1 + h / h_0`` when
``decay_cycles = h_0`` is set, with ``h`` the number of (whole-cycle) updates made so far.

Schedules (:class:`Learner`): an experiment reports every control step to :meth:`Learner.observe` and every cycle
to :meth:`Learner.finish_cycle`; the learner decides when ``theta`` changes. ``per_cycle`` updates once at the end of
each learning cycle; ``online`` updates at every control step with the step size of the previous cycle's curvature.
Cycles ``h < learning.skip_cycles`` and the last cycle only measure. A new schedule or rule is one subclass of
:class:`Learner`, registered in :func:`fel.learning.build_learner`.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fel.config.core import StepConfig


@dataclass
class Update:
    """What one learning step did, per seed: step size, gradient norm and the change of theta."""

    alpha: np.ndarray  # (S,)
    gradient_norm: np.ndarray  # (S,)
    step_norm: np.ndarray  # (S,)


def _only_active(array: np.ndarray, active: np.ndarray) -> np.ndarray:
    """``array`` (S, ...) with the rows of inactive (diverged) seeds set to zero, so that their NaNs stay theirs."""
    if active.all():
        return array
    return np.where(active.reshape((-1,) + (1,) * (array.ndim - 1)), array, 0.0)


@dataclass
class StepSignal:
    """What one control step produced.

    q, q_desired: (S, nq) the state after the step and the desired configuration of the step.
    stance_foot: (S,) index into ``contact_frames`` of the foot in contact, or None (fixed base).
    error: (S, 1, nv) the step's learning error e_k [N m], or None when no learner needs steps.
    jacobian: gives J_k = df/dtheta (S, 1, nv, n_learn, n_basis), or None likewise.
    target_residual: gives ``(r_k, dr_k/dtheta)``, (S, n_stab) [rad] and (S, n_stab, n_learn, n_basis): the
        stabilized coordinates of the step's forward trajectory against their targets, or None.
    """

    q: np.ndarray
    q_desired: np.ndarray
    stance_foot: np.ndarray | None = None
    error: np.ndarray | None = None
    jacobian: Callable[[], np.ndarray] | None = None
    target_residual: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None


@dataclass
class CycleModel:
    """A cycle's closed loop linearized about its measured motion, per control step k (state x = (q, v), n = 2 nv)::

        dx_{k+1} = A_k dx_k + B_k du_k        du_k: a torque (nv,) [N m] added to u_ff and held over step k
        de_k     = C dx_k                     de_k: the change of the learning error (nv,) [N m]

    transition A (S, N, n, n) (the feedback law included), input B (S, N, n, nv), output C (nv, n); drift
    (S, n): ``x(N) - x(0)`` of the measured cycle (zero in periodic steady state), or None.
    """

    transition: np.ndarray
    input: np.ndarray
    output: np.ndarray
    drift: np.ndarray | None = None


@dataclass
class CycleOutcome:
    """A cycle's learning signal: feedback (S,) [N m] (NaN for a seed stopped before the cycle), error e (S, N, nv)
    [N m], and ``jacobian()`` giving J (S, N, nv, n_learn, n_basis) if the learner asks for it.

    Optional, where the experiment can give them (a learner that needs one checks for None):
        closed_loop: gives the periodic closed loop's model (``.sensitivity`` G = de/dtheta (S, N, nv, n_learn,
            n_basis) and ``.steady_error`` (S, N, nv), the error without the cycle's start-up transient; optionally
            ``.transient_map``); ``closed_loop(seeds)`` gives it for the seeds at the batch positions ``seeds``.
        target_residual: gives ``(r, dr/dtheta)``, (S, M) and (S, M, n_learn, n_basis): the stabilized coordinates
            of the forward trajectory against their targets [rad] over the cycle's M samples.
        dq_dtheta: (N, n_basis) the primitive's ``dq_d/dtheta`` over the cycle (shared by every DoF).
        cycle_model: gives the cycle's :class:`CycleModel` (a model-inverse ILC, :mod:`fel.learning.ilc`).
        state_drift: (S, 2 nv) the measured cycle's end state less its start state, ``x_N - x_0``.
    """

    feedback: np.ndarray
    error: np.ndarray
    jacobian: Callable[[], np.ndarray]
    closed_loop: Callable[..., Any] | None = None  # (seeds: batch positions, or None for all)
    target_residual: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None
    dq_dtheta: np.ndarray | None = None  # (N, n_basis) dq_d/dtheta over the cycle, to bound a step's change of q_d
    cycle_model: Callable[[], CycleModel] | None = None
    state_drift: np.ndarray | None = None  # (S, 2 nv) x_N - x_0 of the measured cycle (parked seeds: 0)


class FeedbackErrorLearner:
    """Applies Eq. 10 to the learning rows of a batch of weights.

    Args:
        step: Step-size rule.
        learn_dofs: indices of the primitive DoFs (rows of theta) that learn.
        projection: P, (nv, nv), onto the torque directions of the learning error.
    """

    def __init__(self, step: StepConfig, learn_dofs: np.ndarray, projection: np.ndarray):
        self.step = step
        self.learn_dofs = np.asarray(learn_dofs, dtype=int)
        self.projection = projection
        self.updates = 0

    def curvature(self, jac: np.ndarray) -> np.ndarray:
        """``H = sum_k J_k^T P J_k`` per seed, (S, P, P) with P = n_learn * n_basis."""
        n_seeds = jac.shape[0]
        flat = jac.reshape(n_seeds, -1, jac.shape[2], jac.shape[3] * jac.shape[4])  # (S, N, nv, P)
        projected = np.einsum("rq,snqp->snrp", self.projection, flat)
        return np.einsum("snrp,snrc->spc", flat, projected)

    def step_size(self, jac: np.ndarray | None, curvature: np.ndarray | None = None) -> np.ndarray:
        """``alpha_h`` per seed (S,); the normalized rule uses ``curvature`` when given (else that of ``jac``)."""
        decay = 1.0 if self.step.decay_cycles is None else 1.0 / (1.0 + self.updates / self.step.decay_cycles)
        n_seeds = (jac if curvature is None else curvature).shape[0]
        if self.step.rule == "constant":
            return np.full(n_seeds, self.step.alpha * decay)
        largest = np.linalg.eigvalsh(self.curvature(jac) if curvature is None else curvature)[:, -1]
        with np.errstate(divide="ignore"):
            alpha = np.where(largest > 0, self.step.eta / largest, 0.0)
        return alpha * decay

    def update(self, theta: np.ndarray, jac: np.ndarray, error: np.ndarray, active: np.ndarray,
               curvature: np.ndarray | None = None, count: bool = True, alpha: np.ndarray | None = None) -> Update:
        """Change ``theta`` (S, n_dof, n_basis) in place from ``J`` and errors ``e`` (S, N, nv) of N control steps.

        Per cycle, N is the cycle's steps. Online, N = 1 and the step size is that of a whole (the previous) cycle:
        ``alpha`` computed once per cycle by :meth:`step_size` from that cycle's ``curvature``, so a cycle of online
        steps moves ``theta`` about as far as one per-cycle step; ``count`` is False for all but the cycle's last
        step (the decay counts updates of whole cycles). Seeds with ``active`` False are left unchanged.
        """
        gradient = np.einsum("snr,snrlb->slb", error, jac)  # sum_k J_k^T e_k, (S, n_learn, n_basis)
        alpha = (self.step_size(jac, curvature) if alpha is None else alpha) * active
        change = alpha[:, None, None] * gradient
        theta[:, self.learn_dofs, :] += change
        if count:
            self.updates += 1
        return Update(alpha=alpha, gradient_norm=np.linalg.norm(gradient.reshape(len(theta), -1), axis=1),
                      step_norm=np.linalg.norm(change.reshape(len(theta), -1), axis=1))


class Learner(abc.ABC):
    """When and how ``theta`` changes over a run of ``cycles`` cycles of a batch of ``n_seeds`` seeds.

    Attributes:
        online: True if ``theta`` changes within a cycle (the experiment must then step its primitive one control
            step at a time, with the weights of that moment).
        step_sizes: (S, cycles) the step ``alpha_h`` used in each cycle, 0 where no update was made.
        shifts_primitive: True if the experiment should move its primitive onto the limit cycle of the new weights
            at the cycle boundary (no transient of ``q_d`` after an update); False keeps the paper's behaviour.
    """

    online: bool = False
    shifts_primitive: bool = False

    def __init__(self, rule: FeedbackErrorLearner, skip_cycles: int, n_seeds: int, cycles: int):
        self.rule = rule
        self.skip_cycles = skip_cycles
        self.cycles = cycles
        self.step_sizes = np.zeros((n_seeds, cycles))
        self.cycle = -1

    @property
    def learning(self) -> bool:
        """Whether the current cycle updates ``theta`` (the first ``skip_cycles`` and the last only measure)."""
        return self.skip_cycles <= self.cycle < self.cycles - 1

    def start_cycle(self, cycle: int) -> None:
        """Called before the first control step of ``cycle``."""
        self.cycle = cycle

    def summary_per_seed(self) -> dict[str, list]:
        """The learner's own summary.json entries, each a list with one JSON-ready item per seed (none by default)."""
        return {}

    def feedforward_offset(self) -> np.ndarray | None:
        """An additive feedforward torque (S, N, nv) [N m] for the coming cycle (a learner of torques, such as
        ILC), or None (feedback error learning changes ``theta`` only)."""
        return None

    @abc.abstractmethod
    def observe(self, theta: np.ndarray, step: StepSignal, active: np.ndarray, last_step: bool) -> None:
        """One control step (called only for ``online`` learners): ``step.jacobian()`` gives ``J_k``
        (S, 1, nv, n_learn, n_basis), ``step.error`` is ``e_k`` (S, 1, nv); ``active`` (S,) marks the seeds still
        running."""

    @abc.abstractmethod
    def finish_cycle(self, theta: np.ndarray, outcome: CycleOutcome, active: np.ndarray) -> None:
        """The end of a cycle: ``outcome.jacobian()`` gives the cycle's ``J`` (S, N, nv, n_learn, n_basis),
        ``outcome.error`` its ``e`` (S, N, nv)."""


class PerCycleLearner(Learner):
    """Eq. 10 once per cycle, summed over the cycle's control steps (``learning.update: per_cycle``)."""

    online = False

    def observe(self, theta, step, active, last_step) -> None:
        return None

    def finish_cycle(self, theta, outcome, active) -> None:
        if not self.learning:
            return
        update = self.rule.update(theta, _only_active(outcome.jacobian(), active), _only_active(outcome.error, active),
                                  active)
        self.step_sizes[:, self.cycle] = update.alpha


class OnlineLearner(Learner):
    """Eq. 10 at every control step (``learning.update: online``), with the step size of a whole cycle: ``alpha``
    from the previous cycle's curvature, so a cycle of online steps moves ``theta`` about as far as one per-cycle
    step. The first cycle only measures that curvature."""

    online = True

    def __init__(self, rule: FeedbackErrorLearner, skip_cycles: int, n_seeds: int, cycles: int):
        super().__init__(rule, skip_cycles, n_seeds, cycles)
        self._curvature: np.ndarray | None = None  # sum_k J_k^T P J_k of the previous cycle
        self._pending: np.ndarray | None = None  # ... of this cycle, so far
        self._alpha: np.ndarray | None = None

    def start_cycle(self, cycle: int) -> None:
        super().start_cycle(cycle)
        self._alpha = None if self._curvature is None else self.rule.step_size(None, self._curvature)
        self._pending = None

    def observe(self, theta, step, active, last_step) -> None:
        jac = _only_active(step.jacobian(), active)
        curvature = self.rule.curvature(jac)
        self._pending = curvature if self._pending is None else self._pending + curvature
        if self.learning and self._alpha is not None:
            update = self.rule.update(theta, jac, _only_active(step.error, active), active, alpha=self._alpha,
                                      count=last_step)
            self.step_sizes[:, self.cycle] = update.alpha

    def finish_cycle(self, theta, outcome, active) -> None:
        self._curvature = self._pending
