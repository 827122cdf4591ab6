"""The zero-dynamics orbit of an underactuated walker: the torso motion with which a leg gait needs no foot torque.

A point foot transmits no torque, and the hip motors are internal: they cannot change the angular momentum about the
stance foot. On the pinned walker (:mod:`fel.walker.pinned`) the torques on the absolute angles ``u = f(th, th_dot,
th_ddot)`` that two hips can deliver are those with ``u_stance + u_swing + u_torso = 0`` (each hip puts ``(1, 0, -1)``
or ``(0, 1, -1)`` on the angles); the sum ``1^T f`` is the torque the ground would have to put on the stance foot
(the ``stance_ankle`` actuator of configs/biped.yaml). With the legs prescribed, ``th_stance(t)`` and ``th_swing(t)``,
the condition::

    1^T f(th, th_dot, (th_ddot_stance, th_ddot_swing, th_ddot_torso)) = 0

is linear in the torso acceleration (``f`` is linear in ``th_ddot``) and fixes it: a second-order ODE for the torso,
the walker's zero dynamics. Its periodic solution over one walk cycle (two steps, the legs relabeled at the switch and
the torso rate passed through the plant's impact map) is the orbit: the only torso motion along which the hips alone
produce the leg gait. It is found by Newton's method on the torso's initial (angle, rate) (shooting over one walk
cycle, RK4 with ``substeps`` per control period). The orbit is open-loop unstable (its Poincare map has an eigenvalue
of magnitude > 1, :attr:`Orbit.monodromy`): a stabilizer must keep the walker on it (:mod:`fel.walker.lqr`).

Legs of k joints (n = 2 k + 1 angles; RABBIT: femur and tibia, actuated at the hips and knees). The same holds for
any actuators that are the legs' joints: a joint torque puts +1 on its child link's angle and -1 on its parent's, so
``1^T B_theta = 0`` and ``1^T f = 0`` is again the one condition the actuators cannot meet otherwise (one degree of
underactuation, the point foot). The legs' 2 k angles are prescribed (``LegMotion``, (N, 2 k)), the torso is the zero
dynamics, as above; the three-angle walker is k = 1.

Touchdown (``walker.contact.switch: touchdown``). The legs switch where the swing foot lands, ``lead`` before the
clock's half cycle, inside a step's last control step (:func:`touchdown_lead`). That control step holds one torque
(the controller's, computed before the touchdown), and the impact changes every rate: a walker whose legs were
prescribed by the gait right after the impact would need rates the plant cannot have (measured on RABBIT: the
plant's step across the touchdown missed the orbit's next sample by 0.41 rad/s, and the LQR about such an orbit
lost the walk within two steps). So the orbit takes that control step as the plant does (:meth:`_Shooter.
_landing_step`: zero dynamics to the touchdown, the impact, the plant under the held torque to the step's end) and
the next step's legs start from the state reached there, returning onto the gait over ``blend`` seconds by
:func:`post_impact_correction` (0.00082 rad/s left of the 0.41 on RABBIT at 4 substeps; the hold's own).

The leg motion is given as samples over a cycle (the leg primitives' limit cycle) and evaluated between them as a
periodic Fourier series (:class:`LegMotion`), so the ODE has smooth inputs at every RK4 stage.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.errors import WalkerModelError
from fel.walker.landing import post_impact_correction
from fel.walker.pinned import PinnedStance
from fel.walker.pinned_batch import PinnedBatch
from fel.walker.plant import WalkerPlant

__all__ = ["LegMotion", "Orbit", "ankle_torque", "torso_acceleration", "zero_dynamics_orbit"]



class LegMotion:
    """The legs' angles over a walk cycle as periodic Fourier series, from ``samples`` (N, 2 k) [rad] at ``t_k = k T /
    N``: the k links (hip to foot) of the leg in stance during the first half cycle, then the other leg's.
    """

    def __init__(self, samples: np.ndarray, period: float):
        samples = np.asarray(samples, dtype=float)
        n = samples.shape[0]
        self.period = float(period)
        self.coefficients = np.fft.rfft(samples, axis=0) / n  # (n // 2 + 1, 2)
        self.coefficients[1:] *= 2.0
        if n % 2 == 0:
            self.coefficients[-1] *= 0.5  # the Nyquist term is real, counted once
        self.omega = 2.0 * np.pi * np.arange(self.coefficients.shape[0]) / self.period

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Angles, rates and accelerations of the legs' links at time ``t`` [s], each (2 k,)."""
        phase = np.exp(1j * self.omega * t)[:, None]
        terms = self.coefficients * phase
        w = self.omega[:, None]
        return (terms.real.sum(axis=0), (1j * w * terms).real.sum(axis=0), (-(w**2) * terms).real.sum(axis=0))


