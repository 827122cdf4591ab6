"""The sampled closed loop of the PD roles: the model that :mod:`fel.check.validation` refuses and warns on,
:mod:`fel.check.report` tabulates and :mod:`fel.check.gains` sizes gains from.

**Per-role estimate.** Each role ``j`` is treated as a unit double integrator: its feedback torque enters through
the actuation column ``B_j`` and moves its coordinate ``y_j = C_j q`` with the effective inertia
``m_j = 1 / (C M^-1 B)_jj`` [kg m^2] (the other joints free). The torque ``u_k = -Kp y_k - Kd ydot_k`` is held over
each control period ``dt``, so the exact sampled system is ``x_{k+1} = (Phi - Gamma K) x_k`` with
``Phi = [[1, dt], [0, 1]]``, ``Gamma = [dt^2/2, dt] / m``, ``K = [Kp, Kd]``. Its eigenvalues lie inside the unit
circle exactly when ``Kp dt / 2 < Kd < 2 m / dt`` (Jury's test on the characteristic polynomial). It misses what the
other roles' feedback does to joint ``j``: two coaxial joints under PD (the Panda's first and third) share one light
mode whose damping is the sum of their ``Kd``, so each can pass alone while together they are unstable.

**Coupled check.** The plant is linearized at rest about a configuration ``q``:
``M(q) dqdd + G(q) dq = B du`` with ``G = dg/dq`` [N m/rad] the gravity stiffness (RNEA derivatives at ``v = a = 0``;
velocity terms are left out, they are slow and vary along the motion). With ``x = (dq, dv)`` (2 nv,), the
continuous plant is ``xdot = A x + B_c u``, ``A = [[0, I], [-M^-1 G, 0]]``, ``B_c = [[0], [M^-1 B]]``. Under the zero-
order hold the plant is discretized exactly, ``expm([[A, B_c], [0, 0]] dt) = [[Phi, Gamma], [0, I]]``
(:func:`fel.learning.closed_loop.zero_order_hold`, shared with the learners' linearization), and the
feedback of every role is applied from the sampled state, ``u_k = -[Kp C, Kd C] x_k``, so the sampled closed loop is
``x_{k+1} = (Phi - Gamma [Kp C, Kd C]) x_k`` (2 nv, 2 nv). Its spectral radius is computed at the nominal
configuration (:func:`nominal_configuration`) and at ``MOTION_SAMPLES`` configurations evenly spaced over one cycle
of the primitives' initial trajectories for seed ``run.seed`` (tracking joints on their ``q_d``, stabilized
coordinates at their target).

**Latency.** With ``plant.latency_steps: L`` the torque computed from the sample at step k is held over step
k + L (:mod:`fel.plant.world`), so the loop is ``x_{k+1} = Phi x_k + Gamma u_{k-L}``, ``u_k = -[Kp C, Kd C] x_k``: its
state is augmented with the L torques already sent and not yet applied, ``z_k = (x_k, u_{k-L}, ..., u_{k-1})``
(2 nv + L n_roles,), and the check, the stable gain ranges, the gain margin and the rate it suggests are all of that
delayed loop (the per-role estimate and its closed-form kd range are without latency). The latency is counted in
control steps, so a higher rate also shortens it in seconds.

**Mass error.** Every link's mass and inertia scaled by ``s`` (a plant ``s`` times as heavy as the model, its
centres of mass where they were) scales ``M`` and ``G`` by ``s``: ``s M dqdd + s G dq = B du`` is the loop of the
gains ``Kp / s``, ``Kd / s`` on the model, exactly (the periodic loop of :mod:`fel.check.periodic` too). The mass range
of a loop, :meth:`SampledLoop.mass_range`, is the interval of ``s`` over which it stays stable at every checked
configuration: ``1 / s`` is a gain factor, so heavier links need the gains' *lower* margin (an inverted, gravity-
unstable coordinate needs ``Kp`` above gravity's stiffness), lighter ones their upper margin (the gain margin below).

**Gain margin.** The margin reported and warned about is the factor ``gamma`` by which every ``Kp`` and ``Kd``
together may be multiplied before the sampled closed loop has an eigenvalue on the unit circle at one of the checked
configurations (1 = at the edge). A factor means the same at every control rate, where the spectral radius does not:
at 1000 Hz every well-damped loop has a radius near 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.control.feedback import FeedbackLaw, initial_plant_state
from fel.learning.closed_loop import zero_order_hold
from fel.model.robot import Robot
from fel.primitive.rhythmic import RhythmicPrimitive

MOTION_SAMPLES = 16  # configurations along one cycle of the initial motion, besides the nominal one


@dataclass(frozen=True)
class LoopEstimate:
    """The sampled PD loop of one role at the nominal configuration."""

    name: str
    inertia: float  # m_j [kg m^2] ([kg] prismatic); < 0: the feedback pushes the wrong way; NaN: it cannot move y_j
    radius: float  # spectral radius of the sampled loop [1]; >= 1 is unstable


def sampled_pd_transition(kp: float, kd: float, inertia: float, dt: float) -> np.ndarray:
    """State transition (2, 2) of ``[y, ydot]`` over one control period: a double integrator with inertia ``m``
    [kg m^2] under the torque ``-kp y - kd ydot`` sampled and held for ``dt`` [s]."""
    phi = np.array([[1.0, dt], [0.0, 1.0]])
    gamma = np.array([[0.5 * dt**2], [dt]]) / inertia
    return phi - gamma @ np.array([[kp, kd]])


def spectral_radius(matrix: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def stable_kd_range(kp: float, inertia: float, dt: float) -> tuple[float, float]:
    """The open interval of ``kd`` [N m s/rad] for which the sampled loop is stable: ``(kp dt / 2, 2 m / dt)``."""
    return 0.5 * kp * dt, 2.0 * inertia / dt


def nominal_configuration(law: FeedbackLaw, baselines: np.ndarray, nv: int) -> np.ndarray:
    """``q`` (nv,) with tracking coordinates at their primitive's baseline ``g`` (n_roles,) [rad] and stabilized
    ones at their target."""
    q, _ = initial_plant_state(law, baselines[None], np.zeros((1, len(baselines))), nv)
    return q[0]


def estimate_loops(law: FeedbackLaw, mass: np.ndarray, dt: float) -> list[LoopEstimate]:
    """Each role's effective inertia ``1 / (C M^-1 B)_jj`` and the spectral radius of its sampled loop."""
    gain = np.diag(law.selection @ np.linalg.solve(mass, law.actuation))
    estimates = []
    scale = np.abs(gain).max()
    for j, name in enumerate(law.names):
        if abs(gain[j]) <= 1e-12 * scale:
            estimates.append(LoopEstimate(name=name, inertia=np.nan, radius=np.inf))
            continue
        inertia = 1.0 / gain[j]
        radius = spectral_radius(sampled_pd_transition(law.kp[j], law.kd[j], inertia, dt))
        estimates.append(LoopEstimate(name=name, inertia=float(inertia), radius=radius))
    return estimates


