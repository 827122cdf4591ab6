"""The fixed-base experiment: a robot bolted to the world (the paper's two-link arm, Sec. III-A, Figs. 3 and 4a).

Data flow of one cycle (period T, N control steps of dt), for all seeds at once:

1. the primitive generates ``q_d, qd_d, qdd_d`` (S, N, n_dof) and the sensitivities ``d(.)/dtheta``
   (per-cycle learning: the whole cycle at once; online: one step at a time with the weights of that moment);
2. ``u_ff = f(q_d, qd_d, qdd_d)`` by RNEA (:mod:`fel.control.feedforward`);
3. N control steps: ``u_fb`` from the measured state (:mod:`fel.control.feedback`), torque ``u_ff + B u_fb`` held over
   ``dt``, by the world (:mod:`fel.plant`: the model's own engine, or a plant that is not the model); the
   controller sees only the world's measured ``q, v``;
4. the learning error ``e = B (mask * u_fb)`` of the cycle goes to the learner (:mod:`fel.learning.learner`); seeds
   whose
   cycle left the meaningful region are stopped (:mod:`fel.experiment.divergence`) and parked at their start state.

The cycle's planning (steps 1-2) and its linearization along the measured motion, which the second-order rules
learn on, are in :mod:`fel.experiment.fixed_base_cycle`; this module steps the batch (the stepping interface of
:class:`~fel.experiment.base.ExperimentBase`) and records it.
"""

from __future__ import annotations

import functools
import logging

import numpy as np

from fel.check.periodic import check_gains_periodic
from fel.check.roles import check_roles
from fel.check.validation import check_gains
from fel.config.core import ExperimentConfig
from fel.control.feedback import FeedbackLaw, build_feedback_law, initial_plant_state
from fel.control.seed_models import SeedModels
from fel.errors import ConfigError
from fel.experiment.base import SeedStatus
from fel.experiment.divergence import DivergenceCheck
from fel.experiment.fixed_base_cycle import DesiredCycle, FixedBaseCycle, FixedBaseRollout
from fel.experiment.result import Extras, SavedCycle
from fel.learning.learner import CycleOutcome, Learner, StepSignal
from fel.learning.model import ModelLearner, learned_bodies
from fel.model.robot import Robot
from fel.plant.world import World, build_world, check_changes, check_plant

log = logging.getLogger(__name__)


