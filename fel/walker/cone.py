"""The walker's feedback held inside the friction cone its controller assumes (``walker.stabilizer.friction_limit``).

A stabilizer that answers a large error (a change of the ground, a push, a re-plan whose orbit is far from the
walker's state) with large hip torques can ask the stance foot for more friction than the floor has. The controller
predicts, with its own model (:class:`~fel.walker.contact.PointContact` on the controller's model, the slope it
plans for), the ground force at the start of the control step for the feedforward alone and for the whole torque.
The force is affine in the torque, so along ``tau_ff + a (tau - tau_ff)`` it is ``f_ff + a (f - f_ff)``, and the
largest ``a`` in [0, 1] with

    |f_t| <= mu' f_n    (two linear conditions in a; mu' = friction_limit)

scales the step's feedback ``u_fb`` [N m] (and with it the learning's error: what was applied). The feedforward is never
scaled: where it alone leaves the cone (``a`` = 0) the walker depends on the floor's true friction, as without the
limit. The limit is the controller's assumption, not the floor's ``walker.contact.friction``; a margin below it keeps
the prediction's errors (the model, the step's later RK4 stages) inside the floor's cone.
"""

from __future__ import annotations

import numpy as np

from fel.walker.contact import PointContact
from fel.walker.pinned_batch import chunks

__all__ = ["ConeLimiter", "feedback_scale"]


def feedback_scale(contact: PointContact, q: np.ndarray, v: np.ndarray, tau_ff: np.ndarray, tau: np.ndarray,
                   mu: float, full: np.ndarray | None = None) -> float:
    """The largest ``a`` in [0, 1] whose torque ``tau_ff + a (tau - tau_ff)`` (nv,) [N, N m] keeps the predicted
    ground force at ``(q, v)`` within ``|f_t| <= mu f_n`` (1.0 if the whole torque does; 0.0 if only the feedforward
    is left, whether or not it is inside). ``full``: the force (2,) [N] under ``tau`` if already known."""
    full = contact.dynamics(q, v, tau).force if full is None else full
    if abs(full[0]) <= mu * full[1]:
        return 1.0
    alone = contact.dynamics(q, v, tau_ff).force
    change = full - alone
    scale = 1.0
    for sign in (1.0, -1.0):  # sign f_t - mu f_n <= 0 along the segment: c0 + a c1 <= 0
        c0, c1 = sign * alone[0] - mu * alone[1], sign * change[0] - mu * change[1]
        if c0 + c1 > 0.0 and c1 > 0.0:
            scale = min(scale, max(0.0, -c0 / c1))
    return scale


class ConeLimiter:
    """Per-seed feedback scales of a run (see the module docstring); ``mu``: ``walker.stabilizer.friction_limit``."""

    def __init__(self, mu: float):
        self.mu = float(mu)
        self.start(0)

    def start(self, n_seeds: int) -> None:
        self.scaled_steps = np.zeros(n_seeds, dtype=int)  # control steps whose feedback was scaled down
        self.smallest = np.ones(n_seeds)  # the smallest scale applied

    def limit(self, s: int, contact: PointContact, q: np.ndarray, v: np.ndarray, tau_ff: np.ndarray,
              tau: np.ndarray, full: np.ndarray | None = None) -> float:
        """Seed ``s``'s scale for this control step (recorded); ``full`` as :func:`feedback_scale`'s."""
        scale = feedback_scale(contact, q.copy(), v.copy(), tau_ff, tau, self.mu, full)
        if scale < 1.0:
            self.scaled_steps[s] += 1
            self.smallest[s] = min(self.smallest[s], scale)
        return scale

    def limit_many(self, seeds: list[int], plants: list, shared, stance: str, q: np.ndarray, v: np.ndarray,
                   tau_ff: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """:meth:`limit` of the ``seeds`` (n,), each with its controller's plant ``plants[i]`` (its plan's), from the
        rows of ``q``, ``v``, ``tau_ff``, ``tau`` (S, nv). While every seed has the ``shared`` plant (solver kkt),
        their forces under ``tau`` are predicted in one batched call (the same numbers)."""
        full: np.ndarray | list[None] = [None] * len(seeds)
        if len(seeds) > 1 and all(p is shared for p in plants) and shared.contacts[stance].solver == "kkt":
            a, forces = np.empty((len(seeds), q.shape[1])), np.empty((len(seeds), 2))
            for part in chunks(len(seeds)):
                rows = seeds[part]
                a[part], forces[part] = shared.batched_contact(stance, len(rows)).accelerate(q[rows], v[rows],
                                                                                             tau[rows])
            full = forces if np.isfinite(a).all() else full  # else one at a time, which says what failed
        return np.array([self.limit(s, plant.contacts[stance], q[s], v[s], tau_ff[s], tau[s], force)
                         for s, plant, force in zip(seeds, plants, full)]).reshape(len(seeds))

    def summary(self) -> dict[str, list]:
        return {"feedback_scaled_steps": [int(x) for x in self.scaled_steps],
                "smallest_feedback_scale": [float(x) for x in self.smallest]}
