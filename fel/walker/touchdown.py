"""Touchdown by contact (``walker.contact.switch: touchdown``): the legs switch when the swing foot reaches the ground.

For a walker whose swing foot clears the ground (knees), the plant switches legs at the swing foot's touchdown, not
at the gait clock's half cycle. After each control step of a seed (RK4 with its pinned foot,
:meth:`fel.walker.plant.WalkerPlant.step`) the swing foot's height above the ground ``h`` [m] (its z less the pinned
foot's, in the ground's frame: the ground is where the stance foot stands) is checked:

- ``h <= 0`` after mid-swing: a touchdown in this step. Its time ``t*`` in ``(0, dt]`` is located as a root of
  ``H(t) = h(RK4 of the step's start state over t)`` (``substeps`` RK4 steps of ``t / substeps``: the step's own
  integration, ended at ``t``) by the Illinois variant of regula falsi on the bracket ``H(0) > 0 >= H(dt)``, to
  ``|H| <= 1e-12`` m or a bracket of 1e-12 s; then the plastic impact of the landing foot
  (:meth:`fel.walker.contact.PointContact.impact`), and the rest of the step, ``dt - t*``, with the landing foot
  pinned under the same held torque.
- After the impact the old stance foot must lift off: its vertical velocity after the impact must be upward (> 0; a
  foot at rest or moving down would need an impulse of its own, a double support this plant does not model), and the
  impulse on the landing foot must push (``p_n > 0``) inside the friction cone (``|p_t| <= mu p_n``, with
  ``walker.contact.friction``). Either failing ends the walk (``no lift-off``, ``impact slipped``).
- ``h <= 0`` before mid-swing (the first half of the swing, after lift-off) is a ``scuff``: it ends the walk as a
  contact failure, with the height and time.

The gait clock. The primitives' phase stays on the clock: the controller's roles (which leg is the stance leg of its
feedback and feedforward) and the primitives switch at the clock's half cycles, as before; the plant's pinned foot is
each seed's own. The touchdown must fall within :data:`WINDOW` control steps of the clock's switch, before or
after it: earlier (after mid-swing) ends the walk as ``early touchdown``, a foot not down by then as ``late
touchdown``. docs/biped.md gives the
measured offsets of the touchdowns from the clock (within a fraction of a control step), which is why the phase is not
reset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.walker.contact import foot_velocity
from fel.walker.pinned_batch import chunks
from fel.walker.plant import SwitchRecord, WalkerPlant

__all__ = ["EARLY", "IMPACT_SLIPPED", "LATE", "NO_LIFT_OFF", "SCUFFED", "Touchdown", "locate_touchdown",
           "locate_touchdowns",
           "swing_height", "swing_heights", "touchdown_step"]

SCUFFED = "scuffed"
EARLY = "early touchdown"
LATE = "late touchdown"
NO_LIFT_OFF = "no lift-off"
IMPACT_SLIPPED = "impact slipped"
WINDOW = 1  # [control steps] a touchdown this close to the gait clock's switch, before or after it, is on time
TOLERANCE_M = 1e-12  # [m] |H(t*)| that ends the root search
TOLERANCE_S = 1e-12  # [s] the bracket that ends it
MAX_ITERATIONS = 100


def swing_height(plant: WalkerPlant, q: np.ndarray, stance: str) -> float:
    """The swing foot's height above the pinned ``stance`` foot [m] at ``q`` (the ground's normal)."""
    pinned = plant.pinned
    return float(pinned.foot_position(q, pinned.other(stance))[1] - pinned.foot_position(q, stance)[1])


def swing_heights(plant: WalkerPlant, q: np.ndarray, stances: list[str]) -> np.ndarray:
    """:func:`swing_height` of each row of ``q`` (n, nv) with its own pinned foot ``stances[i]``: (n,) [m], in
    groups of at most MAX_COPIES through the plant's :class:`~fel.walker.pinned_batch.PinnedBatch` (the same
    numbers)."""
    heights = np.empty(len(q))
    for part in chunks(len(q)) if len(q) else ():
        feet = plant.pinned_batches(part.stop - part.start).foot_heights(q[part])
        for i, stance in enumerate(stances[part], start=part.start):
            heights[i] = feet[plant.pinned.other(stance)][i - part.start] - feet[stance][i - part.start]
    return heights


@dataclass(frozen=True)
class Touchdown:
    """A located touchdown: ``time`` [s] into the control step, the switch's record (its landing height is
    ``H(t*)``), the impulse ``(p_t, p_n)`` [N s] on the landing foot, the old stance foot's velocity ``(x, z)`` after
    the impact [m/s], the root search's iterations, and the substeps' forces of the step's two parts (before: the old
    stance foot's, after: the landing foot's) (substeps, 2) [N] each."""

    time: float
    switch: SwitchRecord
    impulse: np.ndarray
    lift_off_velocity: np.ndarray
    iterations: int
    forces_before: np.ndarray
    forces_after: np.ndarray


def locate_touchdown(plant: WalkerPlant, q0: np.ndarray, v0: np.ndarray, tau: np.ndarray, stance: str, dt: float,
                     substeps: int) -> tuple[float, int]:
    """``t*`` [s], the root of ``H(t)`` in ``(0, dt]`` (module docstring), and the iterations taken. Needs
    ``H(0) > 0 >= H(dt)``."""

    def height(t: float) -> float:
        q, v = q0.copy(), v0.copy()
        plant.step(q, v, tau, stance, t, substeps)
        return swing_height(plant, q, stance)

    lo, hi = 0.0, dt
    h_lo, h_hi = swing_height(plant, q0, stance), height(dt)
    if not h_lo > 0.0 >= h_hi:
        raise ValueError(f"no touchdown bracket: H(0) = {h_lo:.3g} m, H(dt) = {h_hi:.3g} m")
    side = 0
    for iteration in range(1, MAX_ITERATIONS + 1):
        t = (lo * h_hi - hi * h_lo) / (h_hi - h_lo)  # regula falsi
        h = height(t)
        if abs(h) <= TOLERANCE_M or hi - lo <= TOLERANCE_S:
            return t, iteration
        if h > 0.0:
            lo, h_lo = t, h
            if side == 1:
                h_hi *= 0.5  # Illinois: halve the end that stayed
            side = 1
        else:
            hi, h_hi = t, h
            if side == -1:
                h_lo *= 0.5
            side = -1
    return hi, MAX_ITERATIONS


def locate_touchdowns(plant: WalkerPlant, q0: np.ndarray, v0: np.ndarray, tau: np.ndarray, stance: str, dt: float,
                      substeps: int) -> list[tuple[float, int]] | None:
    """:func:`locate_touchdown` of every row of ``q0``, ``v0``, ``tau`` (n, nv), all with the ``stance`` foot pinned,
    in lockstep: each iteration integrates the rows still searching in one batched RK4
    (:meth:`WalkerPlant.advance_many`) and each row keeps its own regula falsi, so the roots and iteration counts are
    locate_touchdown's. None if a batched step's dynamics were not finite (the caller then locates one row at a time,
    which raises as locate_touchdown does); a row without a bracket raises locate_touchdown's ValueError."""
    n, stances = len(q0), [stance] * len(q0)

    def heights(t: np.ndarray, rows: np.ndarray) -> np.ndarray | None:
        q, v = q0[rows].copy(), v0[rows].copy()
        if not plant.advance_many(q, v, tau[rows].copy(), stance, t, substeps):
            return None
        return swing_heights(plant, q, stances[:len(rows)])

    lo, hi, every = np.zeros(n), np.full(n, dt), np.arange(n)
    h_lo, h_hi = swing_heights(plant, q0, stances), heights(hi, every)
    if h_hi is None:
        return None
    for i in range(n):
        if not h_lo[i] > 0.0 >= h_hi[i]:
            raise ValueError(f"no touchdown bracket: H(0) = {h_lo[i]:.3g} m, H(dt) = {h_hi[i]:.3g} m")
    side, roots = np.zeros(n, dtype=int), [(dt, MAX_ITERATIONS)] * n
    searching = every
    for iteration in range(1, MAX_ITERATIONS + 1):
        r = searching
        t = (lo[r] * h_hi[r] - hi[r] * h_lo[r]) / (h_hi[r] - h_lo[r])  # regula falsi, row by row
        h = heights(t, r)
        if h is None:
            return None
        done = (np.abs(h) <= TOLERANCE_M) | (hi[r] - lo[r] <= TOLERANCE_S)
        for row, root in zip(r[done], t[done]):
            roots[row] = (float(root), iteration)
        above, below = ~done & (h > 0.0), ~done & ~(h > 0.0)
        up, down = r[above], r[below]
        lo[up], h_lo[up] = t[above], h[above]
        h_hi[up[side[up] == 1]] *= 0.5  # Illinois: halve the end that stayed
        side[up] = 1
        hi[down], h_hi[down] = t[below], h[below]
        h_lo[down[side[down] == -1]] *= 0.5
        side[down] = -1
        searching = r[~done]
        if not len(searching):
            return roots
    for row in searching:
        roots[row] = (float(hi[row]), MAX_ITERATIONS)
    return roots


