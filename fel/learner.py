"""Feedback error learning of the primitive weights (paper Sec. II-E, Eq. 10).

Once per cycle ``h`` (or online: the same sum spread over the cycle's control steps), for every seed::

    theta_{h+1} = theta_h + alpha_h sum_k J_k^T e_k                                        (Eq. 10)
    J_k = df/dtheta at (q_d^k, qd_d^k, qdd_d^k)  =  M(q_d^k) dqdd_d^k/dtheta            (gradient "mass_matrix")
                                               (+ df/dq dq_d^k/dtheta + df/dv dqd_d^k/dtheta   for "full")

with ``e_k`` the learning error of control step ``k`` (see :mod:`fel.controller`), ``M = df/dqdd`` by CRBA and the
exact primitive sensitivities of :mod:`fel.primitive`. Only the rows of ``theta`` of learning joints change.

Step size ``alpha_h``: rule ``constant`` uses ``alpha``; rule ``normalized`` uses ``eta / lambda_max(H)`` with
``H = sum_k J_k^T P J_k`` (P projects onto the error's torque directions), the curvature the cost
``1/2 sum_k |e_k|^2`` would have if the feedback absorbed every feedforward change. It makes ``eta`` dimensionless and
the same for a 1 kg and a 40 kg arm (the raw gradient scales with ``M^2``). Either is divided by ``1 + h / h_0`` when
``decay_cycles = h_0`` is set, with ``h`` the number of (whole-cycle) updates made so far.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.config import StepConfig


@dataclass
class Update:
    """What one learning step did, per seed: step size, gradient norm and the change of theta."""

    alpha: np.ndarray  # (S,)
    gradient_norm: np.ndarray  # (S,)
    step_norm: np.ndarray  # (S,)


def torque_sensitivity(mass: np.ndarray, dqdd: np.ndarray, joints: np.ndarray,
                       dfdq: np.ndarray | None = None, dq: np.ndarray | None = None,
                       dfdv: np.ndarray | None = None, dqd: np.ndarray | None = None) -> np.ndarray:
    """``J = df/dtheta`` for the learning DoFs, (S, N, nv, n_learn, n_basis).

    Args:
        mass: M(q_d^k), (S, N, nv, nv).
        dqdd: dqdd_d/dtheta, (N, n_basis) (shared by all DoFs, see :mod:`fel.primitive`).
        joints: velocity index of each learning DoF's joint, (n_learn,).
        dfdq, dfdv: optional RNEA derivatives (S, N, nv, nv) with the sensitivities ``dq``, ``dqd`` (N, n_basis).
    """
    jac = mass[:, :, :, joints, None] * dqdd[None, :, None, None, :]
    if dfdq is not None:
        jac = jac + dfdq[:, :, :, joints, None] * dq[None, :, None, None, :]
        jac = jac + dfdv[:, :, :, joints, None] * dqd[None, :, None, None, :]
    return jac


class FeedbackErrorLearner:
    """Applies Eq. 10 to the learning rows of a batch of weights.

    Args:
        step: Step-size rule.
        learn_dofs: indices of the primitive DoFs (rows of theta) that learn.
        projection: P, (nv, nv), onto the torque directions of the learning error.
    """

    def __init__(self, step: StepConfig, learn_dofs: np.ndarray, projection: np.ndarray):
        self.step = step
        self.learn_dofs = np.asarray(learn_dofs, dtype=int)
        self.projection = projection
        self.updates = 0

    def curvature(self, jac: np.ndarray) -> np.ndarray:
        """``H = sum_k J_k^T P J_k`` per seed, (S, P, P) with P = n_learn * n_basis."""
        n_seeds = jac.shape[0]
        flat = jac.reshape(n_seeds, -1, jac.shape[2], jac.shape[3] * jac.shape[4])  # (S, N, nv, P)
        projected = np.einsum("rq,snqp->snrp", self.projection, flat)
        return np.einsum("snrp,snrc->spc", flat, projected)

    def step_size(self, jac: np.ndarray | None, curvature: np.ndarray | None = None) -> np.ndarray:
        """``alpha_h`` per seed (S,); the normalized rule uses ``curvature`` when given (else that of ``jac``)."""
        decay = 1.0 if self.step.decay_cycles is None else 1.0 / (1.0 + self.updates / self.step.decay_cycles)
        n_seeds = (jac if curvature is None else curvature).shape[0]
        if self.step.rule == "constant":
            return np.full(n_seeds, self.step.alpha * decay)
        largest = np.linalg.eigvalsh(self.curvature(jac) if curvature is None else curvature)[:, -1]
        with np.errstate(divide="ignore"):
            alpha = np.where(largest > 0, self.step.eta / largest, 0.0)
        return alpha * decay

    def update(self, theta: np.ndarray, jac: np.ndarray, error: np.ndarray, active: np.ndarray,
               curvature: np.ndarray | None = None, count: bool = True, alpha: np.ndarray | None = None) -> Update:
        """Change ``theta`` (S, n_dof, n_basis) in place from ``J`` and errors ``e`` (S, N, nv) of N control steps.

        Per cycle, N is the cycle's steps. Online, N = 1 and the step size is that of a whole (the previous) cycle:
        ``alpha`` computed once per cycle by :meth:`step_size` from that cycle's ``curvature``, so a cycle of online
        steps moves ``theta`` about as far as one per-cycle step; ``count`` is False for all but the cycle's last
        step (the decay counts updates of whole cycles). Seeds with ``active`` False are left unchanged.
        """
        gradient = np.einsum("snr,snrlb->slb", error, jac)  # sum_k J_k^T e_k, (S, n_learn, n_basis)
        alpha = (self.step_size(jac, curvature) if alpha is None else alpha) * active
        change = alpha[:, None, None] * gradient
        theta[:, self.learn_dofs, :] += change
        if count:
            self.updates += 1
        return Update(alpha=alpha, gradient_norm=np.linalg.norm(gradient.reshape(len(theta), -1), axis=1),
                      step_norm=np.linalg.norm(change.reshape(len(theta), -1), axis=1))
