"""What a walker's control step does once its torques are known: its record in the cycle's logs, the plant's motion
for every standing seed, the stance switch at a half-cycle boundary and the ground's slope, and the stops: a fall
(hip too low, torso too far from the vertical, the dynamics failing) or a contact failure (``walker.contact.friction``,
:mod:`fel.walker.ground`: ``slipped``, ``lifted off``), recorded (``fell``, ``fall_reason``, ``contact_failure``, their
times and forces), never raised.
"""

from __future__ import annotations

import numpy as np

from fel.config.walker import WalkerConfig
from fel.experiment.base import ExperimentBase
from fel.walker.ground import ContactFailure, contact_failures, coulomb_check, fall_reason, falls, slope_at
from fel.walker.pinned import PinnedStance
from fel.walker.plant import WalkerPlant
from fel.walker.rollout import WalkerRollout


class WalkerMotion(ExperimentBase):
    """The logging, the plant's motion and the contact/fall handling of
    :class:`~fel.walker.experiment.WalkerExperiment` (module docstring); the attributes below are the experiment's."""

    walker: WalkerConfig
    pinned: PinnedStance
    plant: WalkerPlant
    mapping: np.ndarray
    base_z: int
    base_pitch: int

    def _log_step(self, rollout: WalkerRollout, k, q_des, v_des, u_fb, u_act, forces, error_q, th, des) -> None:
        """Record the state the control step starts from and the torques it applies."""
        logs, u_ff = rollout.logs, rollout.u_ff
        logs["q"][:, k], logs["v"][:, k] = rollout.q, rollout.v
        logs["q_desired"][:, k], logs["v_desired"][:, k] = q_des, v_des
        logs["u_ff"][:, k] = (u_ff @ self.mapping.T) @ forces.T
        logs["u_fb"][:, k] = (u_fb @ self.mapping.T) @ forces.T
        logs["error"][:, k] = error_q
        logs["angles"][:, k], logs["angles_desired"][:, k] = th, des
        logs["feedback_angles"][:, k], logs["feedforward_angles"][:, k] = u_fb, u_ff
        logs["actuator_torque"][:, k] = u_act
        logs["q_d"][:, k] = rollout.state.q

    def _move(self, rollout: WalkerRollout, tau, u_act, stance, cycle, k) -> None:
        """The plant's control step for every standing seed; a seed that falls stops here."""
        logs, stats = rollout.logs, rollout.stats
        step = self.plant.step_many(rollout.q, rollout.v, tau, np.flatnonzero(rollout.status.active).tolist(), stance,
                                    self.dt, self.config.control.substeps)
        moved = step.seeds
        logs["contact_force"][moved, k] = step.forces[:, 0]
        logs["normal"][moved, k], logs["friction"][moved, k] = step.min_normal, step.max_friction
        stats.record_contacts(moved, step.min_normal, step.max_friction)
        slipped = contact_failures(step.forces, self.walker.friction)  # (n,) bool, the cone's test of coulomb_check
        q, v, foot = rollout.q[moved], rollout.v[moved], rollout.foot[moved]
        fell = falls(self.walker.fall, q, v, foot, self.base_z, self.base_pitch)  # (n,) bool, fall_reason's test
        stopped = dict.fromkeys(step.failed, -1) | {moved[i]: i for i in np.flatnonzero(slipped | fell).tolist()}
        for s in sorted(stopped):  # in the order of the seeds, as one seed after another
            i = stopped[s]
            if i < 0:
                self._fall(rollout, s, cycle, k, f"the contact dynamics failed: {step.failed[s]}")
            elif (failure := coulomb_check(step.forces[i], self.walker.friction)) is not None:
                self._contact_failed(rollout, s, cycle, k, failure)
            else:
                self._fall(rollout, s, cycle, k, self._fall_reason(q[i], v[i], foot[i]))
        fine = [s for s in moved if s not in stopped]
        rollout.max_actuator[fine] = np.maximum(rollout.max_actuator[fine], np.abs(u_act[fine]))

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
