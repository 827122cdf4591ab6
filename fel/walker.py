"""Feedback error learning on a walker: the planar biped with a torso (paper Sec. III-B, Figs. 4b and 6).

Data flow of one control step k (dt = 1 / control.rate_hz), for every seed still walking:

1. gait clock: the stance leg is ``first_stance`` in the first half of each walk cycle and the other leg in the
   second; at each half-cycle boundary the plant switches legs (:mod:`fel.walker_plant`);
2. the primitives (one per leg, one for the torso; advanced one control step at a time) give the desired absolute angles
   ``th_d``, relabeled into roles (stance, swing, torso);
3. feedback ``u_fb`` (3,) [N m] on the absolute angles (Eq. 3): tracking for the legs, stabilizing for the torso
   (target angle, desired rate 0);
4. feedforward ``u_ff = f(th_d, thd_d, thdd_d)`` (3,) [N m]: the pinned walker's inverse dynamics in the same
   absolute angles (:mod:`fel.pinned`), with the torso at the primitive's forward trajectory;
5. actuators ``u_act = T (u_ff + u_fb)`` with the config's explicit matrix T (``walker.actuators``); the robot
   receives the generalized force ``B_q u_act``, which puts ``B_theta T u`` on the angles. With a stance-ankle
   actuator ``B_theta T = I`` (every torque is delivered); with the hips alone it cannot be (docs/biped.md, section 1);
6. the plant moves by RK4 with the stance foot pinned; the ground force is recorded;
7. learning (Eq. 10 with the cost of Eq. 5 summed over all three feedbacks): with ``J_k = df/dtheta_torso`` (3, nb)
   and ``e_k = mask * u_fb``, ``theta_torso += alpha J_k^T e_k`` at every control step (``learning.update: online``,
   ``alpha = eta / lambda_max(sum_k J_k^T J_k)`` of the previous cycle) or summed over the cycle once at its end
   (``per_cycle``, the core's rule, which makes ``qdd_d`` jump at each cycle boundary), see :mod:`fel.learner`.

A fall (hip below ``walker.fall.min_hip_height``, torso farther than ``max_torso_angle`` from the vertical, or the
dynamics failing) ends that seed's run; it is recorded (``fell``, ``fell_time_s``, ``fall_reason``), never raised.
"""

from __future__ import annotations

import logging
import math
from typing import Callable

import numpy as np

from fel.config import ExperimentConfig
from fel.errors import ConfigError
from fel.experiment import Experiment, RunResult, SavedCycle, midpoint_step, resolve_period
from fel.learner import FeedbackErrorLearner
from fel.pinned import PinnedStance
from fel.primitive import Cycle, PrimitiveParameters, RhythmicPrimitive
from fel.robot import Robot
from fel.walker_config import ACTUATORS, ANGLES, WalkerConfig
from fel.walker_plant import WalkerPlant

log = logging.getLogger(__name__)

TORSO = 2  # index of the torso among the angles (stance, swing, torso) and among the primitive DoFs
SETTLE_CYCLES = 3  # the acceptance's "after the first 3 cycles" for the normal-force statistic
EARLY_TIME = 40.0  # [s] "at least half of the reduction within the first 40 s"