# ---------------------------------------------------------------------------------------------- the coupled loop


def operating_configurations(law: FeedbackLaw, primitive: RhythmicPrimitive, theta: np.ndarray, g: np.ndarray,
                             nv: int, samples: int = MOTION_SAMPLES) -> tuple[tuple[str, ...], np.ndarray]:
    """Where the coupled check linearizes: the nominal configuration and ``samples`` steps evenly spaced over one
    cycle of the primitives' trajectories with weights ``theta`` (n_roles, n_basis) and baselines ``g`` (n_roles,)
    [rad], settled onto their limit cycle. Tracking coordinates sit on ``q_d``, stabilized ones at their target.

    Returns labels for messages (``"the nominal configuration"``, ``"the configuration at t = 0.25 s of the initial
    cycle"``) and ``q`` (1 + samples, nv). A non-finite motion (a primitive that overflows: that seed's divergence,
    recorded by the run) adds no configuration.
    """
    state = primitive.settle(theta[None], g[None])
    with np.errstate(all="ignore"):
        trajectory = primitive.cycle(theta[None], g[None], state)
    steps = np.unique(np.linspace(0, primitive.steps, samples, endpoint=False).astype(int))
    steps = steps[np.isfinite(trajectory.q[0, steps]).all(axis=1)]
    q_d = trajectory.q[0, steps]
    along, _ = initial_plant_state(law, q_d, np.zeros_like(q_d), nv)
    q = np.vstack([nominal_configuration(law, g, nv), along])
    labels = ("the nominal configuration",) + tuple(f"the configuration at t = {k * primitive.dt:.3g} s of the "
                                                    "initial cycle" for k in steps)
    return labels, q


