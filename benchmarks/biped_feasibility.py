"""Is the paper's biped motion dynamically consistent with only the two hip actuators? Prints numbers.

Desired motion over one step (stance = left, foot pinned at the origin; a step is half of the 1 s walk cycle):
    torso   th_T(t) = pi/6                      (held, zero velocity)
    stance  th_1(t) = -(pi/18) cos(2 pi t)      (-pi/18 -> +pi/18 over t in [0, 0.5] s, zero velocity at the switch)
    swing   th_2(t) = +(pi/18) cos(2 pi t)      (mirror image; with straight legs the swing foot stays at height 0)
Every step is the same after relabeling the legs, so one step tells the whole gait.

Inverse dynamics of the floating model (Pinocchio rnea) gives the generalized force the motion needs. The base rows
(x, z, pitch) are unactuated, so they must be balanced by the stance-foot force f = (f_t, f_n) and, if the motion is
not consistent with hip-only actuation, a stance-ankle torque u_a on the stance leg (ground on leg, about +y):
    rnea(q, v, a)[:3] = J_foot[:, :3]^T f + u_a e_pitch,   hip torques from the remaining rows.
u_a == 0 throughout would mean the two hips alone can produce the motion.

Run:  PYTHONPATH=. python benchmarks/biped_feasibility.py
"""

import argparse

import numpy as np
import pinocchio as pin

from fel.walker.contact import foot_jacobian

URDF = "robots/planar_biped.urdf"
R = 1.0  # [m] leg length
AMP, TORSO, CYCLE = np.pi / 18, np.pi / 6, 1.0  # [rad], [rad], [s]


def desired(t):
    """Absolute angles (stance, swing, torso) and their first two derivatives at time t in a step
    [rad, rad/s, rad/s^2]."""
    w = 2 * np.pi / CYCLE
    c, s = np.cos(w * t), np.sin(w * t)
    th = np.array([-AMP * c, AMP * c, TORSO])
    thd = np.array([AMP * w * s, -AMP * w * s, 0.0])
    thdd = np.array([AMP * w**2 * c, -AMP * w**2 * c, 0.0])
    return th, thd, thdd


def floating(th, thd, thdd):
    """Floating (q, v, a) of the pinned walker, stance = left, foot at the origin (hip = R e(th_1))."""
    th1, th2, th3 = th
    q = np.array([R * np.sin(th1), R * np.cos(th1), th3, th1 - th3, th2 - th3])
    v = np.array([R * np.cos(th1) * thd[0], -R * np.sin(th1) * thd[0], thd[2], thd[0] - thd[2], thd[1] - thd[2]])
    a = np.array(
        [
            R * (np.cos(th1) * thdd[0] - np.sin(th1) * thd[0] ** 2),
            R * (-np.sin(th1) * thdd[0] - np.cos(th1) * thd[0] ** 2),
            thdd[2],
            thdd[0] - thdd[2],
            thdd[1] - thdd[2],
        ]
    )
    return q, v, a


def step_requirements(model, n=501):
    """Rows (t, u_a, f_t, f_n, u_hip_stance, u_hip_swing) over one step."""
    data = model.createData()
    foot = model.getFrameId("left_foot")
    rows = []
    for t in np.linspace(0.0, CYCLE / 2, n):
        q, v, a = floating(*desired(t))
        tau = pin.rnea(model, data, q, v, a).copy()
        Jc = foot_jacobian(model, data, q, foot)  # (2, 5)
        B = np.column_stack([Jc[:, :3].T, [0.0, 0.0, 1.0]])  # unknowns (f_t, f_n, u_a) in the base rows
        f_t, f_n, u_a = np.linalg.solve(B, tau[:3])
        hips = tau[3:] - Jc[:, 3:].T @ np.array([f_t, f_n]) - np.array([u_a, 0.0])  # u_a also loads the stance hip row
        rows.append((t, u_a, f_t, f_n, hips[0], hips[1]))
    return np.array(rows)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--urdf", default=URDF)
    args = parser.parse_args(argv)
    model = pin.buildModelFromUrdf(args.urdf)
    r = step_requirements(model)
    t, u_a, f_t, f_n, u_st, u_sw = r.T
    print(f"model {args.urdf}: total mass {pin.computeTotalMass(model):.1f} kg")
    print(f"stance-ankle torque needed  u_a: max {u_a.max():+8.1f} N m (t={t[u_a.argmax()]:.3f} s), "
          f"min {u_a.min():+8.1f} N m (t={t[u_a.argmin()]:.3f} s); at t=0: {u_a[0]:+.1f}, at t=0.5: {u_a[-1]:+.1f}")
    print(f"stance hip torque: [{u_st.min():+.1f}, {u_st.max():+.1f}] N m;  swing hip: [{u_sw.min():+.1f}, "
          f"{u_sw.max():+.1f}] N m")
    print(f"normal force: [{f_n.min():.1f}, {f_n.max():.1f}] N (weight {pin.computeTotalMass(model) * 9.81:.1f} N); "
          f"tangential: [{f_t.min():+.1f}, {f_t.max():+.1f}] N; max |f_t|/f_n {np.max(np.abs(f_t) / f_n):.3f}")


if __name__ == "__main__":
    main()