class FixedBaseExperiment(FixedBaseCycle):
    """A fixed-base robot, its primitives, the control law and the learner (see the module docstring).

    Args:
        config: The validated experiment (no ``walker`` section).
        check: Refuse unstable gains (the periodic loop over the initial cycle, :mod:`fel.check.periodic`, beside
            the frozen check) and uncovered joints here (``fel run``); ``False`` leaves that to
            :func:`fel.check.report.inspect` (``fel check``, which reports every problem at once).
    """

    def __init__(self, config: ExperimentConfig, check: bool = True):
        super().__init__(config)
        self.law: FeedbackLaw = build_feedback_law(config, self.robot)
        self.primitive_names = self.law.names
        self.learn_dofs = np.array([i for i, j in enumerate(config.joints) if j.learn], dtype=int)
        self.divergence = DivergenceCheck(self.robot, self.law, config.run.max_angle_error,
                                          plant_differs=not config.plant.is_model)
        gain_q, gain_v = self.law.gains()
        self._gain_q_t, self._gain_v_t = np.ascontiguousarray(gain_q.T), np.ascontiguousarray(gain_v.T)
        self._actuation_t = np.ascontiguousarray(self.law.actuation.T)
        check_plant(config, self.robot)  # every robot the plant will be, built once: bad names and values fail here
        if check:
            check_roles(config, self.robot)
            self.gain_report, _ = check_gains_periodic(config, self.law, self.robot, self.primitive,
                                                       *self.initial_weights(config.run.seed))
            self.loops = self.gain_report.loops

    def error_projection(self) -> np.ndarray:
        return self.law.error_projection()

    def forward_trajectories(self, saved: SavedCycle, seed_index: int) -> list[tuple[np.ndarray, np.ndarray, str]]:
        """Every learning joint's forward trajectory and system output over a saved cycle [rad], and its name."""
        rows = []
        for dof in self.learn_dofs:
            joint = self.law.joints[int(dof)]
            rows.append((saved.q_desired[seed_index, :, joint], saved.q[seed_index, :, joint],
                         self.law.names[int(dof)]))
        return rows

    def target_stiffness(self) -> np.ndarray:
        return self.law.kp[self.law.stabilizing]

    def forward_trajectory(self, saved: SavedCycle, seed_index: int) -> tuple[np.ndarray, np.ndarray, str]:
        """For Fig. 3: the first learning joint's forward trajectory and system output over a saved cycle [rad],
        and the joint's name."""
        dof = int(self.learn_dofs[0])
        joint = self.law.joints[dof]
        return saved.q_desired[seed_index, :, joint], saved.q[seed_index, :, joint], self.law.names[dof]

    # ---------------------------------------------------------------- the cycle

    def start_rollout(self, theta, g, status: SeedStatus, learner: Learner, cycles) -> FixedBaseRollout:
        n_seeds, nv, n_steps = len(status.seeds), self.robot.nv, self.steps_per_cycle
        check_changes(self.config, cycles)
        model = self.config.learning.model
        seed_models = SeedModels(self.robot, n_seeds) if model.learn else None
        rollout = FixedBaseRollout(status=status, learner=learner, dynamics=seed_models or self.robot,
                                   world=self.make_world(status.seeds, cycles),
                                   state=self.primitive.settle(theta, g))
        if seed_models is not None:
            bodies = learned_bodies(model, self.robot, self.config.source)
            rollout.model_learner = ModelLearner(model, seed_models, bodies, self.dt, cycles)
        rollout.q_log = np.zeros((n_seeds, n_steps, nv))
        rollout.v_log = np.zeros((n_seeds, n_steps, nv))
        rollout.fb_log = np.zeros((n_seeds, n_steps, len(self.law.names)))
        return rollout

    def make_world(self, seeds: list[int], cycles: int) -> World:
        """The world the batch acts on, as ``plant:`` describes it (checked first); :class:`fel.Controller` gives
        the world of a real robot instead (:mod:`fel.controller`). The plant was checked when the experiment was
        built (:func:`fel.plant.world.check_plant`)."""
        return build_world(self.config, self.robot, seeds)

    def begin_cycle(self, rollout: FixedBaseRollout, theta, g, cycle) -> None:
        n_seeds, n_steps = len(rollout.status.seeds), self.steps_per_cycle
        if rollout.learner.online:
            nv, n_roles = self.robot.nv, len(self.law.names)
            rollout.desired = DesiredCycle(q_des=np.zeros((n_seeds, n_steps, nv)),
                                           v_des=np.zeros((n_seeds, n_steps, nv)),
                                           u_ff=np.zeros((n_seeds, n_steps, nv)),
                                           base=np.zeros((n_seeds, n_steps, n_roles)))
        else:
            planned, rollout.planned = rollout.planned, None
            rollout.trajectory, rollout.desired = planned or self.plan_cycle(rollout.state, theta, g, rollout.dynamics)
        offset = rollout.learner.feedforward_offset()
        if offset is not None:
            rollout.desired.u_ff += offset
        if rollout.q0 is None:
            rollout.q0, rollout.v0 = initial_plant_state(self.law, rollout.state.q, rollout.state.qd, self.robot.nv)
            rollout.world.reset(rollout.q0, rollout.v0)
        rollout.world.begin_cycle(cycle, n_steps)

    def control_step(self, rollout: FixedBaseRollout, theta, g, cycle, k) -> StepSignal:
        desired, world = rollout.desired, rollout.world
        feed_step = self._online_step(rollout, k, theta, g) if rollout.learner.online else None
        q, v = world.measure()
        rollout.q_log[:, k] = q
        rollout.v_log[:, k] = v
        u_fb = desired.base[:, k] - q @ self._gain_q_t - v @ self._gain_v_t
        rollout.fb_log[:, k] = u_fb
        world.apply(desired.u_ff[:, k] + u_fb @ self._actuation_t)
        if feed_step is None:
            return StepSignal(q=q, q_desired=desired.q_des[:, k])
        learn_joints = self.law.joints[self.learn_dofs]
        return StepSignal(q=q, q_desired=desired.q_des[:, k],
                          error=((u_fb * self.law.error_mask) @ self._actuation_t)[:, None],
                          jacobian=lambda: self._torque_sensitivity(rollout.dynamics, feed_step, learn_joints))

    def end_cycle(self, rollout: FixedBaseRollout, cycle) -> CycleOutcome:
        law, status, desired = self.law, rollout.status, rollout.desired
        rollout.q, rollout.v = (np.array(x) for x in rollout.world.measure())  # the state the cycle ends in
        masked = rollout.fb_log * law.error_mask
        error = masked @ self._actuation_t
        feedback = np.abs(masked).sum(axis=2).mean(axis=1)
        torque = desired.u_ff + rollout.fb_log @ self._actuation_t
        was_stopped = ~status.active
        newly = self.divergence.diverged(rollout.q_log, rollout.q, rollout.v, torque) & status.active
        for s in np.flatnonzero(newly).tolist():
            status.stop(s, cycle, self.divergence.reason(rollout.q_log[s], torque[s]))
        feedback[was_stopped] = np.nan
        stopped = ~status.active
        rollout.q[stopped], rollout.v[stopped] = rollout.q0[stopped], rollout.v0[stopped]  # harmless dynamics there
        rollout.world.park(stopped, rollout.q0, rollout.v0)
        error[stopped] = 0.0
        rollout.error = error
        if not rollout.learner.online:
            rollout.state = rollout.trajectory.end
        learn_joints = law.joints[self.learn_dofs]
        feed, traj = desired.feed, rollout.trajectory
        if feed is None:  # online: no whole-cycle trajectory to linearize along
            return CycleOutcome(feedback=feedback, error=error, jacobian=lambda: None)
        return CycleOutcome(feedback=feedback, error=error,
                            jacobian=lambda: self._torque_sensitivity(rollout.dynamics, feed, learn_joints),
                            closed_loop=functools.partial(self._closed_loop, rollout, torque, feed, traj, error),
                            target_residual=lambda: self._target_residual(desired.q_des, traj),
                            dq_dtheta=traj.dq_dtheta,
                            cycle_model=lambda: self._cycle_model(rollout, torque),
                            state_drift=self._state_drift(rollout))

    def learn_model(self, rollout: FixedBaseRollout, cycle: int) -> None:
        """The model learns from the cycle just closed: its measured states and the torques commanded
        (:mod:`fel.learning.model`)."""
        if rollout.model_learner is None:
            return
        torque = rollout.desired.u_ff + rollout.fb_log @ self._actuation_t
        rollout.model_learner.observe_cycle(cycle, rollout.q_log, rollout.v_log, rollout.q, rollout.v, torque,
                                            rollout.status.active)

    def _extras(self, rollout: FixedBaseRollout, feedback: np.ndarray, status: SeedStatus, cycles: int) -> Extras:
        """With model learning: the identified bodies per seed (summary.json ``model``, ``largest_mass_change_kg``)
        and every body's mass per cycle (rollouts.npz ``model_mass`` (S, cycles, n_bodies) [kg])."""
        learner = rollout.model_learner
        if learner is None:
            return Extras()
        bodies = [learner.summary(s) for s in range(len(status.seeds))]
        largest: list[float | None] = [max((abs(float(b["mass_change"])) for b in seed.values()), default=0.0)
                                       for seed in bodies]
        for s in np.flatnonzero(~status.active).tolist():
            largest[s] = None
        margins = [self._learned_gain_margin(learner.models.copies[s], status.seeds[s]) if status.active[s]
                   else None for s in range(len(status.seeds))]
        return Extras(summary_per_seed={"model": bodies, "largest_mass_change_kg": largest,
                                        "model_gain_margin": margins},
                      rollouts_per_seed={"model_mass": learner.history},
                      rollouts_shared={"model_bodies": np.array(self.robot.body_links)})

    def _learned_gain_margin(self, model: Robot, seed: int) -> float | None:
        """The coupled sampled-loop check (:func:`fel.check.validation.check_gains`) redone on a seed's
        learned model, about
        the motion the run started from: its gain margin, or None (and a warning) if the learned model says the loop
        is unstable."""
        try:
            return float(check_gains(self.config, self.law, model, self.primitive, *self.initial_weights(seed))
                         .gain_margin)
        except ConfigError as exc:
            log.warning("seed %d: with the learned model the PD loop is unstable: %s", seed, exc)
            return None

    def _save_cycle(self, rollout: FixedBaseRollout, cycle) -> SavedCycle:
        n_steps, desired = self.steps_per_cycle, rollout.desired
        return SavedCycle(index=cycle, t=(cycle * n_steps + np.arange(n_steps)) * self.dt, q=rollout.q_log.copy(),
                          v=rollout.v_log.copy(), q_desired=desired.q_des, v_desired=desired.v_des,
                          u_ff=desired.u_ff, u_fb=rollout.fb_log @ self._actuation_t, error=rollout.error,
                          q_d=desired.q_des[:, :, self.law.joints])

    def _target_error(self, rollout: FixedBaseRollout) -> np.ndarray:
        stabilizing = self.law.stabilizing
        if not stabilizing.any():
            return np.zeros(len(rollout.status.seeds))
        y_des = self.law.coordinates(rollout.desired.q_des)[:, :, stabilizing]
        return np.abs(y_des - self.law.target[stabilizing]).max(axis=(1, 2))
