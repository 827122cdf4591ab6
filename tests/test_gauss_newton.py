"""The second-order rule: on an exactly linear model it solves in one step and keeps its bound; its trust region
reacts to the measured cost; on the arm it reaches 1 % in a few cycles, and the sign-flipped step does not."""

from dataclasses import dataclass

import numpy as np
import pytest

from fel.config.core import StepConfig, load_config
from fel.experiment import FixedBaseExperiment
from fel.learning.gauss_newton import GaussNewtonLearner
from fel.learning.learner import CycleOutcome, FeedbackErrorLearner


@dataclass
class Model:
    sensitivity: np.ndarray
    steady_error: np.ndarray


def linear_problem(seed=0, n_steps=20, n_basis=4):
    """e(theta) = e0 + G (theta - theta0) exactly, one learning DoF."""
    rng = np.random.default_rng(seed)
    g = rng.standard_normal((1, n_steps, 2, 1, n_basis))
    e0 = rng.standard_normal((1, n_steps, 2))
    theta0 = np.zeros((1, 2, n_basis))
    dq = rng.standard_normal((n_steps, n_basis))

    def outcome(theta):
        error = e0 + np.einsum("snrlb,slb->snr", g, theta[:, 1:2] - theta0[:, 1:2])
        return CycleOutcome(feedback=np.abs(error).sum(axis=2).mean(axis=1), error=error, jacobian=lambda: None,
                            closed_loop=lambda: Model(g, error), dq_dtheta=dq)

    return outcome, theta0.copy(), g, e0, dq


def learner(max_change=None, damping=1e-8, cycles=10):
    step = StepConfig(rule="gauss_newton", damping=damping, max_change=max_change)
    return GaussNewtonLearner(FeedbackErrorLearner(step, np.array([1]), np.eye(2)), 0, 1, cycles)


def test_an_exactly_linear_problem_is_solved_in_one_step():
    outcome, theta, g, e0, _ = linear_problem()
    rule = learner()
    rule.start_cycle(0)
    rule.finish_cycle(theta, outcome(theta), np.ones(1, bool))
    flat = g.reshape(-1, g.shape[-1])
    best = np.linalg.lstsq(flat, -e0.reshape(-1), rcond=None)[0]
    assert np.allclose(theta[0, 1], best, rtol=0, atol=1e-6)
    assert np.all(theta[0, 0] == 0)  # only the learning DoF moves


def test_a_step_never_moves_the_forward_trajectory_by_more_than_the_bound():
    outcome, theta, *_, dq = linear_problem(seed=1)
    rule = learner(max_change=0.01)
    for cycle in range(5):
        before = theta.copy()
        rule.start_cycle(cycle)
        rule.finish_cycle(theta, outcome(theta), np.ones(1, bool))
        change = np.abs(dq @ (theta - before)[0, 1]).max()
        assert change <= 0.01 + 1e-12
    assert rule.step_sizes[0, 0] < 1.0  # the bound cut the first step


def test_a_step_that_raised_the_cost_grows_the_damping():
    outcome, theta, *_ = linear_problem(seed=2)
    rule = learner(damping=1e-3)
    rule.start_cycle(0)
    rule.finish_cycle(theta, outcome(theta), np.ones(1, bool))
    rule.start_cycle(1)
    worse = outcome(theta)
    worse.error = worse.error * 0 + 10.0
    worse.closed_loop = lambda: Model(outcome(theta).closed_loop().sensitivity, worse.error)
    mu = rule.mu.copy()
    rule.finish_cycle(theta, worse, np.ones(1, bool))
    assert rule.mu[0] == pytest.approx(4 * mu[0], rel=1e-12, abs=0)


def test_the_arm_learns_to_one_percent_in_a_few_cycles(root):
    """configs/arm.yaml (gauss_newton): 3 seeds below 1 % of the first cycle within 12 cycles (20 seeds x 30 cycles:
    worst 8, docs/method.md), and the forward trajectory lands on the target (|q1_d + q2_d - pi/2| < 0.02 rad)."""
    result = FixedBaseExperiment(load_config(root / "configs" / "arm.yaml")).run([0, 1, 2], 12)
    ratio = result.feedback_per_cycle / result.feedback_per_cycle[:, :1]
    assert not result.diverged.any()
    assert np.all(ratio[:, -1] < 0.01)
    assert np.all(result.target_error < 0.02)


def test_the_sign_flipped_step_does_not_learn(root, monkeypatch):
    original = GaussNewtonLearner._damped_step  # noqa: SLF001 - flips the rule's own step on purpose
    monkeypatch.setattr(GaussNewtonLearner, "_damped_step", staticmethod(lambda *a: -original(*a)))
    result = FixedBaseExperiment(load_config(root / "configs" / "arm.yaml")).run([0], 12)
    feedback = result.feedback_per_cycle[0]
    assert result.diverged[0] or np.nanmin(feedback[2:]) > 0.1 * feedback[0]


