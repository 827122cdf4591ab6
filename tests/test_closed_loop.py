"""The second-order rule's model, checked against independent references: the ABA derivatives against finite
differences, the zero-order hold against the double integrator's closed form, the periodic solution against a
brute-force simulation of the same linear recursion, and G = de/dtheta against finite differences through fel's own
simulation (the test oracle the issue names; on hardware each would cost a cycle per weight)."""

import numpy as np
import pytest

import fel.experiment.base as base
from fel.config.core import load_config
from fel.learning.closed_loop import periodic_sensitivity, zero_order_hold
from fel.learning.learner import PerCycleLearner
from fel.model.robot import Robot
from fel.runs.build import build_experiment


def test_forward_dynamics_derivatives_match_finite_differences(root):
    """da/dq, da/dv against central differences of ABA (1e-6 of 1 + da/dq's largest entry), and M^-1 against the
    inverse of CRBA (1e-12)."""
    robot = Robot(root / "robots" / "two_link_arm.urdf")
    rng = np.random.default_rng(3)
    q, v, tau = rng.uniform(-2, 2, (3, 4, 2))
    da_dq, da_dv, minv = robot.forward_dynamics_derivatives(q, v, tau)
    eps = 1e-6
    for i in range(4):
        for j, step in enumerate(np.eye(2) * eps):
            aba = robot.forward_dynamics
            fd_q = aba(q[i] + step, v[i], tau[i]) - aba(q[i] - step, v[i], tau[i])
            fd_v = aba(q[i], v[i] + step, tau[i]) - aba(q[i], v[i] - step, tau[i])
            scale = 1.0 + np.abs(da_dq[i]).max()
            assert np.allclose(da_dq[i][:, j], fd_q / (2 * eps), rtol=0, atol=1e-6 * scale)
            assert np.allclose(da_dv[i][:, j], fd_v / (2 * eps), rtol=0, atol=1e-6 * scale)
        assert np.allclose(minv[i], np.linalg.inv(robot.mass_matrix(q[i])), rtol=0, atol=1e-12)


def test_batched_expm_matches_scipy():
    """Against scipy.linalg.expm on random matrices of small and large norm (rel. 1e-12)."""
    from scipy.linalg import expm

    from fel.learning.closed_loop import batched_expm

    rng = np.random.default_rng(5)
    for scale in (0.01, 1.0, 30.0):
        matrices = scale * rng.standard_normal((6, 5, 5))
        expected = np.array([expm(m) for m in matrices])
        assert np.allclose(batched_expm(matrices), expected, rtol=1e-11, atol=1e-12 * np.abs(expected).max())


def test_zero_order_hold_of_a_double_integrator_is_exact():
    """m x'' = u held over dt: Phi = [[1, dt], [0, 1]], Gam = [dt^2 / (2 m), dt / m] (to 1e-12)."""
    m, dt = 2.5, 0.01
    phi, gam = zero_order_hold(np.zeros((1, 1)), np.zeros((1, 1)), np.full((1, 1), 1 / m), dt)
    assert np.allclose(phi, [[1, dt], [0, 1]], rtol=0, atol=1e-12)
    assert np.allclose(gam, [[dt**2 / (2 * m)], [dt / m]], rtol=0, atol=1e-12)


def test_periodic_sensitivity_matches_a_brute_force_simulation():
    """A random stable periodic (time-varying) closed loop driven by a periodic input W_k dtheta: simulating the same
    linear recursion for 200 periods converges to the response G dtheta that the closed form gives (to 1e-9)."""
    rng = np.random.default_rng(0)
    n_steps, nv, n_roles, n_weights = 12, 2, 2, 3
    phi = 0.9 * np.eye(2 * nv) + 0.03 * rng.standard_normal((1, n_steps, 2 * nv, 2 * nv))
    gam = 0.02 * rng.standard_normal((1, n_steps, 2 * nv, nv))
    gain = np.hstack([np.diag([4.0, 3.0]), np.diag([1.0, 0.8])])
    actuation, mask = np.eye(nv), np.array([0.0, 1.0])
    w = rng.standard_normal((1, n_steps, nv, n_weights))
    d = rng.standard_normal((1, n_steps, n_roles, n_weights))
    g, psi = periodic_sensitivity(phi, gam, gain, actuation, mask, w, d)
    assert np.abs(np.linalg.eigvals(psi[0, -1])).max() < 0.9  # the loop is stable, so the brute force converges
    dtheta = rng.standard_normal(n_weights)
    x = np.zeros(2 * nv)
    for _ in range(200):
        errors = []
        for k in range(n_steps):
            base_change = d[0, k] @ dtheta
            errors.append(actuation @ (mask * (base_change - gain @ x)))
            tau = w[0, k] @ dtheta + actuation @ (base_change - gain @ x)
            x = phi[0, k] @ x + gam[0, k] @ tau
    assert np.allclose(np.array(errors), g[0] @ dtheta, rtol=0, atol=1e-9)


