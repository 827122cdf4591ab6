"""The learning rule (Eq. 10): the update direction, the step normalization, and the torque sensitivity
J = df/dtheta against finite differences of the inverse dynamics along the primitive."""

import warnings

import numpy as np
import pytest

from fel.config.core import StepConfig, load_config
from fel.experiment import FixedBaseExperiment
from fel.learning.learner import (
    CycleOutcome,
    FeedbackErrorLearner,
    OnlineLearner,
    PerCycleLearner,
    StepSignal,
    _only_active,
)
from tests.support.closed_forms import two_link_closed_form


def test_update_is_step_times_sum_of_jt_e():
    rng = np.random.default_rng(0)
    jac = rng.standard_normal((2, 7, 3, 1, 4))  # (S, N, nv, n_learn, n_basis)
    error = rng.standard_normal((2, 7, 3))
    theta = np.zeros((2, 2, 4))
    learner = FeedbackErrorLearner(StepConfig(rule="constant", alpha=0.1), np.array([1]), np.eye(3))
    learner.update(theta, jac, error, np.array([True, False]))
    expected = 0.1 * sum(jac[0, k].reshape(3, 4).T @ error[0, k] for k in range(7))
    assert np.allclose(theta[0, 1], expected, rtol=0, atol=1e-12)
    assert np.all(theta[0, 0] == 0) and np.all(theta[1] == 0)  # other DoF and the inactive seed untouched


def test_normalized_step_makes_eta_the_step_on_the_stiffest_direction():
    """alpha = eta / lambda_max(sum_k J_k^T P J_k): scaling J by 10 (a 10x heavier robot) scales alpha by 1/100."""
    rng = np.random.default_rng(1)
    jac = rng.standard_normal((1, 5, 2, 1, 3))
    projection = np.diag([0.0, 1.0])
    learner = FeedbackErrorLearner(StepConfig(rule="normalized", eta=0.5), np.array([0]), projection)
    alpha = learner.step_size(jac)[0]
    flat = jac[0].reshape(5, 2, 3)
    curvature = sum(flat[k].T @ projection @ flat[k] for k in range(5))
    assert np.isclose(alpha, 0.5 / np.linalg.eigvalsh(curvature)[-1], rtol=1e-12, atol=0)
    assert np.isclose(learner.step_size(10 * jac)[0], alpha / 100, rtol=1e-12, atol=0)


@pytest.mark.parametrize("gradient", ["mass_matrix", "full"])
def test_torque_sensitivity_matches_finite_differences_of_rnea(root, gradient):
    """J . dtheta against [f(traj(theta + e dtheta)) - f(traj(theta - e dtheta))] / 2e over a cycle of the arm.
    'full' is exact (rel. 1e-6); 'mass_matrix' (the paper's Eq. 10) keeps only M dqdd/dtheta and misses the
    df/dq and df/dv terms: 4.9 % of the signal here."""
    config = load_config(root / "configs" / "arm.yaml", [f"learning.gradient={gradient}"])
    experiment = FixedBaseExperiment(config)
    theta, g = experiment.initial_weights(3)
    theta, g = theta[None], g[None]
    primitive = experiment.primitive
    rng = np.random.default_rng(2)
    direction = np.zeros_like(theta)
    direction[0, 1] = rng.standard_normal(theta.shape[2])

    def torques(weights):  # the primitive settled on its limit cycle for these weights, as in a run
        cycle = primitive.cycle(weights, g, primitive.settle(weights, g))
        q, v, a = experiment._full_configuration(cycle)  # noqa: SLF001 - the feedforward's torque sensitivity, an internal
        return np.array([experiment.robot.inverse_dynamics(q[0, k], v[0, k], a[0, k]) for k in range(q.shape[1])])

    eps = 1e-3
    numeric = (torques(theta + eps * direction) - torques(theta - eps * direction)) / (2 * eps)
    cycle = primitive.cycle(theta, g, primitive.settle(theta, g))
    q, v, a = experiment._full_configuration(cycle)  # noqa: SLF001 - the feedforward's torque sensitivity, an internal
    joints = experiment.law.joints[experiment.learn_dofs]
    jac = experiment._torque_sensitivity(experiment.robot, (q, v, a, cycle), joints)  # noqa: SLF001 - the feedforward's torque sensitivity, an internal
    predicted = np.einsum("nrlb,lb->nr", jac[0], direction[0, experiment.learn_dofs])
    relative = np.abs(predicted - numeric).max() / np.abs(numeric).max()
    if gradient == "full":
        assert relative < 1e-6
    else:
        # Eq. 10 exactly: M(q_d) from the closed-form two-link equations times dqdd_d/dtheta along the direction
        along = cycle.dqdd_dtheta @ direction[0, 1]  # (N,) d(qdd_d of the elbow) for the perturbation
        expected = np.array([two_link_closed_form(q[0, k], v[0, k], a[0, k], 1.0, 1.0)[0][:, 1] * along[k]
                             for k in range(q.shape[1])])
        assert np.abs(predicted - expected).max() < 1e-9 * np.abs(expected).max()
        assert 0.03 < relative < 0.07  # what Eq. 10 leaves out: 4.9 % here


