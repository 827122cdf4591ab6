"""Iterative learning control (ILC) of a feedforward torque: the controls engineer's baseline to feedback error
learning (``learning.method: ilc``).

FEL learns the primitive weights ``theta``, a kinematic plan whose inverse dynamics is the feedforward. ILC leaves
``theta`` fixed and learns, per phase sample, a torque added to that feedforward. Symbols (per seed; the code carries
a leading seed axis S):

    N        control steps per cycle (one cycle = one period T of the primitive, dt = T / N)
    U        (nv, n_e) the torque directions of the learning error: an orthonormal basis of the range of the error
             projection P (fixed base: one unit column per stabilizing actuator)
    w_j(k)   (n_e,) [N m] the learned torque of cycle j at step k; the plant receives ``u_ff + U w_j(k) + B u_fb``,
             held over step k (zero-order hold)
    eps_j(k) (n_e,) [N m] the learning error of cycle j in those directions, ``U^T e_j(k)``, ``e = B (mask u_fb)``

The update, once per learning cycle (the first ``learning.skip_cycles`` cycles and the last only measure)::

    w_{j+1} = Q[ w_j + gain * L eps_j ]

**The model inverse L (``ilc.model: lifted``, the default).** Linearized about the measured motion of cycle j, the
closed loop is, per step k, with state ``x = (q, v)`` (:class:`fel.learning.learner.CycleModel`, built by the experiment
from
Pinocchio's ABA derivatives and the PD law ``u_fb = base - K x``)::

    dx(k+1) = A_k dx(k) + B_k U dw(k)        A_k = A_plant,k - B_k B K       [A_k: state to state;
                                                                              B_k: (rad, rad/s) per N m]
    deps(k) = U^T C dx(k)                    C = -B diag(mask) K             [N m per (rad, rad/s)]

A torque held over step k first shows in the feedback at step k + 1: this one-step relative degree is the "lead" the
model carries. In periodic steady state ``dx(0) = dx(N)``; stacking the N steps gives the lifted map
``deps = G dw``, G (N n_e, N n_e), from a change of the learned torque sequence to the change of the periodic
feedback sequence::

    dx(k) = Phi(k) dx(0) + sum_{i<k} Phi(k, i+1) B_i U dw(i),    dx(0) = (I - Phi(N))^{-1} sum_i Phi(N, i+1) B_i U dw(i)

with ``Phi(k, i) = A_{k-1} ... A_i`` and ``Phi(k) = Phi(k, 0)``. G maps N m to N m: it is dimensionless. Where the
feedback is stiff (slow motions) ``G ~ -I``, since the feedback takes up any feedforward change in full; at
frequencies above the closed loop's bandwidth ``|G|`` falls and its phase lags.

The measured cycle is not quite periodic: it starts where the last one ended, and ends elsewhere when the torque or
a slow closed-loop mode is still settling. Its steady state under the same torque starts at
``x*(0) = x(0) + (I - Phi(N))^{-1} (x(N) - x(0))`` (the fixed point of ``x(N) = x(0) + Phi(N) (x*(0) - x(0))``), so
the error to cancel is the steady-state one, ``eps* = eps + U^T C Phi(k) (x*(0) - x(0))``. Without this correction
the model inverse chases each cycle's start-up transient (on configs/arm_heavy.yaml, whose slowest closed-loop
mode only halves per cycle, 1 % took 13 cycles, worst seed 16, instead of 6 and 7). The step that best cancels it,
with a Tikhonov penalty ``lambda |dw|^2`` (``ilc.regularization``, dimensionless) on the change::

    L eps = - (G^T G + lambda I)^{-1} G^T eps*                                               [N m]

At ``lambda = 0`` and ``gain = 1`` this is a Newton step: on the linear model the error vanishes in one cycle; it is
re-linearized every cycle about the motion just measured, so the remaining error falls as fast as the model is
right. ``lambda`` keeps the step small where G is small (high frequencies, where the model is least right).

**The classic law (``ilc.model: identity``).** ``L eps(k) = eps(k + lead)`` (indices modulo N, ``ilc.lead`` steps):
``w += gain * u_fb`` advanced by ``lead`` steps, the inverse of ``G ~ -I`` with the delay compensated by hand.
The error's harmonic ``m`` then changes by the factor ``|1 + gain G_m e^{i 2 pi m lead / N}|`` per cycle (G_m the
periodic closed loop's response at that harmonic, ``~ -1`` for slow ones): near ``1 - gain`` for slow harmonics,
near 1 (no learning) where the feedback does not respond, and above 1 (divergence) where the lead does not match
the loop's phase lag. Hence the gain and the lead are per robot (docs/method.md measures it).

**The filter Q.** A zero-phase low-pass over the periodic cycle: the harmonics ``m`` of ``w`` with ``m / T`` above
``ilc.cutoff_hz`` [Hz] are removed (DFT over the N samples, no phase shift, no start or end effect). It keeps the
learned torque from chasing what the model gets wrong at high frequency; the error content above the cutoff is
left to the feedback. ``cutoff_hz: null`` keeps every harmonic.

What ILC does not do: learn anything that carries over to another robot. Its torque is the residual of this
robot's feedforward along this cycle, where FEL's ``theta`` is a plan whose inverse dynamics fits any mass
(docs/method.md, "ILC, the baseline", measures both on the heavy arm).
"""

