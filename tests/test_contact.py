"""fel.walker.contact against independent point-mass kinematics of the planar biped, derived here.

Floating coordinates q = (x, z, pitch, left_hip, right_hip); absolute angles th_T = pitch, th_L = pitch + left_hip,
th_R = pitch + right_hip (from the vertical, positive toward +x). With h = (x, z) the hip, e(th) = (sin th, cos th)
and n(th) = de/dth = (cos th, -sin th), the point masses of the URDF header are
    hip    M_H at h                     velocity h_dot                          (turns with the torso)
    torso  M_T at h + l e(th_T)         velocity h_dot + l th_T_dot n(th_T)
    leg    m   at h - (r/2) e(th_leg)   velocity h_dot - (r/2) th_leg_dot n(th_leg)
    foot       at h - r e(th_leg)       velocity h_dot - r th_leg_dot n(th_leg)
and accelerations follow with d/dt [th_dot n(th)] = th_ddot n(th) - th_dot^2 e(th).
Each point mass also carries the rotational inertia J0 about y.

Planar angular momentum about a point P (about +y; +y is the rotation that takes +z toward +x):
    L_P = sum_i m_i [ (z_i - P_z) v_xi - (x_i - P_x) v_zi ] + sum_i J0 th_i_dot.
Energy: E = sum_i m_i (|v_i|^2 / 2 + g z_i) + sum_i J0 th_i_dot^2 / 2.
"""

import numpy as np
import pinocchio as pin
import pytest

from fel.walker.contact import (
    PointContact,
    foot_drift,
    foot_jacobian,
    foot_jacobian_and_drift,
    foot_position,
    foot_velocity,
)
from tests.support.closed_forms import biped_pinned

URDF = "robots/planar_biped.urdf"
M_LEG, M_HIP, M_TORSO = 15.0, 10.0, 40.0  # [kg], as stated in the URDF header
R, L = 1.0, 0.5  # [m] leg length, hip-to-torso-mass distance
J0 = 1e-6  # [kg m^2]
G = 9.81  # [m/s^2]
LEGS = ("left", "right")
HIP_INDEX = {"left": 3, "right": 4}


@pytest.fixture(scope="module")
def model():
    return pin.buildModelFromUrdf(URDF)


# ---------------------------------------------------------------- independent kinematics
def e(th):
    return np.array([np.sin(th), np.cos(th)])


def n(th):
    return np.array([np.cos(th), -np.sin(th)])


def angles(q):
    """Absolute angles {torso, left, right} [rad] and their rates from q or v (linear, same map)."""
    return {"torso": q[2], "left": q[2] + q[3], "right": q[2] + q[4]}


def link_point(q, v, a, which, arm):
    """Position, velocity, acceleration (each (2,); acceleration None if a is None) of the point h + arm e(th_which)."""
    th, td = angles(q)[which], angles(v)[which]
    pos = q[:2] + arm * e(th)
    vel = v[:2] + arm * td * n(th)
    acc = None if a is None else a[:2] + arm * (angles(a)[which] * n(th) - td**2 * e(th))
    return pos, vel, acc


def point_masses(q, v, a=None):
    """List of (mass, position, velocity, acceleration or None, angular rate) of the four bodies."""
    bodies = [(M_HIP, 0.0, "torso"), (M_TORSO, L, "torso"), (M_LEG, -R / 2, "left"), (M_LEG, -R / 2, "right")]
    return [(m, *link_point(q, v, a, which, arm), angles(v)[which]) for m, arm, which in bodies]


def foot_kinematics(q, v, a, leg):
    """Closed-form foot position, velocity and acceleration (each (2,)); a may be None."""
    return link_point(q, v, a, leg, -R)


def foot_jacobian_closed_form(q, leg):
    """d(foot)/dq (2, 5): foot = h - r e(pitch + hip_leg), so the pitch and hip columns are both -r n(th_leg)."""
    J = np.zeros((2, 5))
    J[:, :2] = np.eye(2)
    J[:, 2] = J[:, HIP_INDEX[leg]] = -R * n(angles(q)[leg])
    return J


