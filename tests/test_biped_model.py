"""The planar biped URDF against its stated masses and lengths, and its pinned-stance dynamics against the closed-form
three-link walker (Grizzle et al. 2001 point-mass model), derived below.

Closed-form model (stance foot pinned at the origin, world x forward, z up, gravity g along -z).
Generalized coordinates: absolute angles from the vertical, positive toward +x (see the URDF header),
    th1 = stance leg, th2 = swing leg, th3 = torso.
Point masses (the URDF header's distribution), with s_i = sin(th_i), c_i = cos(th_i):
    stance leg m   at (r/2) (s1, c1)
    hip       M_H  at  r    (s1, c1)                    = p_H
    swing leg m   at p_H - (r/2) (s2, c2)               (the leg points down from the hip)
    torso     M_T at p_H + l (s3, c3)
Each point mass also has a tiny rotational inertia J0 about y (1e-6 kg m^2 in the URDF); the hip's turns with the torso.

Kinetic energy T = 1/2 th_dot^T M(th) th_dot with p_H_dot = r th1_dot (c1, -s1):
    |v_swing|^2 = r^2 th1d^2 + r^2/4 th2d^2 - r^2 cos(th1 - th2) th1d th2d
    |v_torso|^2 = r^2 th1d^2 + l^2 th3d^2 + 2 r l cos(th1 - th3) th1d th3d
so
    M11 = (m/4 + M_H + m + M_T) r^2 + J0,   M22 = m r^2 / 4 + J0,   M33 = M_T l^2 + 2 J0,
    M12 = -(m r^2 / 2) cos(th1 - th2),      M13 = M_T r l cos(th1 - th3),   M23 = 0.
Potential V = g [ (m r/2 + M_H r + m r + M_T r) c1 - m (r/2) c2 + M_T l c3 ], G = dV/dth:
    G = g [ -(3m/2 + M_H + M_T) r s1,  m (r/2) s2,  -M_T l s3 ].
Coriolis/centrifugal terms from Lagrange's equations. For an entry M_ij = f(th_i - th_j), the pair of terms
M_ij th_id th_jd in T contributes -f' th_jd^2 to equation i and +f' th_id^2 to equation j (f' = df/d(th_i - th_j)).
With a = m r^2 / 2 (M12 = -a cos, f' = a sin) and b = M_T r l (M13 = b cos, f' = -b sin):
    C th_dot = [ -a sin(th1 - th2) th2d^2 + b sin(th1 - th3) th3d^2,  a sin(th1 - th2) th1d^2,
                 -b sin(th1 - th3) th1d^2 ].
Equations of motion: M th_ddot + C th_dot + G = Q, with the generalized forces (virtual work) of
    a hip torque u acting on a leg (and -u on the torso):   Q_leg += u, Q_torso -= u
    an ankle torque u_a acting on the stance leg from the ground:   Q_1 += u_a.

Link to the floating model q = (x_h, z_h, pitch, left_hip, right_hip), stance = left, foot at the origin:
    q = (r s1, r c1, th3, th1 - th3, th2 - th3),  v = Phi th_dot,
    a = Phi th_ddot + (-r s1 th1d^2, -r c1 th1d^2, 0, 0, 0)
with Phi = dq/dth constant except in the first two rows. The pinned dynamics of the floating model are
    M_p = Phi^T M_float Phi,   h_p = Phi^T (nle_float + M_float * a(th_ddot = 0)).
"""

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from fel.walker.contact import PointContact
from tests.support.closed_forms import (
    L_TORSO,
    L_TORSO_COM,
    M_HIP,
    M_LEG,
    M_TORSO,
    R_LEG,
    biped_pinned,
    closed_form_C_dq,
    closed_form_G,
    closed_form_M,
    floating_state,
)

URDF = "robots/planar_biped.urdf"


TOL = 1e-9


@pytest.fixture(scope="module")
def model():
    return pin.buildModelFromUrdf(URDF)


def random_pinned_states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        th = rng.uniform(-0.8, 0.8, 3)
        thd = rng.uniform(-3.0, 3.0, 3)
        yield th, thd, rng


