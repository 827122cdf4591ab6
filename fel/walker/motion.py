"""What a walker's control step does once its torques are known: its record in the cycle's logs, the plant's motion
for every standing seed, the stance switch at a half-cycle boundary and the ground's slope, and the stops: a fall
(hip too low, torso too far from the vertical, the dynamics failing) or a contact failure (``walker.contact.friction``,
:mod:`fel.walker.ground`: ``slipped``, ``lifted off``), recorded (``fell``, ``fall_reason``, ``contact_failure``, their
times and forces), never raised.
"""

from __future__ import annotations

import numpy as np

from fel.config.walker import WalkerConfig
from fel.walker.ground import ContactFailure, contact_failures, coulomb_check, fall_reason, falls, slope_at
from fel.walker.measured_motion import MeasuredMotion
from fel.walker.model_plans import ModelPlanner
from fel.walker.pinned import PinnedStance
from fel.walker.plant import StepBatch, WalkerPlant
from fel.walker.replan import SeedPlans, SlopePlanner
from fel.walker.rollout import WalkerRollout
from fel.walker.touchdown import (
    EARLY,
    LATE,
    SCUFFED,
    WINDOW,
    impact_problem,
    locate_touchdowns,
    swing_heights,
    touchdown_step,
)
from fel.walker.world import WalkerWorld


