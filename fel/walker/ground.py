"""The ground under the walker's stance foot: a unilateral Coulomb contact that can fail.

The plant (:mod:`fel.walker.plant`) pins the stance foot and computes the ground's force on it, ``f = (f_t, f_n)``
[N] (tangential along +x, normal along +z), at the start of every RK4 substep. A real foot on a real floor can only
push (``f_n > 0``) and hold at most ``mu f_n`` tangentially (Coulomb's law, ``mu`` = ``walker.contact.friction``).
Here a violation is not simulated (no sliding or flight phase): it ends that seed's walk, as a fall does, with

- ``lifted off``: ``f_n <= 0``, the foot would have to be pulled onto the ground;
- ``slipped``: ``|f_t| > mu f_n``, the force leaves the friction cone.

Without ``walker.contact.friction`` nothing is enforced (the bilateral pin with unlimited friction of before); the
forces are recorded either way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fel.config.walker import FallConfig, WalkerConfig

__all__ = ["LIFTED_OFF", "SLIPPED", "ContactFailure", "ContactFailures", "contact_failures", "coulomb_check",
           "fall_reason", "falls", "slope_at"]

LIFTED_OFF = "lifted off"
SLIPPED = "slipped"


@dataclass(frozen=True)
class ContactFailure:
    """Where the contact failed within a control step: ``kind`` (``slipped`` or ``lifted off``), the RK4 substep
    (0-based), the force ``(f_t, f_n)`` (2,) [N] there and its friction ratio ``|f_t| / f_n`` (inf if f_n <= 0)."""

    kind: str
    substep: int
    force: np.ndarray
    ratio: float
    reason: str = ""  # a touchdown's failure (fel.walker.touchdown) says what happened

    def describe(self, mu: float | None) -> str:
        if self.reason:
            return f"{self.kind}: {self.reason}"
        f_t, f_n = (float(x) for x in self.force)
        if self.kind == LIFTED_OFF:
            return f"the stance foot lifted off: normal force {f_n:.1f} N <= 0 (tangential {f_t:.1f} N)"
        return (f"the stance foot slipped: |f_t| = {abs(f_t):.1f} N > mu f_n = {mu:g} x {f_n:.1f} N "
                f"(friction ratio {self.ratio:.3f} > walker.contact.friction = {mu:g})")


def coulomb_check(forces: np.ndarray, mu: float | None) -> ContactFailure | None:
    """The first substep whose force ``forces[i] = (f_t, f_n)`` (substeps, 2) [N] leaves the unilateral friction
    cone ``f_n > 0, |f_t| <= mu f_n``; None if none does or ``mu`` is None (not enforced)."""
    if mu is None:
        return None
    for i, (f_t, f_n) in enumerate(np.asarray(forces, dtype=float)):
        if not f_n > 0.0:  # also catches NaN
            return ContactFailure(LIFTED_OFF, i, np.array([f_t, f_n]), float("inf"))
        ratio = abs(f_t) / f_n
        if ratio > mu:
            return ContactFailure(SLIPPED, i, np.array([f_t, f_n]), float(ratio))
    return None


def contact_failures(forces: np.ndarray, mu: float | None) -> np.ndarray:
    """(n,) bool: whether :func:`coulomb_check` finds a failure in each walker's substep forces (n, substeps, 2)."""
    if mu is None:
        return np.zeros(len(forces), dtype=bool)
    f_t, f_n = forces[:, :, 0], forces[:, :, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return (~(f_n > 0.0) | (np.abs(f_t) / f_n > mu)).any(axis=1)


@dataclass
class ContactFailures:
    """The contact failures of a batch of S seeds (at most one each: it ends the seed's walk)."""

    n_seeds: int

    def __post_init__(self) -> None:
        self.kind: list[str | None] = [None] * self.n_seeds
        self.time = np.full(self.n_seeds, np.nan)  # [s]
        self.cycle = np.full(self.n_seeds, -1)
        self.force = np.full((self.n_seeds, 2), np.nan)  # (f_t, f_n) [N]
        self.ratio = np.full(self.n_seeds, np.nan)

    def record(self, s: int, failure: ContactFailure, time: float, cycle: int) -> None:
        self.kind[s], self.time[s], self.cycle[s] = failure.kind, time, cycle
        self.force[s], self.ratio[s] = failure.force, failure.ratio

    def summary(self) -> dict[str, list]:
        """Per-seed summary.json entries (None where the contact held)."""
        failed = [kind is not None for kind in self.kind]
        return {
            "contact_failure": list(self.kind),
            "slipped": [kind == SLIPPED for kind in self.kind],
            "lifted_off": [kind == LIFTED_OFF for kind in self.kind],
            "contact_failure_time_s": [float(t) if f else None for t, f in zip(self.time, failed)],
            "contact_failure_cycle": [int(c) if f else None for c, f in zip(self.cycle, failed)],
            "contact_failure_force_N": [[float(x) for x in row] if f else None for row, f in zip(self.force, failed)],
            "contact_failure_friction_ratio": [float(r) if f and np.isfinite(r) else None for r, f in
                                               zip(self.ratio, failed)],  # None also when lifted off (inf)
        }


def fall_reason(fall: FallConfig, q: np.ndarray, v: np.ndarray, foot: np.ndarray, base_z: int, base_pitch: int
                ) -> str:
    """Why the walker at ``q``, ``v`` (nv,) has fallen ('' if it has not): the hip (velocity index ``base_z``) lower
    than ``fall.min_hip_height`` [m] above the stance foot ``foot`` (x, z), or the torso (``base_pitch``) farther
    than ``fall.max_torso_angle`` [rad] from the ground's normal (its pitch in the ground's frame; the vertical on
    level ground)."""
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        return "the state became NaN/inf"
    height = q[base_z] - foot[1]
    if height < fall.min_hip_height:
        return (f"hip {height:.3f} m above the stance foot, below walker.fall.min_hip_height = "
                f"{fall.min_hip_height} m")
    if abs(q[base_pitch]) > fall.max_torso_angle:
        return (f"torso at {math.degrees(q[base_pitch]):.1f} deg from the ground's normal, past "
                f"walker.fall.max_torso_angle = {math.degrees(fall.max_torso_angle):.1f} deg")
    return ""


def falls(fall: FallConfig, q: np.ndarray, v: np.ndarray, foot: np.ndarray, base_z: int, base_pitch: int
          ) -> np.ndarray:
    """(n,) bool: whether :func:`fall_reason` finds each walker of ``q``, ``v`` (n, nv), ``foot`` (n, 2) fallen."""
    finite = np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)
    with np.errstate(invalid="ignore"):
        return ~finite | (q[:, base_z] - foot[:, 1] < fall.min_hip_height) | (np.abs(q[:, base_pitch])
                                                                               > fall.max_torso_angle)


def slope_at(walker: WalkerConfig, t: float) -> float:
    """The ground's slope [rad] at time ``t`` [s]: ``walker.ground.slope``, then each of ``walker.changes`` from its
    time on."""
    slope = walker.slope
    for change in walker.changes:
        if t >= change.time - 1e-9:
            slope = change.slope
    return slope


def with_push(walker: WalkerConfig, tau: np.ndarray, t: float, base_x: int) -> np.ndarray:
    """``tau`` (S, nv) plus the configured push (a horizontal force on the hip, the base x joint ``base_x``) if the
    control step starting at ``t`` [s] lies in it."""
    push = walker.push
    if push is None or not push.time - 1e-9 <= t < push.time + push.duration - 1e-9:
        return tau
    tau = tau.copy()
    tau[:, base_x] += push.force
    return tau