def sampled_plant(mass: np.ndarray, stiffness: np.ndarray, actuation: np.ndarray, dt: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The exact sampled plant ``x_{k+1} = Phi x_k + Gamma u_k`` of ``M dqdd + G dq = B u``, ``x = (dq, dv)``, with
    ``u`` (n_roles,) held over ``dt`` [s]: :func:`fel.learning.closed_loop.zero_order_hold` of ``da/dq = -M^-1 G``,
    ``da/dv = 0``, then ``Gamma = Gam B``. ``mass``, ``stiffness`` (P, nv, nv) at P configurations, ``actuation``
    B (nv, n_roles). Returns ``Phi`` (P, 2 nv, 2 nv) and ``Gamma`` (P, 2 nv, n_roles)."""
    minv = np.linalg.inv(mass)
    phi, gam = zero_order_hold(-minv @ stiffness, np.zeros_like(mass), minv, dt)
    return phi, gam @ actuation


@dataclass(frozen=True)
class UnstableMode:
    """The least stable eigenvalue ``z`` of the sampled closed loop over the checked configurations."""

    radius: float  # |z| [1]
    point: int  # index of the configuration
    participation: np.ndarray  # (n_roles,) |C dq| of its eigenvector, the largest scaled to 1
    sensitivity: np.ndarray  # (n_roles,) d radius / d ln kd_j at that configuration [1]: whose kd drives it


class SampledLoop:
    """The sampled closed loop of all PD roles at a set of configurations (see the module docstring).

    Args:
        mass, stiffness: ``M`` and ``G = dg/dq`` at each configuration, (P, nv, nv) [kg m^2], [N m/rad].
        law: The feedback law (selection C, actuation B, the gains kp, kd).
        dt: The control period [s].
        labels: (P,) where each configuration comes from, for messages.
        latency: L, control steps between a measurement and the period its torque is held over
            (``plant.latency_steps``; see the module docstring).
    """

    def __init__(self, mass: np.ndarray, stiffness: np.ndarray, law: FeedbackLaw, dt: float,
                 labels: tuple[str, ...], latency: int = 0):
        self.mass, self.stiffness, self.law, self.dt, self.labels = mass, stiffness, law, float(dt), labels
        self.latency = int(latency)
        self.phi, self.gamma = sampled_plant(mass, stiffness, law.actuation, dt)

    def at_rate(self, rate_hz: float) -> SampledLoop:
        """The same loop sampled at another control rate (the same latency in control steps)."""
        return SampledLoop(self.mass, self.stiffness, self.law, 1.0 / rate_hz, self.labels, self.latency)

    def closed_loop(self, kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
        """The sampled closed loop for gains ``kp``, ``kd`` (n_roles,): ``Phi - Gamma [Kp C, Kd C]`` (P, 2 nv, 2 nv)
        without latency; with a latency of L steps the transition (P, n, n), ``n = 2 nv + L n_roles``, of the state
        ``z_k = (x_k, u_{k-L}, ..., u_{k-1})``: ``x_{k+1} = Phi x_k + Gamma u_{k-L}``, the held torques shift by
        one, and ``u_k = -[Kp C, Kd C] x_k`` enters last."""
        selection = self.law.selection
        gain = np.hstack([kp[:, None] * selection, kd[:, None] * selection])
        if not self.latency:
            return self.phi - self.gamma @ gain
        n_points, n_x, n_u = self.gamma.shape
        size = n_x + self.latency * n_u
        out = np.zeros((n_points, size, size))
        out[:, :n_x, :n_x] = self.phi
        out[:, :n_x, n_x:n_x + n_u] = self.gamma
        for i in range(self.latency - 1):  # u_{k-L+i+1} moves up one slot
            row, column = n_x + i * n_u, n_x + (i + 1) * n_u
            out[:, row:row + n_u, column:column + n_u] = np.eye(n_u)
        out[:, size - n_u:, :n_x] = -gain
        return out

    def radii(self, kp: np.ndarray | None = None, kd: np.ndarray | None = None) -> np.ndarray:
        """The spectral radius at each configuration (P,); the law's own gains by default."""
        kp = self.law.kp if kp is None else kp
        kd = self.law.kd if kd is None else kd
        return np.abs(np.linalg.eigvals(self.closed_loop(kp, kd))).max(axis=1)

    def stable(self, kp: np.ndarray | None = None, kd: np.ndarray | None = None) -> bool:
        return bool(self.radii(kp, kd).max() < 1.0)

    def mode(self, kp: np.ndarray | None = None, kd: np.ndarray | None = None) -> UnstableMode:
        """The eigenvalue of largest modulus over all configurations, and which roles its eigenvector moves."""
        kp = self.law.kp if kp is None else kp
        kd = self.law.kd if kd is None else kd
        point = worst_configuration(self.radii(kp, kd))
        values, vectors = np.linalg.eig(self.closed_loop(kp, kd)[point])
        k = int(np.argmax(np.abs(values)))
        nv = self.mass.shape[1]
        moved = np.abs(self.law.selection @ vectors[:nv, k])
        step = 0.01  # a forward difference of 1 % in each kd
        sensitivity = np.empty(len(kd))
        for j in range(len(kd)):
            raised = kd.copy()
            raised[j] *= 1.0 + step
            radius = np.abs(np.linalg.eigvals(self.closed_loop(kp, raised)[point])).max()
            sensitivity[j] = (radius - np.abs(values[k])) / np.log1p(step)
        return UnstableMode(radius=float(np.abs(values[k])), point=point, participation=moved / moved.max(),
                            sensitivity=sensitivity)

    def gain_interval(self, role: int, gain: str) -> tuple[float, float] | None:
        """The stable range ``(low, high)`` of one role's ``gain`` (``"kp"`` or ``"kd"``) with every other gain
        fixed: the stable interval that holds the current value, or else the one nearest to it (``high`` may be
        inf, ``low`` 0). ``None`` if no value of that gain is stable. Searched: 0, the current value, and 57 values
        from ``1e-4 s`` to ``8 s``, ``s`` the per-role bound ``2 m_j / dt`` for kd and the current value for kp,
        then bisection on the edges."""
        kp, kd = self.law.kp.copy(), self.law.kd.copy()
        current = float((kp if gain == "kp" else kd)[role])
        scale = current
        if gain == "kd":
            inertia = 1.0 / (self.law.selection[role] @ np.linalg.solve(self.mass[0], self.law.actuation[:, role]))
            scale = 2.0 * inertia / self.dt if np.isfinite(inertia) and inertia > 0 else current
        scale = scale if scale > 0 else 1.0

        def is_stable(value: float) -> bool:
            (kp if gain == "kp" else kd)[role] = value
            return self.stable(kp, kd)

        grid = np.unique(np.concatenate([[0.0, current], scale * np.geomspace(1e-4, 8.0, 57)]))
        flags = np.array([is_stable(v) for v in grid])
        if not flags.any():
            return None
        here = int(np.searchsorted(grid, current))
        stable_at = np.flatnonzero(flags)
        tiny = 1e-6 * scale
        first = here if flags[here] else \
            stable_at[np.argmin(np.abs(np.log(grid[stable_at] + tiny) - np.log(current + tiny)))]
        low_index = first
        while low_index > 0 and flags[low_index - 1]:
            low_index -= 1
        high_index = first
        while high_index < len(grid) - 1 and flags[high_index + 1]:
            high_index += 1
        low = 0.0 if low_index == 0 else _edge(is_stable, grid[low_index - 1], grid[low_index])
        high = np.inf if high_index == len(grid) - 1 else _edge(is_stable, grid[high_index + 1], grid[high_index])
        return low, high

    def gain_margin(self, limit: float = 1e3) -> float:
        """The factor by which all gains together may grow before the loop is unstable somewhere (module
        docstring); ``inf`` if it stays stable up to ``limit``. Assumes the current gains are stable."""
        kp, kd = self.law.kp, self.law.kd

        def is_stable(factor: float) -> bool:
            return self.stable(factor * kp, factor * kd)

        factor = 1.0
        while factor < limit:
            if not is_stable(1.1 * factor):
                return _edge(is_stable, 1.1 * factor, factor)
            factor *= 1.1
        return np.inf

    def mass_range(self, kp: np.ndarray | None = None, kd: np.ndarray | None = None, limit: float = 10.0
                   ) -> tuple[float, float]:
        """The scales ``(low, high)`` [1] of every link's mass and inertia together, of the model's, between which
        the loop with gains ``kp``, ``kd`` (the law's by default) is stable at every configuration (module
        docstring, Mass error), searched in steps of 1.05 from 1 to ``limit`` each way, then bisected; ``1 / limit``
        or ``limit`` where it stays stable that far; ``(nan, nan)`` if it is unstable at the model's masses."""
        kp = self.law.kp if kp is None else kp
        kd = self.law.kd if kd is None else kd
        if not self.stable(kp, kd):
            return np.nan, np.nan

        def is_stable(scale: float) -> bool:  # masses times ``scale``: gains divided by it
            return self.stable(kp / scale, kd / scale)

        ends = []
        for step in (1.0 / 1.05, 1.05):  # lighter (the gains' upper margin), then heavier (their lower one)
            scale = 1.0
            while True:
                following = scale * step
                if not 1.0 / limit <= following <= limit:
                    ends.append(1.0 / limit if step < 1.0 else limit)
                    break
                if not is_stable(following):
                    ends.append(_edge(is_stable, following, scale))
                    break
                scale = following
        return ends[0], ends[1]

    def rate_needed(self, rate_hz: float, limit: float = 100.0, margin: float | None = None) -> float | None:
        """The lowest control rate above ``rate_hz`` [Hz] (searched in steps of 1.25, then bisected; up to ``limit``
        times it) at which the loop is stable with the current gains (with ``margin``: and has at least that gain
        margin), or ``None``."""

        def is_good(rate: float) -> bool:
            loop = self.at_rate(rate)
            return loop.stable() and (margin is None or loop.gain_margin(limit=2.0 * margin) >= margin)

        rate = rate_hz
        while rate < limit * rate_hz:
            if is_good(1.25 * rate):
                return _edge(is_good, rate, 1.25 * rate, iterations=16)
            rate *= 1.25
        return None


def worst_configuration(radii: np.ndarray) -> int:
    """The configuration of the largest radius; of (near) ties, the first (a gravity mode is the same at every
    configuration of a chain whose upper links do not turn)."""
    return int(np.argmax(radii >= radii.max() * (1 - 1e-9)))


def _edge(is_stable, unstable: float, stable: float, iterations: int = 30) -> float:
    """Bisection for the boundary between an unstable and a stable value (returns the stable side)."""
    for _ in range(iterations):
        middle = 0.5 * (unstable + stable)
        if is_stable(middle):
            stable = middle
        else:
            unstable = middle
    return stable


def sampled_loop(law: FeedbackLaw, robot: Robot, configurations: np.ndarray, dt: float,
                 labels: tuple[str, ...], latency: int = 0) -> SampledLoop:
    """The coupled sampled loop linearized at ``configurations`` (P, nv): ``M`` and ``G = dg/dq`` from the
    robot's RNEA derivatives at rest; ``latency`` L [control steps]."""
    zero = np.zeros_like(configurations)
    stiffness, _, mass = robot.inverse_dynamics_derivatives(configurations, zero, zero)
    return SampledLoop(mass, stiffness, law, dt, labels, latency)
