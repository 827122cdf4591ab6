"""The walker's plant: the stance foot as a point contact, RK4 between control steps, and the switch of stance legs.

Stance phase. The stance foot is a bilateral point contact (no slip, no lift-off) through Pinocchio's constrained
dynamics (:class:`fel.walker.contact.PointContact`): ``M a + h = tau + J^T f`` with the foot's acceleration held at
zero. The
ground force ``f = (f_t, f_n)`` [N] is computed at every RK4 stage; a real contact needs ``f_n > 0`` and a friction
coefficient of at least ``|f_t| / f_n``: every substep's force is returned, and the walker checks it against
``walker.contact.friction`` (:mod:`fel.walker.ground`: a violation ends the walk; without the key it is recorded only).
The swing foot meets no ground (with straight legs it grazes it for the whole step; see docs/biped.md, section 4).

Switch. Every half walk cycle the gait clock swaps the legs. The landing foot becomes the pinned foot where it is
(its height above the old stance foot is recorded): as in the paper's pinned model, the ground is wherever the stance
foot stands, so small mismatches add up to a slow drift of the ground level (recorded by fel.walker). The velocity
jumps by one of:

- ``plastic``: a rigid plastic impulse at the landing foot, ``M (v+ - v-) = J^T p``, ``J v+ = 0``
  (``PointContact.impact``, Pinocchio's impulse dynamics); the old stance foot is assumed to lift off;
- ``relabel``: the paper's coordinate swap: the absolute angles and their rates are kept (``A v+ = A v-``) and only
  the base velocity changes so that the new stance foot is at rest, ``v+ = Phi A v-``.

Both are exact no-ops when the walker reaches the switch at rest, as the paper's motion does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.plant.engine import friction_torque
from fel.walker.contact import PointContact
from fel.walker.contact_batch import BatchedContact
from fel.walker.pinned import PinnedStance
from fel.walker.pinned_batch import MAX_COPIES, PinnedBatches, chunks

__all__ = ["StepBatch", "StepRecord", "SwitchRecord", "WalkerPlant", "gravity_on_slope"]

# a joint friction of the plant: (viscous (nv,) [N m s/rad], coulomb (nv,) [N m], smoothing v_s [rad/s])
Friction = tuple[np.ndarray, np.ndarray, float]


@dataclass(frozen=True)
class StepRecord:
    """Contact force over one control step (at the start of each RK4 substep): f (2,) at its start [N], the minimum
    normal force [N], the maximum friction ratio ``|f_t| / f_n`` (inf if f_n <= 0) and every substep's f
    (substeps, 2) [N]."""

    force: np.ndarray
    min_normal: float
    max_friction: float
    forces: np.ndarray


@dataclass(frozen=True)
class StepBatch:
    """:class:`StepRecord` of several walkers: ``seeds`` (n,) those that moved, their substeps' forces (n, substeps,
    2) [N], minimum normal forces (n,) [N] and maximum friction ratios (n,); ``failed``: the seeds whose contact
    dynamics failed, with the error (left where :meth:`WalkerPlant.step` left them: partly integrated if the failure
    came after the first substep)."""

    seeds: list[int]
    forces: np.ndarray
    min_normal: np.ndarray
    max_friction: np.ndarray
    failed: dict[int, FloatingPointError]


@dataclass(frozen=True)
class SwitchRecord:
    """One switch of stance legs: the landing foot's height above the old stance foot [m] (the ground the walker
    stands on) and its speed [m/s] before the switch, and the jumps of the hip velocity [m/s] and of the absolute
    angle rates [rad/s] (largest of the three)."""

    landing_height: float
    landing_speed: float
    hip_velocity_jump: float
    angle_rate_jump: float


def gravity_on_slope(g: float, slope: float) -> np.ndarray:
    """Gravity [m/s^2] (3,) of magnitude ``g`` in the frame of ground rising by ``slope`` [rad] toward +x (z along the
    ground's normal): ``g (-sin slope, 0, -cos slope)``."""
    return g * np.array([-math.sin(slope), 0.0, -math.cos(slope)])


class WalkerPlant:
    """Integrates one walker at a time (seeds share the plant: it keeps no per-seed state).

    Args:
        model: the floating walker.
        pinned: its absolute-angle kinematics (angle maps, rest velocity).
        feet: foot frame of each leg.
        solver: contact solver of :class:`~fel.walker.contact.PointContact`.
        impact: ``plastic`` or ``relabel``.
        friction: the joints' friction ``viscous v + coulomb tanh(v / v_s)`` (:func:`fel.plant.engine.friction_torque`)
            subtracted from the torque at every RK4 stage, or None (``plant.friction``, :mod:`fel.walker.world`).
    """

    def __init__(self, model: pin.Model, pinned: PinnedStance, feet: dict[str, str], solver: str, impact: str,
                 friction: Friction | None = None):
        self.model = model.copy()  # its own: the ground's slope turns this model's gravity, not the controller's
        self.pinned = pinned
        self.contacts = {leg: PointContact(self.model, foot, solver) for leg, foot in feet.items()}
        self.impact = impact
        self.base_xz = np.array([pinned.base_x, pinned.base_z])
        self._gravity = float(np.linalg.norm(model.gravity.linear))
        self.slope = 0.0
        self._batches: dict[tuple[str, int], BatchedContact] = {}
        self.friction = friction
        self.pinned_batches = PinnedBatches(pinned)  # the kinematics of several walkers at once (made when asked)

    def _with_friction(self, accelerate):
        """``accelerate(q, v, tau)`` with the joints' friction at ``v`` subtracted from ``tau`` (itself without)."""
        if self.friction is None:
            return accelerate
        viscous, coulomb, smoothing = self.friction
        return lambda q, v, tau: accelerate(q, v, tau - friction_torque(v, viscous, coulomb, smoothing))

    def set_slope(self, slope: float) -> None:
        """Stand the walker on ground rising by ``slope`` [rad] toward +x. The plant works in the ground's frame (x
        along the ground, z along its normal: the contact's (f_t, f_n) and the landing heights stay the ground's),
        where gravity is ``g (-sin slope, -cos slope)``; the walker's angles are measured from the ground's normal."""
        self.slope = float(slope)
        self.model.gravity = pin.Motion(gravity_on_slope(self._gravity, self.slope), np.zeros(3))

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, stance: str, dt: float, substeps: int
             ) -> StepRecord:
        """Advance ``q``, ``v`` (nv,) in place by ``dt`` [s] under the generalized force ``tau`` (nv,) held constant,
        ``substeps`` RK4 steps with the ``stance`` foot pinned."""
        forces = np.empty((substeps, 2))
        accelerate = self._with_friction(self.contacts[stance].accelerate)
        _rk4(accelerate, q, v, tau, dt / substeps, substeps, forces)  # raises when not finite
        return _record(forces)

    def step_many(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, seeds: list[int], stance: str, dt: float,
                  substeps: int) -> StepBatch:
        """:meth:`step` for the rows ``seeds`` of ``q``, ``v`` (S, nv) (in place) under ``tau`` (S, nv): their RK4
        stages together (one RK4 on their rows; each stage's dynamics through
        :class:`~fel.walker.contact_batch.BatchedContact`, in groups of at most
        :data:`~fel.walker.pinned_batch.MAX_COPIES`: the same numbers, and the same minimum and maximum as
        :meth:`step`'s, NaN aside). A seed whose contact dynamics fail is in ``failed`` with :meth:`step`'s
        ``FloatingPointError``: then every seed is stepped again one at a time from where it was, so that the others'
        records are those of :meth:`step` as well, and the failed one is left where :meth:`step` left it."""
        if len(seeds) < 2 or self.contacts[stance].solver != "kkt":
            return self._one_by_one(q, v, tau, seeds, stance, dt, substeps)
        x, xd, u = q[seeds], v[seeds], tau[seeds]
        forces = np.empty((len(seeds), substeps, 2))
        if not _rk4(self._with_friction(self._batched_accelerate(stance, len(seeds))), x, xd, u, dt / substeps,
                    substeps, forces):
            return self._one_by_one(q, v, tau, seeds, stance, dt, substeps)
        q[seeds], v[seeds] = x, xd
        min_normal, max_friction = _extremes(forces)
        return StepBatch(seeds=list(seeds), forces=forces, min_normal=min_normal, max_friction=max_friction, failed={})

    def advance_many(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, stance: str, durations: np.ndarray,
                     substeps: int) -> bool:
        """Every row of ``q``, ``v`` (n, nv) in place over its own ``durations`` (n,) [s] under ``tau`` (n, nv) held,
        ``substeps`` RK4 steps each, the ``stance`` foot pinned (solver kkt): :meth:`step` of each row, the same
        numbers, in one RK4 on the rows. False (the rows partly integrated) if a stage's dynamics were not finite."""
        forces = np.empty((len(q), substeps, 2))
        h = (np.asarray(durations, dtype=float) / substeps)[:, None]  # row i's step, as step's dt / substeps
        return _rk4(self._with_friction(self._batched_accelerate(stance, len(q))), q, v, tau, h, substeps, forces)

    def _batched_accelerate(self, stance: str, count: int):
        """``accelerate(q, v, tau) -> (a, force)`` of ``count`` walkers (rows), through BatchedContacts of at most
        MAX_COPIES rows each."""
        parts = [(part, self.batched_contact(stance, part.stop - part.start)) for part in chunks(count)]

        def accelerate(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            a, force = np.empty_like(q), np.empty((count, 2))
            for part, batch in parts:
                batch.accelerate_into(q[part], v[part], tau[part], a[part], force[part])
            return a, force

        return accelerate

    def _one_by_one(self, q, v, tau, seeds, stance, dt, substeps) -> StepBatch:
        records: dict[int, StepRecord] = {}
        failed: dict[int, FloatingPointError] = {}
        for s in seeds:
            try:
                records[s] = self.step(q[s], v[s], tau[s], stance, dt, substeps)
            except FloatingPointError as exc:
                failed[s] = exc
        moved = list(records)
        return StepBatch(seeds=moved, forces=np.array([records[s].forces for s in moved]).reshape(len(moved),
                                                                                                  substeps, 2),
                         min_normal=np.array([records[s].min_normal for s in moved]),
                         max_friction=np.array([records[s].max_friction for s in moved]), failed=failed)

    def batched_contact(self, stance: str, copies: int) -> BatchedContact:
        """The ``stance`` foot's contact dynamics for ``copies`` walkers at once, at most MAX_COPIES (made once per
        pair; solver kkt)."""
        if not 1 <= copies <= MAX_COPIES:
            raise ValueError(f"a BatchedContact of {copies} walkers: take at most {MAX_COPIES} at once (chunks())")
        key = (stance, copies)
        if key not in self._batches:
            self._batches[key] = BatchedContact(self.contacts[stance], copies)
        return self._batches[key]

    def switch(self, q: np.ndarray, v: np.ndarray, landing: str) -> SwitchRecord:
        """Make ``landing`` the stance leg: change ``v`` in place by the configured impact."""
        contact = self.contacts[landing]
        foot_id = contact.foot_id
        pin.forwardKinematics(self.model, contact.data, q, v)
        pin.updateFramePlacements(self.model, contact.data)
        old_foot = self.contacts[self.pinned.other(landing)].foot_id
        height = float(contact.data.oMf[foot_id].translation[2] - contact.data.oMf[old_foot].translation[2])
        speed = float(np.linalg.norm(pin.getFrameVelocity(self.model, contact.data, foot_id,
                                                          pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear[[0, 2]]))
        if self.impact == "plastic":
            v_plus = contact.impact(q, v).v_plus
        else:
            v_plus = self.pinned.rest_velocity(q, v, landing)
        angle_map = self.pinned.angle_map(landing)
        jump = SwitchRecord(landing_height=height, landing_speed=speed,
                            hip_velocity_jump=float(np.linalg.norm((v_plus - v)[self.base_xz])),
                            angle_rate_jump=float(np.abs(angle_map @ (v_plus - v)).max()))
        v[:] = v_plus
        return jump


def _rk4(accelerate, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float | np.ndarray, substeps: int,
         forces: np.ndarray) -> bool:
    """``substeps`` RK4 steps of ``h`` [s] (or each row's, (B, 1)) of ``q``, ``v`` (in place; (nv,) or (B, nv)) under
    ``accelerate(q, v, tau) -> (a, force)``, each substep's first-stage force into ``forces[..., i, :]``. False (and
    ``q``, ``v`` left after the last whole substep) as soon as a substep's accelerations are not all finite."""
    for i in range(substeps):
        a1, forces[..., i, :] = accelerate(q, v, tau)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = accelerate(q2, v2, tau)[0]
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = accelerate(q3, v3, tau)[0]
        q4, v4 = q + h * v3, v + h * a3
        a4 = accelerate(q4, v4, tau)[0]
        if not (np.isfinite(a1).all() and np.isfinite(a2).all() and np.isfinite(a3).all() and np.isfinite(a4).all()):
            return False
        q += (h / 6.0) * (v + 2.0 * (v2 + v3) + v4)
        v += (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
    return True


def _extremes(forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The minimum normal force [N] and the maximum friction ratio ``|f_t| / f_n`` (inf where f_n <= 0, as
    ContactSolution.friction_ratio) over the substeps' forces (..., substeps, 2). fmin / fmax from inf / 0 skip a NaN
    and keep the first of equal values, as Python's min() and max() from those starts do."""
    normal = forces[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(normal > 0, np.abs(forces[..., 0]) / normal, np.inf)
    return np.fmin.reduce(normal, axis=-1, initial=np.inf), np.fmax.reduce(ratio, axis=-1, initial=0.0)


def _record(forces: np.ndarray) -> StepRecord:
    """The StepRecord of one walker's control step from its substeps' forces (substeps, 2) [N]."""
    min_normal, max_friction = _extremes(forces)
    return StepRecord(force=forces[0].copy(), min_normal=float(min_normal), max_friction=float(max_friction),
                      forces=forces)