from __future__ import annotations

import numpy as np

from fel.config.ilc import IlcConfig
from fel.learning.learner import CycleModel, CycleOutcome, Learner, StepSignal


def error_directions(projection: np.ndarray) -> np.ndarray:
    """U (nv, n_e): an orthonormal basis of the range of the orthogonal projector ``projection`` (nv, nv)."""
    values, vectors = np.linalg.eigh(projection)
    basis = vectors[:, values > 0.5]
    for j in range(basis.shape[1]):  # a deterministic sign: the largest entry of each column positive
        if basis[np.argmax(np.abs(basis[:, j])), j] < 0:
            basis[:, j] = -basis[:, j]
    return basis


def lifted_map(model: CycleModel, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The cycle's lifted maps, from its linearization (module docstring):

    G (S, N n_e, N n_e): the periodic steady-state change of ``U^T e`` at step k (row ``k n_e + a``) per N m of learned
    torque in direction b at step i (column ``i n_e + b``);
    the steady-state correction (S, N n_e) [N m]: ``U^T C Phi(k) (I - Phi(N))^{-1} (x(N) - x(0))``, what the measured
    error lacks of the periodic steady state of the same torque; None when the model has no ``drift``.
    """
    transition, inputs = model.transition, model.input
    n_seeds, n_steps, n = transition.shape[:3]
    n_e = directions.shape[1]
    input_w = inputs @ directions  # (S, N, n, n_e)
    output_w = directions.T @ model.output  # (n_e, n)
    forced = np.zeros((n_seeds, n, n_steps * n_e))  # dx(k) from inputs before k, starting at dx(0) = 0
    phi = np.broadcast_to(np.eye(n), (n_seeds, n, n)).copy()  # Phi(k)
    forced_log = np.empty((n_steps, n_seeds, n, n_steps * n_e))
    phi_log = np.empty((n_steps, n_seeds, n, n))
    for k in range(n_steps):
        forced_log[k], phi_log[k] = forced, phi
        forced = transition[:, k] @ forced
        forced[:, :, k * n_e:(k + 1) * n_e] += input_w[:, k]
        phi = transition[:, k] @ phi
    periodic = np.linalg.pinv(np.eye(n) - phi)  # (I - Phi(N))^{-1}; pinv: a model with a periodic mode stays finite
    start = periodic @ forced  # dx(0) = dx(N), (S, n, N n_e)
    states = forced_log + phi_log @ start  # (N, S, n, N n_e)
    gmap = np.einsum("an,ksnc->skac", output_w, states).reshape(n_seeds, n_steps * n_e, n_steps * n_e)
    if model.drift is None:
        return gmap, None
    shift = np.einsum("snm,sm->sn", periodic, model.drift)  # x*(0) - x(0), (S, n)
    correction = np.einsum("an,ksnm,sm->ska", output_w, phi_log, shift)
    return gmap, correction.reshape(n_seeds, n_steps * n_e)


def lifted_step(gmap: np.ndarray, error: np.ndarray, regularization: float) -> np.ndarray:
    """``L eps = -(G^T G + lambda I)^{-1} G^T eps``: G (S, M, M), eps (S, M) [N m] -> (S, M) [N m]."""
    size = gmap.shape[-1]
    normal = np.swapaxes(gmap, 1, 2) @ gmap + regularization * np.eye(size)
    rhs = np.einsum("smc,sm->sc", gmap, error)
    try:
        return -np.linalg.solve(normal, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:  # lambda = 0 and a singular G: the least-squares step of least norm
        return -np.einsum("smc,sc->sm", np.linalg.pinv(normal), rhs)


def lowpass(signal: np.ndarray, period: float, cutoff_hz: float | None) -> np.ndarray:
    """Q: the zero-phase periodic low-pass over axis 1 (the N samples of one period [s]): harmonics ``m`` with
    ``m / period > cutoff_hz`` removed. ``cutoff_hz`` None: the signal unchanged."""
    if cutoff_hz is None:
        return signal
    n_steps = signal.shape[1]
    spectrum = np.fft.rfft(signal, axis=1)
    harmonics = np.arange(spectrum.shape[1]) / period
    if np.all(harmonics <= cutoff_hz):
        return signal
    keep = (harmonics <= cutoff_hz).reshape((1, -1) + (1,) * (signal.ndim - 2))
    return np.fft.irfft(spectrum * keep, n=n_steps, axis=1)


class IlcLearner(Learner):
    """Model-inverse (or classic) ILC of a feedforward torque per phase sample; ``theta`` never changes.

    Args:
        config: the ``learning.ilc`` section.
        projection: P (nv, nv), onto the torque directions of the learning error (the torque is learned there).
        period: T [s], for the filter's cutoff in Hz.
        skip_cycles, n_seeds, cycles: as for every :class:`~fel.learning.learner.Learner`.

    Attributes:
        torque: w (S, N, n_e) [N m] the learned torque in the error directions, None before the first update.
        step_sizes: (S, cycles) ``gain`` in the cycles that updated (0 elsewhere).
    """

    online = False

    def __init__(self, config: IlcConfig, projection: np.ndarray, period: float | None, skip_cycles: int,
                 n_seeds: int, cycles: int):
        super().__init__(None, skip_cycles, n_seeds, cycles)  # no Eq. 10 rule: theta is left alone
        if period is None and config.cutoff_hz is not None:
            raise ValueError("ILC with a filter cutoff needs the period")
        self.config = config
        self.period = period
        self.directions = error_directions(projection)
        self.torque: np.ndarray | None = None

    def feedforward_offset(self) -> np.ndarray | None:
        """``U w`` (S, N, nv) [N m], or None before the first update."""
        return None if self.torque is None else self.torque @ self.directions.T

    def observe(self, theta: np.ndarray, step: StepSignal, active: np.ndarray, last_step: bool) -> None:
        return None

    def correction(self, outcome: CycleOutcome, active: np.ndarray) -> np.ndarray:
        """``L eps`` (S, N, n_e) [N m] of the cycle just closed (zero for inactive seeds)."""
        error = outcome.error @ self.directions  # eps (S, N, n_e)
        error = np.where(active[:, None, None], error, 0.0)
        if self.config.model == "identity":
            return np.roll(error, -self.config.lead, axis=1)
        if outcome.cycle_model is None:
            raise ValueError("ilc.model 'lifted' needs the experiment's cycle model (CycleOutcome.cycle_model)")
        gmap, correction = lifted_map(outcome.cycle_model(), self.directions)
        n_seeds, n_steps, n_e = error.shape
        steady = error.reshape(n_seeds, -1) + (0.0 if correction is None else correction)
        steady = np.where(active[:, None], steady, 0.0)
        gmap = np.where(active[:, None, None], gmap, -np.eye(gmap.shape[-1]))  # stopped seeds: a harmless stand-in
        return lifted_step(gmap, steady, self.config.regularization).reshape(error.shape)

    def finish_cycle(self, theta: np.ndarray, outcome: CycleOutcome, active: np.ndarray) -> None:
        if not self.learning:
            return
        change = self.config.gain * self.correction(outcome, active)
        current = np.zeros_like(change) if self.torque is None else self.torque
        updated = lowpass(current + change, self.period, self.config.cutoff_hz)
        self.torque = np.where(active[:, None, None], updated, current)
        self.step_sizes[:, self.cycle] = self.config.gain * active
