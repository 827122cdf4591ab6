"""A second-order rule for feedback error learning: Levenberg-Marquardt on the cycle's closed-loop linear model.

The cost of cycle h is the paper's (Eq. 5) plus an optional prior that picks the physical forward trajectory::

    C(theta) = 1/2 sum_k |e_k|^2  +  1/2 sum_k sum_j (w_j (y_d,j^k - y*_j))^2

with ``e_k`` the learning error [N m] and ``y_d,j = C_j q_d + c0_j`` the stabilized coordinate of the forward
trajectory [rad], ``w_j = learning.target_weight * Kp_j`` [N m/rad] (``target_weight = 0`` gives the paper's cost).
Among the forward trajectories whose feedback vanishes, the prior prefers the one whose stabilized coordinate is at
its target, which is where the robot's own output is (a second zero-feedback solution a turn away has the same
feedback and is not physical).

The prior starts strong and relaxes: in learning cycle ``h`` (counted from ``learning.skip_cycles``) its weight is
``w_j(h) = Kp_j (target_weight + (target_weight_start - target_weight) 2^(-h / target_weight_halflife))``. Early on,
as strong as the feedback (``target_weight_start = 1``), it pulls every start into the physical solution's basin;
then it fades to ``target_weight``, which decides where the learning ends. With soft stabilizing gains (the wrist of
the three-link arm at kp = 4.84) a constant prior of 0.01 left 15 of 20 seeds 0.73-2.23 rad from their target; the
fading one, none (docs/learning-speed.md).

Model. ``e(theta + d) ~ e^ss + G d``, with ``G = de/dtheta`` the sensitivity of the periodic closed loop
(:mod:`fel.learning.closed_loop`: the PD loop's answer to a feedforward change, linearized along the measured cycle) and
``e^ss`` the measured error with the cycle's start-up transient (left by the previous update) taken out,
and ``r(theta + d) = r + R d`` exactly (the primitive is linear in theta). The step minimizes the model's cost with a
Levenberg-Marquardt damping ``lambda = mu trace(H) / P``::

    d = -(H + lambda I)^-1 (G^T e + R^T r),     H = G^T G + R^T R      (P = n_learn n_basis weights)

then scaled down so that no learning joint's forward trajectory moves by more than ``learning.step.max_change``
[rad] anywhere in the cycle. The damping adapts from the measured change of the cost (a trust region): with
``rho = (C_h - C_{h+1}) / (C_h - C_model)``, ``mu`` grows 4-fold when ``rho < 1/4`` (the step raised the cost or did
far less than predicted) and shrinks 3-fold when ``rho > 3/4``. With ``learning.step.undo: true`` a step that raised
the cost is taken back before the next one.

Recorded per cycle (``step_sizes``): the fraction of the damped step that was taken (1 unless the bound cut it; 0 for
a resting seed).

Rest (``learning.step.rest_below: F``; null, the default, never rests). Linearizing the cycle is most of what the rule
costs, and a converged seed has nothing left to gain from it. A seed whose model, linearized this cycle, predicts
that the best step it allows (the Gauss-Newton step, damping ``MU_MIN``, before the ``max_change`` bound) would lower
the cost by less than ``F`` of it, ``C - C_model < F C``, takes no step and rests: from then on its cycles are not
linearized; each is checked against the model it rested with (its ``G``, with this cycle's measured error and prior),
and the seed wakes, is linearized and steps again, as soon as that model predicts a gain of ``F C`` or more, or the
feedback's part of the cost, ``1/2 |e|^2``, exceeds ``WAKE_GROWTH`` times its value when it went to rest (a change
the old model does not see, such as a payload). With every seed awake the numbers are those of a run without the key,
bit for bit.
"""

from __future__ import annotations

import logging

import numpy as np

from fel.learning.closed_loop import safe_solve
from fel.learning.learner import CycleOutcome, FeedbackErrorLearner, Learner, StepSignal

log = logging.getLogger(__name__)

