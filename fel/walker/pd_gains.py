"""A PD walker's gains judged and sized on its hybrid walk cycle, linearized: ``fel check`` and ``--suggest-gains``.

The nominal cycle. The walker is linearized along the motion its PD stabilizer holds it to: the tracked angles on
their primitives' first cycle (seed ``run.seed``'s weights, as :func:`fel.walker.sizing.gait_hip_heights`), the
stabilized ones at their targets at rest, each step's torque the pinned walker's inverse dynamics there,
``u_k = f(th_d, th_dot_d, th_ddot_d)`` (:mod:`fel.walker.pinned`), the legs switched by the clock at each half cycle
through the model's impact. With every torque delivered (``B_theta T = I``) that is the motion the feedback error
learning converges to (the torso's feedforward that of its target held still, the feedback zero); where the
primitives' steps do not end at rest it is a linearization about a nearby motion, not an orbit. It is linearized as
the per-cycle rule's model linearizes a measured cycle (:func:`fel.walker.cycle_model.linearized_cycle`: ``Phi_k``,
``Gam_k`` (N, 6, 6), (N, 6, 3), the two switches folded in), and the PD loop closed on it::

    A_k = Phi_k - Gam_k [diag(kp), diag(kd)] / s,      Psi = A_{N-1} ... A_0   (6, 6)

``Psi`` is the closed loop's monodromy (the Poincare map's Jacobian at the start of the cycle): the hybrid cycle is
stable when its spectral radius is below 1 and a deviation grows at most ``AMPLIFICATION_LIMIT`` times over a
stretch of it (:class:`fel.check.periodic.PeriodicLoop`). ``s`` is a mass scale: every link's mass and inertia times
``s`` scales ``f`` and ``M = df/dth_ddot`` by ``s`` and leaves a plastic impact as it is, so along the same motion
(with ``s`` times its torque) the plant's linearization is ``Phi_k`` and ``Gam_k / s``: the gains divided by ``s``,
as :mod:`fel.check.sampled_loop` has it for a fixed base.

Sizing (``--suggest-gains``), as :mod:`fel.check.gains` sizes a fixed base's roles: each angle ``j`` a double
integrator of effective inertia ``m_j = min_k 1 / (M_k^-1)_jj`` [kg m^2] (the lightest along the gait, ``M_k =
df/dth_ddot`` the pinned walker's mass matrix in angle coordinates) and position stiffness ``a_j = min_k
-(da/dth)_jj`` [1/s^2] (gravity's, with the motion's own terms; negative for the inverted stance leg and torso)::

    kp_j = m_j (w^2 + max(0, -a_j)),    kd_j = 2 zeta m_j w

for bandwidths ``w`` of :data:`fel.check.gains.FACTORS` times ``W_DT / dt`` (``w dt < 1``) and the dampings of
:data:`fel.check.gains.DAMPING` in turn. A candidate (rounded to 3 digits) holds when the cycle is stable at
``MASS_SAMPLES`` scales over :func:`fel.check.gains.required_masses` (x0.7 to x1.3 widened by 1.2 each way, x0.583
to x1.56) and its monodromy radius at the model's masses is at most ``RADIUS_LIMIT`` = 0.1 (a deviation shrinks
tenfold per walk cycle, so the start-up transient the per-cycle rule fits dies within a few cycles; configs/biped.yaml's
own gains give 1.2e-4). Of the bandwidths that hold for the first damping with any, the one whose mass range
(:meth:`HybridCycle.mass_range`) reaches furthest beyond x0.7 to x1.3 is taken.

Measured (tests/test_walker_pd_gains.py). configs/biped.yaml's gains: radius 1.2e-4, stable for x0.40 to x10 (the
search's end; the light end is the sampling's, kd near 2 m / dt), a margin of 1.73. Its kp and kd 100 times lower:
radius 63, both seeds fall in cycle 2; kp alone 100 times lower: radius 1.15, the feedback grows from cycle 5 on.
Suggested: w = 15.7 rad/s, zeta = 1, radius 0.046, x0.143 to x6.29 (4.84); 2 seeds x 10 cycles walk and learn to
0.049 N m (0.3 % of the feedback's peak as the start ramp brings in the random torso primitive). The mass margin is
the linearized cycle's only: on mu = 0.8 a plant 30 % lighter than the model slips in cycle 0 with either gains (the
model's leg feedforward on a lighter walker needs more friction), and 30 % heavier it walks with a feedback that
learning the torso alone cannot remove (83 N m with these gains, 164 with the config's, after 10 cycles).

Scope: a PD-stabilized walker of three angles (stance, swing, torso), every torque delivered, the legs switched by
the clock, on a known ground (no ``identify_slope``, no ``friction_limit``): the per-cycle model's walker.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fel.check.gains import (
    DAMPING,
    FACTORS,
    MASS_MARGIN,
    MASS_RANGE,
    MASS_SAMPLES,
    W_DT,
    GainSuggestion,
    mass_margin,
    required_masses,
)
from fel.check.periodic import AMPLIFICATION_LIMIT, PeriodicLoop, monodromy
from fel.errors import ConfigError
from fel.walker.cycle_model import MeasuredCycle, batched_derivatives, linearized_cycle
from fel.walker.pinned_batch import chunks

__all__ = ["HybridCycle", "check_pd_cycle", "hybrid_cycle", "pd_cycle_lines", "scope_problem", "suggest_walker_gains",
           "walker_patch_text"]

RADIUS_LIMIT = 0.1  # the largest monodromy spectral radius a suggestion may have at the model's masses [1]
SCALE_STEP = 1.05  # the mass range's search step [1]
SCALE_LIMIT = 10.0  # and its furthest scale each way [1]


def scope_problem(experiment: Any) -> str:
    """Why the hybrid cycle of ``experiment`` cannot be judged here (module docstring, Scope), or ``""``."""
    walker = experiment.walker
    if experiment.lqr is not None:
        return "its stabilizer is the lqr (its gains come from walker.stabilizer.q and r, checked when it is built)"
    if experiment.n_angles != 3:
        return (f"its {experiment.n_angles} angles: the linearized cycle (fel/walker/cycle_model.py) is that of a "
                "three-angle walker (stance, swing, torso)")
    if not experiment.exact_actuation:
        return "not every torque is delivered (B_theta T != I): its nominal motion is not one the plant can follow"
    if walker.switch != "clock":
        return "its legs switch at touchdown, not by the clock"
    if walker.stabilizer.identify_slope is not None or walker.stabilizer.friction_limit is not None:
        return "its PD is re-planned for a slope or scaled into a friction cone"
    return ""


def nominal_motion(experiment: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(th, th_dot, th_ddot)`` (N, n) each: the nominal cycle's angles in each step's roles (module docstring)."""
    theta, g = experiment.initial_weights(experiment.config.run.seed)
    primitive, pinned = experiment.primitive, experiment.pinned
    with np.errstate(all="ignore"):
        cycle = primitive.cycle(theta[None], g[None], primitive.settle(theta[None], g[None]))
    out = [np.empty((primitive.steps, experiment.n_angles)) for _ in range(3)]
    for k in range(primitive.steps):
        order = pinned.roles(experiment.stance_leg(k))
        for part, desired in zip(out, (cycle.q, cycle.qd, cycle.qdd)):
            rest = experiment.targets if desired is cycle.q else 0.0
            part[k] = np.where(experiment.tracking, desired[0, k, order], rest)
    return out[0], out[1], out[2]