class WalkerExperiment:
    """A walker config, built: robot, pinned-stance model, plant, primitives, feedback, actuation and learner.

    Args:
        config: a validated config with a ``walker`` section.
        threads: unused (the walker integrates seed by seed; parallelism comes from ``fel run --jobs``).
    """

    # Shared with the fixed-base experiment: they read config, params, primitive, period and dt only.
    initial_weights = Experiment.initial_weights
    _cycles_to_save = Experiment._cycles_to_save

    def __init__(self, config: ExperimentConfig, threads: int = 1):
        self.config = config
        self.threads = threads
        walker: WalkerConfig = config.walker
        self.walker = walker
        source = config.source
        self.robot = Robot(config.robot.urdf, config.robot.package_dirs, config.robot.root_joint, source)
        robot = self.robot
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
        self.pinned = PinnedStance(robot.model, base, hips, self.feet)
        self.plant = WalkerPlant(robot.model, self.pinned, self.feet, walker.solver, walker.impact)
        self.base_z, self.base_pitch = base[1], base[2]

        self._check_joints()
        joints = config.joints
        self.kp = np.array([j.kp for j in joints])
        self.kd = np.array([j.kd for j in joints])
        self.tracking = np.array([j.role == "track" for j in joints])
        self.target = joints[TORSO].target.angle
        self.error_mask = (np.ones(3) if config.learning.error == "all" else (~self.tracking).astype(float))

        self.dt = 1.0 / config.control.rate_hz
        self.period = resolve_period(config)
        p = config.primitive
        self.params = PrimitiveParameters(period=self.period, n_basis=p.n_basis, alpha_z=p.alpha_z, beta_z=p.beta_z,
                                          width=p.width)
        self.primitive = RhythmicPrimitive(self.params, self.dt)
        if self.primitive.steps % 2:
            raise ConfigError(source, "primitive.period", f"a walk cycle of {self.primitive.steps} control steps "
                                                          "cannot be split into two steps of whole control periods",
                              "choose period * control.rate_hz even")
        self.learn_dofs = np.array([TORSO])

        # actuation: T (n_act, 3) from the config; B_theta (3, n_act) what each actuator puts on the angles
        self.actuator_names = walker.actuators
        self.mapping = np.array(walker.mapping, dtype=float)
        self.actuator_angles = np.array([ACTUATORS[name] for name in walker.actuators]).T
        self.delivered = self.actuator_angles @ self.mapping  # B_theta T (3, 3)
        self.exact_actuation = bool(np.allclose(self.delivered, np.eye(3), atol=1e-12))
        self._actuator_forces = {stance: self._generalized_directions(stance) for stance in self.legs}
        if not self.exact_actuation:
            log.info("the actuators deliver B_theta T = %s on the angles (stance, swing, torso), not the identity",
                     np.round(self.delivered, 6).tolist())

    def _check_joints(self) -> None:
        """The walker's ``joints`` are the absolute angles stance, swing, torso; only the torso learns."""
        config, source = self.config, self.config.source
        names = tuple(j.name for j in config.joints)
        if names != ANGLES:
            raise ConfigError(source, "joints", f"a walker's joints are its absolute angles {list(ANGLES)} in this "
                                                f"order, got {list(names)}",
                              "name the entries stance, swing, torso (see fel/walker_config.py)")
        roles = tuple(j.role for j in config.joints)
        if roles != ("track", "track", "stabilize"):
            raise ConfigError(source, "joints", f"expected roles track, track, stabilize for stance, swing, torso, "
                                                f"got {', '.join(roles)}",
                              "the legs track their primitives; the torso is stabilized at a target angle")
        torso = config.joints[TORSO]
        if torso.target.frame is not None:
            raise ConfigError(source, "joints.torso.target.frame", "the torso's angle is the walker's base pitch; "
                                                                   "a frame target does not apply",
                              "give 'target: {angle: pi/6}' only")
        learning = [j.name for j in config.joints if j.learn]
        if learning != ["torso"]:
            raise ConfigError(source, "joints", f"only the torso primitive can learn on a walker, got learn: true on "
                                                f"{learning}", "set 'learn: true' on torso only")

    def _generalized_directions(self, stance: str) -> np.ndarray:
        """B_q (nv, n_act): the generalized force of each actuator's unit torque with ``stance`` in stance."""
        pinned = self.pinned
        swing = pinned.other(stance)
        out = np.zeros((self.robot.nv, len(self.actuator_names)))
        for i, name in enumerate(self.actuator_names):
            if name == "stance_ankle":  # the ground turns the stance leg: the stance row of A
                out[:, i] = pinned.angle_map(stance)[0]
            elif name == "stance_hip":
                out[pinned.hips[stance], i] = 1.0
            else:
                out[pinned.hips[swing], i] = 1.0
        return out

    def feedback(self, th: np.ndarray, th_dot: np.ndarray, desired: np.ndarray, desired_dot: np.ndarray, stance: str,
                 k: int) -> np.ndarray:
        """``u_fb`` (S, 3) [N m] on the angles (stance, swing, torso) from the measured angles and rates ``th``,
        ``th_dot`` and the desired ones (S, 3), at step ``k`` of the cycle with ``stance`` in stance.

        Eq. 3 with the paper's roles: legs track their primitives, the torso is held at its target with desired rate
        0. This is the extension point for another stabilizer (e.g. a periodic LQR about the torso orbit for a
        hip-only walker): override it and keep the rest of the data flow.
        """
        reference = np.where(self.tracking, desired, self.target)
        rate = np.where(self.tracking, desired_dot, 0.0)
        return self.kp * (reference - th) + self.kd * (rate - th_dot)

    @property
    def steps_per_cycle(self) -> int:
        return self.primitive.steps

    def stance_leg(self, k: int) -> str:
        """The stance leg at step k of a cycle (the gait clock)."""
        first = self.walker.first_stance
        return first if k < self.primitive.steps // 2 else self.pinned.other(first)

    # ---------------------------------------------------------------- simulation

    def run(self, seeds: list[int], cycles: int | None = None, progress: Callable[[int], None] | None = None,
            on_step: Callable[[np.ndarray, np.ndarray], None] | None = None) -> RunResult:
        """Walk ``cycles`` walk cycles for each seed with learning; ``progress(cycle)`` after each cycle,
        ``on_step(q, q_desired)`` (S, nq) after each control step (a live viewer)."""
        config, walker, pinned, plant = self.config, self.walker, self.pinned, self.plant
        cycles = cycles or config.run.cycles
        n_seeds, nv, n_steps = len(seeds), self.robot.nv, self.primitive.steps
        dt, substeps, half = self.dt, config.control.substeps, n_steps // 2
        midpoint = config.control.feedforward == "midpoint"
        full = config.learning.gradient == "full"
        online = config.learning.update == "online"
        first = walker.first_stance

        initial = [self.initial_weights(seed) for seed in seeds]
        theta = np.stack([w for w, _ in initial])
        g = np.stack([b for _, b in initial])
        theta_initial = theta.copy()
        primitive = self.primitive
        pstate = primitive.settle(theta, g)  # (S, 3): first-stance leg, other leg, torso; sensitivities (n_basis,)

        learner = FeedbackErrorLearner(config.learning.step, self.learn_dofs, np.diag(self.error_mask))
        q, v = np.zeros((n_seeds, nv)), np.zeros((n_seeds, nv))
        foot = np.zeros((n_seeds, 2))  # pinned stance foot (x, z) [m]
        for s in range(n_seeds):
            angles = np.array([pstate.q[s, 0], pstate.q[s, 1], self.target])
            rates = np.array([pstate.qd[s, 0], pstate.qd[s, 1], 0.0])
            state = pinned.state(angles, rates, np.zeros(3), first, foot[s])
            q[s], v[s] = state.q, state.v

        active = np.ones(n_seeds, bool)
        fell_time = np.full(n_seeds, np.nan)
        fell_cycle = np.full(n_seeds, -1)
        reasons = [""] * n_seeds
        feedback = np.full((n_seeds, cycles), np.nan)
        step_sizes = np.zeros((n_seeds, cycles))
        min_normal_cycle = np.full((n_seeds, cycles), np.nan)
        max_friction_cycle = np.full((n_seeds, cycles), np.nan)
        steps = {name: [[] for _ in range(n_seeds)] for name in _STEP_STATS}
        step_min_normal = np.full(n_seeds, np.inf)
        step_max_friction = np.zeros(n_seeds)
        step_foot_start = foot.copy()
        max_slip = np.zeros(n_seeds)
        max_actuator = np.zeros((n_seeds, len(self.actuator_names)))
        target_error = np.full(n_seeds, np.nan)
        save = self._cycles_to_save(cycles)
        saved: dict[int, SavedCycle] = {}
        extra_saved: dict[int, dict[str, np.ndarray]] = {}

        logs = {name: np.full((n_seeds, n_steps) + shape, np.nan) for name, shape in (
            ("q", (nv,)), ("v", (nv,)), ("q_desired", (nv,)), ("v_desired", (nv,)), ("u_ff", (nv,)),
            ("u_fb", (nv,)), ("error", (nv,)), ("angles", (3,)), ("angles_desired", (3,)),
            ("feedback_angles", (3,)), ("feedforward_angles", (3,)), ("actuator_torque", (len(self.actuator_names),)),
            ("contact_force", (2,)), ("normal", ()), ("friction", ()), ("q_d", (3,)))}
        stance_log = np.zeros((n_seeds, n_steps), dtype=np.int8)
        jac_log = np.zeros((n_seeds, n_steps, 3, 1, self.params.n_basis))
        error_log = np.zeros((n_seeds, n_steps, 3))
        curvature = None  # online: the normalizer sum_k J_k^T P J_k of the previous cycle
        n_coef = self.params.n_basis
        u_ff = np.zeros((n_seeds, 3))
        d_acc, d_pos, d_vel = (np.zeros((n_seeds, 3)) for _ in range(3))

        for cycle in range(cycles):
            learning = config.learning.skip_cycles <= cycle < cycles - 1  # as the core: the last cycle only measures
            cycle_alpha = learner.step_size(None, curvature) if online and curvature is not None else None
            pending = np.zeros((n_seeds, n_coef, n_coef))
            for log_array in logs.values():
                log_array.fill(np.nan)
            jac_log.fill(0.0)
            error_log.fill(0.0)
            for k in range(n_steps):
                stance = self.stance_leg(k)
                leg_index = self.legs.index(stance)
                if k in (0, half) and (cycle, k) != (0, 0):
                    self._switch(q, v, foot, stance, active, steps, step_min_normal, step_max_friction,
                                 step_foot_start, max_slip)
                # 2. desired angles (the primitives one step at a time), relabeled into (stance, swing, torso)
                qdd, dqdd = primitive.sample(theta, g, pstate, k)
                following = primitive.advance(theta, g, pstate, k)
                here = Cycle(q=pstate.q[:, None], qd=pstate.qd[:, None], qdd=qdd[:, None], dq=pstate.dq[None],
                             dqd=pstate.dqd[None], dqdd=dqdd[None], end=following)
                feed = midpoint_step(here, *primitive.sample(theta, g, following, k + 1), dt) if midpoint else here
                order = [0, 1, 2] if stance == first else [1, 0, 2]
                des, des_d = pstate.q[:, order], pstate.qd[:, order]
                ff = (feed.q[:, 0, order], feed.qd[:, 0, order], feed.qdd[:, 0, order])
                # 3. feedback on the measured absolute angles
                angle_map = pinned.angle_map(stance)
                th, th_d = q @ angle_map.T, v @ angle_map.T
                u_fb = self.feedback(th, th_d, des, des_d, stance, k)
                # 4. feedforward and its sensitivity to the torso weights
                for s in np.flatnonzero(active):
                    inv = pinned.inverse_dynamics(ff[0][s], ff[1][s], ff[2][s], stance, foot[s], TORSO, full)
                    u_ff[s], d_acc[s] = inv.torque, inv.d_acceleration
                    if full:
                        d_pos[s], d_vel[s] = inv.d_position, inv.d_velocity
                jac = d_acc[:, :, None] * feed.dqdd[0]  # (S, 3, n_basis)
                if full:
                    jac = jac + d_pos[:, :, None] * feed.dq[0] + d_vel[:, :, None] * feed.dqd[0]
                # 5. actuators and generalized force
                u_act = (u_ff + u_fb) @ self.mapping.T
                forces = self._actuator_forces[stance]
                tau = u_act @ forces.T
                # log the state the control step starts from
                logs["q"][:, k], logs["v"][:, k] = q, v
                q_des, v_des = self._desired_configuration(q, v, des, des_d, stance)
                logs["q_desired"][:, k], logs["v_desired"][:, k] = q_des, v_des
                logs["u_ff"][:, k] = (u_ff @ self.mapping.T) @ forces.T
                logs["u_fb"][:, k] = (u_fb @ self.mapping.T) @ forces.T
                error = u_fb * self.error_mask
                logs["error"][:, k] = error @ angle_map
                logs["angles"][:, k], logs["angles_desired"][:, k] = th, des
                logs["feedback_angles"][:, k], logs["feedforward_angles"][:, k] = u_fb, u_ff
                logs["actuator_torque"][:, k] = u_act
                logs["q_d"][:, k] = pstate.q
                stance_log[:, k] = leg_index
                for log_array in logs.values():  # seeds that have fallen: nothing to record
                    log_array[~active, k] = np.nan
                # 6. plant
                for s in np.flatnonzero(active):
                    try:
                        record = plant.step(q[s], v[s], tau[s], stance, dt, substeps)
                    except FloatingPointError as exc:
                        self._fall(s, cycle, k, f"the contact dynamics failed: {exc}", active, fell_time, fell_cycle,
                                   reasons, seeds)
                        continue
                    logs["contact_force"][s, k] = record.force
                    logs["normal"][s, k], logs["friction"][s, k] = record.min_normal, record.max_friction
                    step_min_normal[s] = min(step_min_normal[s], record.min_normal)
                    step_max_friction[s] = max(step_max_friction[s], record.max_friction)
                    reason = self._fall_reason(q[s], v[s], foot[s])
                    if reason:
                        self._fall(s, cycle, k, reason, active, fell_time, fell_cycle, reasons, seeds)
                    else:
                        max_actuator[s] = np.maximum(max_actuator[s], np.abs(u_act[s]))
                if on_step is not None:
                    on_step(q, q_des)
                # 7. learning (the primitives' state moves on with the weights held over this step)
                error[~active] = 0.0
                jac[~active] = 0.0
                jac_log[:, k, :, 0, :] = jac
                error_log[:, k] = error
                pstate = following
                if online:
                    jac_k = jac_log[:, k:k + 1]
                    pending += learner.curvature(jac_k)
                    if learning and curvature is not None:
                        update = learner.update(theta, jac_k, error_log[:, k:k + 1], active, alpha=cycle_alpha,
                                                count=k == n_steps - 1)
                        step_sizes[:, cycle] = update.alpha

            # end of cycle
            feedback_row = np.abs(logs["feedback_angles"] * self.error_mask).sum(axis=2)
            with np.errstate(invalid="ignore"), _quiet():
                feedback[:, cycle] = np.nanmean(feedback_row, axis=1)
                min_normal_cycle[:, cycle] = np.nanmin(logs["normal"], axis=1)
                max_friction_cycle[:, cycle] = np.nanmax(logs["friction"], axis=1)
            if online:
                curvature = pending
            elif learning:
                update = learner.update(theta, jac_log, error_log, active)
                step_sizes[:, cycle] = update.alpha
            if cycle in save:
                saved[cycle] = SavedCycle(index=cycle, t=(cycle * n_steps + np.arange(n_steps)) * dt,
                                          **{name: logs[name].copy() for name in
                                             ("q", "v", "q_desired", "v_desired", "u_ff", "u_fb", "error", "q_d")})
                extra_saved[cycle] = {name: logs[name].copy() for name in
                                      ("angles", "angles_desired", "feedback_angles", "feedforward_angles",
                                       "actuator_torque", "contact_force")}
                extra_saved[cycle]["stance_foot"] = stance_log.copy()
            if cycle == cycles - 1:
                with np.errstate(invalid="ignore"):
                    target_error = np.abs(logs["angles_desired"][:, :, TORSO] - self.target).max(axis=1)
            if progress is not None:
                progress(cycle)

        # close the last step's statistics
        for s in np.flatnonzero(active):
            self._close_step(s, q[s], v[s], foot, steps, step_min_normal, step_max_friction, step_foot_start,
                             max_slip, None)
        fell = ~active
        target_error[fell] = np.nan
        extra_summary = self._summary(feedback, fell, fell_time, reasons, steps, min_normal_cycle,
                                      max_friction_cycle, max_slip, max_actuator, foot, cycles)
        ordered = sorted(extra_saved)
        extra_rollouts = {name: np.stack([extra_saved[c][name] for c in ordered], axis=1)
                          for name in extra_saved[ordered[0]]}
        extra_rollouts.update(contact_frames=np.array(self.contact_frames, dtype=str),
                              angle_names=np.array(ANGLES, dtype=str),
                              actuator_names=np.array(self.actuator_names, dtype=str),
                              min_normal_force_per_cycle=min_normal_cycle, max_friction_per_cycle=max_friction_cycle)
        return RunResult(seeds=list(seeds), cycles=cycles, period=self.period, dt=dt, feedback_per_cycle=feedback,
                         diverged=fell, diverged_cycle=fell_cycle, divergence_reason=reasons,
                         target_error=target_error, theta_initial=theta_initial, theta_final=theta.copy(),
                         step_sizes=step_sizes, saved=saved, primitive_names=self.primitive_names,
                         extra_summary=extra_summary,
                         extra_rollouts=extra_rollouts)

    def forward_trajectory(self, saved: SavedCycle, seed_index: int) -> tuple[np.ndarray, np.ndarray, str]:
        """For Fig. 6: the torso's forward trajectory (its primitive) and its actual absolute angle [rad]."""
        pitch = self.base_pitch
        return saved.q_desired[seed_index, :, pitch], saved.q[seed_index, :, pitch], "torso angle"

    # ---------------------------------------------------------------- helpers

    def _desired_configuration(self, q, v, des, des_d, stance) -> tuple[np.ndarray, np.ndarray]:
        """Full (S, nv) desired configuration and velocity: base (x, z) as measured, pitch and hips from the
        desired absolute angles (so that ``A q_desired = th_d``)."""
        pinned = self.pinned
        swing = pinned.other(stance)
        out = []
        for base, angles in ((q, des), (v, des_d)):
            full = base.copy()
            full[:, pinned.base_pitch] = angles[:, TORSO]
            full[:, pinned.hips[stance]] = angles[:, 0] - angles[:, TORSO]
            full[:, pinned.hips[swing]] = angles[:, 1] - angles[:, TORSO]
            out.append(full)
        return out[0], out[1]

    def _switch(self, q, v, foot, landing, active, steps, step_min_normal, step_max_friction, step_foot_start,
                max_slip) -> None:
        for s in np.flatnonzero(active):
            self._close_step(s, q[s], v[s], foot, steps, step_min_normal, step_max_friction, step_foot_start,
                             max_slip, landing)

    def _close_step(self, s, q, v, foot, steps, step_min_normal, step_max_friction, step_foot_start, max_slip,
                    landing) -> None:
        """Record the step that ends now for seed s; switch to ``landing`` (None: the run ends, no switch)."""
        # the leg that stood on the ground during the step that ends (at the end of the run: the last half cycle's)
        stance = self.pinned.other(landing) if landing is not None else self.stance_leg(self.primitive.steps - 1)
        slip = float(np.linalg.norm(self.pinned.foot_position(q, stance) - step_foot_start[s]))
        max_slip[s] = max(max_slip[s], slip)
        steps["min_normal_force_N"][s].append(float(step_min_normal[s]))
        steps["max_friction_ratio"][s].append(float(step_max_friction[s]))
        step_min_normal[s], step_max_friction[s] = np.inf, 0.0
        if landing is None:
            return
        record = self.plant.switch(q, v, landing)
        steps["landing_height_m"][s].append(record.landing_height)
        steps["landing_speed_m_s"][s].append(record.landing_speed)
        steps["hip_velocity_jump_m_s"][s].append(record.hip_velocity_jump)
        steps["angle_rate_jump_rad_s"][s].append(record.angle_rate_jump)
        foot[s] = self.pinned.foot_position(q, landing)
        step_foot_start[s] = foot[s]

    def _fall_reason(self, q: np.ndarray, v: np.ndarray, foot: np.ndarray) -> str:
        """Why the walker has fallen ('' if it has not); the hip height is measured above the stance foot."""
        fall = self.walker.fall
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            return "the state became NaN/inf"
        height = q[self.base_z] - foot[1]
        if height < fall.min_hip_height:
            return (f"hip {height:.3f} m above the stance foot, below walker.fall.min_hip_height = "
                    f"{fall.min_hip_height} m")
        if abs(q[self.base_pitch]) > fall.max_torso_angle:
            return (f"torso at {math.degrees(q[self.base_pitch]):.1f} deg from the vertical, past "
                    f"walker.fall.max_torso_angle = {math.degrees(fall.max_torso_angle):.1f} deg")
        return ""

    def _fall(self, s, cycle, k, reason, active, fell_time, fell_cycle, reasons, seeds) -> None:
        active[s] = False
        fell_time[s] = (cycle * self.primitive.steps + k + 1) * self.dt
        fell_cycle[s] = cycle
        reasons[s] = f"fell at t = {fell_time[s]:.3f} s: {reason}"
        log.warning("seed %d %s", seeds[s], reasons[s])

    def _summary(self, feedback, fell, fell_time, reasons, steps, min_normal_cycle, max_friction_cycle, max_slip,
                 max_actuator, foot_end, cycles) -> dict:
        """Per-seed walker entries of summary.json (see docs/biped.md, Outputs)."""
        period = self.period
        first2 = feedback[:, :2].mean(axis=1)
        tail = min(10, cycles)
        last10 = feedback[:, -tail:].mean(axis=1)
        early_cycles = int(round(EARLY_TIME / period))
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = last10 / first2
            early = feedback[:, max(0, early_cycles - 2):early_cycles].mean(axis=1) if early_cycles <= cycles \
                else np.full(len(first2), np.nan)
            fraction = (first2 - early) / (first2 - last10)
        settled = min_normal_cycle[:, SETTLE_CYCLES:]
        settled_friction = max_friction_cycle[:, SETTLE_CYCLES:]

        def finite(x):
            return None if x is None or not np.isfinite(x) else float(x)

        def per_seed_min(array):
            with _quiet():
                return [finite(np.nanmin(row)) if np.isfinite(row).any() else None for row in array]

        def per_seed_max(values):
            return [finite(max(row)) if row else None for row in values]

        def per_seed_nanmax(array):
            with _quiet():
                return [finite(np.nanmax(row)) if np.isfinite(row).any() else None for row in array]

        return {
            "fell": [bool(x) for x in fell],
            "fell_time_s": [finite(x) for x in fell_time],
            "fall_reason": list(reasons),
            "steps_walked": [len(x) for x in steps["min_normal_force_N"]],
            "stance_foot_height_end_m": [float(x) for x in foot_end[:, 1]],
            "first2_feedback": [finite(x) for x in first2],
            "last10_over_first2": [finite(x) for x in ratio],
            f"feedback_at_{EARLY_TIME:g}s": [finite(x) for x in early],
            f"reduction_fraction_by_{EARLY_TIME:g}s": [finite(x) for x in fraction],
            "min_normal_force_N": per_seed_min(min_normal_cycle),
            f"min_normal_force_after_{SETTLE_CYCLES}_cycles_N": per_seed_min(settled),
            "max_friction_ratio": per_seed_nanmax(max_friction_cycle),
            f"max_friction_ratio_after_{SETTLE_CYCLES}_cycles": per_seed_nanmax(settled_friction),
            "max_abs_landing_height_m": [finite(max(map(abs, r))) if r else None for r in steps["landing_height_m"]],
            "max_hip_velocity_jump_m_s": per_seed_max(steps["hip_velocity_jump_m_s"]),
            "max_angle_rate_jump_rad_s": per_seed_max(steps["angle_rate_jump_rad_s"]),
            "max_stance_foot_slip_m": [float(x) for x in max_slip],
            "max_actuator_torque_Nm": [[float(x) for x in row] for row in max_actuator],
            **{f"step_{name}": [[float(x) for x in row] for row in values] for name, values in steps.items()},
            "walker": {
                "actuators": list(self.actuator_names),
                "mapping_T": self.mapping.tolist(),
                "delivered_B_theta_T": self.delivered.tolist(),
                "exact_actuation": self.exact_actuation,
                "impact": self.walker.impact,
                "update": self.config.learning.update,
                "solver": self.walker.solver,
                "angles": list(ANGLES),
            },
        }


_STEP_STATS = ("landing_height_m", "landing_speed_m_s", "hip_velocity_jump_m_s", "angle_rate_jump_rad_s",
               "min_normal_force_N", "max_friction_ratio")


class _quiet:
    """Silence numpy's 'All-NaN slice' / 'Mean of empty slice' warnings inside a block."""

    def __enter__(self):
        import warnings

        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)
        return self

    def __exit__(self, *exc):
        return self._catch.__exit__(*exc)
