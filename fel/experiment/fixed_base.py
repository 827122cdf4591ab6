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
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import numpy as np

from fel.check.periodic import check_gains_periodic
from fel.check.roles import check_roles
from fel.check.validation import check_gains
from fel.config.core import ExperimentConfig
from fel.control.feedback import FeedbackLaw, build_feedback_law, initial_plant_state
from fel.control.feedforward import midpoint, primitive_step, torque_sensitivity
from fel.control.seed_models import SeedModels
from fel.errors import ConfigError
from fel.experiment.base import ExperimentBase, SeedStatus
from fel.experiment.divergence import DivergenceCheck
from fel.experiment.result import Extras, SavedCycle
from fel.learning.closed_loop import ClosedLoopModel, closed_loop_model, zero_order_hold
from fel.learning.learner import CycleModel, CycleOutcome, Learner, StepSignal
from fel.learning.model import ModelLearner, learned_bodies
from fel.model.robot import Robot
from fel.plant.world import World, build_world, check_changes, check_plant
from fel.primitive.rhythmic import PrimitiveState, Trajectory

log = logging.getLogger(__name__)


@dataclass
class DesiredCycle:
    """A cycle's desired motion as the plant sees it: ``q_des``, ``v_des`` (S, N, nv) full configurations,
    ``u_ff`` (S, N, nv) [N m], ``base`` (S, N, n_roles) the part of ``u_fb`` known in advance, and where ``f`` was
    evaluated (``feed``: q, v, a (S, N, nv) and the primitive's trajectory there), for ``J = df/dtheta``."""

    q_des: np.ndarray
    v_des: np.ndarray
    u_ff: np.ndarray
    base: np.ndarray
    feed: tuple | None = None


@dataclass
class FixedBaseRollout:
    """The state of a batch between control steps."""

    status: SeedStatus
    learner: Learner
    world: World
    dynamics: Robot | SeedModels  # the controller's model: the shared robot, or one per seed when the model learns
    state: PrimitiveState  # the primitive at the next step (per cycle: at the cycle's start)
    q: np.ndarray | None = None  # (S, nv) the measured state after the last step
    v: np.ndarray | None = None
    q0: np.ndarray | None = None  # where a diverged seed is parked
    v0: np.ndarray | None = None
    q_log: np.ndarray | None = None  # (S, N, nv) the state each step starts from
    v_log: np.ndarray | None = None
    fb_log: np.ndarray | None = None  # (S, N, n_roles) u_fb
    desired: DesiredCycle | None = None
    trajectory: Trajectory | None = None
    error: np.ndarray | None = None  # (S, N, nv) the closed cycle's learning error
    model_learner: ModelLearner | None = None  # learning.model.learn
    planned: tuple[Trajectory, DesiredCycle] | None = None  # the next cycle's, computed ahead (fel.Controller)