@dataclass(frozen=True)
class HybridCycle:
    """The walker's cycle linearized along its nominal motion (module docstring).

    phi, gam: (N, 6, 6), (N, 6, 3) the held steps, switches folded in; inertia: (3,) ``m_j`` [kg m^2]; gravity:
    (3,) ``a_j`` [1/s^2]; names: the angles (joints) in roles; kp, kd: (3,) the config's gains; dt [s].
    """

    phi: np.ndarray
    gam: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray
    names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    dt: float

    def loop(self, kp: np.ndarray | None = None, kd: np.ndarray | None = None, scale: float = 1.0) -> PeriodicLoop:
        """The closed loop's monodromy with gains ``kp``, ``kd`` (the config's by default) on a plant whose masses
        are ``scale`` times the model's."""
        kp = self.kp if kp is None else kp
        kd = self.kd if kd is None else kd
        gain = np.hstack([np.diag(kp), np.diag(kd)]) / scale
        return monodromy(self.phi - self.gam @ gain)

    def radii(self, kp: np.ndarray, kd: np.ndarray, scales: np.ndarray) -> np.ndarray:
        """The monodromy spectral radii (len(scales),) [1] at several mass scales at once (renormalized products;
        the amplification is :meth:`loop`'s)."""
        gains = np.hstack([np.diag(kp), np.diag(kd)])[None] / np.asarray(scales)[:, None, None]
        product, log_scale = np.broadcast_to(np.eye(6), (len(scales), 6, 6)).copy(), np.zeros(len(scales))
        with np.errstate(all="ignore"):
            for phi, gam in zip(self.phi, self.gam):
                product = (phi - gam @ gains) @ product
                norm = np.abs(product).max(axis=(1, 2))
                norm = np.where(np.isfinite(norm) & (norm > 0), norm, 1.0)
                product /= norm[:, None, None]
                log_scale += np.log(norm)
            eig = np.abs(np.linalg.eigvals(np.nan_to_num(product, nan=1e300))).max(axis=1)
        radius = np.exp(np.minimum(log_scale + np.log(np.maximum(eig, 1e-300)), 700.0))
        return np.where(np.isfinite(product).all(axis=(1, 2)), radius, np.inf)

    def stable(self, kp: np.ndarray, kd: np.ndarray, scales: np.ndarray) -> bool:
        """Stable at every scale of ``scales``: radius below 1, and the amplification bounded at the ends."""
        if not (self.radii(kp, kd, scales) < 1.0).all():
            return False
        return all(self.loop(kp, kd, float(s)).stable for s in (min(scales), max(scales)))

    def mass_range(self, kp: np.ndarray | None = None, kd: np.ndarray | None = None) -> tuple[float, float]:
        """The mass scales ``(low, high)`` [1] between which the cycle with gains ``kp``, ``kd`` (the config's) is
        stable: in steps of ``SCALE_STEP`` from 1 to ``SCALE_LIMIT`` each way, then bisected 20 times (``1 /
        SCALE_LIMIT`` or ``SCALE_LIMIT`` where it stays stable that far); ``(nan, nan)`` unstable at x1."""
        kp = self.kp if kp is None else kp
        kd = self.kd if kd is None else kd
        count = int(np.ceil(np.log(SCALE_LIMIT) / np.log(SCALE_STEP)))
        ladder = SCALE_STEP ** np.arange(-count, count + 1)
        radii = self.radii(kp, kd, ladder)
        if not radii[count] < 1.0:
            return np.nan, np.nan
        unstable = np.flatnonzero(radii >= 1.0)
        below, above = unstable[unstable < count], unstable[unstable > count]
        ends = []
        for edge, inner, bound in ((below, 1, 1.0 / SCALE_LIMIT), (above, -1, SCALE_LIMIT)):
            if not len(edge):
                ends.append(bound)
                continue
            out = edge.max() if inner == 1 else edge.min()
            bad, good = ladder[out], ladder[out + inner]
            for _ in range(20):
                middle = float(np.sqrt(bad * good))
                bad, good = (middle, good) if self.radii(kp, kd, np.array([middle]))[0] >= 1.0 else (bad, middle)
            ends.append(good)
        return float(ends[0]), float(ends[1])


