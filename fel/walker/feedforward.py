"""The walker's feedforward ``u_ff = f(th_d, th_dot_d, th_ddot_d)`` (paper Eq. 7, the pinned walker's inverse dynamics
of :mod:`fel.walker.pinned`) and its Jacobian with respect to the torso's weights, for every standing seed.

``u_ff`` (S, n) [N m] are the torques on the absolute angles (stance links, swing links, torso); the Jacobian (S, n,
n_basis)
pairs them with the torso primitive's weights ``theta`` (Eq. 10): ``df/dth_ddot dqdd/dtheta`` and, with
``learning.gradient: full``, the position and velocity terms. With ``walker.torso_acceleration: zero_dynamics`` the
torso's desired acceleration is replaced by the one that leaves no stance-foot torque (``1^T f = 0``,
:mod:`fel.walker.orbit`), and the Jacobian is projected accordingly.

With ``full`` and one pinned model for all seeds, the seeds are evaluated together through
:class:`~fel.walker.pinned_batch.PinnedBatch` (single Pinocchio calls on a model of S copies, bit-identical to one
seed at a time); otherwise (a per-seed model of the slope planner, or the mass-matrix term only) one seed at a time.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from fel.primitive.rhythmic import Trajectory
from fel.walker.orbit import torso_acceleration
from fel.walker.pinned import PinnedStance
from fel.walker.pinned_batch import PinnedBatch, PinnedBatches, chunks

__all__ = ["start_ramp", "walker_feedforward", "with_leg_correction"]


def start_ramp(feed: Trajectory, torso: int, target: float, t: float, duration: float) -> Trajectory:
    """The torso column of ``feed`` (the primitives' state where ``f`` is evaluated, at time ``t`` [s] from the run's
    start) moved from its target held still onto the torso primitive over the first ``duration`` [s]
    (``walker.start_ramp``), with the sensitivities to the torso's weights by the chain rule::

        y = y* + s (q - y*),   y' = s qd + s' (q - y*),   y'' = s qdd + 2 s' qd + s'' (q - y*)
        s(x) = 10 x^3 - 15 x^4 + 6 x^5,   x = t / duration    (s, s', s'' = 0 at x = 0; s = 1, s', s'' = 0 at 1)

    ``y*`` the torso's target [rad]. At the start the feedforward is that of the target held still (what the torso,
    started there at rest, does), so the random primitive's torques enter smoothly; ``feed`` itself from ``duration``
    on (or with ``duration`` 0)."""
    if t >= duration:
        return feed
    x = t / duration
    s = x**3 * (10.0 - 15.0 * x + 6.0 * x**2)
    s1 = 30.0 * x**2 * (1.0 - x) ** 2 / duration
    s2 = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / duration**2
    q, qd, qdd = feed.q.copy(), feed.qd.copy(), feed.qdd.copy()
    offset = feed.q[..., torso] - target
    q[..., torso] = target + s * offset
    qd[..., torso] = s * feed.qd[..., torso] + s1 * offset
    qdd[..., torso] = s * feed.qdd[..., torso] + 2.0 * s1 * feed.qd[..., torso] + s2 * offset
    # the sensitivities are shared by the primitives' columns: only the torso's (the learned one) is read from them
    return dataclasses.replace(feed, q=q, qd=qd, qdd=qdd, dq_dtheta=s * feed.dq_dtheta,
                               dqd_dtheta=s * feed.dqd_dtheta + s1 * feed.dq_dtheta,
                               dqdd_dtheta=s * feed.dqdd_dtheta + 2.0 * s1 * feed.dqd_dtheta + s2 * feed.dq_dtheta)

def with_leg_correction(feed: Trajectory, order: list[int], correction: np.ndarray) -> Trajectory:
    """``feed`` with the orbit's post-impact correction (3, n - 1) (angle, rate, acceleration of the legs at this
    step's middle, in roles; :func:`fel.walker.landing.post_impact_correction`) added to the legs' columns: the leg
    gait the orbit follows after a touchdown. The torso's column and the sensitivities are unchanged (the correction
    is the plan's, fixed)."""
    columns = list(order[:correction.shape[1]])
    q, qd, qdd = feed.q.copy(), feed.qd.copy(), feed.qdd.copy()
    q[..., columns] += correction[0]
    qd[..., columns] += correction[1]
    qdd[..., columns] += correction[2]
    return dataclasses.replace(feed, q=q, qd=qd, qdd=qdd)


