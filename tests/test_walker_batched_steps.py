"""The walker control step's batched pieces against the one-at-a-time or per-step forms they replaced:

- ``swing_heights`` (one framesForwardKinematics per group of walkers) equals ``swing_height`` seed by seed (0.0);
- ``closed_loop_step`` (maps ``B_theta K_k`` and ``A_k - B_k K_k`` made once) equals the einsum form
  ``B_theta K_k S_k`` and ``(A_k - B_k K_k) S_k + B_k dh_k`` (rtol 1e-13, atol 1e-12: sums reordered);
- the online Gauss-Newton learner's curvature, one stacked product at the cycle's end, equals the sum of every
  step's ``J_k^T P J_k + R_k^T R_k`` (rtol 1e-12, atol 1e-12), and its weight changes are those of a step-by-step
  sum (the same rtol and atol).
"""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np

from fel.config.core import StepConfig, load_config
from fel.learning.gauss_newton import OnlineGaussNewtonLearner
from fel.learning.learner import FeedbackErrorLearner, StepSignal
from fel.walker.experiment import WalkerExperiment
from fel.walker.lqr import PeriodicLQR, closed_loop_step
from fel.walker.pinned_batch import MAX_COPIES
from fel.walker.touchdown import swing_height, swing_heights

ROOT = Path(__file__).resolve().parents[1]


def test_swing_heights_equal_swing_height_seed_by_seed():
    plant = WalkerExperiment(load_config(ROOT / "configs" / "biped.yaml")).plant
    rng = np.random.default_rng(23)
    count = MAX_COPIES + 4  # two groups
    q = rng.normal(0.0, 0.3, (count, plant.pinned.nv))
    stances = [plant.pinned.legs[i % 2] for i in range(count)]
    heights = swing_heights(plant, q, stances)
    assert np.array_equal(heights, [swing_height(plant, q[i], stances[i]) for i in range(count)])
    assert swing_heights(plant, q[:0], []).shape == (0,)


def test_closed_loop_step_equals_its_einsum_form():
    rng = np.random.default_rng(29)
    steps, n, m, n_basis, seeds = 6, 3, 2, 5, 4
    lqr = types.SimpleNamespace(actuator_torque_map=rng.normal(size=(n, m)), gains=rng.normal(size=(steps, m, 2 * n)),
                                cycle=types.SimpleNamespace(transition=rng.normal(size=(steps, 2 * n, 2 * n)),
                                                            input=rng.normal(size=(steps, 2 * n, m))))
    lqr.closed_loop_maps = types.MethodType(PeriodicLQR.closed_loop_maps, lqr)
    sensitivity, hips = rng.normal(size=(seeds, 2 * n, n_basis)), rng.normal(size=(seeds, m, n_basis))
    for k in range(steps):
        jacobian, following = closed_loop_step(lqr, k, sensitivity, hips)
        gain, a, b = lqr.gains[k], lqr.cycle.transition[k], lqr.cycle.input[k]
        np.testing.assert_allclose(jacobian, np.einsum("ij,jk,skb->sib", lqr.actuator_torque_map, gain, sensitivity),
                                   rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(following, np.einsum("ij,sjb->sib", a - b @ gain, sensitivity)
                                   + np.einsum("ij,sjb->sib", b, hips), rtol=1e-13, atol=1e-12)


def test_online_gauss_newton_curvature_is_the_sum_of_its_steps():
    """Cycle 0 gathers H (no step yet); cycle 1's weight changes use eta (H + mu trace(H)/P I)^-1 with H summed here
    step by step, so they check the stacked product."""
    rng = np.random.default_rng(31)
    seeds, steps, nv, n_basis, eta, damping = 3, 12, 3, 4, 0.5, 1e-3
    projection = np.diag([1.0, 0.0, 1.0])
    learner = OnlineGaussNewtonLearner(FeedbackErrorLearner(StepConfig(rule="gauss_newton", eta=eta, damping=damping),
                                                            np.array([0]), projection), 0, seeds, 3, np.array([2.0]))
    theta = np.zeros((seeds, 1, n_basis))
    active = np.array([True, False, True])
    inverse = None
    for cycle in range(2):
        learner.start_cycle(cycle)
        expected_theta, hessian = theta.copy(), np.zeros((seeds, n_basis, n_basis))
        for _ in range(steps):
            jac = rng.normal(size=(seeds, 1, nv, 1, n_basis))
            error = rng.normal(size=(seeds, 1, nv))
            residual, residual_jac = rng.normal(size=(seeds, 1)), rng.normal(size=(seeds, 1, 1, n_basis))
            step = StepSignal(q=np.zeros((seeds, nv)), q_desired=np.zeros((seeds, nv)), error=error,
                              jacobian=lambda jac=jac: jac,
                              target_residual=lambda r=residual, j=residual_jac: (r, j))
            flat = np.where(active[:, None, None], jac.reshape(seeds, nv, n_basis), 0.0)
            rows = np.where(active[:, None, None], (residual_jac * 2.0).reshape(seeds, 1, n_basis), 0.0)
            gradient = (np.einsum("srp,sr->sp", flat, np.where(active[:, None], error[:, 0], 0.0))
                        - np.einsum("smp,sm->sp", rows, np.where(active[:, None], residual * 2.0, 0.0)))
            hessian += np.einsum("srp,rq,sqc->spc", flat, projection, flat) + np.einsum("smp,smc->spc", rows, rows)
            if inverse is not None:
                expected_theta[:, 0] += np.einsum("spc,sc->sp", inverse, gradient) * active[:, None]
            learner.observe(theta, step, active, False)
        learner.finish_cycle(theta, None, active)
        np.testing.assert_allclose(theta, expected_theta, rtol=1e-12, atol=1e-12)
        scale = np.trace(hessian, axis1=1, axis2=2) / n_basis
        damped = hessian + (damping * np.where(scale > 0, scale, 1.0))[:, None, None] * np.eye(n_basis)
        inverse = eta * np.linalg.inv(damped)
    assert np.abs(theta[[0, 2]]).max() > 0.0 and not theta[1].any()  # cycle 1 stepped, the idle seed did not
