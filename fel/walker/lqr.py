"""A periodic LQR on the actuators about the zero-dynamics orbit: the stabilizer of an underactuated walker.

State and input. With the stance foot pinned the walker's state is ``x = (th, th_dot)`` (2 n,), the n absolute
angles (stance links, swing links, torso) and their rates; the input is the m actuators' torques ``u`` [N m] held
over a control step (the hip-only biped: n = 3, ``u = (stance_hip, swing_hip)``; RABBIT: n = 5, the hips and knees,
m = 4), in the order of :class:`Actuation`. One control step of the real plant (:class:`fel.walker.plant.WalkerPlant`:
RK4 on the point contact, then at the end of a step the switch with the configured impact and the relabeling of the
legs) is a map ``x_{k+1} = F_k(x_k, u_k)``. Along the orbit (:mod:`fel.walker.orbit`), with the nominal torques
``u*_k = T f`` (the actuators' share of ``f`` at the middle of the hold, exact on the orbit where ``1^T f = 0``), it
is linearized by central differences::

    dx_{k+1} = A_k dx_k + B_k du_k          (k = 0 .. N-1, the switch inside the maps that end a step)

Gains. The periodic discrete Riccati recursion, iterated backward over whole cycles until the gains repeat::

    K_k = (R + B_k^T P_{k+1} B_k)^-1 B_k^T P_{k+1} A_k,     P_k = Q + A_k^T P_{k+1} (A_k - B_k K_k),   P_N = P_0

The closed loop's monodromy ``prod_k (A_k - B_k K_k)`` must lie inside the unit circle (:attr:`PeriodicLQR.spectral_
radius`). The feedback is ``du = -K_k (x - x*_k)`` on the actuators, reported on the angles as ``u_fb = B_theta du``
(``B_theta`` (n, m): each actuator's torques on the angles), so ``1^T u_fb = 0`` (joint torques are internal): no
torque at the stance foot, by construction. The desired angles the core passes are not used: the reference is the
orbit (the legs' primitives are the orbit's legs; the torso primitive is the feedforward's, learned by FEL toward the
orbit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.errors import WalkerModelError
from fel.walker.feedback import WalkerFeedback
from fel.walker.orbit import Orbit
from fel.walker.pinned import PinnedStance
from fel.walker.pinned_batch import PinnedBatches, chunks
from fel.walker.plant import WalkerPlant
from fel.walker.touchdown import touchdown_step

__all__ = ["HIP_TORQUE_MAP", "Actuation", "LinearizedCycle", "PeriodicLQR", "closed_loop_step", "hip_actuation",
           "hip_torques", "linearize", "monodromy", "periodic_riccati"]

HIP_TORQUE_MAP = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])  # B_theta: stance_hip, swing_hip -> angles' torques


def hip_torques(u: np.ndarray) -> np.ndarray:
    """The hip torques (stance_hip, swing_hip) that put ``u`` (3,) on the angles when ``1^T u = 0``."""
    return np.array([-(u[1] + u[2]), u[1]])


@dataclass(frozen=True)
class Actuation:
    """The LQR's inputs: ``angles`` B_theta (n, m) what each actuator's unit torque puts on the angles, ``mapping``
    T (m, n) the actuators' torques for torques on the angles (``T B_theta = I``; exact for ``1^T u = 0``), and
    ``directions[stance]`` B_q (nv, m) their generalized forces."""

    angles: np.ndarray
    mapping: np.ndarray
    directions: dict[str, np.ndarray]


def hip_actuation(pinned: PinnedStance) -> Actuation:
    """The hip-only three-angle walker's (stance_hip, swing_hip)."""
    return Actuation(angles=HIP_TORQUE_MAP, mapping=np.array([[0.0, -1.0, -1.0], [0.0, 1.0, 0.0]]),
                     directions={leg: pinned.actuator_directions(leg, ("stance_hip", "swing_hip"))
                                 for leg in pinned.legs})