def _problem(seed=0, n_seeds=2, steps=5, nv=2, n_basis=3):
    """A random J (S, N, nv, 1, n_basis) and e (S, N, nv)."""
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n_seeds, steps, nv, 1, n_basis)), rng.standard_normal((n_seeds, steps, nv))


def _gradient(jac, error):
    """sum_k J_k^T e_k per seed, (S, n_basis), by an explicit loop."""
    return np.array([sum(jac[s, k, :, 0].T @ error[s, k] for k in range(jac.shape[1])) for s in range(len(jac))])


def test_only_active_zeroes_the_rows_of_inactive_seeds():
    array = np.full((3, 2, 4), np.nan)
    array[1] = 7.0
    active = np.array([False, True, False])
    kept = _only_active(array, active)
    assert kept.shape == (3, 2, 4)
    assert np.array_equal(kept[1], np.full((2, 4), 7.0)) and np.array_equal(kept[[0, 2]], np.zeros((2, 2, 4)))
    five = np.ones((3, 1, 2, 1, 4))
    assert np.array_equal(_only_active(five, active), five * active[:, None, None, None, None])
    assert _only_active(array, np.ones(3, dtype=bool)) is array  # all active: the array itself


def test_update_adds_to_theta_and_reports_per_seed_norms():
    """theta += alpha J^T e on the learning rows only (a float index array is taken as indices); the update reports
    alpha, |J^T e| and |change| per seed."""
    jac, error = _problem()
    theta = np.arange(2 * 3 * 3, dtype=float).reshape(2, 3, 3)
    start = theta.copy()
    learner = FeedbackErrorLearner(StepConfig(rule="constant", alpha=0.1), np.array([2.0]), np.eye(2))
    assert learner.learn_dofs.dtype.kind == "i"
    update = learner.update(theta, jac, error, np.array([True, True]))
    gradient = _gradient(jac, error)
    np.testing.assert_allclose(theta[:, 2], start[:, 2] + 0.1 * gradient, rtol=0, atol=1e-12)
    assert np.array_equal(theta[:, :2], start[:, :2])
    np.testing.assert_allclose(update.alpha, [0.1, 0.1], rtol=1e-15, atol=0)
    np.testing.assert_allclose(update.gradient_norm, np.linalg.norm(gradient, axis=1), rtol=1e-12, atol=0)
    np.testing.assert_allclose(update.step_norm, 0.1 * np.linalg.norm(gradient, axis=1), rtol=1e-12, atol=0)