# ---------------------------------------------------------------- URDF facts
def test_masses_total_and_per_link(model):
    assert pin.computeTotalMass(model) == pytest.approx(M_TORSO + 2 * M_LEG + M_HIP, rel=0, abs=1e-12)
    assert pin.computeTotalMass(model) == pytest.approx(80.0, rel=0, abs=1e-12)
    robot = yourdfpy.URDF.load(URDF)
    masses = {name: link.inertial.mass for name, link in robot.link_map.items() if link.inertial is not None}
    assert masses == {"hip": M_HIP, "torso": M_TORSO, "left_leg": M_LEG, "right_leg": M_LEG}
    # point masses where the header says: leg mass at mid-leg, torso mass at the torso's middle, hip mass at the hip
    com = {name: robot.link_map[name].inertial.origin[:3, 3] for name in masses}
    np.testing.assert_allclose(com["hip"], [0, 0, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(com["torso"], [0, 0, L_TORSO_COM], rtol=0, atol=1e-12)
    np.testing.assert_allclose(com["left_leg"], [0, 0, -R_LEG / 2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(com["right_leg"], [0, 0, -R_LEG / 2], rtol=0, atol=1e-12)


def test_joint_layout(model):
    assert (model.nq, model.nv) == (5, 5)
    assert list(model.names) == ["universe", "base_x", "base_z", "base_pitch", "left_hip", "right_hip"]
    # nothing actuates the floating base
    np.testing.assert_array_equal(model.effortLimit[:3], 0.0)


@pytest.mark.parametrize("frame", ["left_foot", "right_foot", "torso_top"])
def test_link_lengths_one_metre(model, frame):
    data = model.createData()
    rng = np.random.default_rng(1)
    hip = model.getFrameId("hip")
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, 5)
        pin.framesForwardKinematics(model, data, q)
        d = data.oMf[model.getFrameId(frame)].translation - data.oMf[hip].translation
        assert np.linalg.norm(d) == pytest.approx(1.0, rel=0, abs=1e-12)
        assert abs(d[1]) < 1e-12  # stays in the x-z plane


def test_zero_configuration_pose(model):
    """q = 0: hip at the origin, torso straight up, both feet straight below."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(5))
    pos = {f: data.oMf[model.getFrameId(f)].translation for f in ("hip", "torso_top", "left_foot", "right_foot")}
    np.testing.assert_allclose(pos["hip"], [0, 0, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pos["torso_top"], [0, 0, L_TORSO], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pos["left_foot"], [0, 0, -R_LEG], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pos["right_foot"], [0, 0, -R_LEG], rtol=0, atol=1e-15)


def test_positive_angles_lean_forward(model):
    """Positive pitch leans the torso toward +x; a positive leg angle puts the hip ahead of that foot."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.array([0, 0, 0.3, 0.2, -0.6]))  # th_T 0.3, th_L 0.5, th_R -0.3
    assert data.oMf[model.getFrameId("torso_top")].translation[0] == pytest.approx(np.sin(0.3), rel=0, abs=1e-12)
    assert data.oMf[model.getFrameId("left_foot")].translation[0] == pytest.approx(-np.sin(0.5), rel=0, abs=1e-12)
    assert data.oMf[model.getFrameId("right_foot")].translation[0] == pytest.approx(np.sin(0.3), rel=0, abs=1e-12)


def test_aba_finite_everywhere(model):
    """No massless leaf body: free dynamics are finite (a massless leaf makes aba return NaN)."""
    data = model.createData()
    rng = np.random.default_rng(2)
    for _ in range(50):
        a = pin.aba(model, data, rng.uniform(-2, 2, 5), rng.uniform(-3, 3, 5), rng.uniform(-100, 100, 5))
        assert np.all(np.isfinite(a))


# ---------------------------------------------------------------- pinned-stance dynamics
@pytest.mark.parametrize("stance", ["left", "right"])
def test_pinned_mass_matrix_and_bias_match_closed_form(model, stance):
    data = model.createData()
    for th, thd, _ in random_pinned_states(30, seed=3):
        q, v, Phi, a0 = floating_state(th, thd, stance)
        M = pin.crba(model, data, q).copy()
        nle = pin.nonLinearEffects(model, data, q, v).copy()
        grav = pin.computeGeneralizedGravity(model, data, q).copy()
        np.testing.assert_allclose(Phi.T @ M @ Phi, closed_form_M(th), rtol=0, atol=TOL)
        np.testing.assert_allclose(Phi.T @ grav, closed_form_G(th), rtol=0, atol=TOL)
        np.testing.assert_allclose(
            Phi.T @ (nle + M @ a0), closed_form_C_dq(th, thd) + closed_form_G(th), rtol=0, atol=TOL
        )


@pytest.mark.parametrize("solver", ["kkt", "proximal"])
@pytest.mark.parametrize("stance", ["left", "right"])
def test_pinned_accelerations_match_closed_form(model, stance, solver):
    """Floating model + stance-foot contact constraint, hip torques and an ankle torque, against the closed form."""
    contact = PointContact(model, f"{stance}_foot", solver=solver)
    A = biped_pinned(model).angle_map(stance)
    st, sw = (3, 4) if stance == "left" else (4, 3)
    for th, thd, rng in random_pinned_states(30, seed=4):
        q, v, _, _ = floating_state(th, thd, stance)
        u_st, u_sw, u_ankle = rng.uniform(-200, 200, 3)
        tau = np.zeros(5)
        tau[st], tau[sw] = u_st, u_sw
        # the ankle torque acts on the stance leg, whose angular velocity is pitch_dot + stance_hip_dot
        tau[2] += u_ankle
        tau[st] += u_ankle
        Q = np.array([u_st + u_ankle, u_sw, -u_st - u_sw])
        thdd = np.linalg.solve(closed_form_M(th), Q - closed_form_C_dq(th, thd) - closed_form_G(th))
        sol = contact.dynamics(q, v, tau)
        np.testing.assert_allclose(A @ sol.a, thdd, rtol=0, atol=TOL)