def ankle_torque(pinned: PinnedStance, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray, stance: str) -> float:
    """``1^T f`` [N m]: the torque the ground must put on the stance foot for this motion of the pinned walker."""
    return float(pinned.inverse_dynamics(th, th_dot, th_ddot, stance, np.zeros(2), pinned.torso).torque.sum())


def torso_acceleration(pinned: PinnedStance, th: np.ndarray, th_dot: np.ndarray, leg_ddot: np.ndarray,
                       stance: str) -> float:
    """The torso acceleration [rad/s^2] that makes ``1^T f = 0`` with the legs' accelerations ``leg_ddot`` (n - 1,)
    (the angles before the torso's)."""
    inv = pinned.inverse_dynamics(th, th_dot, np.append(leg_ddot[:pinned.torso], 0.0), stance, np.zeros(2),
                                  pinned.torso)
    return float(-inv.torque.sum() / inv.d_acceleration.sum())


@dataclass(frozen=True)
class Orbit:
    """The periodic zero-dynamics motion over one walk cycle, at the N control samples ``t_k = k dt`` and at the
    middles of the holds, in roles (stance, swing, torso) of each sample's step.

    th, th_dot, th_ddot: (N, n) at the samples; mid_th, mid_th_dot, mid_th_ddot: (N, n) at ``t_k + dt / 2``.
    stance: (N,) the stance leg of each sample. start: (2,) the torso's (angle, rate) at t = 0.
    residual: (2,) the torso's state after one cycle minus ``start`` (periodicity). monodromy: (2, 2) the cycle's
    Poincare map of the torso state (legs prescribed), by finite differences. max_ankle_torque: the largest ``|1^T f|``
    [N m] over the samples and middles, with the torso acceleration from the ODE (round-off only).
    """

    dt: float
    th: np.ndarray
    th_dot: np.ndarray
    th_ddot: np.ndarray
    mid_th: np.ndarray
    mid_th_dot: np.ndarray
    mid_th_ddot: np.ndarray
    stance: tuple[str, ...]
    start: np.ndarray
    residual: np.ndarray
    monodromy: np.ndarray
    max_ankle_torque: float
    lead: float = 0.0  # [s] the touchdown this long before the clock's switch (walker.contact.switch: touchdown)
    blend: float = 0.0  # [s] the post-impact correction's duration (0: none; :func:`post_impact_correction`)
    correction: np.ndarray | None = None  # (N, 3, n - 1) the legs' correction (angle, rate, acceleration) at the
    # middles of the holds, in roles: what the leg gait needs added for the orbit's legs (None without a blend)


