"""Rhythmic dynamical movement primitives (paper Eq. 1) with exact sensitivities, one whole cycle at a time.

For each DoF ``i`` (all DoFs share one phase oscillator)::

    tau^2 qdd_i = alpha_z (beta_z (g_i - q_i) - tau qd_i) + Psi(phi) theta_i        (Eq. 1)
    phi(t)      = 2 pi t / T  (mod 2 pi),    tau = T / (2 pi)

Symbols:
    T      period of the rhythm [s]; ``tau = T / (2 pi)`` [s] is the time constant of the canonical system
    phi    phase [rad], the canonical system ``tau phi_dot = 1``
    Psi    normalized von Mises basis, (n_basis,): ``psi_b = exp(h (cos(phi - c_b) - 1))``, ``Psi = psi / sum(psi)``,
           centres ``c_b = 2 pi b / n_basis`` on [0, 2 pi)
    theta  weights, (n_dof, n_basis) [rad] (the forcing term ``Psi theta`` has the units of ``alpha_z beta_z q``)
    g      baseline, (n_dof,) [rad]
    q_d, qd_d, qdd_d   the generated desired trajectory [rad, rad/s, rad/s^2]

Time is discrete with step ``dt`` (the control period) and a period is a whole number ``N`` of steps. Eq. 1 is
linear, so it is discretized exactly (matrix exponential), with the forcing interpolated linearly between the ends of
``forcing_intervals`` sub-intervals of each step (first-order hold: the trajectory is C2, and its samples of ``q_d``,
``qd_d``,
``qdd_d`` are exact values of that trajectory). One step is then ``s_{k+1} = A s_k + G_k theta + c g`` for every DoF
of every seed; a cycle is that recursion scanned over its N steps for the whole batch (:meth:`cycle`), or taken one
step at a time when the weights change between steps (:meth:`advance`, online learning).
The same recursion driven by ``Psi`` instead of ``Psi theta`` gives the exact sensitivities ``dq_d/dtheta``,
``dqd_d/dtheta``, ``dqdd_d/dtheta``: DoF ``i`` depends only on its own row ``theta_i``, and the sensitivities do not
depend on ``theta`` at all, so one (N, n_basis) array serves every DoF of every seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm


def von_mises_basis(phase: np.ndarray | float, n_basis: int, width: float) -> np.ndarray:
    """Normalized von Mises basis ``Psi(phi)``: shape (..., n_basis), each row sums to 1. A row whose kernels all but
    underflow (a wide ``width`` between two centres: their sum below the smallest normal float) is computed with its
    exponents shifted by their largest, which the normalization cancels; every other row as written (bit for bit)."""
    centres = 2.0 * np.pi * np.arange(n_basis) / n_basis
    phase = np.asarray(phase, dtype=float)[..., None]
    exponent = width * (np.cos(phase - centres) - 1.0)
    psi = np.exp(exponent)
    total = psi.sum(axis=-1, keepdims=True)
    low = total < np.finfo(float).tiny
    if low.any():
        psi = np.where(low, np.exp(exponent - exponent.max(axis=-1, keepdims=True)), psi)
        total = psi.sum(axis=-1, keepdims=True)
    return psi / total


def default_width(n_basis: int) -> float:
    """Concentration ``h`` for which one kernel's angular spread ``1/sqrt(h)`` equals the spacing of the centres."""
    return (n_basis / (2.0 * np.pi)) ** 2


@dataclass(frozen=True)
class PrimitiveParameters:
    """Hyper-parameters shared by every DoF of a primitive."""

    period: float  # T [s]
    n_basis: int
    alpha_z: float = 25.0
    beta_z: float = 6.25
    width: float | None = None  # h; None: default_width(n_basis)

    @property
    def tau(self) -> float:
        return self.period / (2.0 * np.pi)

    @property
    def h(self) -> float:
        return self.width if self.width is not None else default_width(self.n_basis)

    def basis(self, phase) -> np.ndarray:
        return von_mises_basis(phase, self.n_basis, self.h)

    def phase(self, t) -> np.ndarray:
        return np.mod(2.0 * np.pi * np.asarray(t, dtype=float) / self.period, 2.0 * np.pi)


@dataclass
class PrimitiveState:
    """Where a batch of primitives stands at a cycle boundary.

    q, qd: (n_seeds, n_dof) desired position [rad] and velocity [rad/s].
    dq_dtheta, dqd_dtheta: (n_basis,) their sensitivity to the DoF's own weights (shared by all DoFs and seeds)
        [rad per unit weight, rad/s per unit weight].
    """

    q: np.ndarray
    qd: np.ndarray
    dq_dtheta: np.ndarray
    dqd_dtheta: np.ndarray