class FixedBaseExperiment(ExperimentBase):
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
        self.divergence = DivergenceCheck(self.robot, self.law, config.run.max_angle_error)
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

    def _start(self, theta, g, status: SeedStatus, learner: Learner, cycles) -> FixedBaseRollout:
        n_seeds, nv, n_steps = len(status.seeds), self.robot.nv, self.steps_per_cycle
        check_changes(self.config, cycles)
        model = self.config.learning.model
        seed_models = SeedModels(self.robot, n_seeds) if model.learn else None
        rollout = FixedBaseRollout(status=status, learner=learner, dynamics=seed_models or self.robot,
                                   world=self._world(status.seeds, cycles),
                                   state=self.primitive.settle(theta, g))
        if seed_models is not None:
            bodies = learned_bodies(model, self.robot, self.config.source)
            rollout.model_learner = ModelLearner(model, seed_models, bodies, self.dt, cycles)
        rollout.q_log = np.zeros((n_seeds, n_steps, nv))
        rollout.v_log = np.zeros((n_seeds, n_steps, nv))
        rollout.fb_log = np.zeros((n_seeds, n_steps, len(self.law.names)))
        return rollout

    def _world(self, seeds: list[int], cycles: int) -> World:
        """The world the batch acts on, as ``plant:`` describes it (checked first); :class:`fel.Controller` gives
        the world of a real robot instead (:mod:`fel.controller`). The plant was checked when the experiment was
        built (:func:`fel.plant.world.check_plant`)."""
        return build_world(self.config, self.robot, seeds)

    def _begin_cycle(self, rollout: FixedBaseRollout, theta, g, cycle) -> None:
        n_seeds, n_steps = len(rollout.status.seeds), self.steps_per_cycle
        if rollout.learner.online:
            nv, n_roles = self.robot.nv, len(self.law.names)
            rollout.desired = DesiredCycle(q_des=np.zeros((n_seeds, n_steps, nv)),
                                           v_des=np.zeros((n_seeds, n_steps, nv)),
                                           u_ff=np.zeros((n_seeds, n_steps, nv)),
                                           base=np.zeros((n_seeds, n_steps, n_roles)))
        else:
            planned, rollout.planned = rollout.planned, None
            rollout.trajectory, rollout.desired = planned or self._plan_cycle(rollout.state, theta, g, rollout.dynamics)
        offset = rollout.learner.feedforward_offset()
        if offset is not None:
            rollout.desired.u_ff += offset
        if rollout.q0 is None:
            rollout.q0, rollout.v0 = initial_plant_state(self.law, rollout.state.q, rollout.state.qd, self.robot.nv)
            rollout.world.reset(rollout.q0, rollout.v0)
        rollout.world.begin_cycle(cycle, n_steps)

    def _control_step(self, rollout: FixedBaseRollout, theta, g, cycle, k) -> StepSignal:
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

    def _end_cycle(self, rollout: FixedBaseRollout, cycle) -> CycleOutcome:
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

    def _shift_primitive(self, rollout: FixedBaseRollout, change: np.ndarray) -> None:
        """The periodic solution of Eq. 1 is linear in theta, and the state's sensitivities are those of the limit
        cycle at phase 0: adding them times the change puts the primitive on the new limit cycle, with no transient
        (a jump of ``q_d`` and ``qd_d`` at the boundary instead of a spike of ``qdd_d`` after it)."""
        state = rollout.state
        state.q = state.q + change @ state.dq_dtheta
        state.qd = state.qd + change @ state.dqd_dtheta

    def _linearize_cycle(self, rollout: FixedBaseRollout, torque: np.ndarray, seeds: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The model's hold intervals along the cycle just measured (``zero_order_hold``, fel.learning.closed_loop,
        on the model's ABA derivatives at each step's measured start state and torque): ``(q, v, Phi, Gam)``, with
        ``q, v`` (S', N, nv) where it was linearized, for the seeds at the batch positions ``seeds`` (S',), or all.
        Stopped seeds are linearized at their parking state (their models are discarded). Call it before the next
        cycle overwrites the logs: the learners do, in ``finish_cycle``."""
        pick = slice(None) if seeds is None else seeds
        active = rollout.status.active[pick, None, None]
        q = np.where(active, rollout.q_log[pick], rollout.q0[pick, None])
        v = np.where(active, rollout.v_log[pick], rollout.v0[pick, None])
        dynamics = rollout.dynamics if seeds is None else _seed_subset(rollout.dynamics, seeds)
        derivatives = dynamics.forward_dynamics_derivatives(q, v, np.where(active, torque[pick], 0.0))
        phi, gam = zero_order_hold(*derivatives, self.dt)
        return q, v, phi, gam

    @staticmethod
    def _state_drift(rollout: FixedBaseRollout) -> np.ndarray:
        """``x_N - x_0`` (S, 2 nv) of the cycle just measured; 0 for a stopped seed."""
        drift = np.concatenate([rollout.q - rollout.q_log[:, 0], rollout.v - rollout.v_log[:, 0]], axis=1)
        return np.where(rollout.status.active[:, None], drift, 0.0)

    def _cycle_model(self, rollout: FixedBaseRollout, torque: np.ndarray) -> CycleModel:
        """The closed cycle linearized about its measured motion (a model-inverse ILC's model, :mod:`fel.learning.ilc`):
        the
        plant's hold intervals (:meth:`_linearize_cycle`) closed by ``u_fb = base - K (q, v)``, whose change ``-K dx``
        through the actuators and the error mask is the change of the learning error."""
        law, active = self.law, rollout.status.active[:, None]
        q, v, plant_a, plant_b = self._linearize_cycle(rollout, torque)
        gain = np.hstack(law.gains())  # K (n_roles, 2nv)
        transition = plant_a - plant_b @ (law.actuation @ gain)
        output = -law.actuation @ (law.error_mask[:, None] * gain)
        drift = np.concatenate([rollout.q - q[:, 0], rollout.v - v[:, 0]], axis=1) * active
        return CycleModel(transition=transition, input=plant_b, output=output, drift=drift)

    def _learn_model(self, rollout: FixedBaseRollout, cycle: int) -> None:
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

    # ---------------------------------------------------------------- the desired trajectory

    def _plan_cycle(self, state: PrimitiveState, theta, g, dynamics: Robot | SeedModels | None = None
                    ) -> tuple[Trajectory, DesiredCycle]:
        """Per-cycle updates: the primitive's cycle from ``state`` with weights ``theta`` and its desired motion,
        ``u_ff`` from ``dynamics`` (the controller's model; default the experiment's robot)."""
        trajectory = self.primitive.cycle(theta, g, state)
        return trajectory, self._desired_cycle(dynamics if dynamics is not None else self.robot, trajectory)

    def _desired_cycle(self, dynamics: Robot | SeedModels, traj: Trajectory) -> DesiredCycle:
        """Per-cycle updates: the whole cycle's desired trajectory, ``u_ff`` and feedback references at once."""
        feed = traj if self.config.control.feedforward == "sample" else midpoint(traj, self.dt)
        q_des, v_des, a_des = self._full_configuration(traj)
        q_ff, v_ff, a_ff = (q_des, v_des, a_des) if feed is traj else self._full_configuration(feed)
        return DesiredCycle(q_des=q_des, v_des=v_des, u_ff=dynamics.inverse_dynamics_batch(q_ff, v_ff, a_ff),
                            base=self.law.feedback_base(traj.q, traj.qd), feed=(q_ff, v_ff, a_ff, feed))

    def _online_step(self, rollout: FixedBaseRollout, k: int, theta, g) -> tuple:
        """Fill step ``k`` of an online cycle from the primitive's current state and weights and move the primitive
        one step on (the weights held over this step); returns where ``f`` was evaluated, for ``J``."""
        state, desired = rollout.state, rollout.desired
        at_midpoint = self.config.control.feedforward == "midpoint"
        here, feed = primitive_step(self.primitive, theta, g, state, k, at_midpoint, self.dt)
        sample_point = self._full_configuration(here)
        feed_point = self._full_configuration(feed) if at_midpoint else sample_point
        desired.q_des[:, k] = sample_point[0][:, 0]
        desired.v_des[:, k] = sample_point[1][:, 0]
        desired.u_ff[:, k] = rollout.dynamics.inverse_dynamics_batch(*feed_point)[:, 0]
        desired.base[:, k] = self.law.feedback_base(state.q[:, None], state.qd[:, None])[:, 0]
        rollout.state = here.end
        return (*feed_point, feed)

    def _full_configuration(self, traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The primitive's ``(q_d, qd_d, qdd_d)`` put into full (S, N, nv) joint vectors."""
        joints = self.law.joints
        shape = traj.q.shape[:2] + (self.robot.nv,)
        full = [np.zeros(shape) for _ in range(3)]
        for array, part in zip(full, (traj.q, traj.qd, traj.qdd)):
            array[:, :, joints] = part
        return full[0], full[1], full[2]

    def _closed_loop(self, rollout: FixedBaseRollout, torque: np.ndarray, feed: tuple, traj: Trajectory,
                     error: np.ndarray, seeds: np.ndarray | None = None) -> ClosedLoopModel:
        """The periodic closed loop along the measured cycle (:mod:`fel.learning.closed_loop`): ``G = de/dtheta``
        (S', N, nv, n_learn, n_basis) and the cycle's steady-state error, for the seeds at the batch positions
        ``seeds`` (S',) or all (a learner whose converged seeds rest asks only for the others)."""
        law, nb = self.law, self.params.n_basis
        dynamics = rollout.dynamics
        if seeds is not None:
            dynamics = _seed_subset(dynamics, seeds)
            feed = (feed[0][seeds], feed[1][seeds], feed[2][seeds], feed[3])
            error = error[seeds]
        jac = self._torque_sensitivity(dynamics, feed, law.joints[self.learn_dofs])  # (S', N, nv, n_learn, nb)
        n_seeds, n_steps, nv = jac.shape[:3]
        w = jac.reshape(n_seeds, n_steps, nv, -1)
        q, v, phi, gam = self._linearize_cycle(rollout, torque, seeds)
        gain_q, gain_v = law.gains()
        d = None
        tracking_learners = [i for i, dof in enumerate(self.learn_dofs) if law.tracking[dof]]
        if tracking_learners:  # the references of tracking roles move with their own weights
            d = np.zeros((n_steps, len(law.names), len(self.learn_dofs), nb))
            for i in tracking_learners:
                dof = self.learn_dofs[i]
                d[:, dof, i] = law.kp[dof] * traj.dq_dtheta + law.kd[dof] * traj.dqd_dtheta
            d = np.broadcast_to(d.reshape(n_steps, len(law.names), -1), (n_seeds,) + d.shape[:2] + (w.shape[-1],))
        pick = slice(None) if seeds is None else seeds
        x_start = np.hstack([q[:, 0], v[:, 0]])
        x_end = np.hstack([rollout.q[pick], rollout.v[pick]])  # parked if stopped
        model = closed_loop_model(phi, gam, np.hstack([gain_q, gain_v]), law.actuation, law.error_mask, w, d, error,
                                  x_start, x_end)
        model.sensitivity = model.sensitivity.reshape(jac.shape)
        return model

    def _target_residual(self, q_des: np.ndarray, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
        """The stabilized coordinates of the forward trajectory against their targets, ``r = y_d - y*``
        (S, N * n_stab) [rad], and ``dr/dtheta`` (S, N * n_stab, n_learn, n_basis)."""
        law = self.law
        stab = np.flatnonzero(law.stabilizing)
        y_d = law.coordinates(q_des)[:, :, stab]  # (S, N, n_stab)
        residual = y_d - law.target[stab]
        selection = law.selection[np.ix_(stab, law.joints[self.learn_dofs])]  # (n_stab, n_learn)
        jac = selection[None, :, :, None] * traj.dq_dtheta[:, None, None, :]  # (N, n_stab, n_learn, nb)
        n_seeds = q_des.shape[0]
        return (residual.reshape(n_seeds, -1),
                np.broadcast_to(jac.reshape((1, -1) + jac.shape[2:]), (n_seeds,) + (jac.shape[0] * jac.shape[1],)
                                + jac.shape[2:]))

    def _torque_sensitivity(self, dynamics: Robot | SeedModels, feed: tuple, learn_joints: np.ndarray) -> np.ndarray:
        """``J = df/dtheta`` (S, N, nv, n_learn, n_basis) where ``f`` was evaluated: ``feed = (q, v, a, traj)``."""
        q_des, v_des, a_des, traj = feed
        if self.config.learning.gradient == "mass_matrix":
            return torque_sensitivity(dynamics.mass_matrices(q_des), traj.dqdd_dtheta, learn_joints)
        dfdq, dfdv, mass = dynamics.inverse_dynamics_derivatives(q_des, v_des, a_des)
        return torque_sensitivity(mass, traj.dqdd_dtheta, learn_joints, dfdq, traj.dq_dtheta, dfdv,
                                  traj.dqd_dtheta)


def _seed_subset(dynamics: Robot | SeedModels, seeds: np.ndarray) -> Robot | SeedModels:
    """The controller's model for the seeds at the batch positions ``seeds``: the shared robot, or their own."""
    return dynamics if isinstance(dynamics, Robot) else dynamics.subset(seeds)
