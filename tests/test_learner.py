"""The learning rule (Eq. 10): the update direction, the step normalization, and the torque sensitivity
J = df/dtheta against finite differences of the inverse dynamics along the primitive."""

import numpy as np
import pytest

from fel.config.core import StepConfig, load_config
from fel.experiment import FixedBaseExperiment
from fel.learning.learner import FeedbackErrorLearner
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