@dataclass
class Trajectory:
    """A stretch of N control steps of a batch of primitives: a whole cycle, or a single step (N = 1).

    q, qd, qdd: (n_seeds, N, n_dof) desired trajectory ``q_d, qd_d, qdd_d`` at the N steps [rad, rad/s, rad/s^2].
    dq_dtheta, dqd_dtheta, dqdd_dtheta: (N, n_basis) sensitivities d(q_d)_i/d(theta_i) etc. (same for every DoF and
        seed).
    end: the state after the last step (the next stretch's start).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    dq_dtheta: np.ndarray
    dqd_dtheta: np.ndarray
    dqdd_dtheta: np.ndarray
    end: PrimitiveState


class RhythmicPrimitive:
    """The discrete-time rhythmic primitive of one robot: computes cycles for batches of weights.

    Args:
        params: Shared hyper-parameters.
        dt: Step [s] (the control period); ``params.period / dt`` must be a whole number.
        forcing_intervals: Sub-intervals per step on which the forcing is interpolated linearly (the discretization
            is exact
            otherwise). The transformation system is stiff (natural frequency ``sqrt(alpha_z beta_z) / tau``), so a
            coarse interpolation shows in ``qdd_d``: 1.0 rad/s^2 error at 1 sub-interval against 0.01 at 10 on a
            ``pi/6`` sine at 1 Hz sampled at 100 Hz.
    """

    def __init__(self, params: PrimitiveParameters, dt: float, forcing_intervals: int = 10):
        steps = params.period / dt
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 4:
            raise ValueError(f"the period {params.period} s must be a whole number (>= 4) of steps of {dt} s, "
                             f"got {steps:.6g}")
        self.params = params
        self.dt = float(dt)
        self.steps = int(round(steps))  # N
        tau = params.tau
        self.stiffness = params.alpha_z * params.beta_z / tau**2  # [1/s^2]
        self.damping = params.alpha_z / tau  # [1/s]
        self.input_gain = 1.0 / tau**2  # forcing -> acceleration
        self.forcing_intervals = int(forcing_intervals)
        if self.forcing_intervals < 1:
            raise ValueError(f"Expected forcing_intervals >= 1, got {forcing_intervals}")
        # Exact discretization of [q, qd]' = A [q, qd] + [0, 1] w(t) for w linear over each of the M = forcing_intervals
        # sub-intervals h = dt / M of a step (first-order hold): s_{i+1} = Ah s_i + c0 w_i + c1 w_{i+1}.
        fine = self.dt / self.forcing_intervals
        system = np.zeros((4, 4))
        system[0, 1] = 1.0
        system[1, 0] = -self.stiffness
        system[1, 1] = -self.damping
        system[1, 2] = 1.0
        system[2, 3] = 1.0
        transition = expm(system * fine)
        a = transition[:2, :2]
        hold0, hold1 = transition[:2, 2], transition[:2, 3] / fine
        c0, c1 = hold0 - hold1, hold1
        n, m = self.steps, self.forcing_intervals
        nodes = n * m  # fine intervals per cycle
        fine_powers = np.empty((m + 1, 2, 2))
        fine_powers[0] = np.eye(2)
        for i in range(1, m + 1):
            fine_powers[i] = a @ fine_powers[i - 1]
        # Over step k: s_{k+1} = A^M s_k + sum_{l<M} A^(M-1-l) (c0 w_{kM+l} + c1 w_{kM+l+1}) = A^M s_k + G w_window
        local = np.arange(m)
        gather = np.zeros((m + 1, 2))
        gather[:m] = np.einsum("lab,b->la", fine_powers[m - 1 - local], c0)
        gather[1:] += np.einsum("lab,b->la", fine_powers[m - 1 - local], c1)
        basis_fine = params.basis(params.phase(np.arange(nodes + 1) * fine))  # Psi at the fine nodes (node NM = 0)
        self.basis = basis_fine[:nodes:m]  # Psi at the steps, (N, n_basis)
        windows = np.stack([basis_fine[k * m:(k + 1) * m + 1] for k in range(n)])  # (N, M+1, n_basis)
        self._step_transition = fine_powers[m]  # A^M, (2, 2)
        self._step_sum = gather.sum(axis=0)  # response of a step to a constant unit drive, (2,)
        self._step_basis = self.input_gain * np.einsum("la,klb->kab", gather, windows)  # to each basis, (N, 2, n_basis)

    @property
    def times(self) -> np.ndarray:
        """Times of a cycle's steps from the cycle's start [s], (N,)."""
        return np.arange(self.steps) * self.dt

    def resting_state(self, g: np.ndarray) -> PrimitiveState:
        """Desired state ``q = g, qd = 0`` with zero sensitivities; ``g`` is (n_seeds, n_dof)."""
        g = np.asarray(g, dtype=float)
        nb = self.params.n_basis
        return PrimitiveState(q=g.copy(), qd=np.zeros_like(g), dq_dtheta=np.zeros(nb), dqd_dtheta=np.zeros(nb))

    def cycle(self, theta: np.ndarray, g: np.ndarray, start: PrimitiveState) -> Trajectory:
        """Run one period with weights ``theta`` (n_seeds, n_dof, n_basis) and baselines ``g`` (n_seeds, n_dof)."""
        theta = np.asarray(theta, dtype=float)
        g = np.asarray(g, dtype=float)
        if theta.ndim != 3 or theta.shape[2] != self.params.n_basis:
            raise ValueError(f"Expected theta of shape (n_seeds, n_dof, {self.params.n_basis}), got {theta.shape}")
        if g.shape != theta.shape[:2] or start.q.shape != g.shape:
            raise ValueError(f"Expected g and start.q of shape {theta.shape[:2]}, got {g.shape} and {start.q.shape}")
        n = self.steps
        n_seeds, n_dof = g.shape
        # One scan over the steps for the states of every seed and DoF and the (shared) sensitivities:
        # X_{k+1} = A^M X_k + D_k, X = [(q, qd) of S * n_dof primitives | (dq, dqd) of n_basis sensitivities]
        drive = (np.einsum("sib,kab->kasi", theta, self._step_basis)
                 + self.stiffness * self._step_sum[None, :, None, None] * g[None, None])  # (N, 2, S, n_dof)
        drives = np.concatenate([drive.reshape(n, 2, -1), self._step_basis], axis=2)  # (N, 2, S*n_dof + n_basis)
        states = np.empty((n + 1,) + drives.shape[1:])
        states[0, 0] = np.concatenate([start.q.ravel(), start.dq_dtheta])
        states[0, 1] = np.concatenate([start.qd.ravel(), start.dqd_dtheta])
        transition = self._step_transition
        for k in range(n):
            states[k + 1] = transition @ states[k] + drives[k]
        split = n_seeds * n_dof
        trajectory = states[:, :, :split].reshape(n + 1, 2, n_seeds, n_dof).transpose(2, 0, 3, 1)  # (S, N+1, n_dof, 2)
        sens = states[:, :, split:].transpose(0, 2, 1)  # (N+1, n_basis, 2)
        q, qd = trajectory[:, :-1, :, 0], trajectory[:, :-1, :, 1]
        qdd = (-self.stiffness * q - self.damping * qd + self.stiffness * g[:, None, :]
               + self.input_gain * np.einsum("nb,sib->sni", self.basis, theta))
        dq, dqd = sens[:-1, :, 0], sens[:-1, :, 1]
        dqdd = -self.stiffness * dq - self.damping * dqd + self.input_gain * self.basis
        end = PrimitiveState(q=trajectory[:, -1, :, 0].copy(), qd=trajectory[:, -1, :, 1].copy(),
                             dq_dtheta=sens[-1, :, 0].copy(), dqd_dtheta=sens[-1, :, 1].copy())
        return Trajectory(q=np.ascontiguousarray(q), qd=np.ascontiguousarray(qd), qdd=qdd, dq_dtheta=dq.copy(),
                     dqd_dtheta=dqd.copy(), dqdd_dtheta=dqdd, end=end)

    def sample(self, theta: np.ndarray, g: np.ndarray, state: PrimitiveState, step: int
               ) -> tuple[np.ndarray, np.ndarray]:
        """Desired acceleration at step ``step`` (mod N) of ``state``: ``qdd`` (S, n_dof) and its sensitivity
        (n_basis,). (The position and velocity are ``state.q``, ``state.qd``; their sensitivities ``state.dq_dtheta``,
        ``state.dqd_dtheta``.)"""
        psi = self.basis[step % self.steps]
        qdd = (-self.stiffness * state.q - self.damping * state.qd + self.stiffness * g
               + self.input_gain * (theta @ psi))
        dqdd = -self.stiffness * state.dq_dtheta - self.damping * state.dqd_dtheta + self.input_gain * psi
        return qdd, dqdd

    def advance(self, theta: np.ndarray, g: np.ndarray, state: PrimitiveState, step: int) -> PrimitiveState:
        """The state one step later, with ``theta`` (S, n_dof, n_basis) held over the step. Stepping a whole cycle
        with fixed weights gives exactly :meth:`cycle`."""
        transition, drive = self._step_transition, self._step_basis[step % self.steps]  # (2, 2), (2, n_basis)
        constant = self.stiffness * self._step_sum
        q = transition[0, 0] * state.q + transition[0, 1] * state.qd + constant[0] * g + theta @ drive[0]
        qd = transition[1, 0] * state.q + transition[1, 1] * state.qd + constant[1] * g + theta @ drive[1]
        dq = transition[0, 0] * state.dq_dtheta + transition[0, 1] * state.dqd_dtheta + drive[0]
        dqd = transition[1, 0] * state.dq_dtheta + transition[1, 1] * state.dqd_dtheta + drive[1]
        return PrimitiveState(q=q, qd=qd, dq_dtheta=dq, dqd_dtheta=dqd)

    def settle(self, theta: np.ndarray, g: np.ndarray, cycles: int = 20) -> PrimitiveState:
        """Start from rest at ``g`` and run ``cycles`` periods, so the primitive (and its sensitivities) stand on
        their limit cycle at phase 0."""
        state = self.resting_state(g)
        for _ in range(cycles):
            state = self.cycle(theta, g, state).end
        return state
