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
every ``kp`` and ``kd`` together may grow ``MARGIN`` times before the loop is unstable. Otherwise ``w`` is moved by
factors of 1.25 (down first, then up; up is what an inverted, gravity-unstable role needs) and ``zeta`` tried at
0.7 and 1.5, the nearest passing pair taken. The gains printed are rounded to 3 significant digits and checked
rounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.check.sampled_loop import LoopEstimate, SampledLoop

W_DT = 0.3  # the starting bandwidth times the control period [rad]
MARGIN = 2.0  # the gain margin the suggestion must leave [1]
FACTORS = tuple(1.25 ** k for k in (0, -1, 1, -2, 2, -3, 3, -4, 4, -5, 5, -6, 6, -8, 8, -10, 10, -12, 12))
DAMPING = (1.0, 0.7, 1.5)


@dataclass(frozen=True)
class GainSuggestion:
    """Suggested gains, or why there are none.

    names: the roles; kp, kd: (n_roles,) [N m/rad], [N m s/rad] (NaN where a role cannot be sized);
    bandwidth [rad/s], damping [1]: the chosen ``w`` and ``zeta``; margin: the coupled gain margin reached [1]
    (``>= MARGIN``, or 0 when nothing passed); lines: one line of reasoning per role.
    """

    names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    bandwidth: float
    damping: float
    margin: float
    lines: tuple[str, ...]

    @property
    def found(self) -> bool:
        return self.margin >= MARGIN


def _round(x: np.ndarray) -> np.ndarray:
    return np.array([float(f"{v:.3g}") for v in x])


def margin_at_least(loop: SampledLoop, kp: np.ndarray, kd: np.ndarray, margin: float = MARGIN) -> float:
    """The gain margin of gains ``kp``, ``kd`` on ``loop``, searched in steps of 1.1 up to ``margin`` (returned
    when reached); 0 if the gains themselves are unstable."""
    factor = 1.0
    while factor < margin:
        if not loop.stable(factor * kp, factor * kd):
            return 0.0 if factor == 1.0 else factor / 1.1
        factor = min(1.1 * factor, margin)
    return margin if loop.stable(margin * kp, margin * kd) else factor / 1.1


def gravity_terms(loop: SampledLoop) -> np.ndarray:
    """``a_j`` (n_roles,) [1/s^2]: the lowest over the configurations of ``diag(C M^-1 G C^+)`` (module
    docstring); negative for a coordinate gravity pulls away from rest."""
    selection = loop.law.selection
    terms = selection @ np.linalg.solve(loop.mass, loop.stiffness) @ np.linalg.pinv(selection)
    return np.diagonal(terms, axis1=1, axis2=2).min(axis=0)


def suggest_gains(loop: SampledLoop, loops: list[LoopEstimate]) -> GainSuggestion:
    """Gains for every role of ``loop`` (module docstring).

    Args:
        loop: the coupled sampled loop at the checked configurations (its control period ``dt``).
        loops: each role's estimate at the nominal configuration (its effective inertia ``m_j``).
    """
    dt = loop.dt
    inertia = np.array([lp.inertia for lp in loops])
    usable = np.isfinite(inertia) & (inertia > 0)
    m = np.where(usable, inertia, np.nan)
    start = W_DT / dt
    lift = np.maximum(0.0, -gravity_terms(loop))
    chosen = None
    for zeta in DAMPING:
        for factor in FACTORS:
            w = start * factor
            kp, kd = _round(m * (w**2 + lift)), _round(2.0 * zeta * m * w)
            if not usable.all() or w * dt >= 1.0:
                continue
            reached = margin_at_least(loop, kp, kd)
            if reached >= MARGIN:
                chosen = (w, zeta, kp, kd, reached)
                break
        if chosen is not None:
            break
    if chosen is None:
        w, zeta = start, 1.0
        kp, kd, reached = m * (w**2 + lift), 2.0 * zeta * m * w, 0.0
    else:
        w, zeta, kp, kd, reached = chosen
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
                          margin=float(reached), lines=tuple(lines))


def patch_text(suggestion: GainSuggestion, rate_hz: float, configurations: int) -> str:
    """The suggestion as a YAML patch (merge it under the config's ``joints:``) with its reasoning as comments,
    and the same as ``--set`` arguments."""
    if not suggestion.found:
        head = (f"# fel check --suggest-gains: no bandwidth between {suggestion.bandwidth * FACTORS[-2]:.3g} and "
                f"{suggestion.bandwidth * FACTORS[-1]:.3g} rad/s leaves a gain margin of {MARGIN:g} at "
                f"{rate_hz:g} Hz; raise control.rate_hz (or fix the roles named below) and ask again")
        return "\n".join([head] + [f"#   {line}" for line in suggestion.lines])
    head = (f"# fel check --suggest-gains: kp = m w^2, kd = 2 zeta m w from each role's sampled loop at {rate_hz:g} Hz "
            f"(w = {suggestion.bandwidth:.3g} rad/s, zeta = {suggestion.damping:g}); all roles together leave a "
            f"gain margin of at least {suggestion.margin:.3g} at the {configurations} checked configurations")
    body = ["joints:"]
    for j, name in enumerate(suggestion.names):
        body.append(f"  {name}: {{kp: {suggestion.kp[j]:.3g}, kd: {suggestion.kd[j]:.3g}}}")
    reasons = [f"#   {line}" for line in suggestion.lines]
    sets = " ".join(f"--set joints.{n}.kp={suggestion.kp[j]:.3g} --set joints.{n}.kd={suggestion.kd[j]:.3g}"
                    for j, n in enumerate(suggestion.names))
    return "\n".join([head] + reasons + body + [f"# or: {sets}"])
