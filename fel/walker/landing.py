"""Where a walker's swing foot lands on its leg gait, and how the orbit's legs return onto the gait after it.

``touchdown_lead``: how long before the gait clock's half cycle the swing foot reaches the ground on the legs' motion
alone (the feet's heights do not depend on the torso). ``post_impact_correction``: the legs' correction over the
start of a step that began with a touchdown (:mod:`fel.walker.orbit`, ``walker.stabilizer.post_impact_blend``).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from fel.errors import WalkerModelError
from fel.walker.pinned import PinnedStance


class LegGait(Protocol):
    """The legs' motion over a walk cycle (:class:`fel.walker.orbit.LegMotion`)."""

    period: float

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

__all__ = ["post_impact_correction", "touchdown_lead"]


def post_impact_correction(offset: np.ndarray, jump: np.ndarray, tau: float, duration: float
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The legs' correction ``tau`` [s] into a step that began with a touchdown (Morris and Grizzle, "Hybrid
    invariant manifolds in systems with impulse effects with application to periodic locomotion in bipedal robots",
    IEEE TAC 54(8), 2009: a correction that puts the post-impact state on the gait and decays to nil within the
    step)::

        delta(tau) = (offset (1 + 3 x) + jump tau) (1 - x)^3,   x = tau / duration
                     (tau in [0, duration); 0 after)

    ``offset`` [rad] and ``jump`` [rad/s] (2 k,) (or (B, 2 k), B states at once): the legs' angles and rates at the
    step's start less the gait's, so ``delta(0) = offset``, ``delta'(0) = jump``; delta, delta' and delta'' are nil
    at ``duration`` (the orbit's accelerations stay continuous). Returns (delta, delta', delta'')."""
    if not 0.0 <= tau < duration:
        zero = np.zeros_like(jump)
        return zero, zero, zero
    x = tau / duration
    p, p1 = offset * (1.0 + 3.0 * x) + jump * tau, 3.0 * offset / duration + jump
    u, u1, u2 = (1.0 - x) ** 3, -3.0 * (1.0 - x) ** 2 / duration, 6.0 * (1.0 - x) / duration**2
    return p * u, p1 * u + p * u1, 2.0 * p1 * u1 + p * u2


def touchdown_lead(pinned: PinnedStance, legs: LegGait, first: str, steps: int) -> float:
    """How long [s] before the clock's switch at T/2 the swing foot reaches the ground on the legs' motion alone (the
    feet's heights do not depend on the torso): the root of its height above the stance foot in the step's last
    control step, by bisection to 1e-13 s. Raises WalkerModelError when the foot is not above the ground at the start
    of that step and at or below it at its end."""
    dt = legs.period / steps
    k = pinned.links

    def height(t: float) -> float:
        angles = np.append(legs(t)[0], 0.0)
        q = pinned.configuration(angles, first, np.zeros(2))
        return float(pinned.foot_position(q, pinned.other(first))[1] - pinned.foot_position(q, first)[1])

    lo, hi = legs.period / 2 - dt, legs.period / 2
    if not height(lo) > 0.0 >= height(hi):
        raise WalkerModelError(f"the leg gait's swing foot is {height(lo):.4g} m and {height(hi):.4g} m above the "
                               f"ground at the start and end of the step's last control step: a touchdown must fall "
                               f"inside it (the legs' {2 * k} angles of the gait)")
    while hi - lo > 1e-13:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if height(mid) > 0.0 else (lo, mid)
    return float(legs.period / 2 - hi)
