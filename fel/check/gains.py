"""PD gains from the sampled-loop model: ``fel check --suggest-gains``.

Each role ``j`` is sized as the
double integrator of :mod:`fel.check.sampled_loop`, with effective inertia ``m_j`` [kg m^2]
([kg] prismatic) at the nominal configuration: a chosen bandwidth ``w`` [rad/s] and damping ratio ``zeta`` [1] give

    kp_j = m_j (w^2 + max(0, -a_j)),    kd_j = 2 zeta m_j w,

with ``a_j`` [1/s^2] the gravity term of the role's coordinate, ``ydd_j = -a_j y_j + u_j / m_j`` (the diagonal of
``C M^-1 G C^+``, its lowest value over the checked configurations): an inverted, gravity-unstable role gets the
stiffness gravity takes away added back, so that its closed loop still has the bandwidth ``w``. Light joints get
small ``kp`` and ``kd`` together (the fix a higher control rate does not need). Alone, that loop
is stable for ``kp dt / 2 < kd < 2 m_j / dt``, that is for ``w dt < 4 zeta`` and ``zeta w dt < 1``; the start,
``w0 = W_DT / dt`` (0.3 rad per control step), lies inside with a per-role kd margin of ``1 / (zeta w dt) = 3.3``.

The gains are then checked as ``fel run`` checks them, all roles together at every configuration of the coupled
check (:class:`fel.check.sampled_loop.SampledLoop`, gravity stiffness and coupling included), and accepted only when
they hold a plant whose masses differ from the URDF's: the frozen loop stable at ``MASS_SAMPLES`` scales of every
link's mass and inertia over ``MASS_RANGE`` = x0.7 to x1.3 widened by ``MASS_MARGIN`` = 1.2 each way (x0.583 to
x1.56), and the periodic loop of :mod:`fel.check.periodic` stable at both ends and at x1. A plant ``s`` times as heavy
is the loop of the gains divided by ``s`` (:mod:`fel.check.sampled_loop`, Mass error): the light end asks for the
gain margin ``MARGIN = 1.2 / 0.7 = 1.71`` (the old criterion asked 2 and nothing of the heavy end), the heavy end for
``kp`` well above what gravity takes from the coupled, inverted chain. ``w`` runs over factors of ``sqrt(1.25)``
about ``w0`` for each ``zeta`` of 1, 0.7, 1.5 and 0.5 in turn; of the bandwidths that pass for the first ``zeta`` with
any, the one whose mass range reaches furthest beyond x0.7 to x1.3 is taken. The gains printed are rounded to 3
significant digits and checked rounded.

Why 1.2. Measured on the light-distal-link arm of tests/test_mass_margin.py (3.5, 2, 1, 0.5 kg, 100 Hz): the gains
accepted before (w = 19.2 rad/s, zeta = 0.7) held x0.418 to x1.08, and on a plant 30 % heavier every seed diverged.
Of the bandwidths tried with zeta = 0.7 the best, w = 26.8, reaches 1.22 beyond x0.7 to x1.3 (the light end is
limited by the light links' kd at the sampling rate, the heavy one by gravity; 24 and 30 reach 1.17 and 1.09); it
learns a plant 30 % heavier with ``learning.model.learn`` to 0.0002-0.0005 of its first cycle's feedback, the plan
0.0062 rad off. The 1.5 that ``fel check`` warns below for the gain margin needs zeta = 0.5 there, and lightly damped
loops learned worse (w = 24 and 27: 1-2.5 % after 40 cycles). The shipped configs' gains reach 1.08 (UR5) to 1.65
(heavy arm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.check.periodic import CyclePlant
from fel.check.sampled_loop import LoopEstimate, SampledLoop

W_DT = 0.3  # the starting bandwidth times the control period [rad]
MASS_RANGE = (0.7, 1.3)  # the plant's masses, as scales of the model's, the suggested gains must hold [1]
MASS_MARGIN = 1.2  # the further factor they must hold beyond each end of MASS_RANGE [1] (module docstring)
MARGIN = MASS_MARGIN / MASS_RANGE[0]  # the gain margin at the model's masses that implies [1]
FACTORS = tuple(1.25 ** (k / 2) for k in range(-24, 25))  # bandwidths tried, times W_DT / dt
DAMPING = (1.0, 0.7, 1.5, 0.5)
MASS_SAMPLES = 16  # mass scales checked, evenly in log over the required range


@dataclass(frozen=True)
class GainSuggestion:
    """Suggested gains, or why there are none.

    names: the roles; kp, kd: (n_roles,) [N m/rad], [N m s/rad] (NaN where a role cannot be sized);
    bandwidth [rad/s], damping [1]: the chosen ``w`` and ``zeta``; masses: the mass range ``(low, high)`` of the
    frozen loop with those gains (:meth:`fel.check.sampled_loop.SampledLoop.mass_range`; NaN when nothing passed);
    margin: ``min(MASS_RANGE[0] / low, high / MASS_RANGE[1])`` [1] (``>= MASS_MARGIN``, or 0 when nothing passed);
    lines: one line of reasoning per role.
    """

    names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    bandwidth: float
    damping: float
    masses: tuple[float, float]
    margin: float
    lines: tuple[str, ...]

    @property
    def found(self) -> bool:
        return self.margin >= MASS_MARGIN


def _round(x: np.ndarray) -> np.ndarray:
    return np.array([float(f"{v:.3g}") for v in x])


def required_masses() -> tuple[float, float]:
    """The mass scales the suggested gains must hold: ``MASS_RANGE`` widened by ``MASS_MARGIN`` each way [1]."""
    return MASS_RANGE[0] / MASS_MARGIN, MASS_RANGE[1] * MASS_MARGIN


def mass_margin(masses: tuple[float, float]) -> float:
    """How far a mass range ``(low, high)`` reaches beyond ``MASS_RANGE``: the smaller of ``MASS_RANGE[0] / low``
    and ``high / MASS_RANGE[1]`` [1] (below 1: it does not hold MASS_RANGE; 0 for NaN)."""
    margin = min(MASS_RANGE[0] / masses[0], masses[1] / MASS_RANGE[1])
    return float(margin) if np.isfinite(margin) else 0.0


def holds_masses(loop: SampledLoop, kp: np.ndarray, kd: np.ndarray, periodic: CyclePlant | None = None) -> bool:
    """Whether gains ``kp``, ``kd`` keep the frozen loop stable at every configuration for ``MASS_SAMPLES`` mass
    scales over :func:`required_masses` (the gains divided by each), and, given the cycle's plant, the periodic loop
    stable at both ends and at the model's masses."""
    low, high = required_masses()
    scales = np.geomspace(low, high, MASS_SAMPLES)
    if not all(loop.stable(kp / s, kd / s) for s in (low, high, *scales)):
        return False
    return periodic is None or all(periodic.loop(kp / s, kd / s).stable for s in (low, 1.0, high))