class _Shooter:
    """Integrates the torso's zero dynamics over a walk cycle with the legs prescribed, for B torso states at once
    (the Newton search's shot and its four finite-difference neighbours: :class:`~fel.walker.pinned_batch.PinnedBatch`
    evaluates them in single Pinocchio calls, bit-identical to one at a time)."""

    def __init__(self, pinned: PinnedStance, plant: WalkerPlant, legs: LegMotion, first: str, steps: int,
                 substeps: int, copies: int = 5, lead: float = 0.0, blend: float = 0.0):
        self.pinned, self.plant, self.legs, self.first, self.lead = pinned, plant, legs, first, lead
        self.blend = blend  # with a blend the shooter's states are (torso angle, rate, the legs' offsets and jumps)
        self.steps, self.substeps = steps, substeps
        self.dt = legs.period / steps
        self.batch = PinnedBatch(pinned, copies)
        self._roles: dict[tuple[float, bool], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def roles(self, t: float, stance_first: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The legs' (angles, rates, accelerations) at ``t`` in (stance, swing) order. Every cycle the Newton search
        integrates passes through the same times: each is evaluated once (a quarter of the search's time)."""
        key = (t, stance_first)
        if key not in self._roles:
            q, qd, qdd = self.legs(t)
            k = self.pinned.links
            order = list(range(2 * k)) if stance_first else list(range(k, 2 * k)) + list(range(k))
            self._roles[key] = (q[order], qd[order], qdd[order])
        return self._roles[key]

    def _angles(self, legs: np.ndarray, torso: np.ndarray) -> np.ndarray:
        """(B, n): the legs' (n - 1,) values beside each torso value (B,)."""
        out = np.empty((len(torso), self.pinned.n_angles))
        out[:, :-1] = legs
        out[:, -1] = torso
        return out

    def corrected(self, t: float, z: np.ndarray, stance_first: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The legs' (angles, rates, accelerations) (B, 2 k) each at ``t``: the gait's, plus each state's post-impact
        correction with a blend (from the step's start, at 0 or ``T / 2``)."""
        q, qd, qdd = self.roles(t, stance_first)
        if not self.blend:
            return q, qd, qdd
        half, links = self.legs.period / 2, 2 * self.pinned.links
        tau = t - (0.0 if stance_first else half)  # [s] since the step's start
        delta = post_impact_correction(z[:, 2:2 + links], z[:, 2 + links:], tau, self.blend)  # each row's
        return q + delta[0], qd + delta[1], qdd + delta[2]

    def derivative(self, t: float, z: np.ndarray, stance_first: bool) -> tuple[np.ndarray, np.ndarray]:
        """(d/dt of the shooter's states (B, 2) (or (B, 2 + 4 k) with a blend: the offsets and jumps are constant),
        the full angles' (th, th_dot, th_ddot) (B, 3, n))."""
        stance = self.first if stance_first else self.pinned.other(self.first)
        q, qd, qdd = self.corrected(t, z, stance_first)
        th, th_dot = self._angles(q, z[:, 0]), self._angles(qd, z[:, 1])
        torque, inertia = self.batch.torque_and_inertia(th, th_dot, self._angles(qdd, np.zeros(len(z))), stance,
                                                        np.zeros(2), self.pinned.torso)
        acc = -torque.sum(axis=1) / inertia.sum(axis=1)  # torso_acceleration's, row by row
        rates = np.column_stack([z[:, 1], acc])
        if self.blend:
            rates = np.column_stack([rates, np.zeros((len(z), z.shape[1] - 2))])
        return rates, np.stack([th, th_dot, self._angles(qdd, acc)], axis=1)

    def switch(self, t: float, z: np.ndarray, stance_first: bool) -> np.ndarray:
        """The torso states (B, 2) after the plant's impact at time ``t`` (the step that ends had ``stance_first``)."""
        stance = self.first if stance_first else self.pinned.other(self.first)
        landing = self.pinned.other(stance)
        angle_map = self.pinned.angle_map(landing)
        q, qd, _ = self.roles(t, stance_first)
        out, torso = np.empty_like(z), self.pinned.torso
        for b, (angle, rate) in enumerate(z):
            state = self.pinned.state(np.append(q, angle), np.append(qd, rate), np.zeros(self.pinned.n_angles),
                                      stance, np.zeros(2))
            pos, vel = state.q.copy(), state.v.copy()
            self.plant.switch(pos, vel, landing)
            out[b] = angle_map[torso] @ pos, angle_map[torso] @ vel
        return out

    def _segment(self, ta: float, tb: float, z: np.ndarray, first: bool) -> np.ndarray:
        """RK4 of the torso states from ``ta`` to ``tb`` [s] in ``substeps`` steps, roles ``first``."""
        h = (tb - ta) / self.substeps
        for i in range(self.substeps):
            t = ta + i * h
            d1, _ = self.derivative(t, z, first)
            d2, _ = self.derivative(t + h / 2, z + h / 2 * d1, first)
            d3, _ = self.derivative(t + h / 2, z + h / 2 * d2, first)
            d4, _ = self.derivative(t + h, z + h * d3, first)
            z = z + h / 6 * (d1 + 2 * d2 + 2 * d3 + d4)
        return z

    def _landing_step(self, k: int, z: np.ndarray, first: bool, samples: list, middles: list, record: bool
                      ) -> np.ndarray:
        """The control step k that ends a step when the foot lands ``lead`` before its end, as the plant takes it:
        the torque the step holds is ``f`` at its middle on the old roles' zero dynamics (what the controller's
        midpoint feedforward computes, the clock not yet switched); the zero dynamics up to the touchdown, the
        impact, then the plant itself (RK4 on the landing foot) under that held torque to the step's end. The
        shooter's state there: the torso's (angle, rate) and the legs' angles and rates less the gait's (the next
        step's correction, :func:`post_impact_correction`). Recorded: the sample at its start and the middle."""
        t0 = k * self.dt
        if record:
            samples.append(self.derivative(t0, z, first)[1][0])
        t1, t_down = t0 + self.dt, t0 + self.dt - self.lead
        stance = self.first if first else self.pinned.other(self.first)
        landing, n, torso = self.pinned.other(stance), self.pinned.n_angles, self.pinned.torso
        middle = self.derivative(t0 + self.dt / 2, self._segment(t0, t0 + self.dt / 2, z, first), first)[1]
        if record:
            middles.append(middle[0])
        z = self._segment(t0, t_down, z, first)
        q, qd, _ = self.corrected(t_down, z, first)
        q, qd = np.broadcast_to(q, (len(z), n - 1)), np.broadcast_to(qd, (len(z), n - 1))
        gait_q, gait_qd, _ = self.roles(t1, not first)
        out, links = np.empty_like(z), 2 * self.pinned.links
        for b, row in enumerate(z):
            held = self.pinned.inverse_dynamics(middle[b, 0], middle[b, 1], middle[b, 2], stance, np.zeros(2),
                                                torso).torque
            tau = self.pinned.angle_map(stance).T @ held  # 1^T f = 0: what the actuators put on the angles
            state = self.pinned.state(np.append(q[b], row[0]), np.append(qd[b], row[1]), np.zeros(n), stance,
                                      np.zeros(2))
            pos, vel = state.q.copy(), state.v.copy()
            self.plant.switch(pos, vel, landing)
            self.plant.step(pos, vel, tau, landing, self.lead, self.substeps)
            th, th_dot = self.pinned.angle_map(landing) @ pos, self.pinned.angle_map(landing) @ vel
            out[b, :2] = th[torso], th_dot[torso]
            out[b, 2:2 + links], out[b, 2 + links:] = th[:torso] - gait_q, th_dot[:torso] - gait_qd
        return out

    def cycle(self, z0: np.ndarray, record: bool = False, half: bool = False):
        """The torso states (B, 2) after one cycle from ``z0`` (B, 2) (or after the first step, relabeled, if
        ``half``), and (if ``record``) the first state's samples and middles. With a ``lead`` > 0 the switches are
        at the touchdowns, ``lead`` before the clock's (:meth:`_landing_step`)."""
        z, h = np.array(z0, dtype=float), self.dt / self.substeps
        samples: list = []
        middles: list = []
        for k in range(self.steps // 2 if half else self.steps):
            if k == self.steps // 2 and not self.lead:
                z = self.switch(k * self.dt, z, True)
            first = k < self.steps // 2
            if self.lead and k + 1 in (self.steps // 2, self.steps):
                z = self._landing_step(k, z, first, samples, middles, record)
                continue
            for i in range(self.substeps):
                t = k * self.dt + i * h
                d1, full = self.derivative(t, z, first)
                if record and i == 0:
                    samples.append(full[0])
                if record and 2 * i == self.substeps:
                    middles.append(full[0])
                d2, mid = self.derivative(t + h / 2, z + h / 2 * d1, first)
                if record and 2 * i + 1 == self.substeps:
                    middles.append(mid[0])
                d3, _ = self.derivative(t + h / 2, z + h / 2 * d2, first)
                d4, _ = self.derivative(t + h, z + h * d3, first)
                z = z + h / 6 * (d1 + 2 * d2 + 2 * d3 + d4)
        if not self.lead:
            z = self.switch(self.legs.period / 2, z, True) if half else self.switch(self.legs.period, z, False)
        return z, np.array(samples), np.array(middles)


def zero_dynamics_orbit(pinned: PinnedStance, plant: WalkerPlant, legs: LegMotion, first: str, steps: int,
                        substeps: int = 4, guess: tuple[float, float] = (-0.1, 2.4), tolerance: float = 1e-10,
                        max_iterations: int = 30, lead: float = 0.0, blend: float = 0.0) -> Orbit:
    """The periodic torso motion with zero stance-foot torque (see the module docstring).

    Args:
        pinned, plant: the walker's pinned-stance model and plant (its impact map is used at the switches).
        legs: the leg motion over one walk cycle; first: the leg in stance during the first half.
        steps: control steps per cycle (even); substeps: RK4 steps per control period, even (the middles of the holds
            are RK4 stage points).
        guess: the torso's initial (angle [rad], rate [rad/s]).
        lead: [s] the legs switch this long before the clock's switch, at the swing foot's touchdown
            (:func:`touchdown_lead`; 0: at the clock's).
        blend: [s] with a lead (and only then), the legs' post-impact correction's duration
            (:func:`post_impact_correction`): the orbit's legs after each landing step start from the state the plant
            reaches through the touchdown under the step's held torque (a reference the plant can follow through the
            impact) and the shooting state is the torso's (angle, rate) and the legs' offsets and jumps (4 k,).
    """
    if steps % 2 or substeps % 2 and substeps != 1:
        raise WalkerModelError(f"the orbit needs an even number of control steps ({steps}) and of RK4 substeps "
                               f"({substeps}) or one substep")
    if bool(blend) != bool(lead):
        raise WalkerModelError(f"the touchdown's lead ({lead} s) and the post-impact blend ({blend} s) go together "
                               "(walker.contact.switch: touchdown): both or neither")
    start = np.array(guess, dtype=float)
    if blend:
        start = np.concatenate([start, np.zeros(4 * pinned.links)])
    shooter = _Shooter(pinned, plant, legs, first, steps, substeps, copies=1 + 2 * len(start), lead=lead, blend=blend)
    if blend:  # Newton on the torso alone first (the legs' offsets and jumps iterated), on a shooter of 5 copies
        torso_only = _Shooter(pinned, plant, legs, first, steps, substeps, lead=lead, blend=blend)
        start, _, _ = _newton(torso_only, start, True, 1e-3, max_iterations, free=2)
    z0, _, _ = _newton(shooter, start, True, tolerance * 1e2, max_iterations)  # one step first
    z0, jacobian, (end, samples, middles) = _newton(shooter, z0, False, tolerance, max_iterations)
    stance = tuple(first if k < steps // 2 else pinned.other(first) for k in range(steps))
    torques = [abs(ankle_torque(pinned, s[0], s[1], s[2], stance[k % steps]))
               for k, s in enumerate(np.concatenate([samples, middles]))]
    return Orbit(dt=shooter.dt, th=samples[:, 0], th_dot=samples[:, 1], th_ddot=samples[:, 2], mid_th=middles[:, 0],
                 mid_th_dot=middles[:, 1], mid_th_ddot=middles[:, 2], stance=stance, start=z0, residual=end - z0,
                 monodromy=jacobian, max_ankle_torque=float(max(torques)), lead=lead, blend=blend,
                 correction=_corrections(shooter, middles) if blend else None)


def _corrections(shooter: _Shooter, middles: np.ndarray) -> np.ndarray:
    """(N, 3, n - 1): the orbit's legs at the middles of the holds less the gait's there (the post-impact correction;
    a landing step's middle is that of its old roles, :meth:`_Shooter._landing_step`)."""
    steps, dt, out = shooter.steps, shooter.dt, np.empty((len(middles), 3, shooter.pinned.n_angles - 1))
    for k in range(steps):
        out[k] = middles[k][:, :-1] - np.array(shooter.roles((k + 0.5) * dt, k < steps // 2))
    return out


def _newton(shooter: _Shooter, z0: np.ndarray, half: bool, tolerance: float, max_iterations: int,
            free: int | None = None):
    """A fixed point of the torso's return map (one step relabeled if ``half``, else a walk cycle) near ``z0``; for
    the walk cycle also the map's Jacobian there (central differences) and the fixed point's recorded cycle
    ``(end, samples, middles)`` (:meth:`_Shooter.cycle`). The step's Jacobian at its fixed point is not needed and not
    computed (None), nor is its cycle recorded. Newton steps are limited to 0.2 (rad, rad/s). With ``free`` only the
    state's first ``free`` entries take Newton steps (on their residual), the others the map's values."""
    eps, dim = 1e-6, len(z0) if free is None else free
    residual = np.full(dim, np.nan)
    shots = np.zeros((1 + 2 * dim, len(z0)))  # the shot, then +-eps e_i
    for i in range(dim):
        shots[1 + 2 * i, i], shots[2 + 2 * i, i] = eps, -eps
    for _ in range(max_iterations):
        ends, samples, middles = shooter.cycle(z0 + shots, record=not half, half=half)
        recorded = (ends[0], samples, middles)
        residual = ends[0] - z0
        converged = bool(np.isfinite(residual).all() and np.abs(residual).max() < tolerance)
        residual = residual[:dim]
        if converged and half:
            return z0, None, None
        columns = [(ends[1 + 2 * i] - ends[2 + 2 * i])[:dim] / (2 * eps) for i in range(dim)]
        jacobian = np.column_stack(columns)
        if not np.isfinite(residual).all() or not np.isfinite(jacobian).all():
            break
        if converged:
            return z0, jacobian, recorded
        change = np.linalg.solve(jacobian - np.eye(dim), residual)
        held = ends[0][dim:]  # the held entries take the map's values (a fixed-point iteration on them)
        z0 = z0 - np.append(change * min(1.0, 0.2 / np.abs(change).max()), np.zeros(len(z0) - dim))
        z0[dim:] = held
    raise WalkerModelError(f"the zero-dynamics orbit did not converge in {max_iterations} Newton iterations from the "
                           f"torso state {z0.tolist()} (residual {residual.tolist()})")