def test_the_primitive_lands_on_the_new_limit_cycle_after_an_update(root):
    """After an update, the shifted primitive's next cycle is the settled limit cycle of the new weights (1e-9 rad)."""
    experiment = FixedBaseExperiment(load_config(root / "configs" / "arm.yaml"))
    theta, g = experiment.initial_weights(0)
    theta, g = theta[None], g[None]
    primitive = experiment.primitive
    state = primitive.settle(theta, g)
    change = np.zeros_like(theta)
    change[0, 1] = np.random.default_rng(4).standard_normal(theta.shape[2])

    class Rollout:
        pass

    rollout = Rollout()
    rollout.state = state
    experiment.shift_primitive(rollout, change)
    shifted = primitive.cycle(theta + change, g, rollout.state)
    settled = primitive.cycle(theta + change, g, primitive.settle(theta + change, g))
    assert np.abs(shifted.q - settled.q).max() < 1e-9 and np.abs(shifted.qd - settled.qd).max() < 1e-8


def test_target_residual_jacobian_matches_finite_differences(root):
    """dr/dtheta of the prior (y_d - y*, the arm's q1_d + q2_d - pi/2) against central differences of the primitive's
    limit cycle: r is linear in theta, so they agree to round-off (1e-9 rad per unit weight)."""
    experiment = FixedBaseExperiment(load_config(root / "configs" / "arm.yaml"))
    theta, g = experiment.initial_weights(0)
    theta, g = theta[None], g[None]
    primitive = experiment.primitive
    def residual(weights, start=None):
        start = primitive.settle(theta, g) if start is None else start
        traj = primitive.cycle(weights, g, start)
        q_des = experiment._full_configuration(traj)[0]  # noqa: SLF001 - the prior's residual, an internal of the experiment
        return experiment._target_residual(q_des, traj)  # noqa: SLF001 - the prior's residual, an internal of the experiment

    _, jac = residual(theta)
    direction = np.zeros_like(theta)
    direction[0, 1] = np.random.default_rng(7).standard_normal(theta.shape[2])
    eps = 1e-3
    plus, minus = theta + eps * direction, theta - eps * direction
    up, down = residual(plus, primitive.settle(plus, g))[0], residual(minus, primitive.settle(minus, g))[0]
    numeric = (up - down) / (2 * eps)
    predicted = np.einsum("smlb,lb->sm", jac, direction[0, experiment.learn_dofs])
    assert np.abs(predicted - numeric).max() < 1e-9


def _online_costs(rule, jac, e0, cycles):
    """The cost 1/2 sum_k |e_k|^2 of each cycle of online updates on e_k = e0_k - J_k theta (the quasi-static model)."""
    from fel.learning.learner import StepSignal

    theta = np.zeros((1, 1, jac.shape[-1]))
    costs = []
    for cycle in range(cycles):
        rule.start_cycle(cycle)
        total = 0.0
        for k in range(len(jac)):
            error = e0[k] - np.einsum("srlb,slb->sr", jac[k], theta)
            total += 0.5 * float((error**2).sum())
            rule.observe(theta, StepSignal(q=np.zeros((1, 2)), q_desired=np.zeros((1, 2)), error=error[:, None],
                                           jacobian=lambda k=k: jac[k][None]), np.ones(1, bool), k == len(jac) - 1)
        rule.finish_cycle(theta, None, np.ones(1, bool))
        costs.append(total)
    return np.array(costs)


def test_the_online_form_moves_the_weak_directions_too():
    """On the model it assumes (e_k = e0_k - J_k theta, one stiff and one weak direction), 10 cycles of the online
    damped Newton form leave under 2 % of the initial excess cost over the least-squares floor (measured 1.2 %: online
    steps within a cycle bias the fixed point slightly), where the online normalized Eq. 10 leaves over 30 %."""
    from fel.learning.gauss_newton import OnlineGaussNewtonLearner
    from fel.learning.learner import OnlineLearner

    rng = np.random.default_rng(3)
    jac = rng.standard_normal((30, 1, 2, 1, 4)) * np.array([10.0, 0.1, 1.0, 0.01])
    e0 = rng.standard_normal((30, 1, 2))
    residual = np.linalg.lstsq(jac.reshape(-1, 4), e0.reshape(-1), rcond=None)[1]
    floor = 0.5 * float(residual[0])
    newton = OnlineGaussNewtonLearner(FeedbackErrorLearner(StepConfig(rule="gauss_newton", eta=0.5, damping=1e-6),
                                                           np.array([0]), np.eye(2)), 1, 1, 12)
    normalized = OnlineLearner(FeedbackErrorLearner(StepConfig(rule="normalized", eta=0.5), np.array([0]), np.eye(2)),
                               1, 1, 12)
    second, first = _online_costs(newton, jac, e0, 12), _online_costs(normalized, jac, e0, 12)
    start = second[0] - floor
    assert second[-1] - floor < 0.02 * start
    assert first[-1] - floor > 0.3 * start