def gravity_terms(loop: SampledLoop) -> np.ndarray:
    """``a_j`` (n_roles,) [1/s^2]: the lowest over the configurations of ``diag(C M^-1 G C^+)`` (module
    docstring); negative for a coordinate gravity pulls away from rest."""
    selection = loop.law.selection
    terms = selection @ np.linalg.solve(loop.mass, loop.stiffness) @ np.linalg.pinv(selection)
    return np.diagonal(terms, axis1=1, axis2=2).min(axis=0)


def _candidates(loop: SampledLoop, m: np.ndarray, lift: np.ndarray, zeta: float
                ) -> list[tuple[float, np.ndarray, np.ndarray, tuple[float, float]]]:
    """Every bandwidth of ``FACTORS`` (``w dt < 1``) whose rounded gains hold :func:`required_masses` in the frozen
    loop, with its gains and mass range, the widest margin first."""
    out = []
    for factor in FACTORS:
        w = W_DT / loop.dt * factor
        if w * loop.dt >= 1.0:
            continue
        kp, kd = _round(m * (w**2 + lift)), _round(2.0 * zeta * m * w)
        if holds_masses(loop, kp, kd):
            out.append((w, kp, kd, loop.mass_range(kp, kd)))
    return sorted(out, key=lambda c: -mass_margin(c[3]))