class WalkerMotion(MeasuredMotion):
    """The logging, the plant's motion and the contact/fall handling of
    :class:`~fel.walker.experiment.WalkerExperiment` (module docstring); the attributes below are the experiment's."""

    walker: WalkerConfig
    legs: tuple[str, ...]
    pinned: PinnedStance
    plant: WalkerPlant
    mapping: np.ndarray
    actuator_torque_map: np.ndarray
    planner: SeedPlans | None
    world: WalkerWorld
    base_z: int
    base_pitch: int

    def _log_step(self, rollout: WalkerRollout, k, states, u_fb, u_act, forces, error_q, th, des) -> None:
        """Record the state the control step starts from as the controller measured it, and its desired state
        (``states``: q, v, q_des, v_des (S, nv)), and the torques it applies."""
        logs, u_ff = rollout.logs, rollout.u_ff
        q, v, q_des, v_des = states
        logs["q"][:, k], logs["v"][:, k] = q, v
        logs["q_desired"][:, k], logs["v_desired"][:, k] = q_des, v_des
        logs["u_ff"][:, k] = (u_ff @ self.mapping.T) @ forces.T
        logs["u_fb"][:, k] = (u_fb @ self.mapping.T) @ forces.T
        logs["error"][:, k] = error_q
        logs["angles"][:, k], logs["angles_desired"][:, k] = th, des
        logs["feedback_angles"][:, k], logs["feedforward_angles"][:, k] = u_fb, u_ff
        logs["actuator_torque"][:, k] = u_act
        logs["q_d"][:, k] = rollout.state.q

    def _observe_step(self, rollout: WalkerRollout, k: int, cycle: int, foot_before: np.ndarray,
                      start: tuple[np.ndarray, np.ndarray], u_act: np.ndarray, stance: str,
                      angle_map: np.ndarray) -> None:
        """The step just taken, from the measured angles and rates ``start`` (S, n) each to the next step's, under the
        actuators' ``u_act``, for the planner: the slope planner's identification (every standing seed), or the model
        planner's data (fel.walker.model_plans: the standing seeds whose stance foot stayed where it was, no touchdown
        in the step, and with the touchdown switch on the clock's stance leg)."""
        if self.planner is None:
            return
        q, v = self.world.measure(rollout.q, rollout.v, k + 1)  # the next step's measurement
        end, torque = (q @ angle_map.T, v @ angle_map.T), u_act @ self.actuator_torque_map.T
        if isinstance(self.planner, ModelPlanner):
            same = (rollout.foot == foot_before).all(axis=1) & rollout.status.active
            if self.walker.switch == "touchdown":
                same &= rollout.pinned_leg == self.legs.index(stance)
            self.planner.observe_step(k, np.flatnonzero(same).tolist(), start, end, torque, stance, rollout.foot)
        elif isinstance(self.planner, SlopePlanner):  # identify the ground's slope
            time = (cycle * self.primitive.steps + k + 1) * self.dt
            self.planner.observe_many(np.flatnonzero(rollout.status.active).tolist(), start, end, torque, stance,
                                      rollout.foot, time)

    def learn_model(self, rollout: WalkerRollout, cycle: int) -> None:
        """``learning.model.learn``: each seed's model from the cycle's steps, and its re-plan if it moved enough."""
        if isinstance(self.planner, ModelPlanner):
            self.planner.end_cycle(cycle, rollout.status.active)

    def _move(self, rollout: WalkerRollout, tau, u_act, stance, cycle, k) -> None:
        """The plant's control step for every standing seed; a seed that falls stops here."""
        logs, stats = rollout.logs, rollout.stats
        touchdowns: dict[int, ContactFailure] = {}
        if self.ground is not None:  # MuJoCo's ground: touchdowns and stops measured (fel.walker.measured_motion)
            step, touchdowns = self._measured_move(rollout, tau, stance, cycle, k)
        elif self.walker.switch == "touchdown":
            step, touchdowns = self._touchdown_move(rollout, tau, stance, cycle, k)
        else:
            step = self.plant.step_many(rollout.q, rollout.v, tau, np.flatnonzero(rollout.status.active).tolist(),
                                        stance, self.dt, self.config.control.substeps)
        moved = step.seeds
        logs["contact_force"][moved, k] = step.forces[:, 0]
        logs["normal"][moved, k], logs["friction"][moved, k] = step.min_normal, step.max_friction
        stats.record_contacts(moved, step.min_normal, step.max_friction)
        slipped = (contact_failures(step.forces, self.walker.friction) if self.ground is None  # (n,) bool, the
                   else np.zeros(len(moved), dtype=bool))  # cone's test of coulomb_check; measured: in touchdowns
        q, v, foot = rollout.q[moved], rollout.v[moved], rollout.foot[moved]
        fell = falls(self.walker.fall, q, v, foot, self.base_z, self.base_pitch)  # (n,) bool, fall_reason's test
        stopped = dict.fromkeys(step.failed, -1) | {moved[i]: i for i in np.flatnonzero(slipped | fell).tolist()}
        stopped |= {s: -2 for s in touchdowns if s not in stopped}
        for s in sorted(stopped):  # in the order of the seeds, as one seed after another
            i = stopped[s]
            if i == -2:
                self._contact_failed(rollout, s, cycle, k, touchdowns[s])
            elif i < 0:
                self._fall(rollout, s, cycle, k, f"the contact dynamics failed: {step.failed[s]}")
            elif self.ground is None and (failure := coulomb_check(step.forces[i], self.walker.friction)) is not None:
                self._contact_failed(rollout, s, cycle, k, failure)
            else:
                self._fall(rollout, s, cycle, k, self._fall_reason(q[i], v[i], foot[i]))
        fine = [s for s in moved if s not in stopped]
        rollout.max_actuator[fine] = np.maximum(rollout.max_actuator[fine], np.abs(u_act[fine]))

    def _touchdown_move(self, rollout: WalkerRollout, tau, stance, cycle, k
                        ) -> tuple[StepBatch, dict[int, ContactFailure]]:
        """The plant's control step with the legs switched at each seed's touchdown (fel.walker.touchdown): each
        seed's pinned foot is its own (``rollout.pinned_leg``); the stops it finds (scuff, early or late touchdown,
        no lift-off, impact outside the cone, the landing foot's force after the impact) as contact failures."""
        dt, substeps, legs, half = self.dt, self.config.control.substeps, self.legs, self.primitive.steps // 2
        active = np.flatnonzero(rollout.status.active).tolist()
        if not active:
            return self.plant.step_many(rollout.q, rollout.v, tau, active, stance, dt, substeps), {}
        q0, v0 = rollout.q.copy(), rollout.v.copy()
        parts = [self.plant.step_many(rollout.q, rollout.v, tau, seeds, leg, dt, substeps) for i, leg in enumerate(legs)
                 if (seeds := [s for s in active if rollout.pinned_leg[s] == i])]
        order = np.argsort(np.concatenate([p.seeds for p in parts]).astype(int), kind="stable")
        step = StepBatch(seeds=[s for p in parts for s in p.seeds], forces=np.concatenate([p.forces for p in parts]),
                         min_normal=np.concatenate([p.min_normal for p in parts]),
                         max_friction=np.concatenate([p.max_friction for p in parts]),
                         failed={s: e for p in parts for s, e in p.failed.items()})
        step = StepBatch(seeds=[step.seeds[i] for i in order], forces=step.forces[order],
                         min_normal=step.min_normal[order], max_friction=step.max_friction[order], failed=step.failed)
        problems: dict[int, ContactFailure] = {}
        j, late_step = k % half, k % half < WINDOW
        heights = swing_heights(self.plant, rollout.q[step.seeds], [legs[rollout.pinned_leg[s]] for s in step.seeds])
        landings: list[tuple[int, int, str, bool]] = []  # (row in step, seed, pinned leg, clock switched first)
        for i, s in enumerate(step.seeds):
            leg, height = legs[rollout.pinned_leg[s]], float(heights[i])
            if leg != stance and j >= half // 2:  # landed before the clock's switch: the foot just lifted is the swing
                continue
            late = leg != stance  # the clock has switched, this foot has not landed yet
            where = f"step {k} of cycle {cycle}, its swing foot {height * 1e3:.3f} mm above the ground"
            if late and not late_step:
                problems[s] = self._touchdown_failure(LATE, f"not down {WINDOW} control step(s) after the gait "
                                                      f"clock's switch ({where})", step.forces[i])
                continue
            if height > 0.0:
                if not late:
                    rollout.clearance[s] = min(rollout.clearance[s], height)
                continue
            if not late and j < half // 2:
                problems[s] = self._touchdown_failure(SCUFFED, f"the swing foot met the ground before mid-swing "
                                                      f"({where})", step.forces[i])
                continue
            if not late and j < half - WINDOW:
                problems[s] = self._touchdown_failure(EARLY, f"more than {WINDOW} control step(s) before the gait "
                                                      f"clock's switch ({where})", step.forces[i])
                continue
            landings.append((i, s, leg, late))
        roots = self._touchdown_roots(landings, q0, v0, tau)
        for (i, s, leg, late), root in zip(landings, roots):
            touchdown = touchdown_step(self.plant, rollout.q[s], rollout.v[s], q0[s], v0[s], tau[s], leg, dt,
                                       substeps, root)
            self._land(rollout, step, problems, (i, s, leg, late), touchdown, (q0[s], k))
        return step, problems

    def _touchdown_roots(self, landings: list[tuple[int, int, str, bool]], q0: np.ndarray, v0: np.ndarray,
                         tau: np.ndarray) -> list[tuple[float, int] | None]:
        """``(t*, iterations)`` of each landing seed's touchdown in this step, the seeds on the same pinned leg located
        together (:func:`~fel.walker.touchdown.locate_touchdowns`); None where touchdown_step is to locate it alone
        (a batched step's dynamics failed)."""
        roots: list[tuple[float, int] | None] = [None] * len(landings)
        for leg in self.legs:
            picked = [n for n, landing in enumerate(landings) if landing[2] == leg]
            seeds = [landings[n][1] for n in picked]
            found = locate_touchdowns(self.plant, q0[seeds], v0[seeds], tau[seeds], leg, self.dt,
                                      self.config.control.substeps) if seeds else None
            for n, root in zip(picked, found or []):
                roots[n] = root
        return roots

    def _land(self, rollout: WalkerRollout, step: StepBatch, problems: dict[int, ContactFailure],
              landing_row: tuple[int, int, str, bool], touchdown, start: tuple[np.ndarray, int]) -> None:
        """A seed's located touchdown (``landing_row``: its row in ``step``, the seed, its pinned leg and whether the
        clock switched first): its switch, records and stops, as _touchdown_move's loop had them."""
        i, s, leg, late = landing_row
        q0, k = start
        legs, half, dt = self.legs, self.primitive.steps // 2, self.dt
        j = k % half
        landing = self.pinned.other(leg)
        rollout.stats.close_step(s, self.pinned.foot_position(q0, leg))
        rollout.foot[s] = self.pinned.foot_position(rollout.q[s], landing)
        rollout.stats.record_switch(s, touchdown.switch, rollout.foot[s])
        rollout.pinned_leg[s] = legs.index(landing)
        boundary = ((k + WINDOW) // half) * half if not late else k - j
        rollout.touchdowns[s].append(((k - boundary) * dt + touchdown.time, float(touchdown.impulse[1]),
                                      float(touchdown.lift_off_velocity[1]), touchdown.iterations))
        after = np.concatenate([touchdown.forces_before, touchdown.forces_after])
        step.forces[i] = touchdown.forces_before
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(after[:, 1] > 0, np.abs(after[:, 0]) / after[:, 1], np.inf)
        step.min_normal[i], step.max_friction[i] = np.nanmin(after[:, 1]), np.nanmax(ratio)
        problem = impact_problem(touchdown, self.walker.friction)
        failure = coulomb_check(touchdown.forces_after, self.walker.friction)
        if problem is not None:
            problems[s] = self._touchdown_failure(problem[0], problem[1], touchdown.forces_after[0])
        elif failure is not None:
            problems[s] = failure

    @staticmethod
    def _touchdown_failure(kind: str, reason: str, force: np.ndarray) -> ContactFailure:
        f_t, f_n = (float(x) for x in np.asarray(force, dtype=float).reshape(-1, 2)[0])
        return ContactFailure(kind, 0, np.array([f_t, f_n]), abs(f_t) / f_n if f_n > 0 else float("inf"), reason)

    def _switch(self, rollout: WalkerRollout, landing: str) -> None:
        """Every standing seed ends its step and lands on ``landing``."""
        old_stance = self.pinned.other(landing)
        for s in np.flatnonzero(rollout.status.active).tolist():
            q, v = rollout.q[s], rollout.v[s]
            if landing != self.walker.first_stance:  # the mid-cycle switch: the cycle model's (the last: rollout.q)
                angle_map = self.pinned.angle_map(old_stance)
                rollout.middle[s] = np.concatenate([angle_map @ q, angle_map @ v])
            rollout.stats.close_step(s, self.pinned.foot_position(q, old_stance))
            record = self.plant.switch(q, v, landing)
            rollout.foot[s] = self.pinned.foot_position(q, landing)
            rollout.stats.record_switch(s, record, rollout.foot[s])

    def _fall_reason(self, q: np.ndarray, v: np.ndarray, foot: np.ndarray) -> str:
        """Why the walker has fallen ('' if it has not); the hip height is measured above the stance foot."""
        return fall_reason(self.walker.fall, q, v, foot, self.base_z, self.base_pitch)

    def _fall(self, rollout: WalkerRollout, s: int, cycle: int, k: int, reason: str) -> None:
        rollout.fell_time[s] = (cycle * self.primitive.steps + k + 1) * self.dt
        rollout.status.stop(s, cycle, f"fell at t = {rollout.fell_time[s]:.3f} s: {reason}")

    def _contact_failed(self, rollout: WalkerRollout, s: int, cycle: int, k: int, failure: ContactFailure) -> None:
        substeps = self.config.control.substeps
        time = (cycle * self.primitive.steps + k + failure.substep / substeps) * self.dt
        rollout.failures.record(s, failure, time, cycle)
        rollout.status.stop(s, cycle, f"{failure.kind} at t = {time:.3f} s: {failure.describe(self.walker.friction)}")

    def _ground(self, cycle: int, k: int) -> None:
        """The ground's slope for the control step starting at ``(cycle N + k) dt``: the plant's, never the
        controller's (it is not told)."""
        slope = slope_at(self.walker, (cycle * self.primitive.steps + k) * self.dt)
        if slope != self.plant.slope:
            self.plant.set_slope(slope)
            if self.ground is not None:
                self.ground.set_slope(slope)