def touchdown_step(plant: WalkerPlant, q: np.ndarray, v: np.ndarray, q0: np.ndarray, v0: np.ndarray,
                   tau: np.ndarray, stance: str, dt: float, substeps: int,
                   root: tuple[float, int] | None = None) -> Touchdown:
    """The control step from ``q0``, ``v0`` (nv,) with its touchdown: ``q``, ``v`` (nv,) are set in place to the state
    at the step's end (after the impact at ``t*`` and the rest of the step on the landing foot). ``root``: ``(t*,
    iterations)`` already located (:func:`locate_touchdowns`), else located here."""
    landing = plant.pinned.other(stance)
    t_star, iterations = root if root is not None else locate_touchdown(plant, q0, v0, tau, stance, dt, substeps)
    q[:], v[:] = q0, v0
    before = plant.step(q, v, tau, stance, t_star, substeps)
    contact = plant.contacts[landing]
    impulse = contact.impact(q, v).impulse
    record = plant.switch(q, v, landing)
    lift = foot_velocity(plant.model, contact.data, q, v, plant.contacts[stance].foot_id)
    after = plant.step(q, v, tau, landing, dt - t_star, substeps) if dt - t_star > 0.0 else None
    forces_after = before.forces[:1] * np.nan if after is None else after.forces
    return Touchdown(time=t_star, switch=record, impulse=np.asarray(impulse, dtype=float).copy(),
                     lift_off_velocity=lift, iterations=iterations, forces_before=before.forces,
                     forces_after=forces_after)


def impact_problem(touchdown: Touchdown, mu: float | None) -> tuple[str, str] | None:
    """(kind, reason) if the old stance foot does not lift off or the impulse leaves the friction cone; else None."""
    speed = float(touchdown.lift_off_velocity[1])
    if not speed > 0.0:
        return NO_LIFT_OFF, (f"the old stance foot does not lift off after the impact: its vertical velocity is "
                             f"{speed:.4f} m/s (it would need an impulse of its own)")
    p_t, p_n = (float(x) for x in touchdown.impulse)
    if not p_n > 0.0 or (mu is not None and abs(p_t) > mu * p_n):
        return IMPACT_SLIPPED, (f"the landing impulse (p_t, p_n) = ({p_t:.3f}, {p_n:.3f}) N s leaves the friction "
                                f"cone (walker.contact.friction = {mu})")
    return None