def suggest_gains(loop: SampledLoop, loops: list[LoopEstimate], periodic: CyclePlant | None = None
                  ) -> GainSuggestion:
    """Gains for every role of ``loop`` (module docstring).

    Args:
        loop: the coupled sampled loop at the checked configurations (its control period ``dt``).
        loops: each role's estimate at the nominal configuration (its effective inertia ``m_j``).
        periodic: the plant along the initial cycle (:func:`fel.check.periodic.cycle_plant`), whose periodic loop
            must hold the masses too; None: the frozen loop only.
    """
    dt = loop.dt
    inertia = np.array([lp.inertia for lp in loops])
    usable = np.isfinite(inertia) & (inertia > 0)
    m = np.where(usable, inertia, np.nan)
    lift = np.maximum(0.0, -gravity_terms(loop))
    chosen = None
    for zeta in DAMPING if usable.all() else ():
        for w, kp, kd, masses in _candidates(loop, m, lift, zeta):
            if periodic is None or holds_masses(loop, kp, kd, periodic):
                chosen = (w, zeta, kp, kd, masses)
                break
        if chosen is not None:
            break
    if chosen is None:
        w, zeta = W_DT / dt, 1.0
        kp, kd, masses = m * (w**2 + lift), 2.0 * zeta * m * w, (np.nan, np.nan)
    else:
        w, zeta, kp, kd, masses = chosen
    lines = []
    for j, name in enumerate(loop.law.names):
        if not usable[j]:
            lines.append(f"{name}: cannot be sized, its feedback does not move its coordinate forward "
                         f"(effective inertia {inertia[j]:.4g}): fix its target first")
            continue
        high = 2.0 * m[j] / dt
        gravity = f" + {lift[j]:.3g} (gravity)" if lift[j] > 0 else ""
        lines.append(f"{name}: m = {m[j]:.4g}, w = {w:.3g} rad/s, zeta = {zeta:g}: "
                     f"kp = m (w^2{gravity}) = {kp[j]:.3g}, "
                     f"kd = 2 zeta m w = {kd[j]:.3g}; alone stable for {0.5 * kp[j] * dt:.3g} < kd < {high:.4g} "
                     f"(kd margin {high / kd[j]:.3g}); was kp {loop.law.kp[j]:g}, kd {loop.law.kd[j]:g}")
    return GainSuggestion(names=tuple(loop.law.names), kp=kp, kd=kd, bandwidth=float(w), damping=float(zeta),
                          masses=(float(masses[0]), float(masses[1])), margin=mass_margin(masses),
                          lines=tuple(lines))


def _required_words() -> str:
    low, high = required_masses()
    return (f"masses x{MASS_RANGE[0]:g} to x{MASS_RANGE[1]:g} of the URDF's with a margin of {MASS_MARGIN:g} "
            f"(x{low:.3g} to x{high:.3g})")


def patch_text(suggestion: GainSuggestion, rate_hz: float, configurations: int) -> str:
    """The suggestion as a YAML patch (merge it under the config's ``joints:``) with its reasoning as comments,
    and the same as ``--set`` arguments."""
    if not suggestion.found:
        head = (f"# fel check --suggest-gains: no bandwidth between {W_DT * rate_hz * FACTORS[0]:.3g} and "
                f"{W_DT * rate_hz * FACTORS[-1]:.3g} rad/s keeps the sampled loop stable for {_required_words()} "
                f"at {rate_hz:g} Hz; raise control.rate_hz (or fix the roles named below) and ask again")
        return "\n".join([head] + [f"#   {line}" for line in suggestion.lines])
    low, high = suggestion.masses
    head = (f"# fel check --suggest-gains: kp = m w^2, kd = 2 zeta m w from each role's sampled loop at {rate_hz:g} Hz "
            f"(w = {suggestion.bandwidth:.3g} rad/s, zeta = {suggestion.damping:g}); all roles together stay stable "
            f"at the {configurations} checked configurations for masses x{low:.3g} to x{high:.3g} of the URDF's "
            f"(every link's mass and inertia together; {suggestion.margin:.3g} beyond x{MASS_RANGE[0]:g} to "
            f"x{MASS_RANGE[1]:g}, {MASS_MARGIN:g} asked); the periodic loop over the initial cycle stable at "
            f"x{required_masses()[0]:.3g}, x1 and x{required_masses()[1]:.3g}")
    body = ["joints:"]
    for j, name in enumerate(suggestion.names):
        body.append(f"  {name}: {{kp: {suggestion.kp[j]:.3g}, kd: {suggestion.kd[j]:.3g}}}")
    reasons = [f"#   {line}" for line in suggestion.lines]
    sets = " ".join(f"--set joints.{n}.kp={suggestion.kp[j]:.3g} --set joints.{n}.kd={suggestion.kd[j]:.3g}"
                    for j, n in enumerate(suggestion.names))
    return "\n".join([head] + reasons + body + [f"# or: {sets}"])
