"""A walker's control step on a ground fel does not compute (:mod:`fel.walker.mujoco_ground`): touchdown and
lift-off from the feet's switches, as a robot measures them.

Each standing seed's walker is stepped by MuJoCo under the control step's held torque; what comes back is its
measured ``q, v`` and, at every MuJoCo step, each foot's contact force and switch (normal force above
:data:`~fel.walker.mujoco_ground.SWITCH_THRESHOLD_N`). Each seed keeps its own measured stance foot
(``rollout.pinned_leg``):

- ``switch: touchdown``: the swing foot's switch turning on after mid-swing is its touchdown; the foot becomes the
  seed's stance foot where the plant has it (``rollout.foot``). Before mid-swing it is a ``scuffed`` walk; more than
  :data:`~fel.walker.touchdown.WINDOW` control steps before or after the gait clock's switch an ``early`` or ``late
  touchdown``, as on fel's own ground. The old stance foot must have lifted off (its switch off) by the end of the
  control step after the touchdown's, else ``no lift-off`` (a double support the controller does not model).
- ``switch: clock``: the legs switch at the clock's half cycle (:meth:`MeasuredMotion._measured_switch`): the old
  stance foot stops colliding (the grazing swing foot of a straight-legged walker) and the new one starts.
- In every control step: a foot must touch at the step's end (else, for more than
  :data:`~fel.walker.touchdown.WINDOW` steps in a row, ``lifted off``), and the stance foot slide at most
  :data:`SLIP_DISTANCE` [m] from where it landed (else ``slipped``; MuJoCo's elliptic cone holds ``|f_t| <= mu
  f_n``, so a foot at the cone slides instead; a landing foot slides a little while its soft impact lasts). The
  friction ratio and normal force recorded are the measured stance foot's.
"""

from __future__ import annotations

import numpy as np

from fel.config.walker import WalkerConfig
from fel.experiment.base import ExperimentBase
from fel.walker.contact import foot_velocity
from fel.walker.ground import LIFTED_OFF, SLIPPED, ContactFailure
from fel.walker.mujoco_ground import MujocoGround
from fel.walker.pinned import PinnedStance
from fel.walker.plant import StepBatch, SwitchRecord, WalkerPlant
from fel.walker.rollout import WalkerRollout
from fel.walker.touchdown import EARLY, LATE, NO_LIFT_OFF, SCUFFED, WINDOW

SLIP_DISTANCE = 0.01  # [m] the stance foot's slide from where it landed above which it slipped


def _failure(kind: str, reason: str, force: np.ndarray) -> ContactFailure:
    f_t, f_n = (float(x) for x in force)
    return ContactFailure(kind, 0, np.array([f_t, f_n]), abs(f_t) / f_n if f_n > 0 else float("inf"), reason)


