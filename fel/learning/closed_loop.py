"""The closed-loop (lifted) sensitivity of a cycle's learning error to the weights: ``G = de/dtheta``.

A change ``dtheta`` of the weights changes, at every control step k of the cycle, the feedforward by
``W_k dtheta`` (``W_k = J_k = df/dtheta``, :mod:`fel.control.feedforward`) and the known part of the feedback by
``D_k dtheta`` (only for tracking roles that learn: ``D = Kp dq_d/dtheta + Kd dqd_d/dtheta``). The PD loop answers
that change; the learning error it leaves is what a second-order learner must predict. Along the measured cycle
(state ``x_k = (q_k, v_k)``, held torque ``tau_k``) the plant is linearized with Pinocchio's ABA derivatives and
discretized exactly under the zero-order hold of one control period ``dt``::

    A_c = [[0, I], [da/dq, da/dv]],  B_c = [[0], [M^-1]]       expm([[A_c, B_c], [0, 0]] dt) = [[Phi_k, Gam_k], [0, I]]
    dx_{k+1} = Phi_k dx_k + Gam_k dtau_k,     dtau_k = W_k dtheta + B (D_k dtheta - K dx_k)
    de_k     = B diag(mask) (D_k dtheta - K dx_k)

with ``K = [Kp C, Kd C]`` (n_roles, 2 nv) the sampled feedback and ``B`` (nv, n_roles) the actuation. For a periodic
change of the weights the loop settles on a periodic response ``dx_0 = dx_N``; that steady state is the lifted
system of iterative learning control, solved in closed form per cycle::

    Z_0 = 0, Psi_0 = I,  Z_{k+1} = A_k Z_k + Gam_k (W_k + B D_k),  Psi_{k+1} = A_k Psi_k,  A_k = Phi_k - Gam_k B K
    X_0 = (I - Psi_N)^-1 Z_N,   X_k = Z_k + Psi_k X_0,   G_k = B diag(mask) (D_k - K X_k)

Shapes: S seeds, N steps, nv joints, P = n_learn * n_basis weights; ``G`` is (S, N, nv, P) [N m per unit weight].

The steady state of the measured cycle. A cycle that follows an update starts from the previous steady state, so its
error holds a transient that the periodic model does not. In the same linear model the cycle's state is
``x_k = x_k^ss + Psi_k d0`` with ``x_N^ss = x_0^ss``, so the measured start and end give the offset from the
periodic orbit, ``d0 = (Psi_N - I)^-1 (x_N - x_0)``, and the error the cycle would have had on it::

    e_k^ss = e_k + B diag(mask) K Psi_k d0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def safe_solve(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``matrix^-1 rhs`` per seed, (S, n, n) and (S, n, m); a seed whose matrix is singular or not finite (an
    unstable or diverged loop) gets NaN instead of an exception, so that it costs only that seed's step."""
    try:
        return np.linalg.solve(matrix, rhs)
    except np.linalg.LinAlgError:
        out = np.full(rhs.shape, np.nan)
        for s in range(matrix.shape[0]):
            try:
                out[s] = np.linalg.solve(matrix[s], rhs[s])
            except np.linalg.LinAlgError:
                pass
        return out


