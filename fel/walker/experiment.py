"""Feedback error learning on a walker: the planar biped with a torso (paper Sec. III-B, Figs. 4b and 6).

Data flow of one control step k (dt = 1 / control.rate_hz), for every seed still walking:

1. gait clock: the stance leg is ``first_stance`` in the first half of each walk cycle and the other leg in the
   second; at each half-cycle boundary the plant switches legs (:mod:`fel.walker.plant`);
2. the primitives (one per leg, one for the torso; advanced one control step at a time) give the desired absolute angles
   ``th_d``, relabeled into roles (stance, swing, torso);
3. feedback ``u_fb`` (3,) [N m] on the absolute angles (Eq. 3): tracking for the legs, stabilizing for the torso
   (target angle, desired rate 0);
4. feedforward ``u_ff = f(th_d, thd_d, thdd_d)`` (3,) [N m]: the pinned walker's inverse dynamics in the same
   absolute angles (:mod:`fel.walker.pinned`), with the torso at the primitive's forward trajectory;
5. actuators ``u_act = T (u_ff + u_fb)`` with the config's explicit matrix T (``walker.actuators``); the robot
   receives the generalized force ``B_q u_act``, which puts ``B_theta T u`` on the angles. With a stance-ankle
   actuator ``B_theta T = I`` (every torque is delivered); with the hips alone it cannot be (docs/biped.md, section 1);
6. the plant moves by RK4 with the stance foot pinned; the ground force is recorded;
7. learning (Eq. 10, the cost of Eq. 5 over all three feedbacks, :mod:`fel.learning.learner`): with
   ``J_k = df/dtheta_torso`` and ``e_k = mask * u_fb``, ``theta_torso += alpha J_k^T e_k`` at every control step
   (``learning.update: online``) or summed over the cycle at its end (``per_cycle``).

A fall (hip too low, torso too far from the vertical, the dynamics failing) or a contact failure
(``walker.contact.friction``, :mod:`fel.walker.ground`: ``slipped``, ``lifted off``) ends that seed's run; it is
recorded (``fell``, ``fall_reason``, ``contact_failure``, their times and forces), never raised.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fel.config.core import ExperimentConfig
from fel.config.walker import ACTUATORS, WalkerConfig, check_walker_joints
from fel.control.feedforward import primitive_step
from fel.errors import ConfigError
from fel.experiment.base import ExperimentBase, SeedStatus
from fel.experiment.result import Extras, SavedCycle
from fel.learning.learner import CycleOutcome, Learner, StepSignal
from fel.primitive.rhythmic import PrimitiveState
from fel.walker.cone import ConeLimiter
from fel.walker.cycle_model import cycle_drift, measured_cycle, walker_closed_loop
from fel.walker.feedback import PDFeedback, WalkerFeedback
from fel.walker.feedforward import walker_feedforward
from fel.walker.ground import (
    ContactFailure,
    ContactFailures,
    contact_failures,
    coulomb_check,
    fall_reason,
    falls,
    slope_at,
    with_push,
)
from fel.walker.lqr import HIP_ANGLES, PeriodicLQR, closed_loop_step
from fel.walker.orbit import LegMotion, Orbit, zero_dynamics_orbit
from fel.walker.pinned import PinnedStance
from fel.walker.pinned_batch import PinnedBatches
from fel.walker.plant import WalkerPlant, world_model
from fel.walker.replan import PlanSetting, SlopePlanner
from fel.walker.stats import StepStats
from fel.walker.summary import quiet, walker_extras

TORSO = 2  # index of the torso among the angles (stance, swing, torso) and among the primitive DoFs
LOGS = (("q", "nv"), ("v", "nv"), ("q_desired", "nv"), ("v_desired", "nv"), ("u_ff", "nv"), ("u_fb", "nv"),
        ("error", "nv"), ("angles", 3), ("angles_desired", 3), ("feedback_angles", 3), ("feedforward_angles", 3),
        ("actuator_torque", "n_act"), ("contact_force", 2), ("normal", None), ("friction", None), ("q_d", 3))
log = logging.getLogger(__name__)

SAVED_EXTRAS = ("angles", "angles_desired", "feedback_angles", "feedforward_angles", "actuator_torque",
                "contact_force")


@dataclass
class WalkerRollout:
    """The state of a batch of walkers between control steps (S seeds, N steps per cycle)."""

    status: SeedStatus
    pstate: PrimitiveState  # the primitives at the next step: (S, 3) first-stance leg, other leg, torso
    q: np.ndarray  # (S, nv) plant state
    v: np.ndarray
    foot: np.ndarray  # (S, 2) pinned stance foot (x, z) [m]
    stats: StepStats
    logs: dict[str, np.ndarray]  # (S, N, ...) this cycle, NaN where a seed had fallen
    stance_log: np.ndarray  # (S, N) index of the stance foot into contact_frames
    jac_log: np.ndarray  # (S, N, 3, 1, n_basis) J_k on the angles
    error_log: np.ndarray  # (S, N, 3) e_k on the angles
    min_normal_cycle: np.ndarray  # (S, cycles) [N]; max_friction_cycle likewise, the ratio |f_t| / f_n
    max_friction_cycle: np.ndarray
    max_actuator: np.ndarray  # (S, n_act) [N m]; fell_time (S,) [s], NaN if standing
    fell_time: np.ndarray
    u_ff: np.ndarray  # (S, 3) the last u_ff of each seed [N m]
    d_ff: np.ndarray  # (3, S, 3) df/dth_ddot, df/dth, df/dth_dot of the torso column
    failures: ContactFailures  # the seeds whose stance foot slipped or lifted off
    state_sensitivity: np.ndarray | None = None  # (S, 6, n_basis) dx/dtheta through the LQR loop (closed_loop)
    extra_saved: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    middle: np.ndarray | None = None  # (S, 6) the state before the mid-cycle switch, in the first step's roles
    dq_log: np.ndarray | None = None  # (N, n_basis) the primitive's dq_d/dtheta at each step


class WalkerExperiment(ExperimentBase):
    """A walker config (with a ``walker`` section), built: robot, pinned-stance model, plant, primitives, feedback,
    actuation and learner."""

    def __init__(self, config: ExperimentConfig, shared: Any = None):
        super().__init__(config)
        self._shared = shared  # shared_state() of an experiment of the same config: its orbit and LQR
        walker: WalkerConfig = config.walker
        self.walker = walker
        source, robot = config.source, self.robot
        base = tuple(robot.joint_index(name, f"walker.base.{axis}", source)
                     for axis, name in (("x", walker.base_x), ("z", walker.base_z), ("pitch", walker.base_pitch)))
        hips = {leg: robot.joint_index(cfg.hip, f"walker.legs.{leg}.hip", source) for leg, cfg in walker.legs.items()}
        for leg, cfg in walker.legs.items():
            robot.frame_id(cfg.foot, f"walker.legs.{leg}.foot", source)
        if len(set(base) | set(hips.values())) != robot.nv:
            raise ConfigError(source, "walker", f"the base joints {base} and hips {hips} must be all {robot.nv} "
                                                f"joints of {robot.urdf.name} ({', '.join(robot.joint_names)})",
                              "name each joint once: three base joints and one hip per leg")
        self.legs = tuple(walker.legs)  # (left, right): index 0 / 1 in stance_foot
        self.feet = {leg: cfg.foot for leg, cfg in walker.legs.items()}
        self.contact_frames = tuple(self.feet[leg] for leg in self.legs)  # indexed by rollouts' stance_foot
        first = walker.first_stance
        self.primitive_names = (f"{first}_leg", f"{'right' if first == 'left' else 'left'}_leg", "torso")
        self._base, self._hips = (base[0], base[1], base[2]), hips
        self.pinned = self._make_pinned(robot.model)
        self.pinned_batches = PinnedBatches(self.pinned)  # the feedforward of all standing seeds in single calls
        # the model's plant (orbit, LQR) and the world's, which may differ (plant.urdf, mass_scale, payload)
        self.model_plant = self._make_plant(robot.model, self.pinned)
        world = world_model(config, robot)
        self.plant = (self.model_plant if world is robot.model
                      else self._make_plant(world, self._make_pinned(world)))
        self.base_z, self.base_pitch = base[1], base[2]

        check_walker_joints(config)
        joints = config.joints
        self.tracking = np.array([j.role == "track" for j in joints])
        self.target = joints[TORSO].target.angle
        self._gains = (np.array([j.kp for j in joints]), np.array([j.kd for j in joints]))  # of the roles
        self.stabilizer: WalkerFeedback = PDFeedback(self._gains[0], self._gains[1], self.tracking, self.target)
        self.error_mask = (np.ones(3) if config.learning.error == "all" else (~self.tracking).astype(float))
        if self.primitive.steps % 2:
            raise ConfigError(source, "primitive.period", f"a walk cycle of {self.primitive.steps} control steps "
                                                          "cannot be split into two steps of whole control periods",
                              "choose period * control.rate_hz even")
        self.learn_dofs = np.array([TORSO])
        self._build_actuation()
        self.per_cycle_model = config.learning.step.rule == "gauss_newton" and config.learning.update == "per_cycle"
        if self.per_cycle_model and (walker.stabilizer.kind != "pd" or not self.exact_actuation
                                     or walker.stabilizer.identify_slope is not None
                                     or walker.stabilizer.friction_limit is not None):
            raise ConfigError(source, "learning.update", "the per-cycle gauss_newton rule's cycle model (fel/walker/"
                              "cycle_model.py) is that of the PD stabilizer, unscaled, with every torque delivered "
                              "(B_theta T = I) on a known ground", "use learning.update: online (its damped Newton "
                              "step; eta 0.25 as the biped had), or step.rule: normalized")
        self.orbit: Orbit | None = None
        self.lqr: PeriodicLQR | None = None
        self.planner: SlopePlanner | None = None
        self.cone = None if walker.stabilizer.friction_limit is None else ConeLimiter(walker.stabilizer.friction_limit)
        if walker.stabilizer.kind == "lqr":
            self._build_lqr()
        elif walker.torso_acceleration != "primitive":
            raise ConfigError(source, "walker.torso_acceleration", "the zero-dynamics feedforward is the hip-only "
                                                                   "walker's (its 1^T f = 0 is the hips' constraint)",
                              "remove the key, or use 'stabilizer: {kind: lqr}'")
        if walker.torso_acceleration == "zero_dynamics" and config.learning.gradient != "full":
            raise ConfigError(source, "learning.gradient", "the zero-dynamics feedforward's Jacobian is through the "
                                                           "torso's angle and rate only", "use 'gradient: full'")

    def _build_lqr(self) -> None:
        """The zero-dynamics orbit of the leg primitives' gait and the periodic LQR about it (the hips only)."""
        source, cfg = self.config.source, self.walker.stabilizer
        hips = np.array([[float(name == "stance_hip"), float(name == "swing_hip")] for name in self.actuator_names])
        self._hip_order = hips  # (n_act, 2): actuator i is hip j
        if set(self.actuator_names) != {"stance_hip", "swing_hip"} or not np.allclose(self.mapping @ HIP_ANGLES, hips):
            raise ConfigError(source, "walker.actuators", "the lqr stabilizer drives the two hips: it needs the "
                                                          "actuators stance_hip and swing_hip with T B_theta = I",
                              "declare 'stance_hip: [0, -1, -1]' and 'swing_hip: [0, 1, 0]' only")
        theta, g = self.initial_weights(self.config.run.seed)
        self._orbit_legs = theta[:2].copy()
        start = self.primitive.settle(theta[None], g[None])
        legs = self.primitive.cycle(theta[None], g[None], start).q[0, :, :2]
        if self._shared is not None and np.array_equal(self._shared[0], legs):  # found once per run, not per worker
            self.lqr = self._shared[1]
            self.orbit = self.lqr.orbit
        else:
            self.orbit = zero_dynamics_orbit(self.pinned, self.model_plant, LegMotion(legs, self.period),
                                             self.walker.first_stance, self.primitive.steps)
            self.lqr = PeriodicLQR(self.pinned, self.model_plant, self.orbit, np.array(cfg.q), cfg.r,
                                   self.config.control.substeps)
        self._shared = (legs, self.lqr)
        self.stabilizer = self.lqr
        if cfg.identify_slope is not None:  # per-seed plans, re-planned for the slope the walker finds
            setting = PlanSetting(self.robot.model, self._make_pinned, self._make_plant, LegMotion(legs, self.period),
                                  self.walker.first_stance, self.primitive.steps, np.array(cfg.q), cfg.r,
                                  self.config.control.substeps)
            self.stabilizer = self.planner = SlopePlanner(setting, self.pinned, self.model_plant, self.orbit, self.lqr,
                                                          cfg.identify_slope, self.dt)
        log.info("zero-dynamics orbit: torso %.4f .. %.4f rad, closed-loop monodromy radius %.3g (open loop %.3g)",
                 self.orbit.th[:, TORSO].min(), self.orbit.th[:, TORSO].max(), self.lqr.spectral_radius,
                 self.lqr.open_loop_radius)

    def torso_reference(self, k: int) -> float | np.ndarray:
        """The torso's reference at step k [rad]: the orbit's (lqr; each seed's plan's (S,) with identify_slope) or
        the target angle (pd)."""
        if self.planner is not None:
            return self.planner.torso_reference(k)
        return self.target if self.orbit is None else float(self.orbit.th[k, TORSO])

    def _build_actuation(self) -> None:
        """T (n_act, 3) from the config; B_theta (3, n_act) what each actuator puts on the angles."""
        walker = self.walker
        self.actuator_names = walker.actuators
        self.mapping = np.array(walker.mapping, dtype=float)
        self.actuator_angles = np.array([ACTUATORS[name] for name in walker.actuators]).T
        self.delivered = self.actuator_angles @ self.mapping  # B_theta T (3, 3)
        self.exact_actuation = bool(np.allclose(self.delivered, np.eye(3), atol=1e-12))
        self._actuator_forces = {leg: self.pinned.actuator_directions(leg, walker.actuators) for leg in self.legs}
        if not self.exact_actuation:
            log.info("the actuators deliver B_theta T = %s on the angles (stance, swing, torso), not the identity",
                     np.round(self.delivered, 6).tolist())

    def _make_pinned(self, model) -> PinnedStance:  # on the controller's model, the world's, or a re-plan's
        return PinnedStance(model, self._base, self._hips, self.feet)

    def _make_plant(self, model, pinned: PinnedStance) -> WalkerPlant:
        return WalkerPlant(model, pinned, self.feet, self.walker.solver, self.walker.impact)

    def shared_state(self) -> Any:
        """The leg gait's samples and the LQR (with its orbit) found for them, for the workers of a run."""
        return self._shared if self.lqr is not None else None

    def stance_leg(self, k: int) -> str:
        """The stance leg at step k of a cycle (the gait clock)."""
        first = self.walker.first_stance
        return first if k < self.primitive.steps // 2 else self.pinned.other(first)

    def error_projection(self) -> np.ndarray:
        return np.diag(self.error_mask)

    def target_stiffness(self) -> np.ndarray:
        return np.array([self.config.joints[TORSO].kp])

    def _target_residual(self, torso: np.ndarray, dq_dtheta: np.ndarray, k: int
                         ) -> tuple[np.ndarray, np.ndarray]:
        """The torso's forward trajectory against its reference at step k, ``r`` (S, 1) [rad], and ``dr/dtheta``
        (S, 1, 1, n_basis)."""
        residual = (torso - self.torso_reference(k))[:, None]
        return residual, np.broadcast_to(dq_dtheta, (len(torso), 1, 1, len(dq_dtheta)))

    def forward_trajectory(self, saved: SavedCycle, seed_index: int) -> tuple[np.ndarray, np.ndarray, str]:
        """For Fig. 6: the torso's forward trajectory (its primitive) and its actual absolute angle [rad]."""
        pitch = self.base_pitch
        return saved.q_desired[seed_index, :, pitch], saved.q[seed_index, :, pitch], "torso angle"

    # ---------------------------------------------------------------- the cycle

    def _start(self, theta, g, status: SeedStatus, learner: Learner, cycles) -> WalkerRollout:
        n_seeds, nv, n_steps = len(status.seeds), self.robot.nv, self.primitive.steps
        for per_seed in (self.planner, self.cone):
            if per_seed is not None:
                per_seed.start(n_seeds)
        pstate = self.primitive.settle(theta, g)
        q, v = np.zeros((n_seeds, nv)), np.zeros((n_seeds, nv))
        foot = np.zeros((n_seeds, 2))
        if self.orbit is not None and not np.allclose(theta[:, :2], self._orbit_legs[None], rtol=0, atol=1e-12):
            raise ConfigError(self.config.source, "joints", "the lqr stabilizer's orbit is that of one leg gait; "
                                                            "these seeds' leg primitives differ",
                              "give the legs an 'imitate' init (the same for every seed)")
        for s in range(n_seeds):
            angles = np.array([pstate.q[s, 0], pstate.q[s, 1], self.target])
            rates = np.array([pstate.qd[s, 0], pstate.qd[s, 1], 0.0])
            if self.orbit is not None:  # the walker starts on its orbit (the torso moving at 2.4 rad/s)
                angles, rates = self.orbit.th[0], self.orbit.th_dot[0]
            state = self.pinned.state(angles, rates, np.zeros(3), self.walker.first_stance, foot[s])
            q[s], v[s] = state.q, state.v
        sizes = {"nv": (nv,), "n_act": (len(self.actuator_names),), None: (), 2: (2,), 3: (3,)}
        logs = {name: np.full((n_seeds, n_steps) + sizes[size], np.nan) for name, size in LOGS}
        return WalkerRollout(
            status=status, pstate=pstate, q=q, v=v, foot=foot, stats=StepStats(n_seeds, foot), logs=logs,
            stance_log=np.zeros((n_seeds, n_steps), dtype=np.int8),
            jac_log=np.zeros((n_seeds, n_steps, 3, 1, self.params.n_basis)), error_log=np.zeros((n_seeds, n_steps, 3)),
            min_normal_cycle=np.full((n_seeds, cycles), np.nan), max_friction_cycle=np.full((n_seeds, cycles), np.nan),
            max_actuator=np.zeros((n_seeds, len(self.actuator_names))), fell_time=np.full(n_seeds, np.nan),
            u_ff=np.zeros((n_seeds, 3)), d_ff=np.zeros((3, n_seeds, 3)), failures=ContactFailures(n_seeds),
            state_sensitivity=np.zeros((n_seeds, 6, self.params.n_basis)) if self.orbit is not None else None,
            middle=np.zeros((n_seeds, 6)), dq_log=np.zeros((n_steps, self.params.n_basis)))

    def _begin_cycle(self, rollout: WalkerRollout, theta, g, cycle) -> None:
        for log_array in rollout.logs.values():
            log_array.fill(np.nan)
        rollout.jac_log.fill(0.0)
        rollout.error_log.fill(0.0)

    def _control_step(self, rollout: WalkerRollout, theta, g, cycle, k) -> StepSignal:
        pinned, status, logs = self.pinned, rollout.status, rollout.logs
        self._ground(cycle, k)
        active, q, v = status.active, rollout.q, rollout.v
        stance = self.stance_leg(k)
        if k in (0, self.primitive.steps // 2) and (cycle, k) != (0, 0):
            self._switch(rollout, stance)
        # desired angles (the primitives one step at a time), relabeled into (stance, swing, torso)
        pstate = rollout.pstate
        at_midpoint = self.config.control.feedforward == "midpoint"
        here, feed = primitive_step(self.primitive, theta, g, pstate, k, at_midpoint, self.dt)
        order = [0, 1, 2] if stance == self.walker.first_stance else [1, 0, 2]
        des, des_d = pstate.q[:, order], pstate.qd[:, order]
        # feedback on the measured absolute angles; feedforward and its sensitivity to the torso weights
        angle_map = pinned.angle_map(stance)
        th, th_d = q @ angle_map.T, v @ angle_map.T
        u_fb = self.stabilizer.feedback(th, th_d, des, des_d, stance, k)
        jac = self._feedforward(rollout, feed, order, stance)
        if not self.exact_actuation:  # the feedforward as delivered, B_theta T f: what the feedback has to make up
            jac = np.einsum("ij,sjb->sib", self.delivered, jac)
        if self.lqr is not None and self.walker.stabilizer.gradient == "closed_loop":
            jac = self._closed_loop_jacobian(rollout, jac, k)
        if self.cone is not None:  # the feedback scaled into the friction cone the controller assumes
            u_fb = self._limit_feedback(rollout, u_fb, stance, self.cone)
        # actuators and generalized force
        u_act = (rollout.u_ff + u_fb) @ self.mapping.T
        forces = self._actuator_forces[stance]
        q_des, v_des = pinned.desired_configuration(q, v, des, des_d, stance)
        error = u_fb * self.error_mask
        self._log_step(rollout, k, q_des, v_des, u_fb, u_act, forces, error @ angle_map, th, des)
        rollout.stance_log[:, k] = self.legs.index(stance)
        for log_array in logs.values():  # seeds that have fallen: nothing to record
            log_array[~active, k] = np.nan
        tau = with_push(self.walker, u_act @ forces.T, (cycle * self.primitive.steps + k) * self.dt, self.pinned.base_x)
        self._move(rollout, tau, u_act, stance, cycle, k)
        if self.planner is not None:  # identify the ground's slope from the step just taken
            torque, time = u_act @ self.actuator_angles.T, (cycle * self.primitive.steps + k + 1) * self.dt
            self.planner.observe_many(np.flatnonzero(status.active).tolist(), (th, th_d),
                                      (q @ angle_map.T, v @ angle_map.T), torque, stance, rollout.foot, time)
        # learning signal (the primitives' state moves on with the weights held over this step)
        error[~active] = 0.0
        jac[~active] = 0.0
        rollout.jac_log[:, k, :, 0, :] = jac
        rollout.error_log[:, k] = error
        rollout.pstate = here.end
        torso, dq_dtheta = pstate.q[:, TORSO], pstate.dq_dtheta
        rollout.dq_log[k] = dq_dtheta
        return StepSignal(q=q, q_desired=q_des, stance_foot=rollout.stance_log[:, k],
                          error=rollout.error_log[:, k:k + 1], jacobian=lambda: rollout.jac_log[:, k:k + 1],
                          target_residual=lambda: self._target_residual(torso, dq_dtheta, k))

    def _feedforward(self, rollout: WalkerRollout, feed, order, stance) -> np.ndarray:
        """``u_ff`` (into ``rollout.u_ff``) of every standing seed at ``feed`` and its Jacobian (S, 3, n_basis)."""
        pinned = [self.pinned] * len(rollout.foot) if self.planner is None else [p.pinned for p in self.planner.of_seed]
        shared = all(p is self.pinned for p in pinned)  # until a seed re-plans for a slope
        return walker_feedforward(pinned, self.pinned_batches if shared else None, feed, order, stance,
                                  rollout.foot, np.flatnonzero(rollout.status.active).tolist(),
                                  self.config.learning.gradient == "full",
                                  self.walker.torso_acceleration == "zero_dynamics", rollout.u_ff, rollout.d_ff)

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
        logs["q_d"][:, k] = rollout.pstate.q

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

    def _end_cycle(self, rollout: WalkerRollout, cycle) -> CycleOutcome:
        logs = rollout.logs
        feedback_row = np.abs(logs["feedback_angles"] * self.error_mask).sum(axis=2)
        with np.errstate(invalid="ignore"), quiet():
            feedback = np.nanmean(feedback_row, axis=1)
            rollout.min_normal_cycle[:, cycle] = np.nanmin(logs["normal"], axis=1)
            rollout.max_friction_cycle[:, cycle] = np.nanmax(logs["friction"], axis=1)
        if not self.per_cycle_model:
            return CycleOutcome(feedback=feedback, error=rollout.error_log, jacobian=lambda: rollout.jac_log)
        first = self.walker.first_stance
        cycle_log = measured_cycle(self.pinned, logs, (first, self.pinned.other(first)), rollout.middle, rollout.q,
                                   rollout.v)
        n_seeds, n_steps = rollout.error_log.shape[:2]
        closed_loop = functools.partial(walker_closed_loop, self.pinned, self.model_plant, cycle_log,
                                        self._gains, self.error_mask,
                                        rollout.jac_log.reshape(n_seeds, n_steps, 3, -1), rollout.error_log, self.dt,
                                        rollout.status.active.copy(), batches=self.pinned_batches)
        residual = logs["q_d"][:, :, TORSO] - np.array([self.torso_reference(k) for k in range(n_steps)])
        residual_jac = np.broadcast_to(rollout.dq_log[None, :, None], (n_seeds, n_steps, 1, rollout.dq_log.shape[1]))
        return CycleOutcome(feedback=feedback, error=rollout.error_log, jacobian=lambda: rollout.jac_log,
                            closed_loop=closed_loop, target_residual=lambda: (np.nan_to_num(residual), residual_jac),
                            dq_dtheta=rollout.dq_log.copy(),
                            state_drift=cycle_drift(self.pinned, self.model_plant, cycle_log, rollout.status.active))

    def _shift_primitive(self, rollout: WalkerRollout, change: np.ndarray) -> None:
        """As the fixed base's (fel.experiment.fixed_base): the primitives' state moves onto the limit cycle of the
        changed weights at the cycle boundary (their sensitivities there are the limit cycle's at phase 0)."""
        state = rollout.pstate
        state.q, state.qd = state.q + change @ state.dq_dtheta, state.qd + change @ state.dqd_dtheta

    def _save_cycle(self, rollout: WalkerRollout, cycle) -> SavedCycle:
        logs, n_steps = rollout.logs, self.primitive.steps
        rollout.extra_saved[cycle] = {name: logs[name].copy() for name in SAVED_EXTRAS}
        rollout.extra_saved[cycle]["stance_foot"] = rollout.stance_log.copy()
        return SavedCycle(index=cycle, t=(cycle * n_steps + np.arange(n_steps)) * self.dt,
                          **{name: logs[name].copy() for name in
                             ("q", "v", "q_desired", "v_desired", "u_ff", "u_fb", "error", "q_d")})

    def _target_error(self, rollout: WalkerRollout) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            reference = np.array([self.torso_reference(k) for k in range(self.primitive.steps)]).T
            return np.abs(rollout.logs["angles_desired"][:, :, TORSO] - reference).max(axis=1)

    def _extras(self, rollout: WalkerRollout, feedback, status, cycles) -> Extras:
        return walker_extras(self, rollout, feedback, status, cycles)

    # ---------------------------------------------------------------- helpers

    def _closed_loop_jacobian(self, rollout: WalkerRollout, delivered: np.ndarray, k: int) -> np.ndarray:
        """``-de_k/dtheta`` (S, 3, n_basis) through the LQR's linearized closed loop (``stabilizer.gradient:
        closed_loop``): ``S_k = dx_k/dtheta`` carried from step to step, ``S_{k+1} = (A_k - B_k K_k) S_k + B_k dh_k``
        with ``dh_k`` the hips' share of this step's feedforward sensitivity, and ``de_k = -B_theta K_k S_k``."""
        sens = rollout.state_sensitivity
        assert self.lqr is not None and sens is not None
        groups = [(self.lqr, slice(None))] if self.planner is None else [
            (plan.lqr, seeds) for plan, seeds in self.planner.groups()]
        jac, hips = np.zeros_like(delivered), np.einsum("aj,sjb->sab", self._hip_order.T @ self.mapping, delivered)
        for lqr, seeds in groups:
            jac[seeds], sens[seeds] = closed_loop_step(lqr, k, sens[seeds], hips[seeds])
        return jac

    def _limit_feedback(self, rollout: WalkerRollout, u_fb: np.ndarray, stance: str, cone: ConeLimiter) -> np.ndarray:
        forces, scaled = self._actuator_forces[stance], u_fb.copy()
        tau_ff, tau = ((rollout.u_ff @ self.mapping.T) @ forces.T, ((rollout.u_ff + u_fb) @ self.mapping.T) @ forces.T)
        seeds = np.flatnonzero(rollout.status.active).tolist()
        plants = [self.model_plant if self.planner is None else self.planner.of_seed[s].plant for s in seeds]
        scale = cone.limit_many(seeds, plants, self.model_plant, stance, rollout.q, rollout.v, tau_ff, tau)
        scaled[seeds] *= scale[:, None]
        return scaled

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
