"""The periodic stability test: the sampled closed loop linearized over the whole initial cycle, not frozen.

The coupled check of :mod:`fel.check.validation` freezes the loop at configurations of the motion (at rest, gravity
stiffness only). A motion may cross a window where the frozen loop is unstable in a fraction of a second and still
run: what decides is the loop over the whole cycle. Along the cycle the plant would follow on the control law
(tracking coordinates on ``q_d``, ``qd_d``, ``qdd_d``, stabilized ones at their target, at rest),
``q_k = C^+ (y_k - c0)``, ``v_k = C^+ ydot_k``, ``a_k = C^+ yddot_k`` (N, nv), driven by its inverse dynamics
``tau_k = RNEA(q_k, v_k, a_k)``, the plant is linearized with Pinocchio's ABA derivatives (velocity terms included)
and held over each control period (:func:`fel.learning.closed_loop.zero_order_hold`, as the second-order rule's
lifted model)::

    A_k = Phi_k - Gam_k B [Kp C, Kd C]        Psi_N = A_{N-1} ... A_1 A_0     (2 nv, 2 nv)

``Psi_N`` is the monodromy matrix of the periodic closed loop (``Psi_N`` of
:func:`fel.learning.closed_loop.periodic_sensitivity`): a deviation at the start of a cycle is ``Psi_N`` times it
at the end. The periodic loop is stable exactly when its spectral radius is below 1; ``radius^(1/N)`` is the mean
contraction per control step (comparable to the frozen radii). The product is renormalized at every step (the scale
kept as a logarithm), so a long unstable window cannot overflow it.

A radius below 1 is not enough: inside an unstable window a deviation grows before the rest of the cycle shrinks it,
and a deviation grown large is out of the linear range. The test also bounds that growth, the largest
``|A_j ... A_i|`` (Frobenius norm) over stretches of up to one cycle from ``STARTS`` = 50 starts ``i`` evenly over the
cycle, by ``AMPLIFICATION_LIMIT`` = 1e3 (1 mrad of deviation grows to at most 1 rad). Measured (3 cycles, no
learning, ``pytest tests/test_periodic_check.py``): the three-link arm with the elbow's kd = 10 and the wrist's
kd = 2 (frozen-unstable for 0.23 s of the cycle) grows a deviation at most 145 times and runs; the Panda with kd = 25
on joints 1 and 3 has a radius of 0.44 but grows a deviation 7.5e7 times, and diverges in cycle 0 (the radius alone
would pass it). The bound is conservative: the arm with the wrist's kd = 2.5 and 3 (2.7e6 and 3.3e11 times) still
runs in simulation, and is refused; at kd = 3.5 the radius is 5e9 and it diverges. Every shipped config grows a
deviation at most 33 times.

:func:`check_gains_periodic` decides with both: the periodic loop unstable is refused (the frozen check's error, or
this module's if the frozen check passed); only frozen windows unstable is a warning, and the run goes on.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from fel.check.sampled_loop import estimate_loops, operating_configurations, sampled_loop
from fel.check.validation import GainReport, check_gains, direction_problems
from fel.config.core import ExperimentConfig
from fel.control.feedback import FeedbackLaw
from fel.errors import ConfigError
from fel.learning.closed_loop import zero_order_hold
from fel.model.robot import Robot
from fel.primitive.rhythmic import RhythmicPrimitive

log = logging.getLogger(__name__)

AMPLIFICATION_LIMIT = 1e3  # a deviation may grow at most this much over a stretch of the cycle [1]
STARTS = 50  # where the stretches start, evenly over the cycle
MAX_DELAYED_STATE = 64  # the largest state 2 nv + L n_roles of the delayed loop the frozen check analyses


def check_latency_size(config: ExperimentConfig, law: FeedbackLaw, nv: int) -> None:
    """Refuse a ``plant.latency_steps`` L whose delayed loop (:mod:`fel.check.validation`, Latency: the state
    ``2 nv + L n_roles``) is larger than ``MAX_DELAYED_STATE``: the check's searches (the gain margin, the stable gain
    ranges, the rate that would work) take about a thousand eigenvalue decompositions of it at each of the checked
    configurations, each ``O(n^3)``. Measured (the arm, 2 roles, ``fel check`` of a refused loop on a shared core):
    n = 44 (L = 20) 7.5 s, n = 64 (L = 30) 32 s, n = 124 (L = 60) over 10 min, n = 2004 (L = 1000) hours."""
    latency, n_roles = config.plant.latency_steps, len(law.names)
    size = 2 * nv + latency * n_roles
    if size <= MAX_DELAYED_STATE:
        return
    largest = (MAX_DELAYED_STATE - 2 * nv) // n_roles
    rate = config.control.rate_hz
    fix = (f"give at most {largest} steps ({1e3 * largest / rate:.3g} ms at control.rate_hz = {rate:g})"
           if largest >= 1 else "set plant.latency_steps: 0 (this robot's loop has no room for a latency)")
    raise ConfigError(config.source, "plant.latency_steps",
                      f"a latency of {latency} control steps makes the delayed loop that the gain check analyses "
                      f"{size} states (2 nv + L n_roles = 2*{nv} + {latency}*{n_roles}), more than the "
                      f"{MAX_DELAYED_STATE} it can decide in bounded time (its searches cost O(n^3) each)",
                      f"{fix}; the latency counts control steps, so a lower control.rate_hz holds a longer latency "
                      "in seconds")


@dataclass(frozen=True)
class PeriodicLoop:
    """The monodromy of the sampled closed loop over one cycle.

    radius: spectral radius of ``Psi_N`` [1] (NaN if the motion is not finite); per_step: ``radius^(1/N)`` [1];
    steps: N; amplification: the largest growth of a deviation over any stretch of the cycle [1] (module docstring).
    """

    radius: float
    per_step: float
    steps: int
    amplification: float = 1.0

    @property
    def stable(self) -> bool:
        """NaN (a motion that is not finite: that seed's divergence, which the run records) is not refused."""
        return not (self.radius >= 1.0 or self.amplification > AMPLIFICATION_LIMIT)


def cycle_motion(law: FeedbackLaw, primitive: RhythmicPrimitive, theta: np.ndarray, g: np.ndarray, nv: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q, v, a)`` (N, nv) of one settled cycle with weights ``theta`` (n_roles, n_basis) and baselines ``g``
    (n_roles,) [rad] on the control law (module docstring)."""
    state = primitive.settle(theta[None], g[None])
    with np.errstate(all="ignore"):
        trajectory = primitive.cycle(theta[None], g[None], state)
    track = law.tracking
    solve = np.linalg.pinv(law.selection).T
    y = np.where(track, trajectory.q[0], law.target) - law.offset
    ydot = np.where(track, trajectory.qd[0], 0.0)
    yddot = np.where(track, trajectory.qdd[0], 0.0)
    return y @ solve, ydot @ solve, yddot @ solve


def closed_loop_transitions(law: FeedbackLaw, robot: Robot, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                            dt: float) -> np.ndarray:
    """``A_k = Phi_k - Gam_k B K`` (N, 2 nv, 2 nv) of the plant linearized at ``q, v, tau`` (N, nv) and held over
    ``dt`` [s], closed by the law's sampled PD feedback ``K = [Kp C, Kd C]``."""
    phi, gam = zero_order_hold(*robot.forward_dynamics_derivatives(q, v, tau), dt)
    return phi - gam @ (law.actuation @ np.hstack(law.gains()))


@dataclass(frozen=True)
class CyclePlant:
    """The open loop along one cycle, ``Phi_k``, ``Gam_k`` (N, 2 nv, 2 nv), (N, 2 nv, nv) (None: a motion that is
    not finite), to close with any gains: :meth:`loop`. Scaling every link's mass and inertia by ``s`` scales ``M``,
    ``C``, ``g`` and the torque of the motion by ``s``, which leaves ``Phi_k`` and divides ``Gam_k`` by ``s``: the
    loop of gains ``kp, kd`` on that plant is the loop of ``kp / s, kd / s`` on this one."""

    law: FeedbackLaw
    phi: np.ndarray | None
    gam: np.ndarray | None
    steps: int

    def loop(self, kp: np.ndarray | None = None, kd: np.ndarray | None = None) -> PeriodicLoop:
        """The periodic loop closed by gains ``kp``, ``kd`` (n_roles,) (the law's by default)."""
        if self.phi is None or self.gam is None:
            return PeriodicLoop(radius=np.nan, per_step=np.nan, steps=self.steps)  # not checked (see ``stable``)
        law = self.law
        kp = law.kp if kp is None else kp
        kd = law.kd if kd is None else kd
        with np.errstate(all="ignore"):
            closed = self.phi - self.gam @ (law.actuation @ np.hstack([kp[:, None] * law.selection,
                                                                       kd[:, None] * law.selection]))
        return monodromy(closed)


def cycle_plant(law: FeedbackLaw, robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float
                ) -> CyclePlant:
    """The plant linearized along the motion ``q, v, a`` (N, nv) and held over ``dt`` [s] (module docstring)."""
    steps = len(q)
    if not (np.isfinite(q).all() and np.isfinite(v).all() and np.isfinite(a).all()):
        return CyclePlant(law, None, None, steps)
    with np.errstate(all="ignore"):
        tau = robot.inverse_dynamics_batch(q[None], v[None], a[None])[0]
        phi, gam = zero_order_hold(*robot.forward_dynamics_derivatives(q, v, tau), dt)
    if not (np.isfinite(phi).all() and np.isfinite(gam).all()):  # a motion too large for the dynamics: not checked
        return CyclePlant(law, None, None, steps)
    return CyclePlant(law, phi, gam, steps)


def periodic_loop(law: FeedbackLaw, robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float
                  ) -> PeriodicLoop:
    """The monodromy of the sampled loop along the motion ``q, v, a`` (N, nv) (module docstring)."""
    return cycle_plant(law, robot, q, v, a, dt).loop()


def monodromy(closed: np.ndarray) -> PeriodicLoop:
    """The periodic loop of the transitions ``A_k`` (N, n, n) (module docstring); a non-finite ``A_k``: not
    checked."""
    steps = len(closed)
    if not np.isfinite(closed).all():  # a motion too large for the dynamics: that seed's divergence, not checked
        return PeriodicLoop(radius=np.nan, per_step=np.nan, steps=steps)
    product, log_scale = np.eye(closed.shape[-1]), 0.0
    for k in range(steps):
        product = closed[k] @ product
        norm = float(np.abs(product).max())
        if not np.isfinite(norm) or norm == 0.0:
            return PeriodicLoop(radius=np.inf if not np.isfinite(norm) else 0.0, per_step=np.inf, steps=steps)
        product /= norm
        log_scale += np.log(norm)
    log_radius = log_scale + np.log(max(float(np.abs(np.linalg.eigvals(product)).max()), 1e-300))
    radius = float(np.exp(min(log_radius, 700.0)))
    return PeriodicLoop(radius=radius, per_step=float(np.exp(log_radius / steps)), steps=steps,
                        amplification=amplification(closed))


def amplification(closed: np.ndarray, starts: int = STARTS) -> float:
    """The largest Frobenius norm of ``A_j ... A_i`` over stretches of at most one cycle from ``starts`` starts ``i``
    evenly spaced over the cycle, ``closed`` (N, n, n) the ``A_k``; stops growing past 1e12."""
    steps = len(closed)
    first = np.unique(np.linspace(0, steps, starts, endpoint=False).astype(int))
    product = np.broadcast_to(np.eye(closed.shape[-1]), (len(first),) + closed.shape[1:]).copy()
    worst = 1.0
    for k in range(steps):
        product = closed[(first + k) % steps] @ product
        worst = max(worst, float(np.sqrt((product**2).sum(axis=(1, 2))).max()))
        if worst > 1e12 or not np.isfinite(worst):
            return float(min(worst, 1e12)) if np.isfinite(worst) else np.inf
    return worst


def check_gains_periodic(config: ExperimentConfig, law: FeedbackLaw, robot: Robot, primitive: RhythmicPrimitive,
                         theta: np.ndarray, g: np.ndarray) -> tuple[GainReport, PeriodicLoop]:
    """The frozen coupled check (:func:`fel.check.validation.check_gains`) beside the periodic test, which decides
    (module docstring). Returns the frozen check's report (its numbers, even where it would have refused) and the
    periodic loop; raises the :class:`ConfigError` of an unstable periodic loop, or of a latency too long to check
    (:func:`check_latency_size`)."""
    check_latency_size(config, law, robot.nv)
    dt = 1.0 / config.control.rate_hz
    periodic = periodic_loop(law, robot, *cycle_motion(law, primitive, theta, g, robot.nv), dt)
    try:
        report = check_gains(config, law, robot, primitive, theta, g)
    except ConfigError as frozen:
        labels, configurations = operating_configurations(law, primitive, theta, g, robot.nv)
        loops = estimate_loops(law, robot.mass_matrix(configurations[0]), dt)
        if direction_problems(config, loops) or config.plant.latency_steps:
            raise  # a wrong sign; or a latency, which the periodic loop does not model: the frozen verdict stands
        if not periodic.stable:
            raise ConfigError(frozen.source, frozen.key, f"{frozen.problem}; {_periodic_words(periodic)}",
                              frozen.fix) from None
        coupled = sampled_loop(law, robot, configurations, dt, labels, config.plant.latency_steps)
        radii = coupled.radii()
        worst = int(np.argmax(radii))
        log.warning("%s: the frozen sampled loop is unstable at %s (spectral radius %.4g), but %s: running. Where the "
                    "motion differs from the initial one this may not hold (fel check shows both)", config.source,
                    labels[worst], radii[worst], _periodic_words(periodic))
        return GainReport(loops=loops, coupled=coupled, radius=float(radii[worst]), where=labels[worst],
                          gain_margin=float("nan")), periodic
    if not periodic.stable:
        raise ConfigError(config.source, "joints", f"the sampled closed loop of the PD roles passes the frozen check, "
                                                   f"but {_periodic_words(periodic)}",
                          "lower the kd of the lightest joints, or raise control.rate_hz (fel check --suggest-gains)")
    return report, periodic


def _periodic_words(periodic: PeriodicLoop) -> str:
    verdict = "stable" if periodic.stable else "unstable"
    return (f"the periodic loop over the initial cycle is {verdict} (monodromy spectral radius {periodic.radius:.4g} "
            f"over {periodic.steps} steps, {periodic.per_step:.4f} per step; a deviation grows at most "
            f"{periodic.amplification:.3g} times over a stretch of it, refused above {AMPLIFICATION_LIMIT:g})")