def batched_expm(matrices: np.ndarray, terms: int = 12) -> np.ndarray:
    """``exp(M)`` for a batch (..., n, n) by scaling and squaring of a Taylor series: ``M`` is scaled by ``2^-s`` to a
    norm of at most 1/2 (s the same for the batch), where 12 terms leave a relative error below 1e-16, and the result
    squared s times. ``scipy.linalg.expm`` does the same with Pade approximants one matrix at a time, far slower
    for the thousands of small matrices of a cycle (tests/test_closed_loop.py compares the two)."""
    norm = float(np.abs(matrices).sum(axis=-2).max()) if matrices.size else 0.0  # largest 1-norm of the batch
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    scaled = matrices / 2.0**squarings
    identity = np.broadcast_to(np.eye(matrices.shape[-1]), matrices.shape)
    result, term = identity.copy(), identity.copy()
    for k in range(1, terms + 1):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def zero_order_hold(da_dq: np.ndarray, da_dv: np.ndarray, minv: np.ndarray, dt: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gam)`` of the plant linearized at each sample: (..., 2 nv, 2 nv) and (..., 2 nv, nv)."""
    nv = da_dq.shape[-1]
    batch = da_dq.shape[:-2]
    augmented = np.zeros(batch + (3 * nv, 3 * nv))
    augmented[..., :nv, nv:2 * nv] = np.eye(nv)
    augmented[..., nv:2 * nv, :nv] = da_dq
    augmented[..., nv:2 * nv, nv:2 * nv] = da_dv
    augmented[..., nv:2 * nv, 2 * nv:] = minv
    transition = batched_expm(augmented * dt)
    return transition[..., :2 * nv, :2 * nv], transition[..., :2 * nv, 2 * nv:]


@dataclass
class ClosedLoopModel:
    """The periodic closed loop of one cycle: ``sensitivity`` G (S, N, nv, P) [N m per unit weight] and
    ``steady_error`` e^ss (S, N, nv) [N m], the measured error with the start-up transient taken out."""

    sensitivity: np.ndarray
    steady_error: np.ndarray
    transient_map: np.ndarray | None = None  # (S, N, nv, 2 nv): e^ss = e + T (x_N - x_0) [N m per unit state]


def closed_loop_model(phi: np.ndarray, gam: np.ndarray, feedback_gain: np.ndarray, actuation: np.ndarray,
                      error_mask: np.ndarray, w: np.ndarray, d: np.ndarray | None, error: np.ndarray,
                      x_start: np.ndarray, x_end: np.ndarray) -> ClosedLoopModel:
    """G and e^ss (see the module docstring) from the cycle's linearization, its measured error (S, N, nv) and its
    measured start and end states ``x = (q, v)`` (S, 2 nv)."""
    sensitivity, psi = periodic_sensitivity(phi, gam, feedback_gain, actuation, error_mask, w, d)
    n_state = psi.shape[-1]
    offset = safe_solve(psi[:, -1] - np.eye(n_state), (x_end - x_start)[:, :, None])  # d0 (S, 2nv, 1)
    state_error = np.einsum("jr,rc->jc", actuation * error_mask, feedback_gain)  # B diag(mask) K (nv, 2nv)
    transient = np.einsum("jc,snci->snj", state_error, psi[:, :-1] @ offset[:, None])
    inverse = safe_solve(psi[:, -1] - np.eye(n_state), np.broadcast_to(np.eye(n_state), psi[:, -1].shape))
    transient_map = np.einsum("jc,snci->snji", state_error, psi[:, :-1] @ inverse[:, None])
    return ClosedLoopModel(sensitivity=sensitivity, steady_error=error + transient, transient_map=transient_map)


def periodic_sensitivity(phi: np.ndarray, gam: np.ndarray, feedback_gain: np.ndarray, actuation: np.ndarray,
                         error_mask: np.ndarray, w: np.ndarray, d: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """``G = de/dtheta`` (S, N, nv, P) of the periodic closed loop (see the module docstring), and the homogeneous
    transitions ``Psi_k`` (S, N + 1, 2 nv, 2 nv).

    Args:
        phi, gam: (S, N, 2 nv, 2 nv), (S, N, 2 nv, nv) the plant's zero-order-hold transition at each step.
        feedback_gain: K (n_roles, 2 nv); actuation: B (nv, n_roles); error_mask (n_roles,).
        w: (S, N, nv, P) the feedforward's sensitivity W_k; d: (S, N, n_roles, P) the feedback base's, or None.
    """
    n_seeds, n_steps, n_state, _ = phi.shape
    closed = phi - np.einsum("snij,jr,rc->snic", gam, actuation, feedback_gain)  # A_k (S, N, 2nv, 2nv)
    drive = w if d is None else w + np.einsum("jr,snrp->snjp", actuation, d)  # (S, N, nv, P)
    forced = np.einsum("snij,snjp->snip", gam, drive)  # (S, N, 2nv, P)
    z = np.zeros((n_seeds, n_steps + 1, n_state, w.shape[-1]))
    psi = np.zeros((n_seeds, n_steps + 1, n_state, n_state))
    psi[:, 0] = np.eye(n_state)
    for k in range(n_steps):
        z[:, k + 1] = closed[:, k] @ z[:, k] + forced[:, k]
        psi[:, k + 1] = closed[:, k] @ psi[:, k]
    x0 = safe_solve(np.eye(n_state) - psi[:, -1], z[:, -1])  # (S, 2nv, P)
    x = z[:, :-1] + psi[:, :-1] @ x0[:, None]  # (S, N, 2nv, P)
    error_map = actuation * error_mask  # B diag(mask), (nv, n_roles)
    response = -np.einsum("jr,rc,sncp->snjp", error_map, feedback_gain, x)
    if d is not None:
        response = response + np.einsum("jr,snrp->snjp", error_map, d)
    return response, psi