class MeasuredMotion(ExperimentBase):
    """The plant's motion of :class:`~fel.walker.experiment.WalkerExperiment` on MuJoCo's ground (module
    docstring); the attributes below are the experiment's."""

    ground: MujocoGround | None
    walker: WalkerConfig
    legs: tuple[str, ...]
    pinned: PinnedStance
    plant: WalkerPlant

    def _measured_move(self, rollout: WalkerRollout, tau: np.ndarray, stance: str, cycle: int, k: int
                       ) -> tuple[StepBatch, dict[int, ContactFailure]]:
        """Every standing seed's control step on the ground, its touchdowns and stops (module docstring)."""
        assert self.ground is not None
        half, dt = self.primitive.steps // 2, self.dt
        j = k % half
        seeds = np.flatnonzero(rollout.status.active).tolist()
        forces, min_normal, max_friction = [], [], []
        problems: dict[int, ContactFailure] = {}
        touchdown = self.walker.switch == "touchdown"
        for s in seeds:
            measured = self.ground.step(s, rollout.q[s], rollout.v[s], tau[s], dt)
            leg, landed_at = int(rollout.pinned_leg[s]), None
            if touchdown:
                problem, landed_at = self._touchdown_of(rollout, s, measured, leg, stance, cycle, k, j, half)
                if problem is not None:
                    problems[s] = problem
            stance_forces = measured.forces[:, leg]
            if landed_at is not None:  # the old stance foot's force up to the touchdown, the landing foot's after it
                leg = 1 - leg
                stance_forces = np.concatenate([stance_forces[:landed_at], measured.forces[landed_at:, leg]])
            forces.append(stance_forces)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(stance_forces[:, 1] > 0, np.abs(stance_forces[:, 0]) / stance_forces[:, 1], np.inf)
            min_normal.append(float(np.min(stance_forces[:, 1])))
            max_friction.append(float(np.max(ratio)))
            if s not in problems:
                problems.update(self._stance_problems(rollout, s, measured, leg))
        steps = max(1, round(dt / self.ground.model.opt.timestep))
        step = StepBatch(seeds=seeds, forces=np.array(forces).reshape(len(seeds), steps, 2),
                         min_normal=np.array(min_normal), max_friction=np.array(max_friction), failed={})
        return step, problems

    def _touchdown_of(self, rollout: WalkerRollout, s: int, measured, leg: int, stance: str, cycle: int, k: int,
                      j: int, half: int) -> tuple[ContactFailure | None, int | None]:
        """Seed ``s``'s touchdown in this control step, if its swing foot's switch came on: (a problem or None,
        the MuJoCo step of the touchdown or None). Also the pending lift-off check of the old stance foot."""
        legs, other = self.legs, 1 - leg
        pending = rollout.lift_off_pending
        if pending is not None and pending[s] >= 0:  # the old stance foot must be off by the step after landing's
            if not measured.touching[-1, other]:
                pending[s] = -1
            elif (k - pending[s]) % self.primitive.steps >= WINDOW:
                pending[s] = -1
                return _failure(NO_LIFT_OFF, f"the old stance foot still touches {WINDOW} control step(s) after the "
                                f"touchdown (step {k} of cycle {cycle})", measured.forces[-1, other]), None
            else:
                return None, None  # a double support of less than WINDOW steps: the old foot is leaving
        on = np.flatnonzero(measured.touching[:, other])
        late = legs[leg] != stance  # the clock has switched, this seed has not landed yet
        if late and j >= WINDOW:
            return _failure(LATE, f"not down {WINDOW} control step(s) after the gait clock's switch (step {k} of "
                            f"cycle {cycle})", measured.forces[-1, leg]), None
        if not len(on):
            return None, None
        where = f"step {k} of cycle {cycle}"
        if not late and j < half // 2:
            return _failure(SCUFFED, f"the swing foot met the ground before mid-swing ({where})",
                            measured.forces[on[0], other]), None
        if not late and j < half - WINDOW:
            return _failure(EARLY, f"more than {WINDOW} control step(s) before the gait clock's switch ({where})",
                            measured.forces[on[0], other]), None
        landing = legs[other]
        q, v = rollout.q[s], rollout.v[s]
        rollout.stats.close_step(s, self.pinned.foot_position(q, legs[leg]))
        rollout.foot[s] = self.pinned.foot_position(q, landing)
        rollout.stats.record_switch(s, self._switch_record(q, v, landing), rollout.foot[s])
        rollout.pinned_leg[s] = other
        boundary = ((k + WINDOW) // half) * half if not late else k - j
        time = (on[0] + 1) * self.ground.model.opt.timestep
        lift = self._foot_velocity(q, v, legs[leg])
        rollout.touchdowns[s].append(((k - boundary) * self.dt + time, float("nan"), float(lift[1]), 0))
        if pending is not None:
            pending[s] = k
        return None, int(on[0])

    def _stance_problems(self, rollout: WalkerRollout, s: int, measured, leg: int) -> dict[int, ContactFailure]:
        """The measured stance foot's lift-off (its switch off at the step's end, the other's too) or slip."""
        q = rollout.q[s]
        force = measured.forces[-1, leg]
        airborne = rollout.airborne
        assert airborne is not None
        airborne[s] = 0 if measured.touching[-1].any() else airborne[s] + 1
        if airborne[s] > WINDOW:  # a landing foot a fraction of a millimetre above the floor comes down in a step
            return {s: _failure(LIFTED_OFF, f"neither foot touches the ground at the end of {airborne[s]} control "
                                f"steps in a row", force)}
        if not measured.touching[-1].any():
            return {}
        if not measured.touching[-1, leg]:
            return {}  # the swing foot carries the walker: its touchdown is the next step's (or a scuff's) business
        slide = abs(float(self.pinned.foot_position(q, self.legs[leg])[0] - rollout.foot[s, 0]))
        if slide > SLIP_DISTANCE:
            return {s: _failure(SLIPPED, f"the stance foot slid {slide * 1e3:.1f} mm (> {SLIP_DISTANCE * 1e3:.0f} mm) "
                                f"from where it landed on MuJoCo's ground", force)}
        return {}

    def _foot_velocity(self, q: np.ndarray, v: np.ndarray, leg: str) -> np.ndarray:
        contact = self.plant.contacts[leg]
        return foot_velocity(self.plant.model, contact.data, q, v, contact.foot_id)

    def _switch_record(self, q: np.ndarray, v: np.ndarray, landing: str) -> SwitchRecord:
        """The measured switch: the landing foot's height above the old stance foot [m] and speed [m/s]; no jump
        (MuJoCo's impact is not an instant: it is in the motion)."""
        old = self.pinned.other(landing)
        height = float(self.pinned.foot_position(q, landing)[1] - self.pinned.foot_position(q, old)[1])
        speed = float(np.linalg.norm(self._foot_velocity(q, v, landing)))
        return SwitchRecord(landing_height=height, landing_speed=speed, hip_velocity_jump=0.0, angle_rate_jump=0.0)

    def _measured_switch(self, rollout: WalkerRollout, landing: str) -> None:
        """The clock's switch on MuJoCo's ground (``switch: clock``): the old stance foot stops colliding, the
        landing one collides; each standing seed's stance foot is the landing one where the plant has it."""
        assert self.ground is not None
        old = self.pinned.other(landing)
        self.ground.set_swing(old)
        for s in np.flatnonzero(rollout.status.active).tolist():
            q, v = rollout.q[s], rollout.v[s]
            if landing != self.walker.first_stance:
                angle_map = self.pinned.angle_map(old)
                rollout.middle[s] = np.concatenate([angle_map @ q, angle_map @ v])
            rollout.stats.close_step(s, self.pinned.foot_position(q, old))
            rollout.foot[s] = self.pinned.foot_position(q, landing)
            rollout.stats.record_switch(s, self._switch_record(q, v, landing), rollout.foot[s])
            rollout.pinned_leg[s] = self.legs.index(landing)