@dataclass(frozen=True)
class LinearizedCycle:
    """A (N, 2 n, 2 n), B (N, 2 n, m) of the control steps along the orbit; u (N, m) the nominal actuator torques
    [N m]; defect (N, 2 n): ``F_k(x*_k, u*_k) - x*_{k+1}`` (the zero-order hold's departure from the orbit)."""

    transition: np.ndarray
    input: np.ndarray
    nominal_input: np.ndarray
    defect: np.ndarray


class _StepMap:
    """``F_k``: one control step of the plant from pinned states ``x`` (B, 2 n) under actuator torques ``u`` (B, m),
    the B states together (:class:`~fel.walker.pinned_batch.PinnedBatch`, :meth:`WalkerPlant.step_many`: the numbers
    of one state at a time); a state (2 n,) and input (m,) give the state (2 n,) after the step."""

    def __init__(self, pinned: PinnedStance, plant: WalkerPlant, orbit: Orbit, substeps: int,
                 actuation: Actuation | None = None):
        self.pinned, self.plant, self.orbit, self.substeps = pinned, plant, orbit, substeps
        self.actuation = hip_actuation(pinned) if actuation is None else actuation
        self.steps = len(orbit.stance)
        self.batches = PinnedBatches(pinned)

    def __call__(self, k: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        if x.ndim == 1:
            return self(k, x[None], u[None])[0]
        pinned, stance, n = self.pinned, self.orbit.stance[k], self.pinned.n_angles
        q, v = np.empty((len(x), pinned.nv)), np.empty((len(x), pinned.nv))
        for part in chunks(len(x)):
            rows = x[part]
            q[part], v[part] = self.batches(len(rows)).state(rows[:, :n], rows[:, n:], np.zeros((len(rows), n)),
                                                              stance, np.zeros(2))[:2]
        tau = u @ self.actuation.directions[stance].T  # each actuator's unit generalized force (exact: 0/1 columns)
        following = self.orbit.stance[(k + 1) % self.steps]
        ends = k + 1 in (self.steps // 2, self.steps)
        if ends and self.orbit.lead:  # switch: touchdown: each state's own touchdown, located as the plant does
            for b in range(len(x)):
                touchdown_step(self.plant, q[b], v[b], q[b].copy(), v[b].copy(), tau[b], stance, self.orbit.dt,
                               self.substeps)
        else:
            moved = self.plant.step_many(q, v, tau, list(range(len(x))), stance, self.orbit.dt, self.substeps)
            if moved.failed:
                raise next(iter(moved.failed.values()))
            if ends:
                for b in range(len(x)):
                    self.plant.switch(q[b], v[b], following)
        angle_map = pinned.angle_map(following)
        return np.concatenate([q @ angle_map.T, v @ angle_map.T], axis=1)


def linearize(pinned: PinnedStance, plant: WalkerPlant, orbit: Orbit, substeps: int, eps_x: float = 1e-6,
              eps_u: float = 1e-3, actuation: Actuation | None = None) -> LinearizedCycle:
    """``A_k``, ``B_k`` by central differences of the plant's control step (see the module docstring): the step
    and its 2 (2 n + m) perturbations (+-eps_x on each state, +-eps_u on each input) taken together."""
    step = _StepMap(pinned, plant, orbit, substeps, actuation)
    n, ns, m = step.steps, 2 * pinned.n_angles, step.actuation.mapping.shape[0]
    states = np.concatenate([orbit.th, orbit.th_dot], axis=1)
    torques = np.array([pinned.inverse_dynamics(orbit.mid_th[k], orbit.mid_th_dot[k], orbit.mid_th_ddot[k],
                                                orbit.stance[k], np.zeros(2), pinned.torso).torque for k in range(n)])
    nominal = (np.array([hip_torques(u) for u in torques]) if actuation is None  # the three-angle form, as it was
               else torques @ step.actuation.mapping.T)
    transition, inputs, defect = np.empty((n, ns, ns)), np.empty((n, ns, m)), np.empty((n, ns))
    dx = np.zeros((1 + 2 * (ns + m), ns))  # rows 1 + 2 i, 2 + 2 i: +-eps_x on state i; then +-eps_u on input j
    du = np.zeros((1 + 2 * (ns + m), m))
    for i in range(ns):
        dx[1 + 2 * i, i], dx[2 + 2 * i, i] = eps_x, -eps_x
    for j in range(m):
        du[1 + 2 * (ns + j), j], du[2 + 2 * (ns + j), j] = eps_u, -eps_u
    for k in range(n):
        ends = step(k, states[k] + dx, nominal[k] + du)
        defect[k] = ends[0] - states[(k + 1) % n]
        for i in range(ns):
            transition[k, :, i] = (ends[1 + 2 * i] - ends[2 + 2 * i]) / (2 * eps_x)
        for j in range(m):
            inputs[k, :, j] = (ends[1 + 2 * (ns + j)] - ends[2 + 2 * (ns + j)]) / (2 * eps_u)
    return LinearizedCycle(transition=transition, input=inputs, nominal_input=nominal, defect=defect)


def periodic_riccati(transition: np.ndarray, inputs: np.ndarray, q: np.ndarray, r: np.ndarray,
                     tolerance: float = 1e-10, max_cycles: int = 500) -> tuple[np.ndarray, np.ndarray]:
    """The periodic LQR gains ``K`` (N, m, n) and cost-to-go ``P`` (N, n, n) (see the module docstring)."""
    n_steps = transition.shape[0]
    p_next = q.copy()
    gains = np.zeros((n_steps, inputs.shape[2], transition.shape[1]))
    costs = np.zeros((n_steps,) + q.shape)
    for _ in range(max_cycles):
        previous = gains.copy()
        for k in range(n_steps - 1, -1, -1):
            a, b = transition[k], inputs[k]
            gains[k] = np.linalg.solve(r + b.T @ p_next @ b, b.T @ p_next @ a)
            p_next = q + a.T @ p_next @ (a - b @ gains[k])
            p_next = 0.5 * (p_next + p_next.T)
            costs[k] = p_next
        if np.abs(gains - previous).max() <= tolerance * max(1.0, np.abs(gains).max()):
            return gains, costs
    raise WalkerModelError(f"the periodic Riccati recursion did not converge in {max_cycles} cycles")


def monodromy(transition: np.ndarray, inputs: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """``prod_k (A_k - B_k K_k)`` over a cycle, (n, n) (K = 0: the open loop's)."""
    product = np.eye(transition.shape[1])
    for k in range(transition.shape[0]):
        product = (transition[k] - inputs[k] @ gains[k]) @ product
    return product


def delayed_monodromy(transition: np.ndarray, inputs: np.ndarray, gains: np.ndarray, latency: int) -> np.ndarray:
    """The closed loop's monodromy over a cycle when the torque computed at step k acts over step k + ``latency``
    (``plant.latency_steps``): the state ``z_k = (x_k, u_{k-1}, ..., u_{k-L})``, ``x_{k+1} = A_k x_k + B_k u_{k-L}``,
    ``u_k = -K_k x_k``; (n + L m, n + L m). ``latency`` 0 is :func:`monodromy`."""
    if latency == 0:
        return monodromy(transition, inputs, gains)
    n, m = transition.shape[1], inputs.shape[2]
    size = n + latency * m
    product = np.eye(size)
    for k in range(transition.shape[0]):
        step = np.zeros((size, size))
        step[:n, :n] = transition[k]
        step[:n, n + (latency - 1) * m:] = inputs[k]  # the torque of L steps ago acts now
        step[n:n + m, :n] = -gains[k]  # the torque computed now
        for j in range(1, latency):  # the older ones move down the line
            step[n + j * m:n + (j + 1) * m, n + (j - 1) * m:n + j * m] = np.eye(m)
        product = step @ product
    return product


class PeriodicLQR(WalkerFeedback):
    """``u_fb = B_theta (-K_k (x - x*_k))`` about the orbit (see the module docstring).

    Args:
        pinned, plant: the walker's model and plant; orbit: the zero-dynamics orbit.
        q: (2 n,) state weights [N^2 m^2 / rad^2 ...]; r: input weight [1] (R = r I); substeps: the plant's.
        actuation: the actuators (None: the hip-only walker's stance_hip, swing_hip, :func:`hip_actuation`).
    """

    def __init__(self, pinned: PinnedStance, plant: WalkerPlant, orbit: Orbit, q: np.ndarray, r: float,
                 substeps: int, actuation: Actuation | None = None):
        self.orbit = orbit
        self.actuator_torque_map = HIP_TORQUE_MAP if actuation is None else actuation.angles  # B_theta (n, m)
        self.reference = np.concatenate([orbit.th, orbit.th_dot], axis=1)  # (N, 2 n)
        self.cycle = linearize(pinned, plant, orbit, substeps, actuation=actuation)
        m = self.actuator_torque_map.shape[1]
        self.gains, _ = periodic_riccati(self.cycle.transition, self.cycle.input, np.diag(q), r * np.eye(m))
        closed = monodromy(self.cycle.transition, self.cycle.input, self.gains)
        self.spectral_radius = float(np.abs(np.linalg.eigvals(closed)).max())
        self.open_loop_radius = float(np.abs(np.linalg.eigvals(
            monodromy(self.cycle.transition, self.cycle.input, np.zeros_like(self.gains)))).max())

    def delayed_radius(self, latency: int) -> float:
        """The closed loop's monodromy spectral radius when the torque acts ``latency`` control steps late
        (:func:`delayed_monodromy`; 0: :attr:`spectral_radius`)."""
        if latency == 0:
            return self.spectral_radius
        return float(np.abs(np.linalg.eigvals(delayed_monodromy(self.cycle.transition, self.cycle.input, self.gains,
                                                                latency))).max())

    def closed_loop_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """``B_theta K_k`` (N, n, 2 n) [N m / rad ...] and ``A_k - B_k K_k`` (N, 2 n, 2 n), made once (for
        :func:`closed_loop_step`)."""
        if getattr(self, "_closed_loop_maps", None) is None:
            self._closed_loop_maps = (self.actuator_torque_map @ self.gains,
                                      self.cycle.transition - self.cycle.input @ self.gains)
        return self._closed_loop_maps

    def hip_feedback(self, th: np.ndarray, th_dot: np.ndarray, k: int) -> np.ndarray:
        """``du`` (S, m) [N m] on the actuators (the hip-only walker: stance_hip, swing_hip)."""
        x = np.concatenate([th, th_dot], axis=1) - self.reference[k]
        return -x @ self.gains[k].T

    def feedback(self, th, th_dot, desired, desired_dot, stance, k) -> np.ndarray:
        if stance != self.orbit.stance[k]:
            raise WalkerModelError(f"step {k}: the orbit has {self.orbit.stance[k]} in stance, the walker {stance}")
        return self.hip_feedback(th, th_dot, k) @ self.actuator_torque_map.T


def closed_loop_step(lqr: PeriodicLQR, k: int, sensitivity: np.ndarray, hips: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """One control step of the learning's Jacobian through the LQR's linearized closed loop: from ``S_k = dx_k/dtheta``
    (S, 2 n, n_basis) and the actuators' share ``dh_k`` (S, m, n_basis) of the step's feedforward sensitivity,
    ``(-de_k/dtheta = B_theta K_k S_k`` (S, n, n_basis), ``S_{k+1} = (A_k - B_k K_k) S_k + B_k dh_k)``."""
    feedback_map, closed = lqr.closed_loop_maps()
    return feedback_map[k] @ sensitivity, closed[k] @ sensitivity + lqr.cycle.input[k] @ hips