def walker_feedforward(pinned: list[PinnedStance], batches: PinnedBatches | None, feed, order: list[int],
                       stance: str, foot: np.ndarray, active: list[int], full: bool, zero_dynamics: bool,
                       u_ff: np.ndarray, d_ff: np.ndarray) -> np.ndarray:
    """``u_ff`` of the ``active`` seeds into ``u_ff`` (S, n) and its Jacobian (S, n, n_basis).

    Args:
        pinned: each seed's pinned model; batches: the batched form of them all (one model), or None.
        feed: the primitives' state where the feedforward is evaluated (q, qd, qdd (S, 1, n) and their weight
            sensitivities); order: the primitives' columns in roles (stance links, swing links, torso).
        stance: the stance leg; foot: (S, 2) each seed's stance foot [m].
        d_ff: (3, S, n) out: df/dth_ddot, df/dth, df/dth_dot of the torso column.
    """
    ff = (feed.q[:, 0, order], feed.qd[:, 0, order], feed.qdd[:, 0, order].copy())
    torso = pinned[0].torso  # the learned column: the last angle
    d_acc, d_pos, d_vel = d_ff
    if batches is not None and full and len(active) > 1:
        for part in chunks(len(active)):
            rows = active[part]
            _batched(batches(len(rows)), ff, foot, rows, stance, zero_dynamics, u_ff, d_ff)
        active = []
    for s in active:
        if zero_dynamics:  # the torso acceleration that leaves no stance-foot torque, 1^T u_ff = 0
            ff[2][s, torso] = torso_acceleration(pinned[s], ff[0][s], ff[1][s], ff[2][s], stance)
        inv = pinned[s].inverse_dynamics(ff[0][s], ff[1][s], ff[2][s], stance, foot[s], torso, full)
        u_ff[s], d_acc[s] = inv.torque, inv.d_acceleration
        if full:
            d_pos[s], d_vel[s] = inv.d_position, inv.d_velocity
    if zero_dynamics:  # d/dth_t of f(th, th_dot, a(th, th_dot)), 1^T f = 0: P df/dth_t, P = I - d_acc 1^T/1^T d_acc
        scale = d_acc / d_acc.sum(axis=1, keepdims=True)
        return ((d_pos - scale * d_pos.sum(axis=1, keepdims=True))[:, :, None] * feed.dq_dtheta[0]
                + (d_vel - scale * d_vel.sum(axis=1, keepdims=True))[:, :, None] * feed.dqd_dtheta[0])
    jac = d_acc[:, :, None] * feed.dqdd_dtheta[0]  # (S, 3, n_basis)
    if full:
        jac = jac + d_pos[:, :, None] * feed.dq_dtheta[0] + d_vel[:, :, None] * feed.dqd_dtheta[0]
    return jac


def _batched(batch: PinnedBatch, ff: tuple[np.ndarray, np.ndarray, np.ndarray], foot: np.ndarray, rows: list[int],
             stance: str, zero_dynamics: bool, u_ff: np.ndarray, d_ff: np.ndarray) -> None:
    """The loop of :func:`walker_feedforward` (``full``) for the seeds ``rows`` in single calls of ``batch``
    (B = ``len(rows)`` copies)."""
    th, th_dot, torso = ff[0][rows], ff[1][rows], batch.pinned.torso
    if zero_dynamics:  # as torso_acceleration (there with the foot at 0, here where it stands: the same up to rounding)
        ff[2][rows, torso], (torque, d_acc, d_pos, d_vel) = batch.zero_dynamics_inverse_dynamics(
            th, th_dot, ff[2][rows], stance, foot[rows], torso)
    else:
        torque, d_acc, d_pos, d_vel = batch.inverse_dynamics(th, th_dot, ff[2][rows], stance, foot[rows], torso)
    u_ff[rows], d_ff[0][rows], d_ff[1][rows], d_ff[2][rows] = torque, d_acc, d_pos, d_vel