MU_MIN, MU_MAX = 1e-8, 1e4  # bounds of the relative damping [1]
WAKE_GROWTH = 2.0  # a resting seed wakes when 1/2 |e|^2 exceeds this times its value at rest [1]


class GaussNewtonLearner(Learner):
    """Levenberg-Marquardt per cycle on the closed-loop model (see the module docstring).

    Args:
        rule: Eq. 10's rule (its step config holds ``damping``, ``max_change``, ``undo``); learn_dofs from it.
        skip_cycles, n_seeds, cycles: as :class:`~fel.learning.learner.Learner`.
        target_weights: (n_stab,) ``w_j`` [N m/rad] of the prior, or None for the paper's cost.
        start_weights: (n_stab,) the prior's weights in the first learning cycle [N m/rad], or None (constant).
        halflife: learning cycles over which the excess of the start weights halves [cycles].
    """

    online = False
    shifts_primitive = True

    def __init__(self, rule: FeedbackErrorLearner, skip_cycles: int, n_seeds: int, cycles: int,
                 target_weights: np.ndarray | None = None, start_weights: np.ndarray | None = None,
                 halflife: float = 2.0):
        super().__init__(rule, skip_cycles, n_seeds, cycles)
        self.start_weights, self.halflife = start_weights, float(halflife)
        step = rule.step
        self.max_change = step.max_change
        self.undo = step.undo
        self.target_weights = target_weights
        self.mu = np.full(n_seeds, step.damping)
        self.cost = np.full(n_seeds, np.nan)  # C of the last measured cycle
        self.predicted = np.full(n_seeds, np.nan)  # the model's C after the last step
        self.previous: np.ndarray | None = None  # theta before the last step (for undo)
        self.costs = np.full((n_seeds, cycles), np.nan)  # measured C per cycle [N^2 m^2]
        self.rest_below = step.rest_below
        self.resting = np.zeros(n_seeds, dtype=bool)
        self.rest_cost = np.full(n_seeds, np.nan)  # 1/2 |e|^2 (the feedback's part of C) when the seed went to rest
        self.rest_model: np.ndarray | None = None  # (S, N nv, P) the G each resting seed rested with
        self.rest_transient: np.ndarray | None = None  # (S, N, nv, 2 nv) and its transient map
        self.linearized = np.zeros((n_seeds, cycles), dtype=bool)  # whether each cycle was linearized

    def observe(self, theta: np.ndarray, step: StepSignal, active: np.ndarray, last_step: bool) -> None:
        return None

    def finish_cycle(self, theta: np.ndarray, outcome: CycleOutcome, active: np.ndarray) -> None:
        n_seeds = theta.shape[0]
        target = self._target_residual(outcome)  # once per cycle: this cycle's prior and the rest checks' weigh it
        residual, residual_jac = self._prior(target, active)
        shape = theta[:, self.rule.learn_dofs].shape[1:]  # (n_learn, nb)
        n_weights = int(np.prod(shape))
        if self.rest_below is not None:
            self._wake(outcome, target, active, n_weights)
        resting = self.resting & active
        error = self._rest_error(outcome, resting)  # a resting seed's steady error, by its rest model
        sens = np.zeros((n_seeds, error.shape[1], n_weights))
        transient = None
        if not resting.any():  # every seed linearized, as without rest
            linearized = active
            model = outcome.closed_loop()
            error = np.where(active[:, None, None], model.steady_error, 0.0).reshape(n_seeds, -1)
            sens = np.where(active[:, None, None], model.sensitivity.reshape(sens.shape), 0.0)
            transient = getattr(model, "transient_map", None)
        else:
            linearized = active & ~resting
            seeds = np.flatnonzero(linearized)
            if len(seeds):
                model = outcome.closed_loop(seeds)
                error[seeds] = model.steady_error.reshape(len(seeds), -1)
                sens[seeds] = model.sensitivity.reshape((len(seeds),) + sens.shape[1:])
                if getattr(model, "transient_map", None) is not None:
                    transient = np.zeros((n_seeds,) + model.transient_map.shape[1:])
                    transient[seeds] = model.transient_map
        self.linearized[:, self.cycle] = linearized
        cost = 0.5 * (error**2).sum(axis=1) + (0.5 * (residual**2).sum(axis=1) if residual is not None else 0.0)
        self.costs[:, self.cycle] = np.where(active, cost, np.nan)
        undone = self._adapt(theta, cost, active)
        self.cost = cost
        if not self.learning:
            return
        jac, value = self._stacked(sens, error, residual, residual_jac, n_weights)
        step = np.zeros((n_seeds, n_weights))
        live = np.flatnonzero(~resting)  # a resting seed takes no step
        step[live] = self._damped_step(jac[live], value[live], self.mu[live])
        fraction = self._bound(step, outcome.dq_dtheta, shape)
        step *= fraction[:, None]
        failed = ~np.isfinite(step).all(axis=1) & active  # the model of an unstable loop: no step, more damping
        self.mu[failed] = np.minimum(self.mu[failed] * 4.0, MU_MAX)
        if self.rest_below is not None:
            self._rest(target, sens, transient, error, linearized & ~undone & ~failed & active, n_weights)
            resting = self.resting & active
        step[~active | undone | failed | resting] = 0.0  # an undone seed measures its restored weights first
        fraction[failed | resting] = 0.0
        self.predicted = 0.5 * ((value + np.einsum("smp,sp->sm", jac, step)) ** 2).sum(axis=1)
        self.predicted[resting] = np.nan  # no step: nothing for the trust region to compare
        self.previous = theta.copy()
        theta[:, self.rule.learn_dofs, :] += step.reshape((n_seeds,) + shape)
        self.step_sizes[:, self.cycle] = np.where(active, fraction, 0.0)

    def summary_per_seed(self) -> dict[str, list]:
        """summary.json entries: with rest, how many cycles each seed had linearized."""
        if self.rest_below is None:
            return {}
        return {"linearized_cycles": [int(n) for n in self.linearized.sum(axis=1)]}

    def _stacked(self, sens: np.ndarray, error: np.ndarray, residual: np.ndarray | None,
                 residual_jac: np.ndarray | None, n_weights: int) -> tuple[np.ndarray, np.ndarray]:
        """The model's rows and values, ``[G; R]`` (S, M, P) and ``[e; r]`` (S, M)."""
        rows, values = [sens], [error]
        if residual is not None:
            rows.append(residual_jac.reshape(sens.shape[0], -1, n_weights))
            values.append(residual)
        return np.concatenate(rows, axis=1), np.concatenate(values, axis=1)

    def _model_gain(self, jac: np.ndarray, value: np.ndarray, which: np.ndarray) -> np.ndarray:
        """The largest lowering of the cost the model allows, ``C - C_model`` (S,) of the Gauss-Newton step, for the
        seeds ``which`` (S,) (NaN for the others)."""
        gain = np.full(len(which), np.nan)
        seeds = np.flatnonzero(which)
        if len(seeds):
            jac, value = jac[seeds], value[seeds]
            step = self._damped_step(jac, value, np.full(len(seeds), MU_MIN))
            after = 0.5 * ((value + np.einsum("smp,sp->sm", jac, step)) ** 2).sum(axis=1)
            gain[seeds] = 0.5 * (value**2).sum(axis=1) - after
        return gain

    def _rest_value(self, target: tuple[np.ndarray, np.ndarray] | None, sens: np.ndarray, error: np.ndarray,
                    active: np.ndarray, n_weights: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The model's rows and values with the prior at its final weights (``target_weights``: where the learning
        ends, not where the fading prior stands this cycle), and the cost they give (S,)."""
        residual, residual_jac = self._prior(target, active, final=True)
        jac, value = self._stacked(sens, error, residual, residual_jac, n_weights)
        return jac, value, 0.5 * (value**2).sum(axis=1)

    def _rest(self, target: tuple[np.ndarray, np.ndarray] | None, sens: np.ndarray, transient: np.ndarray | None,
              error: np.ndarray, candidates: np.ndarray, n_weights: int) -> None:
        """Seeds (of ``candidates``, just linearized) whose model predicts a gain below the floor go to rest, with
        that model (``G`` and the map of the start-up transient)."""
        jac, value, cost = self._rest_value(target, sens, error, candidates, n_weights)
        gain = self._model_gain(jac, value, candidates)
        sleeping = candidates & (gain < self.rest_below * cost)
        if not sleeping.any():
            return
        if self.rest_model is None:
            self.rest_model = np.zeros(sens.shape)
            self.rest_transient = None if transient is None else np.zeros(transient.shape)
        self.rest_model[sleeping] = sens[sleeping]
        if transient is not None and self.rest_transient is not None:
            self.rest_transient[sleeping] = transient[sleeping]
        self.resting |= sleeping
        self.rest_cost[sleeping] = 0.5 * (error[sleeping]**2).sum(axis=1)
        log.debug("cycle %d: seeds %s rest (predicted gain below %g of the cost)", self.cycle,
                  np.flatnonzero(sleeping).tolist(), self.rest_below)

    def _rest_error(self, outcome: CycleOutcome, resting: np.ndarray) -> np.ndarray:
        """(S, N nv) the measured error, with the start-up transient taken out by each resting seed's rest model
        (``e^ss = e + T (x_N - x_0)``, :mod:`fel.learning.closed_loop`); 0 for a seed not resting."""
        n_seeds = len(resting)
        error = np.where(resting[:, None], outcome.error.reshape(n_seeds, -1), 0.0)
        if self.rest_transient is not None and outcome.state_drift is not None and resting.any():
            shift = np.einsum("snji,si->snj", self.rest_transient, outcome.state_drift).reshape(n_seeds, -1)
            error = error + np.where(resting[:, None], shift, 0.0)
        return error

    def _wake(self, outcome: CycleOutcome, target: tuple[np.ndarray, np.ndarray] | None, active: np.ndarray,
              n_weights: int) -> None:
        """Resting seeds whose rest model predicts a gain of the floor or more, or whose feedback's part of the cost
        grew past ``WAKE_GROWTH`` times its rest level, wake (this cycle is linearized)."""
        self.resting &= active
        if not self.resting.any() or self.rest_model is None:
            return
        error = self._rest_error(outcome, self.resting)
        jac, value, cost = self._rest_value(target, self.rest_model, error, self.resting, n_weights)
        gain = self._model_gain(jac, value, self.resting)
        grown = 0.5 * (error**2).sum(axis=1) > WAKE_GROWTH * self.rest_cost  # the feedback's part: the prior's
        waking = self.resting & ((gain >= self.rest_below * cost) | grown | ~np.isfinite(cost))  # is constant at rest
        if waking.any():
            log.debug("cycle %d: seeds %s wake", self.cycle, np.flatnonzero(waking).tolist())
        self.resting &= ~waking

    def prior_weights(self) -> np.ndarray:
        """``w_j(h)`` (n_stab,) [N m/rad] of this cycle: from ``start_weights`` toward ``target_weights``, the
        difference halved every ``halflife`` learning cycles (module docstring)."""
        assert self.target_weights is not None
        if self.start_weights is None:
            return self.target_weights
        fade = 0.5 ** (max(self.cycle - self.skip_cycles, 0) / self.halflife)
        return self.target_weights + (self.start_weights - self.target_weights) * fade

    def _target_residual(self, outcome: CycleOutcome) -> tuple[np.ndarray, np.ndarray] | None:
        """The cycle's target residual ``(y_d - y*, d/dtheta)`` (``outcome.target_residual()``, unweighted), or None
        if the cost has no prior. Computed once per cycle: :meth:`_prior` weighs it for every use."""
        if self.target_weights is None or outcome.target_residual is None or not self.target_weights.any():
            return None
        return outcome.target_residual()

    def _prior(self, target: tuple[np.ndarray, np.ndarray] | None, active: np.ndarray, final: bool = False
               ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The weighted target residual ``w (y_d - y*)`` (S, M) and its Jacobian, or (None, None), from ``target``
        (:meth:`_target_residual`); ``final``: with the weights the prior fades to, not this cycle's."""
        if target is None:
            return None, None
        residual, jac = target
        n_stab = len(self.target_weights)
        prior = self.target_weights if final else self.prior_weights()
        weights = np.tile(prior, residual.shape[1] // n_stab)  # the samples are (step, role) ordered
        residual = np.where(active[:, None], residual * weights, 0.0)
        return residual, jac * weights[None, :, None, None]

    def _adapt(self, theta: np.ndarray, cost: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Trust region: compare the measured cost with the cost the last step's model predicted. Returns the seeds
        (S,) whose last step was taken back (``undo``)."""
        undone = np.zeros(len(cost), dtype=bool)
        measured = np.isfinite(self.predicted) & np.isfinite(self.cost) & active
        if not measured.any():
            return undone
        predicted_gain = self.cost - self.predicted
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = (self.cost - cost) / np.where(predicted_gain > 0, predicted_gain, np.nan)
        worse = measured & ~(rho >= 0.25)  # includes a raised cost and a NaN ratio
        better = measured & (rho > 0.75)
        self.mu = np.clip(np.where(worse, self.mu * 4.0, np.where(better, self.mu / 3.0, self.mu)), MU_MIN, MU_MAX)
        if self.undo and self.previous is not None:
            undone = measured & (cost > self.cost)
            theta[undone] = self.previous[undone]
            cost[undone] = self.cost[undone]  # back where the last step started
        self.predicted = np.full_like(self.predicted, np.nan)
        return undone

    @staticmethod
    def _damped_step(jac: np.ndarray, value: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """``-(H + lambda I)^-1 J^T r`` per seed, (S, P), with ``lambda = mu trace(H) / P``, ``mu`` (S,)."""
        hessian = np.einsum("smp,smq->spq", jac, jac)
        gradient = np.einsum("smp,sm->sp", jac, value)
        n_weights = hessian.shape[-1]
        scale = np.trace(hessian, axis1=1, axis2=2) / n_weights
        damped = hessian + (mu * np.where(scale > 0, scale, 1.0))[:, None, None] * np.eye(n_weights)
        finite = np.isfinite(damped).all(axis=(1, 2)) & np.isfinite(gradient).all(axis=1)
        damped[~finite], gradient[~finite] = np.eye(n_weights), np.nan
        return -safe_solve(damped, gradient[:, :, None])[:, :, 0]

    def _bound(self, step: np.ndarray, dq_dtheta: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
        """The fraction (S,) of ``step`` that moves no learning joint's ``q_d`` by more than ``max_change``."""
        if dq_dtheta is None or self.max_change is None:
            return np.ones(step.shape[0])
        change = np.einsum("nb,slb->snl", dq_dtheta, step.reshape((step.shape[0],) + tuple(shape)))
        largest = np.abs(change).max(axis=(1, 2))
        with np.errstate(divide="ignore"):
            return np.minimum(1.0, np.where(largest > 0, self.max_change / largest, 1.0))


class OnlineGaussNewtonLearner(Learner):
    """The online form (``learning.update: online``, for walkers): a damped Newton step spread over the cycle's
    control steps, on the quasi-static model (the feedback absorbs each feedforward change, ``de = -P J dtheta``)::

        theta += eta (H + lambda I)^-1 (J_k^T e_k - R_k^T r_k)      at every control step k
        H = sum_k (J_k^T P J_k + R_k^T R_k) of the previous cycle,   lambda = mu trace(H) / P

    ``eta = learning.step.eta`` (a cycle of such steps is about ``eta`` of one Newton step), ``mu =
    learning.step.damping``. The preconditioner moves the slow directions that one global step leaves behind (the
    walker torso's offset: a time constant of about 1300 cycles under the normalized step). The quasi-static model is
    poor for the basis' higher harmonics when the PD loop is slow (the arm), which the damping covers; a fixed-base
    robot should use the per-cycle rule, whose model is the closed loop's.
    """

    online = True

    def __init__(self, rule: FeedbackErrorLearner, skip_cycles: int, n_seeds: int, cycles: int,
                 target_weights: np.ndarray | None = None):
        super().__init__(rule, skip_cycles, n_seeds, cycles)
        self.target_weights = target_weights
        self._curvature: np.ndarray | None = None
        self._pending_rows: list[np.ndarray] = []  # this cycle's J_k (S, nv, P) and R_k (S, m, P), in step order
        self._pending_projected: list[np.ndarray] = []  # P J_k and R_k
        self._inverse: np.ndarray | None = None  # eta (H + lambda I)^-1 of the previous cycle, (S, P, P)

    def start_cycle(self, cycle: int) -> None:
        super().start_cycle(cycle)
        self._pending_rows, self._pending_projected = [], []
        if self._curvature is None:
            self._inverse = None
            return
        hessian = self._curvature
        n_weights = hessian.shape[-1]
        scale = np.trace(hessian, axis1=1, axis2=2) / n_weights
        damped = hessian + (self.rule.step.damping * np.where(scale > 0, scale, 1.0))[:, None, None] * np.eye(n_weights)
        finite = np.isfinite(damped).all(axis=(1, 2))
        damped[~finite] = np.eye(n_weights)
        self._inverse = self.rule.step.eta * safe_solve(damped, np.broadcast_to(np.eye(n_weights), damped.shape))
        self._inverse[~finite] = 0.0

    def observe(self, theta: np.ndarray, step: StepSignal, active: np.ndarray, last_step: bool) -> None:
        n_seeds = theta.shape[0]
        jac = np.where(active[:, None, None, None, None], step.jacobian(), 0.0)  # (S, 1, nv, n_learn, nb)
        shape = jac.shape[3:]
        flat = jac.reshape(n_seeds, -1, int(np.prod(shape)))  # (S, nv, P)
        error = np.where(active[:, None], step.error.reshape(n_seeds, -1), 0.0)  # (S, nv)
        flat_t = np.swapaxes(flat, 1, 2)  # (S, P, nv)
        gradient = (flat_t @ error[:, :, None])[:, :, 0]  # J^T e: the descent direction of 1/2 |e|^2
        self._pending_rows.append(flat)  # H's terms, summed at the cycle's end (_cycle_curvature)
        self._pending_projected.append(self.rule.projection @ flat)
        if self.target_weights is not None and step.target_residual is not None and self.target_weights.any():
            residual, residual_jac = step.target_residual()
            rows = (residual_jac * self.target_weights[None, :, None, None]).reshape(n_seeds, -1, flat.shape[-1])
            rows = np.where(active[:, None, None], rows, 0.0)
            value = np.where(active[:, None], residual * self.target_weights, 0.0)
            gradient = gradient - (np.swapaxes(rows, 1, 2) @ value[:, :, None])[:, :, 0]
            self._pending_rows.append(rows)
            self._pending_projected.append(rows)
        if self.learning and self._inverse is not None:
            change = (self._inverse @ gradient[:, :, None])[:, :, 0] * active[:, None]
            theta[:, self.rule.learn_dofs, :] += change.reshape((n_seeds,) + shape)
            self.step_sizes[:, self.cycle] = np.where(active, self.rule.step.eta, 0.0)

    def _cycle_curvature(self) -> np.ndarray | None:
        """``H = sum_k (J_k^T P J_k + R_k^T R_k)`` (S, P, P) of the cycle's steps, in one stacked product (None if
        the cycle had no step)."""
        if not self._pending_rows:
            return None
        rows = np.concatenate(self._pending_rows, axis=1)  # (S, rows of every step, P)
        return np.swapaxes(rows, 1, 2) @ np.concatenate(self._pending_projected, axis=1)

    def finish_cycle(self, theta: np.ndarray, outcome: CycleOutcome, active: np.ndarray) -> None:
        self._curvature = self._cycle_curvature()