def hybrid_cycle(experiment: Any) -> HybridCycle:
    """The linearized cycle of a PD walker in scope (:func:`scope_problem`)."""
    pinned, plant, dt = experiment.pinned, experiment.model_plant, experiment.dt
    th, th_dot, th_ddot = nominal_motion(experiment)
    n_steps, half = len(th), len(th) // 2
    first = experiment.walker.first_stance
    stance = (first, pinned.other(first))
    torque = np.empty_like(th)
    da_dq, minv = np.empty((n_steps, 3, 3)), np.empty((n_steps, 3, 3))
    for leg, steps in ((stance[0], range(half)), (stance[1], range(half, n_steps))):
        for part in chunks(len(steps)):
            index = np.arange(steps.start, steps.stop)[part]
            batch = experiment.pinned_batches(len(index))
            torque[index], _ = batch.torque_and_inertia(th[index], th_dot[index], th_ddot[index], leg,
                                                        np.zeros((len(index), 2)), experiment.torso)
            da_dq[index], _, minv[index] = batched_derivatives(batch, th[index], th_dot[index], torque[index], leg)

    def ending(k: int, leg: str) -> np.ndarray:  # the state the half cycle ends in, in its own roles
        order = np.array(pinned.roles(leg))
        angles, rates, _ = (x[k % n_steps][np.argsort(pinned.roles(experiment.stance_leg(k % n_steps)))][order]
                            for x in (th, th_dot, th_ddot))
        return np.concatenate([angles, rates])

    cycle = MeasuredCycle(angles=th[None], rates=th_dot[None], torque=torque[None],
                          middle=ending(half, stance[0])[None], end=ending(n_steps, stance[1])[None], stance=stance)
    phi, gam, _ = linearized_cycle(pinned, plant, cycle, dt, experiment.pinned_batches)
    kp, kd = (np.array([getattr(j, key) for j in experiment.config.joints]) for key in ("kp", "kd"))
    return HybridCycle(phi=phi[0], gam=gam[0], inertia=1.0 / np.diagonal(minv, axis1=1, axis2=2).max(axis=0),
                       gravity=(-np.diagonal(da_dq, axis1=1, axis2=2)).min(axis=0),
                       names=tuple(experiment.angle_names), kp=kp, kd=kd, dt=dt)