def kkt_reference(model, q, v, tau, leg):
    """numpy solve of [M -J^T; J 0] [a; f] = [tau - h; -drift], J and drift in closed form, M and h from Pinocchio
    (checked against the closed-form walker in test_biped_model.py)."""
    data = model.createData()
    M = pin.crba(model, data, q).copy()
    h = pin.nonLinearEffects(model, data, q, v).copy()
    J = foot_jacobian_closed_form(q, leg)
    _, _, drift = foot_kinematics(q, v, np.zeros(5), leg)
    K = np.block([[M, -J.T], [J, np.zeros((2, 2))]])
    sol = np.linalg.solve(K, np.concatenate([tau - h, -drift]))
    return sol[:5], sol[5:]


def impact_reference(model, q, v, leg):
    """numpy solve of [M -J^T; J 0] [v_plus; p] = [M v; 0] with the closed-form foot Jacobian."""
    M = pin.crba(model, model.createData(), q).copy()
    J = foot_jacobian_closed_form(q, leg)
    K = np.block([[M, -J.T], [J, np.zeros((2, 2))]])
    sol = np.linalg.solve(K, np.concatenate([M @ v, np.zeros(2)]))
    return sol[:5], sol[5:]


def angular_momentum(q, v, point):
    return sum(
        m * ((p[1] - point[1]) * vel[0] - (p[0] - point[0]) * vel[1]) + J0 * w for m, p, vel, _, w in point_masses(q, v)
    )


def linear_momentum(q, v):
    return sum(m * vel for m, _, vel, _, _ in point_masses(q, v))


def energy(q, v):
    return sum(m * (vel @ vel / 2 + G * p[1]) + J0 * w**2 / 2 for m, p, vel, _, w in point_masses(q, v))


def random_states(n_states, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n_states):
        q = np.concatenate([rng.uniform(-2, 2, 1), rng.uniform(0.5, 1.5, 1), rng.uniform(-0.8, 0.8, 3)])
        v = rng.uniform(-2, 2, 5)
        tau = rng.uniform(-300, 300, 5)
        yield q, v, tau