def test_update_takes_a_given_alpha_or_curvature():
    """``alpha`` given: used as it is (times active); ``curvature`` given: the normalized step comes from it, not
    from ``J``."""
    jac, error = _problem(1)
    learner = FeedbackErrorLearner(StepConfig(rule="normalized", eta=0.5), np.array([0]), np.eye(2))
    theta = np.zeros((2, 1, 3))
    update = learner.update(theta, jac, error, np.array([True, False]), alpha=np.array([0.02, 0.02]))
    np.testing.assert_allclose(update.alpha, [0.02, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(theta[0, 0], 0.02 * _gradient(jac, error)[0], rtol=0, atol=1e-12)
    curvature = np.stack([np.diag([4.0, 2.0, 1.0]), np.diag([8.0, 1.0, 1.0])])
    update = learner.update(np.zeros((2, 1, 3)), jac, error, np.array([True, True]), curvature=curvature)
    np.testing.assert_allclose(update.alpha, [0.5 / 4.0, 0.5 / 8.0], rtol=1e-14, atol=0)


@pytest.mark.parametrize("rule", ["constant", "normalized"])
def test_step_size_decays_as_one_over_one_plus_updates_over_decay_cycles(rule):
    """alpha_h = alpha_0 / (1 + h / h_0) with h the whole-cycle updates so far (h_0 = 2: 1, 1/1.5, 1/2, 1/2.5);
    an update with ``count=False`` (online, within a cycle) does not advance h; no decay without decay_cycles."""
    jac, error = _problem(2)
    step = StepConfig(rule=rule, alpha=0.3, eta=0.5, decay_cycles=2.0)
    learner = FeedbackErrorLearner(step, np.array([0]), np.eye(2))
    first = FeedbackErrorLearner(StepConfig(rule=rule, alpha=0.3, eta=0.5), np.array([0]), np.eye(2)).step_size(jac)
    theta = np.zeros((2, 1, 3))
    for h in range(4):
        np.testing.assert_allclose(learner.step_size(jac), first / (1 + h / 2.0), rtol=1e-14, atol=0)
        learner.update(theta, jac, error, np.array([True, True]), count=False)
        assert learner.updates == h
        update = learner.update(theta, jac, error, np.array([True, True]))
        np.testing.assert_allclose(update.alpha, first / (1 + h / 2.0), rtol=1e-14, atol=0)
        assert learner.updates == h + 1
    steady = FeedbackErrorLearner(StepConfig(rule=rule, alpha=0.3, eta=0.5), np.array([0]), np.eye(2))
    for _ in range(3):
        steady.update(theta, jac, error, np.array([True, True]))
    np.testing.assert_allclose(steady.step_size(jac), first, rtol=0, atol=0)


def test_normalized_step_is_zero_without_curvature_and_eta_over_a_small_one():
    """lambda_max = 0 (J = 0, nothing to learn): alpha = 0, with no division warning; lambda_max = 0.25 < 1:
    alpha = eta / 0.25."""
    learner = FeedbackErrorLearner(StepConfig(rule="normalized", eta=0.5), np.array([0]), np.eye(2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(learner.step_size(np.zeros((2, 3, 2, 1, 4))), [0.0, 0.0])
    jac = np.zeros((1, 1, 2, 1, 4))
    jac[0, 0, 0, 0, 1] = 0.5  # H = diag(0, 0.25, 0, 0)
    np.testing.assert_allclose(learner.step_size(jac), [2.0], rtol=1e-14, atol=0)


def _outcome(jac, error):
    return CycleOutcome(feedback=np.zeros(len(jac)), error=error, jacobian=lambda: jac)


def test_per_cycle_learner_updates_between_the_skipped_and_the_last_cycle():
    """skip_cycles = 1 of 4 cycles: cycles 1 and 2 update (each by alpha J^T e), cycles 0 and 3 only measure; a seed
    stopped (inactive, its J and e NaN) keeps its theta and step 0."""
    jac, error = _problem(3)
    jac[1], error[1] = np.nan, np.nan
    learner = PerCycleLearner(FeedbackErrorLearner(StepConfig(rule="constant", alpha=0.1), np.array([0]), np.eye(2)),
                              skip_cycles=1, n_seeds=2, cycles=4)
    assert not learner.learning  # before the first cycle
    theta = np.ones((2, 1, 3))
    active = np.array([True, False])
    changes = []
    for cycle in range(4):
        learner.start_cycle(cycle)
        before = theta.copy()
        learner.observe(theta, None, active, True)  # per cycle: the steps change nothing
        assert np.array_equal(theta, before)
        learner.finish_cycle(theta, _outcome(jac, error), active)
        changes.append(theta[0, 0] - before[0, 0])
    step = 0.1 * _gradient(jac, error)[0]
    for cycle, expected in enumerate([0 * step, step, step, 0 * step]):
        np.testing.assert_allclose(changes[cycle], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(learner.step_sizes, [[0, 0.1, 0.1, 0], [0, 0, 0, 0]], rtol=0, atol=1e-15)
    assert np.array_equal(theta[1], np.ones((1, 3)))


def test_online_learner_steps_with_the_previous_cycles_curvature():
    """Online, 4 cycles (skip 1): cycle 0 only measures H_0 = sum_k J_k^T J_k; cycles 1 and 2 add alpha_h J_k^T e_k
    at every step with alpha_h = eta / lambda_max(H_{h-1}) / (1 + h' / h_0), h' the updates counted so far (once per
    cycle, on its last step); the last cycle (3) only measures. A stopped seed (NaN J and e) keeps its theta."""
    jac, error = _problem(4, steps=4)
    jac[1], error[1] = np.nan, np.nan
    rule = FeedbackErrorLearner(StepConfig(rule="normalized", eta=0.5, decay_cycles=1.0), np.array([0]), np.eye(2))
    learner = OnlineLearner(rule, skip_cycles=1, n_seeds=2, cycles=4)
    scale = [1.0, 2.0, 3.0, 4.0]  # J of cycle h is scale[h] J: H_h = scale[h]^2 H
    theta = np.zeros((2, 1, 3))
    active = np.array([True, False])
    changes = []
    for cycle in range(4):
        learner.start_cycle(cycle)
        before = theta.copy()
        for k in range(4):
            signal = StepSignal(q=np.zeros((2, 1)), q_desired=np.zeros((2, 1)), error=error[:, k:k + 1],
                                jacobian=lambda k=k, c=cycle: scale[c] * jac[:, k:k + 1])
            learner.observe(theta, signal, active, k == 3)
        learner.finish_cycle(theta, _outcome(jac, error), active)
        changes.append(theta[0, 0] - before[0, 0])
    flat = jac[0, :, :, 0]  # (N, nv, n_basis)
    alpha = 0.5 / np.linalg.eigvalsh(sum(flat[k].T @ flat[k] for k in range(4)))[-1]  # eta / lambda_max(H)
    alphas = [0.0, alpha, alpha / 4.0 / 2.0, 0.0]  # cycle 1: H_0, no update yet; cycle 2: H_1 = 4 H, one update
    gradient = _gradient(jac, error)[0]
    for cycle in range(4):
        np.testing.assert_allclose(changes[cycle], alphas[cycle] * scale[cycle] * gradient, rtol=1e-12, atol=1e-15)
    assert rule.updates == 2
    np.testing.assert_allclose(learner.step_sizes, [alphas, [0, 0, 0, 0]], rtol=1e-12, atol=0)
    assert np.array_equal(theta[1], np.zeros((1, 3)))
