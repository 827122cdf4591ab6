"""The feedforward ``u_ff = f(q_d, qd_d, qdd_d)`` (paper Eq. 7) and its sensitivity ``J = df/dtheta`` (Eq. 10).

Symbols (a leading seed axis S on everything per seed):
    q_d, qd_d, qdd_d  the primitive's desired trajectory [rad, rad/s, rad/s^2]
                      (:class:`fel.primitive.rhythmic.Trajectory`)
    u_ff              feedforward torque [N m], the inverse dynamics at the desired trajectory (RNEA)
    J_k               ``df/dtheta`` at control step k [N m per unit weight], (S, N, nv, n_learn, n_basis)

Where ``f`` is evaluated. A torque held over ``[t_k, t_k + dt]`` (zero-order hold) acts, to first order, on the motion
at the interval's middle, so ``control.feedforward: midpoint`` evaluates ``f`` half a control period after the sample
(:func:`midpoint`, :func:`midpoint_step`); ``sample`` (the paper) evaluates it at the sample.
"""

from __future__ import annotations

import numpy as np

from fel.primitive.rhythmic import PrimitiveState, RhythmicPrimitive, Trajectory


def midpoint(traj: Trajectory, dt: float) -> Trajectory:
    """The desired trajectory (and its sensitivities) half a control period later, by a Taylor step:
    ``q + dt/2 qd + dt^2/8 qdd``, ``qd + dt/2 qdd``, and the mean of this and the next step's ``qdd`` (the cycle is
    treated as periodic for the last step)."""

    def shift(q, qd, qdd, axis):
        qdd_next = np.roll(qdd, -1, axis=axis)
        return q + 0.5 * dt * qd + 0.125 * dt**2 * qdd, qd + 0.5 * dt * qdd, 0.5 * (qdd + qdd_next)

    q, qd, qdd = shift(traj.q, traj.qd, traj.qdd, axis=1)
    dq, dqd, dqdd = shift(traj.dq_dtheta, traj.dqd_dtheta, traj.dqdd_dtheta, axis=0)
    return Trajectory(q=q, qd=qd, qdd=qdd, dq_dtheta=dq, dqd_dtheta=dqd, dqdd_dtheta=dqdd, end=traj.end)


def midpoint_step(step: Trajectory, qdd_next: np.ndarray, dqdd_next: np.ndarray, dt: float) -> Trajectory:
    """:func:`midpoint` for a single step (S, 1, n_dof), given the next step's acceleration and its sensitivity."""
    half, eighth = 0.5 * dt, 0.125 * dt**2
    return Trajectory(q=step.q + half * step.qd + eighth * step.qdd, qd=step.qd + half * step.qdd,
                      qdd=0.5 * (step.qdd + qdd_next[:, None]),
                      dq_dtheta=step.dq_dtheta + half * step.dqd_dtheta + eighth * step.dqdd_dtheta,
                      dqd_dtheta=step.dqd_dtheta + half * step.dqdd_dtheta,
                      dqdd_dtheta=0.5 * (step.dqdd_dtheta + dqdd_next[None]), end=step.end)


def primitive_step(primitive: RhythmicPrimitive, theta: np.ndarray, g: np.ndarray, state: PrimitiveState, k: int,
                   at_midpoint: bool, dt: float) -> tuple[Trajectory, Trajectory]:
    """Step ``k`` of the primitives with the weights ``theta`` held over it (online learning changes them between
    steps): ``(here, feed)``, the one-step trajectory at the sample and where ``f`` is evaluated (the same object
    unless ``at_midpoint``). ``here.end`` is the state at step ``k + 1``."""
    qdd, dqdd = primitive.sample(theta, g, state, k)
    following = primitive.advance(theta, g, state, k)
    here = Trajectory(q=state.q[:, None], qd=state.qd[:, None], qdd=qdd[:, None], dq_dtheta=state.dq_dtheta[None],
                      dqd_dtheta=state.dqd_dtheta[None], dqdd_dtheta=dqdd[None], end=following)
    if not at_midpoint:
        return here, here
    return here, midpoint_step(here, *primitive.sample(theta, g, following, k + 1), dt)


def torque_sensitivity(mass: np.ndarray, dqdd: np.ndarray, joints: np.ndarray,
                       dfdq: np.ndarray | None = None, dq: np.ndarray | None = None,
                       dfdv: np.ndarray | None = None, dqd: np.ndarray | None = None) -> np.ndarray:
    """``J = df/dtheta`` for the learning DoFs, (S, N, nv, n_learn, n_basis)::

        J_k = M(q_d^k) dqdd_d^k/dtheta                                   (gradient "mass_matrix", Eq. 10)
              (+ df/dq dq_d^k/dtheta + df/dv dqd_d^k/dtheta              for "full")

    Args:
        mass: M(q_d^k) = df/dqdd, (S, N, nv, nv).
        dqdd: dqdd_d/dtheta, (N, n_basis) (shared by all DoFs, see :mod:`fel.primitive.rhythmic`).
        joints: velocity index of each learning DoF's joint, (n_learn,).
        dfdq, dfdv: optional RNEA derivatives (S, N, nv, nv) with the sensitivities ``dq``, ``dqd`` (N, n_basis).
    """
    jac = mass[:, :, :, joints, None] * dqdd[None, :, None, None, :]
    if dfdq is not None:
        jac = jac + dfdq[:, :, :, joints, None] * dq[None, :, None, None, :]
        jac = jac + dfdv[:, :, :, joints, None] * dqd[None, :, None, None, :]
    return jac
