"""The fixed-base experiment's cycle, planned and linearized (:class:`~fel.experiment.fixed_base.FixedBaseExperiment`
is built on it): the state of a batch between control steps (:class:`FixedBaseRollout`), the desired motion of a
cycle (:class:`DesiredCycle`: per cycle at once, ``plan_cycle``, or one step at a time online) with ``u_ff`` by RNEA
(:mod:`fel.control.feedforward`), and the closed loop along the measured cycle that the second-order rules learn on
(``G = de/dtheta``, :mod:`fel.learning.closed_loop`; the model-inverse ILC's cycle model; the target residual).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.control.feedback import FeedbackLaw
from fel.control.feedforward import midpoint, primitive_step, torque_sensitivity
from fel.control.seed_models import SeedModels
from fel.experiment.base import ExperimentBase, SeedStatus
from fel.learning.closed_loop import ClosedLoopModel, closed_loop_model, zero_order_hold
from fel.learning.learner import CycleModel, Learner
from fel.learning.model import ModelLearner
from fel.model.robot import Robot
from fel.plant.world import World
from fel.primitive.rhythmic import PrimitiveState, Trajectory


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


class FixedBaseCycle(ExperimentBase):
    """The planning of a fixed-base cycle and its linearization along the measured motion: the part of
    :class:`~fel.experiment.fixed_base.FixedBaseExperiment` that maps weights to a desired motion and a measured cycle
    to a linear model (see the module docstring). Its feedback law ``law`` is the experiment's."""

    law: FeedbackLaw

    # ---------------------------------------------------------------- the desired trajectory

    def plan_cycle(self, state: PrimitiveState, theta, g, dynamics: Robot | SeedModels | None = None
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

    # ---------------------------------------------------------------- the closed loop along the measured cycle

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
