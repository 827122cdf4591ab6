"""The fixed-base experiment: a robot bolted to the world (the paper's two-link arm, Sec. III-A, Figs. 3 and 4a).

Data flow of one cycle (period T, N control steps of dt), for all seeds at once:

1. the primitive generates ``q_d, qd_d, qdd_d`` (S, N, n_dof) and the sensitivities ``d(.)/dtheta``
   (per-cycle learning: the whole cycle at once; online: one step at a time with the weights of that moment);
2. ``u_ff = f(q_d, qd_d, qdd_d)`` by RNEA (:mod:`fel.feedforward`);
3. N control steps: ``u_fb`` from the measured state (:mod:`fel.feedback`), torque ``u_ff + B u_fb`` held over
   ``dt``, plant by RK4/ABA (:mod:`fel.experiment.plant`);
4. the learning error ``e = B (mask * u_fb)`` of the cycle goes to the learner (:mod:`fel.learner`); seeds whose
   cycle left the meaningful region are stopped (:mod:`fel.experiment.divergence`) and parked at their start state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.closed_loop import ClosedLoopModel, closed_loop_model, zero_order_hold
from fel.config import ExperimentConfig
from fel.experiment.base import ExperimentBase, SeedStatus
from fel.experiment.divergence import DivergenceCheck
from fel.experiment.plant import BatchPlant
from fel.experiment.result import SavedCycle
from fel.feedback import FeedbackLaw, build_feedback_law, initial_plant_state
from fel.feedforward import midpoint, primitive_step, torque_sensitivity
from fel.learner import CycleModel, CycleOutcome, Learner, StepSignal
from fel.primitive import PrimitiveState, Trajectory
from fel.validation import check_gains, check_roles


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
    plant: BatchPlant
    state: PrimitiveState  # the primitive at the next step (per cycle: at the cycle's start)
    q: np.ndarray | None = None  # (S, nv) plant state
    v: np.ndarray | None = None
    q0: np.ndarray | None = None  # where a diverged seed is parked
    v0: np.ndarray | None = None
    q_log: np.ndarray | None = None  # (S, N, nv) the state each step starts from
    v_log: np.ndarray | None = None
    fb_log: np.ndarray | None = None  # (S, N, n_roles) u_fb
    desired: DesiredCycle | None = None
    trajectory: Trajectory | None = None
    error: np.ndarray | None = None  # (S, N, nv) the closed cycle's learning error


class FixedBaseExperiment(ExperimentBase):
    """A fixed-base robot, its primitives, the control law and the learner (see the module docstring).

    Args:
        config: The validated experiment (no ``walker`` section).
    """

    def __init__(self, config: ExperimentConfig):
        super().__init__(config)
        self.law: FeedbackLaw = build_feedback_law(config, self.robot)
        self.primitive_names = self.law.names
        self.learn_dofs = np.array([i for i, j in enumerate(config.joints) if j.learn], dtype=int)
        self.divergence = DivergenceCheck(self.robot, self.law, config.run.max_angle_error)
        gain_q, gain_v = self.law.gains()
        self._gain_q_t, self._gain_v_t = np.ascontiguousarray(gain_q.T), np.ascontiguousarray(gain_v.T)
        self._actuation_t = np.ascontiguousarray(self.law.actuation.T)
        check_roles(config, self.robot)
        self.gain_report = check_gains(config, self.law, self.robot, self.primitive,
                                       *self.initial_weights(config.run.seed))
        self.loops = self.gain_report.loops

    def error_projection(self) -> np.ndarray:
        return self.law.error_projection()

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
        rollout = FixedBaseRollout(status=status, learner=learner, plant=BatchPlant(self.robot, n_seeds),
                                   state=self.primitive.settle(theta, g))
        rollout.q_log = np.zeros((n_seeds, n_steps, nv))
        rollout.v_log = np.zeros((n_seeds, n_steps, nv))
        rollout.fb_log = np.zeros((n_seeds, n_steps, len(self.law.names)))
        return rollout

    def _begin_cycle(self, rollout: FixedBaseRollout, theta, g, cycle) -> None:
        n_seeds, n_steps = len(rollout.status.seeds), self.steps_per_cycle
        if rollout.learner.online:
            nv, n_roles = self.robot.nv, len(self.law.names)
            rollout.desired = DesiredCycle(q_des=np.zeros((n_seeds, n_steps, nv)),
                                           v_des=np.zeros((n_seeds, n_steps, nv)),
                                           u_ff=np.zeros((n_seeds, n_steps, nv)),
                                           base=np.zeros((n_seeds, n_steps, n_roles)))
        else:
            rollout.trajectory = self.primitive.cycle(theta, g, rollout.state)
            rollout.desired = self._desired_cycle(rollout.trajectory, rollout.plant)
        offset = rollout.learner.feedforward_offset()
        if offset is not None:
            rollout.desired.u_ff += offset
        if rollout.q is None:
            rollout.q, rollout.v = initial_plant_state(self.law, rollout.state.q, rollout.state.qd, self.robot.nv)
            rollout.q0, rollout.v0 = rollout.q.copy(), rollout.v.copy()

    def _control_step(self, rollout: FixedBaseRollout, theta, g, cycle, k) -> StepSignal:
        desired, q, v = rollout.desired, rollout.q, rollout.v
        feed_step = self._online_step(rollout, k, theta, g) if rollout.learner.online else None
        rollout.q_log[:, k] = q
        rollout.v_log[:, k] = v
        u_fb = desired.base[:, k] - q @ self._gain_q_t - v @ self._gain_v_t
        rollout.fb_log[:, k] = u_fb
        rollout.plant.step(q, v, desired.u_ff[:, k] + u_fb @ self._actuation_t, self.dt, self.config.control.substeps)
        if feed_step is None:
            return StepSignal(q=q, q_desired=desired.q_des[:, k])
        learn_joints = self.law.joints[self.learn_dofs]
        return StepSignal(q=q, q_desired=desired.q_des[:, k],
                          error=((u_fb * self.law.error_mask) @ self._actuation_t)[:, None],
                          jacobian=lambda: self._torque_sensitivity(feed_step, learn_joints))

    def _end_cycle(self, rollout: FixedBaseRollout, cycle) -> CycleOutcome:
        law, status, desired = self.law, rollout.status, rollout.desired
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
        error[stopped] = 0.0
        rollout.error = error
        if not rollout.learner.online:
            rollout.state = rollout.trajectory.end
        learn_joints = law.joints[self.learn_dofs]
        feed, traj = desired.feed, rollout.trajectory
        if feed is None:  # online: no whole-cycle trajectory to linearize along
            return CycleOutcome(feedback=feedback, error=error, jacobian=lambda: None)
        return CycleOutcome(feedback=feedback, error=error,
                            jacobian=lambda: self._torque_sensitivity(feed, learn_joints),
                            closed_loop=lambda: self._closed_loop(rollout, torque, feed, traj, error),
                            target_residual=lambda: self._target_residual(desired.q_des, traj),
                            dq_dtheta=traj.dq_dtheta,
                            cycle_model=lambda: self._cycle_model(rollout, torque))

    def _shift_primitive(self, rollout: FixedBaseRollout, change: np.ndarray) -> None:
        """The periodic solution of Eq. 1 is linear in theta, and the state's sensitivities are those of the limit
        cycle at phase 0: adding them times the change puts the primitive on the new limit cycle, with no transient
        (a jump of ``q_d`` and ``qd_d`` at the boundary instead of a spike of ``qdd_d`` after it)."""
        state = rollout.state
        state.q = state.q + change @ state.dq_dtheta
        state.qd = state.qd + change @ state.dqd_dtheta

    def _linearize_cycle(self, rollout: FixedBaseRollout, torque: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The plant's hold intervals along the cycle just closed (:func:`fel.closed_loop.zero_order_hold` of the ABA
        derivatives at each step's start state and torque): ``(q, v, Phi, Gam)``, with ``q, v`` (S, N, nv) where it
        was linearized. Stopped seeds are linearized at their parking state (their models are discarded). Call it
        before the next cycle overwrites the logs: the learners do, in ``finish_cycle``."""
        active = rollout.status.active[:, None, None]
        q = np.where(active, rollout.q_log, rollout.q0[:, None])
        v = np.where(active, rollout.v_log, rollout.v0[:, None])
        derivatives = self.robot.forward_dynamics_derivatives(q, v, np.where(active, torque, 0.0))
        phi, gam = zero_order_hold(*derivatives, self.dt)
        return q, v, phi, gam

    def _cycle_model(self, rollout: FixedBaseRollout, torque: np.ndarray) -> CycleModel:
        """The closed cycle linearized about its measured motion (a model-inverse ILC's model, :mod:`fel.ilc`): the
        plant's hold intervals (:meth:`_linearize_cycle`) closed by ``u_fb = base - K (q, v)``, whose change ``-K dx``
        through the actuators and the error mask is the change of the learning error."""
        law, active = self.law, rollout.status.active[:, None]
        q, v, plant_a, plant_b = self._linearize_cycle(rollout, torque)
        gain = np.hstack(law.gains())  # K (n_roles, 2nv)
        transition = plant_a - plant_b @ (law.actuation @ gain)
        output = -law.actuation @ (law.error_mask[:, None] * gain)
        drift = np.concatenate([rollout.q - q[:, 0], rollout.v - v[:, 0]], axis=1) * active
        return CycleModel(transition=transition, input=plant_b, output=output, drift=drift)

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

    def _desired_cycle(self, traj: Trajectory, plant: BatchPlant) -> DesiredCycle:
        """Per-cycle updates: the whole cycle's desired trajectory, ``u_ff`` and feedback references at once."""
        feed = traj if self.config.control.feedforward == "sample" else midpoint(traj, self.dt)
        q_des, v_des, a_des = self._full_configuration(traj)
        q_ff, v_ff, a_ff = (q_des, v_des, a_des) if feed is traj else self._full_configuration(feed)
        return DesiredCycle(q_des=q_des, v_des=v_des, u_ff=plant.inverse_dynamics(q_ff, v_ff, a_ff),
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
        desired.u_ff[:, k] = rollout.plant.inverse_dynamics(*feed_point)[:, 0]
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
                     error: np.ndarray) -> ClosedLoopModel:
        """The periodic closed loop along the measured cycle (:mod:`fel.closed_loop`): ``G = de/dtheta``
        (S, N, nv, n_learn, n_basis) and the cycle's steady-state error."""
        law, nb = self.law, self.params.n_basis
        jac = self._torque_sensitivity(feed, law.joints[self.learn_dofs])  # (S, N, nv, n_learn, nb)
        n_seeds, n_steps, nv = jac.shape[:3]
        w = jac.reshape(n_seeds, n_steps, nv, -1)
        q, v, phi, gam = self._linearize_cycle(rollout, torque)
        gain_q, gain_v = law.gains()
        d = None
        tracking_learners = [i for i, dof in enumerate(self.learn_dofs) if law.tracking[dof]]
        if tracking_learners:  # the references of tracking roles move with their own weights
            d = np.zeros((n_steps, len(law.names), len(self.learn_dofs), nb))
            for i in tracking_learners:
                dof = self.learn_dofs[i]
                d[:, dof, i] = law.kp[dof] * traj.dq_dtheta + law.kd[dof] * traj.dqd_dtheta
            d = np.broadcast_to(d.reshape(n_steps, len(law.names), -1), (n_seeds,) + d.shape[:2] + (w.shape[-1],))
        x_start, x_end = np.hstack([q[:, 0], v[:, 0]]), np.hstack([rollout.q, rollout.v])  # parked if stopped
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

    def _torque_sensitivity(self, feed: tuple, learn_joints: np.ndarray) -> np.ndarray:
        """``J = df/dtheta`` (S, N, nv, n_learn, n_basis) where ``f`` was evaluated: ``feed = (q, v, a, traj)``."""
        q_des, v_des, a_des, traj = feed
        if self.config.learning.gradient == "mass_matrix":
            return torque_sensitivity(self.robot.mass_matrices(q_des), traj.dqdd_dtheta, learn_joints)
        dfdq, dfdv, mass = self.robot.inverse_dynamics_derivatives(q_des, v_des, a_des)
        return torque_sensitivity(mass, traj.dqdd_dtheta, learn_joints, dfdq, traj.dq_dtheta, dfdv,
                                  traj.dqd_dtheta)