def _settled_run(experiment, theta, g0, captured, cycles=8):
    experiment.initial_weights = lambda seed: (theta.copy(), g0.copy())
    experiment.run([0], cycles)
    return captured["error"][0].copy(), captured["outcome"]


@pytest.fixture
def settled_arm(root, monkeypatch):
    """The arm with learning off for 8 cycles (the loop settles on its periodic orbit), capturing the last cycle."""
    config = load_config(root / "configs" / "arm.yaml", ["learning.skip_cycles=7", "run.cycles=8",
                                                           "learning.step.rule=normalized"])
    experiment = build_experiment(config)
    captured = {}

    class Capture(PerCycleLearner):
        def finish_cycle(self, theta, outcome, active):
            captured["outcome"], captured["error"] = outcome, outcome.error.copy()

    original = base.build_learner
    monkeypatch.setattr(base, "build_learner", lambda learning, *args: Capture(
        original(learning, *args).rule, learning.skip_cycles, args[2], args[3]))
    return experiment, captured


def test_closed_loop_sensitivity_matches_finite_differences_through_the_simulation(settled_arm):
    """G dtheta against [e(theta + eps dtheta) - e(theta - eps dtheta)] / 2 eps of settled cycles: within 3 % (1.3 %
    measured; the model linearizes each control step once, at its start). The quasi-static model -P J, which assumes
    the feedback absorbs every feedforward change, is off by more than 100 %."""
    experiment, captured = settled_arm
    theta0, g0 = experiment.initial_weights(0)
    error, outcome = _settled_run(experiment, theta0, g0, captured)
    sensitivity = outcome.closed_loop().sensitivity[0]
    learn = experiment.learn_dofs
    direction = np.zeros_like(theta0)
    direction[learn] = np.random.default_rng(1).standard_normal((len(learn), theta0.shape[1]))
    eps = 1e-3
    plus, _ = _settled_run(experiment, theta0 + eps * direction, g0, captured)
    minus, _ = _settled_run(experiment, theta0 - eps * direction, g0, captured)
    numeric = (plus - minus) / (2 * eps)
    predicted = np.einsum("nrlb,lb->nr", sensitivity, direction[learn])
    assert np.abs(predicted - numeric).max() < 0.03 * np.abs(numeric).max()
    quasi_static = -np.einsum("nrlb,lb->nr", outcome.jacobian()[0], direction[learn]) * (np.abs(error).max(0) > 0)
    assert np.abs(quasi_static - numeric).max() > 1.0 * np.abs(numeric).max()


def test_steady_error_of_a_settled_cycle_is_its_error(settled_arm):
    """On the periodic orbit the start-up transient is zero: e^ss = e (to 2 % of |e|)."""
    experiment, captured = settled_arm
    theta0, g0 = experiment.initial_weights(0)
    error, outcome = _settled_run(experiment, theta0, g0, captured)
    steady = outcome.closed_loop().steady_error[0]
    assert np.abs(steady - error).max() < 0.02 * np.abs(error).max()


def test_steady_error_takes_the_start_up_transient_out(settled_arm):
    """Cycle 0 starts the plant at rest on its targets, off the periodic orbit: its measured error holds a start-up
    transient. e^ss of that cycle (the transient taken out with the linear model) is much closer to the error of the
    settled cycle 7 than the measured one is (measured: 2.5 % against 70 % of |e|; bound: under half of the raw
    distance and under 10 %). A wrong sign of the transient term fails it (checked), which the settled-cycle test
    above cannot see."""
    experiment, captured = settled_arm
    theta0, g0 = experiment.initial_weights(0)
    settled, _ = _settled_run(experiment, theta0, g0, captured, cycles=8)
    first, outcome = _settled_run(experiment, theta0, g0, captured, cycles=1)
    steady = outcome.closed_loop().steady_error[0]
    scale = np.abs(settled).max()
    raw, corrected = np.abs(first - settled).max() / scale, np.abs(steady - settled).max() / scale
    assert corrected < 0.5 * raw and corrected < 0.1, (raw, corrected)