def _round(x: np.ndarray) -> np.ndarray:
    return np.array([float(f"{v:.3g}") for v in x])


def holds(cycle: HybridCycle, kp: np.ndarray, kd: np.ndarray) -> bool:
    """Whether gains ``kp``, ``kd`` keep the cycle stable at ``MASS_SAMPLES`` mass scales over
    :func:`fel.check.gains.required_masses` with a radius of at most ``RADIUS_LIMIT`` at x1 (module docstring)."""
    low, high = required_masses()
    if not cycle.radii(kp, kd, np.array([1.0]))[0] <= RADIUS_LIMIT:
        return False
    return cycle.stable(kp, kd, np.geomspace(low, high, MASS_SAMPLES))


def suggest_walker_gains(cycle: HybridCycle) -> GainSuggestion:
    """Gains for every angle of the walker's cycle (module docstring, Sizing); ``found`` False when no bandwidth
    holds."""
    dt, m, lift = cycle.dt, cycle.inertia, np.maximum(0.0, -cycle.gravity)
    chosen = None
    for zeta in DAMPING:
        passing = []
        for factor in FACTORS:
            w = W_DT / dt * factor
            if w * dt >= 1.0:
                continue
            kp, kd = _round(m * (w**2 + lift)), _round(2.0 * zeta * m * w)
            if holds(cycle, kp, kd):
                passing.append((w, kp, kd, cycle.mass_range(kp, kd)))
        if passing:
            w, kp, kd, masses = max(passing, key=lambda c: mass_margin(c[3]))
            chosen = (w, zeta, kp, kd, masses)
            break
    if chosen is None:
        w, zeta = W_DT / dt, 1.0
        kp, kd, masses = m * (w**2 + lift), 2.0 * zeta * m * w, (np.nan, np.nan)
    else:
        w, zeta, kp, kd, masses = chosen
    radius = cycle.radii(kp, kd, np.array([1.0]))[0]
    lines = [f"{name}: m = {m[j]:.4g} kg m^2 (the lightest along the gait), w = {w:.3g} rad/s, zeta = {zeta:g}: "
             f"kp = m (w^2{f' + {lift[j]:.3g} (gravity)' if lift[j] > 0 else ''}) = {kp[j]:.3g}, "
             f"kd = 2 zeta m w = {kd[j]:.3g}; was kp {cycle.kp[j]:g}, kd {cycle.kd[j]:g}"
             for j, name in enumerate(cycle.names)]
    lines.append(f"the hybrid cycle's monodromy radius {radius:.3g} at the URDF's masses with these gains "
                 f"({cycle.loop().radius:.3g} with the config's)")
    return GainSuggestion(names=cycle.names, kp=kp, kd=kd, bandwidth=float(w), damping=float(zeta),
                          masses=(float(masses[0]), float(masses[1])), margin=mass_margin(masses),
                          lines=tuple(lines))


