"""Feedback error learning on a walker: the planar biped with a torso (paper Sec. III-B, Figs. 4b and 6).

Data flow of one control step k (dt = 1 / control.rate_hz), for every seed still walking:

1. gait clock: the stance leg is ``first_stance`` in the first half of each walk cycle and the other leg in the
   second; at each half-cycle boundary the plant switches legs (:mod:`fel.walker.plant`);
2. the primitives (one per leg, one for the torso; advanced one control step at a time) give the desired absolute angles
   ``th_d``, relabeled into roles (stance, swing, torso);
3. feedback ``u_fb`` (n,) [N m] on the absolute angles (Eq. 3): tracking for the legs, stabilizing for the torso
   (target angle, desired rate 0);
4. feedforward ``u_ff = f(th_d, thd_d, thdd_d)`` (n,) [N m]: the pinned walker's inverse dynamics in the same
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

This module builds the walker and steps it (the stepping interface of :class:`~fel.experiment.base.ExperimentBase`).
The batch's state and logs are :mod:`fel.walker.rollout`'s; the actuation and the LQR stabilizer are built in
:mod:`fel.walker.actuation` (with the LQR's closed-loop Jacobian and the friction cone of a step); the record of a
step, the plant's motion (6), the switches of stance and the falls and contact failures are :mod:`fel.walker.motion`'s.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pinocchio as pin

from fel.config.core import ExperimentConfig
from fel.config.walker import WalkerConfig
from fel.config.walker_checks import check_walker_joints, walker_angle_names
from fel.control.feedforward import primitive_step
from fel.errors import ConfigError, WalkerModelError
from fel.experiment.base import SeedStatus
from fel.experiment.result import Extras, SavedCycle
from fel.learning.learner import CycleOutcome, Learner, StepSignal
from fel.walker.actuation import WalkerActuation
from fel.walker.cone import ConeLimiter
from fel.walker.cycle_model import cycle_drift, lqr_closed_loop, measured_cycle, walker_closed_loop
from fel.walker.feedback import PDFeedback, WalkerFeedback
from fel.walker.feedforward import start_ramp, walker_feedforward, with_leg_correction
from fel.walker.ground import ContactFailures, with_push
from fel.walker.lqr import PeriodicLQR
from fel.walker.model_plans import ModelPlanner, check_walker_model_learning
from fel.walker.motion import WalkerMotion
from fel.walker.mujoco_ground import MujocoGround
from fel.walker.orbit import Orbit
from fel.walker.pinned_batch import PinnedBatches
from fel.walker.replan import SeedPlans
from fel.walker.rollout import LOGS, SAVED_EXTRAS, WalkerRollout
from fel.walker.sizing import check_gait_height, sized_walker
from fel.walker.stats import StepStats
from fel.walker.summary import quiet, walker_extras
from fel.walker.world import WalkerWorld


class WalkerExperiment(WalkerActuation, WalkerMotion):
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
        chains = {leg: tuple(robot.joint_index(name, f"walker.legs.{leg}.{cfg.chain_key}", source)
                             for name in cfg.joints) for leg, cfg in walker.legs.items()}
        for leg, cfg in walker.legs.items():
            robot.frame_id(cfg.foot, f"walker.legs.{leg}.foot", source)
        used = list(base) + [i for chain in chains.values() for i in chain]
        if len(set(used)) != len(used) or len(used) != robot.nv:
            raise ConfigError(source, "walker", f"the base joints {base} and the legs' joints {chains} must be all "
                                                f"{robot.nv} joints of {robot.urdf.name} "
                                                f"({', '.join(robot.joint_names)})",
                              "name each joint once: three base joints and each leg's chain, hip to foot")
        self.legs = tuple(walker.legs)  # (left, right): index 0 / 1 in stance_foot
        self.feet = {leg: cfg.foot for leg, cfg in walker.legs.items()}
        self.contact_frames = tuple(self.feet[leg] for leg in self.legs)  # indexed by rollouts' stance_foot
        self._base, self._hips = (base[0], base[1], base[2]), chains
        self.walker = walker = sized_walker(source, robot.model, walker)  # feet on their legs, walker.fall sized
        self._build_chains(chains)
        self.pinned_batches = PinnedBatches(self.pinned)  # the feedforward of all standing seeds in single calls
        # the model's plant (orbit, LQR) and the world's, which may differ (the plant: keys, fel.walker.world)
        self.model_plant = self._make_plant(robot.model, self.pinned)
        self.world = WalkerWorld(config, robot, tuple(j for cfg in walker.legs.values() for j in cfg.joints),
                                 lambda model, friction: self._make_plant(model, self._make_pinned(model), friction),
                                 self.model_plant)
        self.ground: MujocoGround | None = None  # MuJoCo's ground (plant.engine: mujoco), made for each run's seeds
        self.plant = self.world.plant_at(0)
        self.base_z, self.base_pitch = base[1], base[2]

        check_walker_joints(config, self.angle_names)
        joints, torso = config.joints, self.torso
        self.tracking = np.array([j.role == "track" for j in joints])
        self.target = joints[torso].target.angle
        self.targets = np.array([0.0 if j.target is None else j.target.angle for j in joints])  # stabilized angles
        self._gains = (np.array([j.kp for j in joints]), np.array([j.kd for j in joints]))  # of the roles
        self.stabilizer: WalkerFeedback = PDFeedback(self._gains[0], self._gains[1], self.tracking, self.targets)
        self.error_mask = (np.ones(self.n_angles) if config.learning.error == "all"
                           else (~self.tracking).astype(float))
        if self.primitive.steps % 2:
            raise ConfigError(source, "primitive.period", f"a walk cycle of {self.primitive.steps} control steps "
                                                          "cannot be split into two steps of whole control periods",
                              "choose period * control.rate_hz even")
        self.learn_dofs = np.array([torso])
        self._build_actuation()
        self._check_per_cycle()
        check_gait_height(self)  # the gait's hip above walker.fall.min_hip_height (fel.walker.sizing), before the orbit
        self.orbit: Orbit | None = None
        self.lqr: PeriodicLQR | None = None
        self.planner: SeedPlans | None = None
        self.cone = None if walker.stabilizer.friction_limit is None else ConeLimiter(walker.stabilizer.friction_limit)
        if config.learning.model.learn:  # refused before the orbit search, naming the key
            check_walker_model_learning(config.learning.model, walker.stabilizer, source)
        if walker.stabilizer.kind == "lqr":
            if walker.start_ramp > 0.0:
                raise ConfigError(source, "walker.start_ramp", "the lqr walker starts on its orbit, the torso's "
                                                               "reference: there is no target to ramp from",
                                  "remove the key")
            self._build_lqr()
        elif walker.torso_acceleration != "primitive":
            raise ConfigError(source, "walker.torso_acceleration", "the zero-dynamics feedforward is the hip-only "
                                                                   "walker's (its 1^T f = 0 is the hips' constraint)",
                              "remove the key, or use 'stabilizer: {kind: lqr}'")
        if walker.torso_acceleration == "zero_dynamics" and config.learning.gradient != "full":
            raise ConfigError(source, "learning.gradient", "the zero-dynamics feedforward's Jacobian is through the "
                                                           "torso's angle and rate only", "use 'gradient: full'")

    def _check_per_cycle(self) -> None:
        """``learning.update: per_cycle`` with the gauss_newton rule needs a model of the cycle: the three-angle PD
        walker's (fel/walker/cycle_model.py) or an LQR walker's closed loop (``lqr_closed_loop``)."""
        config, walker, source = self.config, self.walker, self.config.source
        self.per_cycle_model = config.learning.step.rule == "gauss_newton" and config.learning.update == "per_cycle"
        stabilizer = walker.stabilizer
        self.per_cycle_lqr = (self.per_cycle_model and stabilizer.kind == "lqr" and stabilizer.gradient == "closed_loop"
                              and stabilizer.identify_slope is None and stabilizer.friction_limit is None)
        pd_model = (stabilizer.kind == "pd" and self.exact_actuation and self.n_angles == 3 and walker.switch == "clock"
                    and stabilizer.identify_slope is None and stabilizer.friction_limit is None)
        if self.per_cycle_model and not self.per_cycle_lqr and not pd_model:
            raise ConfigError(source, "learning.update", "the per-cycle gauss_newton rule's cycle model (fel/walker/"
                              "cycle_model.py) is that of the three-angle walker's PD stabilizer, unscaled, with "
                              "every torque delivered (B_theta T = I) on a known ground, the legs switched by the "
                              "clock; an LQR walker's is its closed loop's (stabilizer.gradient: closed_loop)",
                              "use learning.update: online (its damped Newton step; eta 0.25 as the biped had), or "
                              "step.rule: normalized")

    def _build_chains(self, chains: dict[str, tuple[int, ...]]) -> None:
        """The pinned model on the URDF's leg chains, the angles' and primitives' names."""
        source, walker, first = self.config.source, self.walker, self.walker.first_stance
        try:
            self.pinned = self._make_pinned(self.robot.model)
        except WalkerModelError as exc:
            raise ConfigError(source, "walker.legs", str(exc), "list each leg's joints from the hip to the joint "
                                                               "that carries its foot frame") from exc
        self.n_angles, self.torso = self.pinned.n_angles, self.pinned.torso
        links = walker.links  # one-joint legs unnamed: the angles stance, swing, torso
        if links is None and self.pinned.links > 1:
            links = self._link_names(chains)
        self.angle_names = walker_angle_names(links, self.pinned.links)
        other = self.pinned.other(first)
        self.primitive_names = ((f"{first}_leg", f"{other}_leg", "torso") if links is None else
                                tuple(f"{leg}_{link}" for leg in (first, other) for link in links) + ("torso",))

    def _link_names(self, chains: dict[str, tuple[int, ...]]) -> tuple[str, ...]:
        """The legs' links, hip to foot, named after the URDF body each joint moves with the leg's name taken off
        (``left_femur`` -> ``femur``); ``walker.links`` names them when the two legs' names do not agree."""
        model, names = self.robot.model, []
        joint_of = {model.joints[j].idx_v: j for j in range(1, model.njoints)}
        for leg, chain in chains.items():
            bodies = []
            for i in chain:
                body = next((f.name for f in model.frames if f.type == pin.FrameType.BODY
                             and f.parentJoint == joint_of[i]), "")
                bodies.append(body[len(leg):].strip("_") if body.startswith(leg) else "")
            names.append(tuple(bodies))
        if names[0] != names[1] or not all(names[0]) or len(set(names[0])) != len(names[0]):
            raise ConfigError(self.config.source, "walker.links", f"the legs' links are named {names} in the URDF: "
                                                                  "no common names for the coordinates",
                              "name them, e.g. 'links: [femur, tibia]'")
        return names[0]

    def torso_reference(self, k: int) -> float | np.ndarray:
        """The torso's reference at step k [rad]: the orbit's (lqr; each seed's plan's (S,) with identify_slope) or
        the target angle (pd)."""
        if self.planner is not None:
            return self.planner.torso_reference(k)
        return self.target if self.orbit is None else float(self.orbit.th[k, self.torso])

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
        return np.array([self.config.joints[self.torso].kp])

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

    def start_rollout(self, theta, g, status: SeedStatus, learner: Learner, cycles) -> WalkerRollout:
        n_seeds, nv, n_steps = len(status.seeds), self.robot.nv, self.primitive.steps
        if self.planner is not None:
            self.planner.start(n_seeds, cycles)
        if self.cone is not None:
            self.cone.start(n_seeds)
        pstate = self.primitive.settle(theta, g)
        q, v = np.zeros((n_seeds, nv)), np.zeros((n_seeds, nv))
        foot = np.zeros((n_seeds, 2))
        legs = theta[:, :self.torso]
        if self.orbit is not None and not np.allclose(legs, self._orbit_legs[None], rtol=0, atol=1e-12):
            raise ConfigError(self.config.source, "joints", "the lqr stabilizer's orbit is that of one leg gait; "
                                                            "these seeds' leg primitives differ",
                              "give the legs an 'imitate' init (the same for every seed)")
        n = self.n_angles
        for s in range(n_seeds):  # tracked angles on their primitives, stabilized ones at their targets, at rest
            angles = np.where(self.tracking, pstate.q[s], self.targets)
            rates = np.where(self.tracking, pstate.qd[s], 0.0)
            if self.orbit is not None:  # the walker starts on its orbit (the torso moving at 2.4 rad/s)
                angles, rates = self.orbit.th[0], self.orbit.th_dot[0]
            state = self.pinned.state(angles, rates, np.zeros(n), self.walker.first_stance, foot[s])
            q[s], v[s] = state.q, state.v
        pending = None
        self.world.start(status.seeds)
        self.plant = self.world.plant_at(0)
        if self.world.mujoco:  # the walkers on MuJoCo's ground, at the states above
            self.ground = self.world.ground(self.robot.joint_names, self.feet, self.walker.friction, n_seeds,
                                            self.config.source)
            self.ground.set_slope(self.plant.slope)
            for s in range(n_seeds):
                self.ground.reset(s, q[s], v[s])
            if self.walker.switch == "clock":  # the straight-legged swing foot grazes: it collides from its landing
                self.ground.set_swing(self.pinned.other(self.walker.first_stance))
            pending = np.zeros(n_seeds, dtype=int)  # the start's swing foot may touch: it must lift by step 1
        sizes = {"nv": (nv,), "n_act": (len(self.actuator_names),), "n": (n,), None: (), 2: (2,)}
        logs = {name: np.full((n_seeds, n_steps) + sizes[size], np.nan) for name, size in LOGS}
        return WalkerRollout(
            status=status, state=pstate, q=q, v=v, foot=foot, stats=StepStats(n_seeds, foot), logs=logs,
            stance_log=np.zeros((n_seeds, n_steps), dtype=np.int8),
            jac_log=np.zeros((n_seeds, n_steps, n, 1, self.params.n_basis)), error_log=np.zeros((n_seeds, n_steps, n)),
            min_normal_cycle=np.full((n_seeds, cycles), np.nan), max_friction_cycle=np.full((n_seeds, cycles), np.nan),
            max_actuator=np.zeros((n_seeds, len(self.actuator_names))), fell_time=np.full(n_seeds, np.nan),
            u_ff=np.zeros((n_seeds, n)), d_ff=np.zeros((3, n_seeds, n)), failures=ContactFailures(n_seeds),
            state_sensitivity=np.zeros((n_seeds, 2 * n, self.params.n_basis)) if self.orbit is not None else None,
            middle=np.zeros((n_seeds, 2 * n)), dq_log=np.zeros((n_steps, self.params.n_basis)),
            pinned_leg=np.full(n_seeds, self.legs.index(self.walker.first_stance)), clearance=np.full(n_seeds, np.inf),
            touchdowns=[[] for _ in range(n_seeds)], lift_off_pending=pending,
            airborne=None if pending is None else np.zeros(n_seeds, dtype=int))

    def begin_cycle(self, rollout: WalkerRollout, theta, g, cycle) -> None:
        for log_array in rollout.logs.values():
            log_array.fill(np.nan)
        rollout.jac_log.fill(0.0)
        rollout.error_log.fill(0.0)
        self.plant, self.ground = self.world.begin_cycle(cycle, self.primitive.steps, self.plant, self.ground)
        if isinstance(self.planner, ModelPlanner):
            self.planner.begin_cycle(self.primitive.steps)

    def control_step(self, rollout: WalkerRollout, theta, g, cycle, k) -> StepSignal:
        pinned, status, logs = self.pinned, rollout.status, rollout.logs
        self._ground(cycle, k)
        active = status.active
        stance = self.stance_leg(k)
        if k in (0, self.primitive.steps // 2) and (cycle, k) != (0, 0) and self.walker.switch == "clock":
            if self.ground is not None:  # (switch: touchdown: the plant switched each seed at its touchdown)
                self._measured_switch(rollout, stance)
            else:
                self._switch(rollout, stance)
        q, v = self.world.measure(rollout.q, rollout.v, k)  # what the controller measures (plant.noise)
        # desired angles (the primitives one step at a time), relabeled into roles (stance links, swing links, torso)
        pstate = rollout.state
        at_midpoint = self.config.control.feedforward == "midpoint"
        here, feed = primitive_step(self.primitive, theta, g, pstate, k, at_midpoint, self.dt)
        if self.walker.start_ramp > 0.0:  # the torso's feedforward from its target onto the primitive
            t_feed = (cycle * self.primitive.steps + k + (0.5 if at_midpoint else 0.0)) * self.dt
            feed = start_ramp(feed, self.torso, self.target, t_feed, self.walker.start_ramp)
        order = pinned.roles(stance)
        if self.orbit is not None and self.orbit.correction is not None:  # the legs after a touchdown (orbit.py)
            feed = with_leg_correction(feed, order, self.orbit.correction[k])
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
            u_fb = self._limit_feedback(rollout, u_fb, stance, self.cone, q, v)
        # actuators and generalized force
        u_act = (rollout.u_ff + u_fb) @ self.mapping.T
        forces = self._actuator_forces[stance]
        q_des, v_des = pinned.desired_configuration(q, v, des, des_d, stance)
        error = u_fb * self.error_mask
        self._log_step(rollout, k, (q, v, q_des, v_des), u_fb, u_act, forces, error @ angle_map, th, des)
        rollout.stance_log[:, k] = self.legs.index(stance)
        for log_array in logs.values():  # seeds that have fallen: nothing to record
            log_array[~active, k] = np.nan
        tau = with_push(self.walker, self.world.delay(u_act @ forces.T), (cycle * self.primitive.steps + k) * self.dt,
                        self.pinned.base_x)  # the joints' torque as plant.latency_steps delays it, the push not
        foot_before = rollout.foot.copy() if self.planner is not None else rollout.foot  # the planner's data only
        self._move(rollout, tau, u_act, stance, cycle, k)
        self._observe_step(rollout, k, cycle, foot_before, (th, th_d), u_act, stance, angle_map)
        # learning signal (the primitives' state moves on with the weights held over this step)
        error[~active] = 0.0
        jac[~active] = 0.0
        rollout.jac_log[:, k, :, 0, :] = jac
        rollout.error_log[:, k] = error
        rollout.state = here.end
        torso, dq_dtheta = pstate.q[:, self.torso], pstate.dq_dtheta
        rollout.dq_log[k] = dq_dtheta
        return StepSignal(q=rollout.q, q_desired=q_des, stance_foot=rollout.stance_log[:, k],
                          error=rollout.error_log[:, k:k + 1], jacobian=lambda: rollout.jac_log[:, k:k + 1],
                          target_residual=lambda: self._target_residual(torso, dq_dtheta, k))

    def _feedforward(self, rollout: WalkerRollout, feed, order, stance) -> np.ndarray:
        """``u_ff`` (into ``rollout.u_ff``) of every standing seed at ``feed`` and its Jacobian (S, n, n_basis)."""
        pinned = [self.pinned] * len(rollout.foot) if self.planner is None else [p.pinned for p in self.planner.of_seed]
        shared = all(p is self.pinned for p in pinned)  # until a seed re-plans for a slope
        return walker_feedforward(pinned, self.pinned_batches if shared else None, feed, order, stance,
                                  rollout.foot, np.flatnonzero(rollout.status.active).tolist(),
                                  self.config.learning.gradient == "full",
                                  self.walker.torso_acceleration == "zero_dynamics", rollout.u_ff, rollout.d_ff)

    def end_cycle(self, rollout: WalkerRollout, cycle) -> CycleOutcome:
        logs = rollout.logs
        feedback_row = np.abs(logs["feedback_angles"] * self.error_mask).sum(axis=2)
        with np.errstate(invalid="ignore"), quiet():
            feedback = np.nanmean(feedback_row, axis=1)
            rollout.min_normal_cycle[:, cycle] = np.nanmin(logs["normal"], axis=1)
            rollout.max_friction_cycle[:, cycle] = np.nanmax(logs["friction"], axis=1)
        if not self.per_cycle_model:
            return CycleOutcome(feedback=feedback, error=rollout.error_log, jacobian=lambda: rollout.jac_log)
        n_seeds, n_steps = rollout.error_log.shape[:2]
        residual = logs["q_d"][:, :, self.torso] - np.array([self.torso_reference(k) for k in range(n_steps)])
        residual_jac = np.broadcast_to(rollout.dq_log[None, :, None], (n_seeds, n_steps, 1, rollout.dq_log.shape[1]))
        common = dict(feedback=feedback, error=rollout.error_log, jacobian=lambda: rollout.jac_log,
                      target_residual=lambda: (np.nan_to_num(residual), residual_jac), dq_dtheta=rollout.dq_log.copy())
        if self.per_cycle_lqr:  # through the LQR's closed loop (fel.walker.cycle_model.lqr_closed_loop)
            return CycleOutcome(closed_loop=lqr_closed_loop(rollout.jac_log, rollout.error_log, self.n_angles),
                                **common)
        first = self.walker.first_stance
        cycle_log = measured_cycle(self.pinned, logs, (first, self.pinned.other(first)), rollout.middle, rollout.q,
                                   rollout.v)
        closed_loop = functools.partial(walker_closed_loop, self.pinned, self.model_plant, cycle_log,
                                        self._gains, self.error_mask,
                                        rollout.jac_log.reshape(n_seeds, n_steps, self.n_angles, -1), rollout.error_log,
                                        self.dt,
                                        rollout.status.active.copy(), batches=self.pinned_batches)
        return CycleOutcome(closed_loop=closed_loop, **common,
                            state_drift=cycle_drift(self.pinned, self.model_plant, cycle_log, rollout.status.active))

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
            return np.abs(rollout.logs["angles_desired"][:, :, self.torso] - reference).max(axis=1)

    def _extras(self, rollout: WalkerRollout, feedback, status, cycles) -> Extras:
        return walker_extras(self, rollout, feedback, status, cycles)