# ---------------------------------------------------------------- kinematic helpers
@pytest.mark.parametrize("leg", LEGS)
def test_foot_kinematics_match_closed_form(model, leg):
    data = model.createData()
    fid = model.getFrameId(f"{leg}_foot")
    for q, v, _ in random_states(20, seed=10):
        p, vel, acc0 = foot_kinematics(q, v, np.zeros(5), leg)
        np.testing.assert_allclose(foot_position(model, data, q, fid), p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(foot_velocity(model, data, q, v, fid), vel, rtol=0, atol=1e-12)
        np.testing.assert_allclose(foot_jacobian(model, data, q, fid) @ v, vel, rtol=0, atol=1e-12)
        np.testing.assert_allclose(foot_drift(model, data, q, v, fid), acc0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(foot_jacobian(model, data, q, fid), foot_jacobian_closed_form(q, leg),
                                   rtol=0, atol=1e-12)
        J, drift = foot_jacobian_and_drift(model, data, q, v, fid)
        np.testing.assert_allclose(J, foot_jacobian_closed_form(q, leg), rtol=0, atol=1e-12)
        np.testing.assert_allclose(drift, acc0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("stance", LEGS)
def test_absolute_angles_from_geometry(model, stance):
    """The walker's absolute angles (PinnedStance.angle_map) against the atan2 of the link vectors (lower end to upper
    end) measured on Pinocchio's frames."""
    swing = "right" if stance == "left" else "left"
    angle_map = biped_pinned(model).angle_map(stance)
    data = model.createData()
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(-1.2, 1.2, 5)
        pin.framesForwardKinematics(model, data, q)
        pos = {f: data.oMf[model.getFrameId(f)].translation for f in ("hip", "torso_top", "left_foot", "right_foot")}

        def from_vertical(lower, upper):
            d = pos[upper] - pos[lower]
            return np.arctan2(d[0], d[2])

        expected = [
            from_vertical(f"{stance}_foot", "hip"),
            from_vertical(f"{swing}_foot", "hip"),
            from_vertical("hip", "torso_top"),
        ]
        np.testing.assert_allclose(angle_map @ q, expected, rtol=0, atol=1e-12)


# ---------------------------------------------------------------- constrained dynamics
@pytest.mark.parametrize("solver", ["kkt", "proximal"])
@pytest.mark.parametrize("stance", LEGS)
def test_stance_foot_acceleration_is_zero(model, stance, solver):
    contact = PointContact(model, f"{stance}_foot", solver=solver)
    for q, v, tau in random_states(50, seed=12):
        sol = contact.dynamics(q, v, tau)
        _, _, acc = foot_kinematics(q, v, sol.a, stance)
        assert np.max(np.abs(acc)) < 1e-9


@pytest.mark.parametrize("solver", ["kkt", "proximal"])
@pytest.mark.parametrize("stance", LEGS)
def test_solvers_match_numpy_kkt_reference(model, stance, solver):
    contact = PointContact(model, f"{stance}_foot", solver=solver)
    for q, v, tau in random_states(50, seed=13):
        a_ref, f_ref = kkt_reference(model, q, v, tau, stance)
        sol = contact.dynamics(q, v, tau)
        np.testing.assert_allclose(sol.a, a_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(sol.force, f_ref, rtol=0, atol=1e-8)  # forces ~1e3 N


@pytest.mark.parametrize("stance", LEGS)
def test_kkt_and_proximal_solvers_agree(model, stance):
    kkt = PointContact(model, f"{stance}_foot", solver="kkt")
    prox = PointContact(model, f"{stance}_foot", solver="proximal")
    worst_a = worst_f = 0.0
    for q, v, tau in random_states(200, seed=17):
        s1, s2 = kkt.dynamics(q, v, tau), prox.dynamics(q, v, tau)
        worst_a = max(worst_a, np.max(np.abs(s1.a - s2.a)))
        worst_f = max(worst_f, np.max(np.abs(s1.force - s2.force)))
    assert worst_a < 1e-9 and worst_f < 1e-8


@pytest.mark.parametrize("solver", ["kkt", "proximal"])
@pytest.mark.parametrize("stance", LEGS)
def test_contact_force_balances_linear_momentum(model, stance, solver):
    """Newton for the whole robot: f = sum m_i a_i + m_total g e_z, with only internal hip torques and a pure moment
    on the base (neither changes the linear momentum)."""
    contact = PointContact(model, f"{stance}_foot", solver=solver)
    for q, v, tau in random_states(30, seed=14):
        tau[:2] = 0.0
        sol = contact.dynamics(q, v, tau)
        rate = sum(m * acc for m, _, _, acc, _ in point_masses(q, v, sol.a))
        expected = rate + np.array([0.0, (2 * M_LEG + M_HIP + M_TORSO) * G])
        np.testing.assert_allclose(sol.force, expected, rtol=0, atol=1e-8)
        assert sol.tangential == sol.force[0] and sol.normal == sol.force[1]


def test_standing_still_force_is_weight(model):
    """Upright at rest, no torque: the stance foot carries the whole weight, 80 kg * g, with no friction."""
    contact = PointContact(model, "left_foot", solver="kkt")
    q = np.array([0.0, R, 0.0, 0.0, 0.0])
    sol = contact.dynamics(q, np.zeros(5), np.zeros(5))
    np.testing.assert_allclose(sol.force, [0.0, 80.0 * G], rtol=0, atol=1e-9)
    assert sol.friction_ratio == pytest.approx(0.0, rel=0, abs=1e-12)


# ---------------------------------------------------------------- impact
def impact_states(n_states, seed):
    """Pre-impact states: stance (left) foot at the origin, right foot landing at the ground (straight legs at +-th,
    so both feet touch), stance foot at rest, swing foot moving down and forward; plus fully random states."""
    rng = np.random.default_rng(seed)
    for _ in range(n_states):
        th1 = rng.uniform(0.05, 0.4)
        th = np.array([th1, -th1, rng.uniform(-0.5, 0.8)])  # stance, swing, torso
        thd = rng.uniform(-2, 2, 3)
        q = np.array([R * np.sin(th1), R * np.cos(th1), th[2], th[0] - th[2], th[1] - th[2]])
        v = np.array([R * np.cos(th1) * thd[0], -R * np.sin(th1) * thd[0], thd[2], thd[0] - thd[2], thd[1] - thd[2]])
        yield q, v
        q_r, v_r, _ = next(random_states(1, seed=int(rng.integers(1 << 31))))
        yield q_r, v_r


@pytest.mark.parametrize("solver", ["kkt", "proximal"])
def test_impact_stops_landing_foot_and_conserves_angular_momentum(model, solver):
    landing = PointContact(model, "right_foot", solver=solver)
    for q, v in impact_states(20, seed=15):
        imp = landing.impact(q, v)
        foot, _, _ = foot_kinematics(q, v, None, "right")
        _, foot_vel_after, _ = foot_kinematics(q, imp.v_plus, None, "right")
        assert np.max(np.abs(foot_vel_after)) < 1e-12
        l_before, l_after = angular_momentum(q, v, foot), angular_momentum(q, imp.v_plus, foot)
        assert abs(l_after - l_before) < 1e-10 * max(1.0, abs(l_before))
        np.testing.assert_allclose(linear_momentum(q, imp.v_plus) - linear_momentum(q, v), imp.impulse,
                                   rtol=0, atol=1e-10)


@pytest.mark.parametrize("solver", ["kkt", "proximal"])
@pytest.mark.parametrize("leg", LEGS)
def test_impact_matches_numpy_kkt_reference(model, leg, solver):
    contact = PointContact(model, f"{leg}_foot", solver=solver)
    for q, v in impact_states(20, seed=16):
        v_ref, p_ref = impact_reference(model, q, v, leg)
        imp = contact.impact(q, v)
        np.testing.assert_allclose(imp.v_plus, v_ref, rtol=0, atol=1e-11)
        np.testing.assert_allclose(imp.impulse, p_ref, rtol=0, atol=1e-9)


# ---------------------------------------------------------------- passive pinned walker
def test_passive_pinned_walker_conserves_energy_rk4(model):
    """No torque, stance foot pinned: RK4 at dt = 1 ms over 0.5 s keeps E (~1e3 J) to 1e-7 J and the foot in place.

    The passive walker collapses (the torso passes 1 rad within 0.5 s); later the swing leg whips at ~27 rad/s and RK4
    at 1 ms drifts ~5e-4 J by 1 s (~4e-5 J at 0.5 ms: 4th order), so the horizon stops before that.
    Measured at 0.5 s: |dE| ~ 2e-9 J, foot drift ~ 4e-12 m."""
    contact = PointContact(model, "left_foot", solver="kkt")
    th1, th2, th3 = 0.1, -0.15, 0.05
    thd = np.array([0.3, -0.5, 0.2])
    q = np.array([R * np.sin(th1), R * np.cos(th1), th3, th1 - th3, th2 - th3])
    v = np.array([R * np.cos(th1) * thd[0], -R * np.sin(th1) * thd[0], thd[2], thd[0] - thd[2], thd[1] - thd[2]])
    zero = np.zeros(5)

    def f(x):
        return np.concatenate([x[5:], contact.dynamics(x[:5], x[5:], zero).a])

    x, dt = np.concatenate([q, v]), 1e-3
    e0 = energy(q, v)
    worst = 0.0
    for _ in range(500):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, abs(energy(x[:5], x[5:]) - e0))
    assert worst < 1e-7
    foot, foot_vel, _ = foot_kinematics(x[:5], x[5:], None, "left")
    assert np.max(np.abs(foot)) < 1e-10 and np.max(np.abs(foot_vel)) < 1e-10
    assert abs((biped_pinned(model).angle_map("left") @ x[:5])[2] - th3) > 1.0  # it really moved


# ---------------------------------------------------------------- errors
def test_unknown_solver_lists_valid_ones(model):
    with pytest.raises(ValueError, match=r"Unknown contact solver 'kk'.*Did you mean 'kkt'.*\['kkt', 'proximal'\]"):
        PointContact(model, "left_foot", solver="kk")


def test_unknown_foot_suggests_close_frame(model):
    with pytest.raises(ValueError, match=r"Frame 'left_fot'.*Did you mean.*'left_foot'"):
        PointContact(model, "left_fot", solver="kkt")


def test_wrong_shape_is_reported(model):
    contact = PointContact(model, "left_foot", solver="kkt")
    with pytest.raises(ValueError, match=r"Expected tau with shape \(5,\), got shape \(2,\)"):
        contact.dynamics(np.zeros(5), np.zeros(5), np.zeros(2))


def test_friction_ratio_infinite_without_normal_force():
    from fel.walker.contact import ContactSolution

    assert ContactSolution(a=np.zeros(5), force=np.array([1.0, -2.0])).friction_ratio == float("inf")
    ratio = ContactSolution(a=np.zeros(5), force=np.array([-3.0, 6.0])).friction_ratio
    assert ratio == pytest.approx(0.5, rel=0, abs=1e-15)


def test_each_wrong_shape_names_its_argument(model):
    """Every entry point checks q and v and names the one of the wrong shape."""
    data = model.createData()
    contact = PointContact(model, "left_foot", solver="kkt")
    good, bad = np.zeros(5), np.zeros(4)
    calls = {
        "q": [lambda: foot_position(model, data, bad, 0), lambda: foot_velocity(model, data, bad, good, 0),
              lambda: foot_jacobian(model, data, bad, 0), lambda: foot_drift(model, data, bad, good, 0),
              lambda: contact.dynamics(bad, good, good), lambda: contact.impact(bad, good)],
        "v": [lambda: foot_velocity(model, data, good, bad, 0), lambda: foot_drift(model, data, good, bad, 0),
              lambda: contact.dynamics(good, bad, good), lambda: contact.impact(good, bad)],
    }
    for name, makers in calls.items():
        for call in makers:
            with pytest.raises(ValueError, match=rf"^Expected {name} with shape \(5,\), got shape \(4,\)$"):
                call()


def test_frame_and_solver_errors_hint_only_when_something_is_close(model):
    """Up to 3 close frame names, none (and no hint) when nothing is close; an unknown solver likewise."""
    names = [f.name for f in model.frames]
    with pytest.raises(ValueError, match=r"Did you mean \['right_foot', 'right_leg', 'right_hip'\]\? Valid"):
        PointContact(model, "right_fo", solver="kkt")  # 'right_foot_joint' is the 4th closest
    with pytest.raises(ValueError) as error:
        PointContact(model, "qqq", solver="kkt")
    assert str(error.value) == f"Frame 'qqq' not in model {model.name!r}. Valid frames: {names}"
    with pytest.raises(ValueError) as error:
        PointContact(model, "left_foot", solver="zzz")
    assert str(error.value) == "Unknown contact solver 'zzz'. Valid solvers: ['kkt', 'proximal']"


def test_point_contact_refuses_a_model_with_nq_not_nv(model):
    free = pin.buildModelFromUrdf(URDF, pin.JointModelFreeFlyer())
    with pytest.raises(ValueError, match=r"^PointContact needs nq == nv, got nq=12, nv=11: build the floating base "
                                         r"from prismatic and revolute joints \(no 'continuous' or 'planar'\)$"):
        PointContact(free, "left_foot", solver="kkt")
    contact = PointContact(model, "right_foot", solver="proximal")
    assert contact.foot == "right_foot" and contact.solver == "proximal"
    assert contact.foot_id == model.getFrameId("right_foot")


def test_jacobian_and_drift_ignore_an_acceleration_left_in_data(model):
    """foot_jacobian_and_drift sets a = 0 itself: a stale data.a from an earlier call does not leak into the drift
    (closed form: the foot's acceleration at a = 0)."""
    data = model.createData()
    for q, v, _ in random_states(3, 11):
        pin.forwardKinematics(model, data, q, v, np.full(5, 7.0))  # leaves data.a nonzero
        J, drift = foot_jacobian_and_drift(model, data, q, v, model.getFrameId("left_foot"))
        _, _, expected = foot_kinematics(q, v, np.zeros(5), "left")
        np.testing.assert_allclose(drift, expected, rtol=0, atol=1e-10)
        np.testing.assert_allclose(J, foot_jacobian_closed_form(q, "left"), rtol=0, atol=1e-12)


def test_non_finite_dynamics_raise_with_the_state(model):
    contact = PointContact(model, "left_foot", solver="kkt")
    with pytest.raises(FloatingPointError, match=r"^kkt contact dynamics returned \[nan"):
        contact.dynamics(np.array([0.0, 1.0, 0.1, 0.2, -0.2]), np.zeros(5), np.full(5, np.nan))


def test_proximal_solver_warns_when_it_runs_out_of_iterations(model, monkeypatch, caplog):
    """With one proximal iteration allowed (it needs ~4) the solver logs that it did not converge, with the count and
    the state; with the shipped 50 it does not."""
    import fel.walker.contact as contact_module

    q, v, tau = next(random_states(1, 5))
    with caplog.at_level("WARNING", logger="fel.walker.contact"):
        PointContact(model, "left_foot", solver="proximal").dynamics(q, v, tau)
    assert not caplog.records
    monkeypatch.setattr(contact_module, "PROXIMAL_MAX_ITER", 1)
    with caplog.at_level("WARNING", logger="fel.walker.contact"):
        PointContact(model, "left_foot", solver="proximal").dynamics(q, v, tau)
    assert [r.getMessage() for r in caplog.records] == [
        f"constraintDynamics did not converge in 1 iterations at q={q}"]