def walker_patch_text(suggestion: GainSuggestion, rate_hz: float) -> str:
    """The suggestion as a YAML patch (merge it under the config's ``joints:``) with its reasoning as comments, and
    the same as ``--set`` arguments."""
    low, high = required_masses()
    asked = (f"stable for masses x{low:.3g} to x{high:.3g} of the URDF's (x{MASS_RANGE[0]:g} to x{MASS_RANGE[1]:g} "
             f"with a margin of {MASS_MARGIN:g}) and a monodromy radius at most {RADIUS_LIMIT:g} at x1")
    if not suggestion.found:
        head = (f"# fel check --suggest-gains: no bandwidth between {W_DT * rate_hz * FACTORS[0]:.3g} and "
                f"{rate_hz:.3g} rad/s keeps the PD walker's hybrid cycle {asked} at {rate_hz:g} Hz; raise "
                "control.rate_hz or check the leg gait, and ask again")
        return "\n".join([head] + [f"#   {line}" for line in suggestion.lines])
    head = (f"# fel check --suggest-gains: kp = m w^2, kd = 2 zeta m w per angle of the pinned walker along the gait "
            f"(w = {suggestion.bandwidth:.3g} rad/s, zeta = {suggestion.damping:g}); the hybrid walk cycle, "
            f"linearized at {rate_hz:g} Hz with both switches, is stable for masses x{suggestion.masses[0]:.3g} to "
            f"x{suggestion.masses[1]:.3g} of the URDF's (every link's mass and inertia together; "
            f"{suggestion.margin:.3g} beyond x{MASS_RANGE[0]:g} to x{MASS_RANGE[1]:g}, {MASS_MARGIN:g} asked)")
    body = ["joints:"] + [f"  {name}: {{kp: {suggestion.kp[j]:.3g}, kd: {suggestion.kd[j]:.3g}}}"
                          for j, name in enumerate(suggestion.names)]
    sets = " ".join(f"--set joints.{n}.kp={suggestion.kp[j]:.3g} --set joints.{n}.kd={suggestion.kd[j]:.3g}"
                    for j, n in enumerate(suggestion.names))
    return "\n".join([head] + [f"#   {line}" for line in suggestion.lines] + body + [f"# or: {sets}"])


def pd_cycle_lines(experiment: Any) -> tuple[list[str], HybridCycle | None]:
    """What ``fel check`` prints of a PD walker's hybrid cycle with the config's gains, and the cycle (None when it
    is out of scope, :func:`scope_problem`); :func:`check_pd_cycle` judges it."""
    problem = scope_problem(experiment)
    if experiment.lqr is not None:
        return [], None  # the lqr's own line says its monodromy (fel.walker.sizing.check_summary)
    if problem:
        return [f"hybrid cycle: not checked ({problem}); a run shows it"], None
    cycle = hybrid_cycle(experiment)
    loop, (low, high) = cycle.loop(), cycle.mass_range()
    head = (f"hybrid cycle: the PD's linearized monodromy radius {loop.radius:.3g} over {loop.steps} steps (a "
            f"deviation grows at most {loop.amplification:.3g} times over a stretch of it)")
    if not loop.stable:
        return [f"{head}: unstable at the URDF's masses"], cycle
    margin = mass_margin((low, high))
    verdict = "holds" if margin >= MASS_MARGIN else "does not hold"
    return [f"{head}, stable for masses x{low:.3g} to x{high:.3g} of the URDF's: {margin:.3g} beyond "
            f"x{MASS_RANGE[0]:g} to x{MASS_RANGE[1]:g} ({verdict} the {MASS_MARGIN:g} fel check --suggest-gains "
            "asks)"], cycle


def check_pd_cycle(experiment: Any, cycle: HybridCycle) -> None:
    """Refuse gains that leave the hybrid cycle unstable at the model's masses (radius at least 1, or a deviation
    grown more than ``AMPLIFICATION_LIMIT`` times), naming every angle's kp and kd and the gains that would hold."""
    loop = cycle.loop()
    if loop.stable or not np.isfinite(loop.radius):
        return
    gains = ", ".join(f"{name} kp {cycle.kp[j]:g} kd {cycle.kd[j]:g}" for j, name in enumerate(cycle.names))
    suggestion = suggest_walker_gains(cycle)
    fix = ("raise kp and kd together" if not suggestion.found else
           "use the gains fel check --suggest-gains prints: " + " ".join(
               f"--set joints.{n}.kp={suggestion.kp[j]:.3g} --set joints.{n}.kd={suggestion.kd[j]:.3g}"
               for j, n in enumerate(suggestion.names)))
    raise ConfigError(experiment.config.source, "joints",
                      f"the PD stabilizer's gains ({gains}: joints.<angle>.kp, .kd) leave the hybrid walk cycle "
                      f"unstable: its linearized monodromy spectral radius is {loop.radius:.4g} (stable below 1; a "
                      f"deviation grows {loop.amplification:.3g} times over a stretch of it, at most "
                      f"{AMPLIFICATION_LIMIT:g} allowed), so every seed drifts off the gait", fix)
