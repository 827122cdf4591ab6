"""Closed-form models derived by hand, independent of Pinocchio: the references the dynamics tests check against.

- :func:`two_link_closed_form`: two uniform rods (derivation in tests/test_arm_dynamics.py).
- the planar biped's pinned three-link model, Grizzle et al.'s point masses (derivation in
  tests/test_biped_model.py): :func:`closed_form_M`, :func:`closed_form_C_dq`, :func:`closed_form_G`,
  :func:`floating_state`.
"""

import numpy as np

GRAVITY = 9.81  # [m/s^2]

# The biped as stated in robots/planar_biped.urdf's header (the paper's biped, Grizzle-style point masses).
M_LEG, M_HIP, M_TORSO = 15.0, 10.0, 40.0  # [kg]
R_LEG, L_TORSO_COM, L_TORSO = 1.0, 0.5, 1.0  # [m]
J0 = 1e-6  # [kg m^2] tiny inertia of each point mass
G = GRAVITY


def two_link_closed_form(q, qd, qdd, m1, m2, l1=1.0, l2=1.0):
    """``(M, tau)`` of two uniform rods from their Lagrangian (derived in tests/test_arm_dynamics.py's docstring)."""
    c1, c2 = l1 / 2, l2 / 2
    i1, i2 = m1 * l1**2 / 12, m2 * l2**2 / 12
    cos2, sin2 = np.cos(q[1]), np.sin(q[1])
    mass = np.array([
        [m1 * c1**2 + i1 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cos2) + i2, m2 * (c2**2 + l1 * c2 * cos2) + i2],
        [m2 * (c2**2 + l1 * c2 * cos2) + i2, m2 * c2**2 + i2],
    ])
    coriolis = np.array([-m2 * l1 * c2 * sin2 * (2 * qd[0] * qd[1] + qd[1] ** 2), m2 * l1 * c2 * sin2 * qd[0] ** 2])
    gravity = GRAVITY * np.array([m1 * c1 * np.cos(q[0]) + m2 * (l1 * np.cos(q[0]) + c2 * np.cos(q[0] + q[1])),
                                  m2 * c2 * np.cos(q[0] + q[1])])
    return mass, mass @ qdd + coriolis + gravity


def closed_form_M(th):
    m, MH, MT, r, l = M_LEG, M_HIP, M_TORSO, R_LEG, L_TORSO_COM
    th1, th2, th3 = th
    M = np.zeros((3, 3))
    M[0, 0] = (m / 4 + MH + m + MT) * r**2 + J0
    M[1, 1] = m * r**2 / 4 + J0
    M[2, 2] = MT * l**2 + 2 * J0  # torso point mass + hip point mass, both turning with the torso
    M[0, 1] = M[1, 0] = -(m * r**2 / 2) * np.cos(th1 - th2)
    M[0, 2] = M[2, 0] = MT * r * l * np.cos(th1 - th3)
    return M


def closed_form_C_dq(th, thd):
    m, MT, r, l = M_LEG, M_TORSO, R_LEG, L_TORSO_COM
    a, b = m * r**2 / 2, MT * r * l
    s12, s13 = np.sin(th[0] - th[1]), np.sin(th[0] - th[2])
    return np.array(
        [
            -a * s12 * thd[1] ** 2 + b * s13 * thd[2] ** 2,
            a * s12 * thd[0] ** 2,
            -b * s13 * thd[0] ** 2,
        ]
    )


def closed_form_G(th):
    m, MH, MT, r, l = M_LEG, M_HIP, M_TORSO, R_LEG, L_TORSO_COM
    return G * np.array(
        [-(1.5 * m + MH + MT) * r * np.sin(th[0]), m * (r / 2) * np.sin(th[1]), -MT * l * np.sin(th[2])]
    )


def floating_state(th, thd, stance):
    """Floating-base (q, v, Phi, a0) of the pinned walker with its stance foot at the origin; a0 = a(th_ddot = 0)."""
    r = R_LEG
    th1, th2, th3 = th
    st, sw = (3, 4) if stance == "left" else (4, 3)
    q = np.zeros(5)
    q[0], q[1], q[2] = r * np.sin(th1), r * np.cos(th1), th3
    q[st], q[sw] = th1 - th3, th2 - th3
    Phi = np.zeros((5, 3))
    Phi[0, 0], Phi[1, 0] = r * np.cos(th1), -r * np.sin(th1)
    Phi[2, 2] = 1.0
    Phi[st, 0], Phi[st, 2] = 1.0, -1.0
    Phi[sw, 1], Phi[sw, 2] = 1.0, -1.0
    a0 = np.zeros(5)
    a0[0], a0[1] = -r * np.sin(th1) * thd[0] ** 2, -r * np.cos(th1) * thd[0] ** 2
    return q, Phi @ thd, Phi, a0


def biped_pinned(model):
    """The production PinnedStance of robots/planar_biped.urdf, its joints found by name (nq == nv)."""
    from fel.walker.pinned import PinnedStance

    def index(name):
        return model.joints[model.getJointId(name)].idx_v

    base = (index("base_x"), index("base_z"), index("base_pitch"))
    hips = {"left": index("left_hip"), "right": index("right_hip")}
    return PinnedStance(model, base, hips, {"left": "left_foot", "right": "right_foot"})
