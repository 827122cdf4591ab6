"""The arm URDFs against the closed-form two-link equations (Lagrangian of two uniform rods), and the plant
integrator against energy conservation of the passive arm.

Closed form, derived here independently of Pinocchio. Angles in the vertical x-z plane, gravity -z; q1 is the lower
link's angle from the horizontal, q2 the upper link's angle relative to the lower one (both counter-clockwise seen with
+x right and +z up). Link i: mass m_i, length l_i, centre of mass at c_i = l_i / 2, inertia about it I_i = m_i l_i^2/12.

    p1 = c1 (cos q1, sin q1),   p2 = l1 (cos q1, sin q1) + c2 (cos(q1+q2), sin(q1+q2))
    T  = 1/2 m1 |p1'|^2 + 1/2 I1 q1'^2 + 1/2 m2 |p2'|^2 + 1/2 I2 (q1' + q2')^2
    V  = g (m1 p1_z + m2 p2_z)
gives M(q) q'' + c(q, q') + g(q) = tau with
    M11 = m1 c1^2 + I1 + m2 (l1^2 + c2^2 + 2 l1 c2 cos q2) + I2
    M12 = m2 (c2^2 + l1 c2 cos q2) + I2,   M22 = m2 c2^2 + I2
    c1  = -m2 l1 c2 sin q2 (2 q1' q2' + q2'^2),   c2 = m2 l1 c2 sin q2 q1'^2
    g1  = g (m1 c1 cos q1 + m2 (l1 cos q1 + c2 cos(q1+q2))),   g2 = g m2 c2 cos(q1+q2)
"""

import numpy as np
import pytest

from fel.model.robot import Robot
from fel.plant.pinocchio_plant import PinocchioEngine
from tests.support.closed_forms import GRAVITY, two_link_closed_form

ARMS = {"two_link_arm.urdf": (1.0, 1.0), "two_link_arm_heavy.urdf": (15.0, 40.0)}


@pytest.mark.parametrize("urdf", sorted(ARMS))
def test_inverse_dynamics_and_mass_matrix_match_two_link_closed_form(root, urdf):
    # Tolerance 1e-10 relative: the URDFs store the rod inertias m l^2 / 12 with 10 significant digits.
    robot = Robot(root / "robots" / urdf)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, qd, qdd = rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2), rng.uniform(-20, 20, 2)
        mass, tau = two_link_closed_form(q, qd, qdd, *ARMS[urdf])
        scale = 1.0 + np.abs(tau).max()
        assert np.allclose(robot.inverse_dynamics(q, qd, qdd), tau, rtol=0, atol=1e-10 * scale)
        assert np.allclose(robot.mass_matrix(q), mass, rtol=0, atol=1e-10 * (1 + np.abs(mass).max()))
        assert np.allclose(robot.forward_dynamics(q, qd, tau), qdd, rtol=0, atol=1e-9 * (1 + np.abs(qdd).max()))


def test_rnea_derivatives_match_finite_differences(root):
    """df/dq and df/dv (used by the 'full' gradient) against central differences of the closed form (1e-6 rel)."""
    robot = Robot(root / "robots" / "two_link_arm.urdf")
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.uniform(-2, 2, (3, 2))
    dq, dv, mass = robot.inverse_dynamics_derivatives(q[None], qd[None], qdd[None])
    eps = 1e-6
    for j in range(2):
        step = np.eye(2)[j] * eps
        fd_q = (two_link_closed_form(q + step, qd, qdd, 1, 1)[1]
                - two_link_closed_form(q - step, qd, qdd, 1, 1)[1]) / (2 * eps)
        fd_v = (two_link_closed_form(q, qd + step, qdd, 1, 1)[1]
                - two_link_closed_form(q, qd - step, qdd, 1, 1)[1]) / (2 * eps)
        # atol for the entries that are 0 (tau_2 does not depend on qd_2): there the analytic one is round-off
        assert np.allclose(dq[0][:, j], fd_q, rtol=1e-6, atol=1e-12)
        assert np.allclose(dv[0][:, j], fd_v, rtol=1e-6, atol=1e-12)
    # relative 1e-10: the URDF stores the rod inertias m l^2 / 12 with 10 significant digits (measured 1e-11; the
    # 1e-12 absolute bound alone fails, it passed on numpy's default rtol=1e-5)
    assert np.allclose(mass[0], two_link_closed_form(q, qd, qdd, 1, 1)[0], rtol=1e-10, atol=0)


def test_batched_dynamics_equal_single_calls(root):
    robot = Robot(root / "robots" / "two_link_arm.urdf")
    plant = PinocchioEngine(robot.model, 5)
    rng = np.random.default_rng(3)
    q, v, a = rng.uniform(-2, 2, (3, 5, 7, 2))
    tau = robot.inverse_dynamics_batch(q, v, a)
    for s, k in [(0, 0), (4, 6), (2, 3)]:
        assert np.allclose(tau[s, k], robot.inverse_dynamics(q[s, k], v[s, k], a[s, k]), rtol=0, atol=1e-12)
    acc = plant.accelerations(q[:, 0].copy(), v[:, 0].copy(), tau[:, 0].copy())
    assert np.allclose(acc, a[:, 0], rtol=0, atol=1e-9)


def test_passive_arm_conserves_energy_under_rk4(root):
    """No torque, no damping: total energy drifts by less than 1e-7 of its swing over 5 s at dt = 1 ms."""
    robot = Robot(root / "robots" / "two_link_arm.urdf")
    plant = PinocchioEngine(robot.model, 2)
    q = np.array([[0.3, 0.5], [1.2, -0.4]])
    v = np.array([[0.0, 1.0], [2.0, 0.0]])
    energy0 = np.array([robot.energy(q[i], v[i]) for i in range(2)])
    potential_swing = 2 * GRAVITY * 2.0  # the arm's potential energy range [J] (both 1 kg links, 2 m reach)
    for _ in range(5000):
        plant.step(q, v, np.zeros_like(q), 1e-3, 1)
    energy = np.array([robot.energy(q[i], v[i]) for i in range(2)])
    assert np.abs(energy - energy0).max() < 1e-7 * potential_swing
