"""The rhythmic primitive (paper Eq. 1) one control step at a time, so its weights may change between steps.

:class:`fel.primitive.RhythmicPrimitive` computes a whole cycle at once with ``theta`` fixed. Online learning changes
``theta`` every control step, so the walker advances the primitive step by step with the same exact discretization:
over step ``k`` of a cycle (phase fixed by ``k``) the state ``s = (q, qd)`` of each DoF moves by::

    s_{k+1} = P s_k + G_k theta + stiffness * g * c_k

where ``P`` (2, 2) is the one-step transition, ``G_k`` (2, n_basis) the response to the basis over the step and
``c_k`` (2,) the response to a constant unit drive. Both are read off the cycle map of ``RhythmicPrimitive``
(``G_k = K[k+1] - P K[k]`` for its response ``K[k]`` at step k to weights applied from the cycle's start), so with
``theta`` constant over a cycle the steps reproduce ``RhythmicPrimitive.cycle`` to rounding (tests/test_walker.py).

The sensitivities ``d(q, qd, qdd)/dtheta`` do not depend on ``theta``; those of the limit cycle are precomputed
(:meth:`PrimitiveStepper.sensitivities`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.primitive import PrimitiveState, RhythmicPrimitive


@dataclass(frozen=True)
class Sensitivities:
    """d(q_d, qd_d, qdd_d)/dtheta of the limit cycle at each of its N steps, each (N, n_basis)."""

    dq: np.ndarray
    dqd: np.ndarray
    dqdd: np.ndarray


class PrimitiveStepper:
    """Steps a batch of primitives (S seeds, n_dof DoFs) through a cycle of ``primitive.steps`` control steps."""

    def __init__(self, primitive: RhythmicPrimitive):
        self.primitive = primitive
        n = primitive.steps
        nb = primitive.params.n_basis
        transition = primitive._powers[1]  # A^M: one control step
        response = primitive._kernel_basis.reshape(n + 1, 2, nb)  # K[k]: state at step k per unit basis weight
        constant = primitive._kernel_sum.reshape(n + 1, 2)  # state at step k per unit constant drive
        self.transition = transition
        self.basis_gain = response[1:] - np.einsum("ab,kbc->kac", transition, response[:-1])  # G_k (N, 2, nb)
        self.constant_gain = constant[1:] - constant[:-1] @ transition.T  # c_k (N, 2)
        self.basis = primitive.basis  # Psi at the steps (N, nb)
        self.steps = n

    def accelerations(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray, g: np.ndarray, k: int) -> np.ndarray:
        """qdd_d at step k (Eq. 1): (S, n_dof) from q, qd (S, n_dof), theta (S, n_dof, nb), g (S, n_dof)."""
        p = self.primitive
        return (-p.stiffness * q - p.damping * qd + p.stiffness * g
                + p.input_gain * np.einsum("b,sib->si", self.basis[k], theta))

    def advance(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray, g: np.ndarray, k: int
                ) -> tuple[np.ndarray, np.ndarray]:
        """The state at step k + 1 from the state at step k under weights ``theta``: new (q, qd), each (S, n_dof)."""
        a = self.transition
        drive = np.einsum("ab,sib->sia", self.basis_gain[k], theta)  # (S, n_dof, 2)
        const = self.primitive.stiffness * g[..., None] * self.constant_gain[k]
        q_next = a[0, 0] * q + a[0, 1] * qd + drive[..., 0] + const[..., 0]
        qd_next = a[1, 0] * q + a[1, 1] * qd + drive[..., 1] + const[..., 1]
        return q_next, qd_next

    def sensitivities(self, start: PrimitiveState) -> Sensitivities:
        """The sensitivities over one cycle from a (settled) cycle-start state, e.g. ``primitive.settle(...)``."""
        nb = self.primitive.params.n_basis
        n_dof = 1
        cycle = self.primitive.cycle(np.zeros((1, n_dof, nb)), np.zeros((1, n_dof)),
                                     PrimitiveState(q=np.zeros((1, n_dof)), qd=np.zeros((1, n_dof)), dq=start.dq,
                                                    dqd=start.dqd))
        return Sensitivities(dq=cycle.dq, dqd=cycle.dqd, dqdd=cycle.dqdd)
