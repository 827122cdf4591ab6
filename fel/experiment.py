"""One experiment: a robot, its primitives, the control law and the learner, simulated for a batch of seeds.

Data flow of one cycle (period T, N control steps of dt), for all seeds at once:

1. the primitive generates ``q_d, qd_d, qdd_d`` (S, N, n_dof) and the sensitivities ``d(.)/dtheta``;
2. ``u_ff = f(q_d, qd_d, qdd_d)`` by RNEA, for the whole cycle;
3. N control steps: ``u_fb`` from the measured state, torque ``u_ff + B u_fb`` held over ``dt``, plant by RK4/ABA;
4. the learning error ``e = B (mask * u_fb)`` of the cycle updates ``theta`` by Eq. 10 (after ``skip_cycles``).

Seed ``s`` is the integer fed to ``numpy.random.default_rng``; it draws the random initial weights and any noise in a
demonstration, so a seed gives the same run whatever other seeds run beside it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fel.config import CsvDemo, ExperimentConfig, JointConfig, SineDemo
from fel.controller import FeedbackLaw, build_feedback_law, initial_plant_state
from fel.errors import ConfigError
from fel.imitation import estimate_period, fit_fourier, imitate
from fel.learner import FeedbackErrorLearner, torque_sensitivity
from fel.primitive import Cycle, PrimitiveParameters, PrimitiveState, RhythmicPrimitive
from fel.robot import Robot
from fel.simulation import BatchPlant
from fel.validation import check_gains, check_roles, nominal_configuration

log = logging.getLogger(__name__)

DEMO_PERIODS = 4  # periods of a generated (sine) demonstration
LIMIT_OVERSHOOT = 0.25  # a joint this fraction of its URDF range past a limit counts as diverged [1]
EFFORT_OVERSHOOT = 10.0  # a torque this many times the URDF effort limit counts as diverged [1]


@dataclass
class SavedCycle:
    """Everything recorded in one cycle, for every seed of the batch.

    t (N,) [s] from the run's start; q, v (S, N, nv) actual state; q_desired, v_desired, a_desired (S, N, nv) the
    desired trajectory as a full configuration; u_ff, u_fb (S, N, nv) [N m] (u_fb through the actuation B);
    error (S, N, nv) the learning error e [N m].
    """

    index: int
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_desired: np.ndarray
    v_desired: np.ndarray
    u_ff: np.ndarray
    u_fb: np.ndarray
    error: np.ndarray
    q_d: np.ndarray | None = None  # (S, N, n_dof) the primitives' own output (for the arm: the joints' q_d)


@dataclass
class RunResult:
    """The outcome of an experiment over a batch of seeds.

    feedback_per_cycle (S, cycles) [N m]: mean over the cycle's control steps of the summed absolute learning error
    ``sum_j |mask_j u_fb,j|`` (the stabilizing feedback for a fully actuated robot); NaN after a divergence.
    target_error (S,) [rad]: over the last cycle simulated, the largest distance of a stabilized coordinate evaluated on
    the forward trajectory (``C q_d + c0``) from its target (the arm: ``|q1_d + q2_d - pi/2|``).
    """

    seeds: list[int]
    cycles: int
    period: float
    dt: float
    feedback_per_cycle: np.ndarray
    diverged: np.ndarray
    diverged_cycle: np.ndarray
    divergence_reason: list[str]
    target_error: np.ndarray
    theta_initial: np.ndarray
    theta_final: np.ndarray
    step_sizes: np.ndarray  # (S, cycles) alpha_h, 0 where no update
    saved: dict[int, SavedCycle] = field(default_factory=dict)
    primitive_names: tuple[str, ...] = ()  # what each primitive DoF drives (the arm: joint names)
    extra_summary: dict = field(default_factory=dict)  # more summary.json entries (JSON-ready), e.g. contact stats
    extra_rollouts: dict = field(default_factory=dict)  # more rollouts.npz arrays, leading axes (S, C, N)

    @property
    def control_steps(self) -> int:
        """Control steps simulated over all seeds (a diverged seed stops counting)."""
        steps_per_cycle = int(round(self.period / self.dt))
        finished = np.where(self.diverged, self.diverged_cycle + 1, self.cycles)
        return int(finished.sum() * steps_per_cycle)


def midpoint(traj: Cycle, dt: float) -> Cycle:
    """The desired trajectory (and its sensitivities) half a control period later, by a Taylor step:
    ``q + dt/2 qd + dt^2/8 qdd``, ``qd + dt/2 qdd``, and the mean of this and the next step's ``qdd`` (the cycle is
    treated as periodic for the last step). A torque held over ``[t_k, t_k + dt]`` then feeds the motion of the
    interval's middle, which removes the half-period lag of a zero-order hold to first order."""

    def shift(q, qd, qdd, axis):
        qdd_next = np.roll(qdd, -1, axis=axis)
        return q + 0.5 * dt * qd + 0.125 * dt**2 * qdd, qd + 0.5 * dt * qdd, 0.5 * (qdd + qdd_next)

    q, qd, qdd = shift(traj.q, traj.qd, traj.qdd, axis=1)
    dq, dqd, dqdd = shift(traj.dq, traj.dqd, traj.dqdd, axis=0)
    return Cycle(q=q, qd=qd, qdd=qdd, dq=dq, dqd=dqd, dqdd=dqdd, end=traj.end)


def midpoint_step(step: Cycle, qdd_next: np.ndarray, dqdd_next: np.ndarray, dt: float) -> Cycle:
    """:func:`midpoint` for a single step (S, 1, n_dof), given the next step's acceleration and its sensitivity."""
    return Cycle(q=step.q + 0.5 * dt * step.qd + 0.125 * dt**2 * step.qdd, qd=step.qd + 0.5 * dt * step.qdd,
                 qdd=0.5 * (step.qdd + qdd_next[:, None]), dq=step.dq + 0.5 * dt * step.dqd + 0.125 * dt**2 * step.dqdd,
                 dqd=step.dqd + 0.5 * dt * step.dqdd, dqdd=0.5 * (step.dqdd + dqdd_next[None]), end=step.end)


def check_save_cycles(config: ExperimentConfig, cycles: int) -> None:
    """``run.save_cycles`` must name cycles that a run of ``cycles`` cycles has."""
    beyond = [int(c) for c in config.run.save_cycles if c not in ("first", "last") and int(c) >= cycles]
    if beyond:
        raise ConfigError(config.source, "run.save_cycles", f"cycle indices {beyond} are past the last cycle "
                                                            f"({cycles - 1}) of a {cycles}-cycle run",
                          "use indices below the number of cycles, or 'first'/'last'")


def resolve_period(config: ExperimentConfig, rng: np.random.Generator | None = None) -> float:
    """The primitive period [s]: the config's, or estimated by Fourier analysis from the first demonstration;
    rounded to a whole number of control steps."""
    dt = 1.0 / config.control.rate_hz
    period = config.primitive.period
    if period is None:
        demos = [j for j in config.joints if j.init.kind == "imitate"]
        if not demos:
            raise ConfigError(config.source, "primitive.period", "no period given and no demonstration to estimate "
                                                                 "it from", "set 'primitive.period' in seconds")
        t, q = sample_demonstration(demos[0], None, dt, rng or np.random.default_rng(0), config.source)
        try:
            period = estimate_period(q, float(np.mean(np.diff(t))))  # the demonstration's own sampling interval
        except ValueError as exc:
            raise ConfigError(config.source, f"joints.{demos[0].name}.init.imitate",
                              f"cannot estimate the period from this demonstration: {exc}",
                              "give primitive.period, or a demonstration that oscillates") from None
        log.info("estimated period %.6f s from the demonstration of %s", period, demos[0].name)
    steps = period * config.control.rate_hz
    if abs(steps - round(steps)) > 1e-6:
        if config.primitive.period is not None:
            raise ConfigError(config.source, "primitive.period",
                              f"{period} s is not a whole number of control steps at {config.control.rate_hz} Hz "
                              f"({steps:.4f} steps)", "choose period and control.rate_hz with period*rate_hz whole")
        log.info("rounding the estimated period %.6f s to %d control steps", period, round(steps))
    if round(steps) < 8:
        raise ConfigError(config.source, "control.rate_hz", f"only {round(steps)} control steps per period",
                          "raise control.rate_hz to at least 8 steps per period")
    return round(steps) / config.control.rate_hz


def sample_demonstration(joint: JointConfig, period: float | None, dt: float, rng: np.random.Generator,
                         source: str) -> tuple[np.ndarray, np.ndarray]:
    """Times (n,) [s] and angles (n,) [rad] of a joint's demonstration."""
    demo = joint.init.demo
    if isinstance(demo, SineDemo):
        demo_period = demo.period or period
        if demo_period is None:
            raise ConfigError(source, f"joints.{joint.name}.init.imitate.sine.period",
                              "the sine demonstration has no period and primitive.period is null",
                              "give the demonstration's period, or primitive.period")
        t = np.arange(int(round(DEMO_PERIODS * demo_period / dt))) * dt
        q = demo.offset + demo.amplitude * np.sin(2.0 * np.pi * t / demo_period + demo.phase)
        return t, q + demo.noise_std * rng.standard_normal(t.shape)
    assert isinstance(demo, CsvDemo)
    table = np.genfromtxt(demo.path, delimiter=",", names=True)
    names = table.dtype.names or ()
    for column in ("t", demo.column):
        if column not in names:
            raise ConfigError(demo.path, f"joints.{joint.name}.init.imitate.csv.column",
                              f"column '{column}' not in the CSV header {list(names)}",
                              "the CSV needs a 't' column [s] and the named joint column [rad]")
    t = np.atleast_1d(np.asarray(table["t"], dtype=float))
    steps = np.diff(t)
    if len(t) < 8 or np.any(steps <= 0) or np.ptp(steps) > 1e-6 * max(1.0, steps.mean()):
        raise ConfigError(demo.path, None, "the demonstration must be at least 8 uniformly spaced samples in time",
                          "resample it at a constant rate")
    return t - t[0], np.atleast_1d(np.asarray(table[demo.column], dtype=float))


class Experiment:
    """Builds everything a config describes and simulates batches of seeds.

    Args:
        config: The validated experiment.
        threads: Cores for Pinocchio's batched dynamics.
    """

    def __init__(self, config: ExperimentConfig, threads: int = 1):
        self.config = config
        self.threads = threads
        self.robot = Robot(config.robot.urdf, config.robot.package_dirs, config.robot.root_joint, config.source)
        self.law: FeedbackLaw = build_feedback_law(config, self.robot)
        self.dt = 1.0 / config.control.rate_hz
        self.period = resolve_period(config)
        p = config.primitive
        self.params = PrimitiveParameters(period=self.period, n_basis=p.n_basis, alpha_z=p.alpha_z,
                                          beta_z=p.beta_z, width=p.width)
        self.primitive = RhythmicPrimitive(self.params, self.dt)
        self.learn_dofs = np.array([i for i, j in enumerate(config.joints) if j.learn], dtype=int)
        self.loops = []  # the sampled PD loop of each role at the nominal configuration (fel.validation)
        if config.walker is None:  # a legged robot's base joints are unactuated and its loop closes through contacts
            check_roles(config, self.robot)
            _, baselines = self.initial_weights(config.run.seed)
            nominal = nominal_configuration(self.law, baselines, self.robot.nv)
            self.loops = check_gains(config, self.law, self.robot.mass_matrix(nominal))

    @property
    def steps_per_cycle(self) -> int:
        return self.primitive.steps

    # ---------------------------------------------------------------- initialization

    def initial_weights(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """``(theta, g)`` of one seed: (n_dof, n_basis) and (n_dof,)."""
        rng = np.random.default_rng(seed)
        p = self.params
        n_dof = len(self.config.joints)
        theta = np.zeros((n_dof, p.n_basis))
        g = np.zeros(n_dof)
        for i, joint in enumerate(self.config.joints):
            init = joint.init
            if init.kind == "imitate":
                t, q = sample_demonstration(joint, self.period, self.dt, rng, self.config.source)
                series = fit_fourier(t, q, self.period, max(1, p.n_basis // 2))
                times = self.primitive.times
                q_demo, qd_demo, qdd_demo = series.evaluate(times)
                g[i] = init.baseline if init.baseline is not None else float(series.constant[0])
                theta[i] = imitate(p, times, q_demo, qd_demo, qdd_demo, np.array([g[i]]))[0]
            elif init.kind == "random":
                g[i] = init.baseline
                theta[i] = p.alpha_z * p.beta_z * init.std * rng.standard_normal(p.n_basis)
            else:
                g[i] = init.baseline
        return theta, g

    # ---------------------------------------------------------------- simulation

    def run(self, seeds: list[int], cycles: int | None = None,
            progress: Callable[[int], None] | None = None,
            on_step: Callable[[np.ndarray, np.ndarray], None] | None = None) -> RunResult:
        """Simulate ``cycles`` periods for each seed (as one batch) with learning; ``progress(cycle)`` after each
        cycle, ``on_step(q, q_desired)`` (S, nq) after each control step (a live viewer)."""
        config = self.config
        cycles = cycles or config.run.cycles
        law, robot = self.law, self.robot
        n_seeds, nv, n_steps = len(seeds), robot.nv, self.steps_per_cycle
        dt, substeps = self.dt, config.control.substeps

        initial = [self.initial_weights(seed) for seed in seeds]
        theta = np.stack([w for w, _ in initial])
        g = np.stack([b for _, b in initial])
        theta_initial = theta.copy()
        state = self.primitive.settle(theta, g)

        plant = BatchPlant(robot, n_seeds, self.threads)
        learner = FeedbackErrorLearner(config.learning.step, self.learn_dofs, law.error_projection())
        gain_q, gain_v = law.gains()
        gain_q_t, gain_v_t = np.ascontiguousarray(gain_q.T), np.ascontiguousarray(gain_v.T)
        actuation_t = np.ascontiguousarray(law.actuation.T)
        learn_joints = law.joints[self.learn_dofs]
        stabilizing = law.stabilizing

        feedback = np.full((n_seeds, cycles), np.nan)
        step_sizes = np.zeros((n_seeds, cycles))
        diverged = np.zeros(n_seeds, bool)
        diverged_cycle = np.full(n_seeds, -1)
        reasons = [""] * n_seeds
        target_error = np.full(n_seeds, np.nan)
        save = self._cycles_to_save(cycles)
        saved: dict[int, SavedCycle] = {}

        q = v = None
        q_log = np.zeros((n_seeds, n_steps, nv))
        v_log = np.zeros((n_seeds, n_steps, nv))
        fb_log = np.zeros((n_seeds, n_steps, len(law.names)))
        online = config.learning.update == "online"
        curvature = None  # online: the normalizer sum_k J_k^T P J_k of the previous cycle
        for cycle in range(cycles):
            learning = config.learning.skip_cycles <= cycle < cycles - 1
            cycle_alpha = learner.step_size(None, curvature) if online and curvature is not None else None
            if online:
                plan = self._online_plan(n_seeds, n_steps)
                size = len(self.learn_dofs) * self.params.n_basis
                pending = np.zeros((n_seeds, size, size))
            else:
                traj = self.primitive.cycle(theta, g, state)
                plan = self._cycle_plan(traj, plant)
            q_des, v_des, u_ff, base = plan["q_des"], plan["v_des"], plan["u_ff"], plan["base"]
            if q is None:
                y0 = state if online else PrimitiveState(traj.q[:, 0], traj.qd[:, 0], None, None)
                q, v = initial_plant_state(law, y0.q, y0.qd, nv)
                q0, v0 = q.copy(), v.copy()
            for k in range(n_steps):
                if online:
                    state = self._online_step(plan, k, theta, g, state, plant)
                q_log[:, k] = q
                v_log[:, k] = v
                u_fb = base[:, k] - q @ gain_q_t - v @ gain_v_t
                fb_log[:, k] = u_fb
                plant.step(q, v, u_ff[:, k] + u_fb @ actuation_t, dt, substeps)
                if on_step is not None:
                    on_step(q, q_des[:, k])
                if online:
                    jac = self._torque_sensitivity(*plan["feed_step"], learn_joints)  # (S, 1, nv, n_l, n_b)
                    pending += learner.curvature(jac)
                    if learning and curvature is not None:
                        error_k = ((u_fb * law.error_mask) @ actuation_t)[:, None]
                        error_k[diverged] = 0.0
                        update = learner.update(theta, jac, error_k, ~diverged, alpha=cycle_alpha,
                                                count=k == n_steps - 1)
                        step_sizes[:, cycle] = update.alpha

            masked = fb_log * law.error_mask
            error = masked @ actuation_t
            feedback[:, cycle] = np.abs(masked).sum(axis=2).mean(axis=1)
            torque = u_ff + fb_log @ actuation_t
            was_diverged = diverged.copy()
            newly = self._check_divergence(q_log, q, v, stabilizing, torque) & ~was_diverged
            for s in np.flatnonzero(newly):
                diverged[s], diverged_cycle[s] = True, cycle
                reasons[s] = self._divergence_reason(q_log[s], stabilizing, torque[s])
                log.warning("seed %d diverged in cycle %d: %s", seeds[s], cycle, reasons[s])
            feedback[was_diverged, cycle] = np.nan
            q[diverged], v[diverged] = q0[diverged], v0[diverged]  # park diverged seeds where dynamics are harmless
            error[diverged] = 0.0
            active = ~diverged

            if cycle in save:
                saved[cycle] = SavedCycle(index=cycle, t=(cycle * n_steps + np.arange(n_steps)) * dt,
                                          q=q_log.copy(), v=v_log.copy(), q_desired=q_des, v_desired=v_des,
                                          u_ff=u_ff, u_fb=fb_log @ actuation_t, error=error,
                                          q_d=q_des[:, :, law.joints])
            if cycle == cycles - 1:
                y_des = law.coordinates(q_des)[:, :, stabilizing]
                target_error = np.abs(y_des - law.target[stabilizing]).max(axis=(1, 2)) if stabilizing.any() \
                    else np.zeros(n_seeds)
            if online:
                curvature = pending
            else:
                if learning:
                    jac = self._torque_sensitivity(*plan["feed"], learn_joints)
                    update = learner.update(theta, jac, error, active)
                    step_sizes[:, cycle] = update.alpha
                state = traj.end
            if progress is not None:
                progress(cycle)

        target_error[diverged] = np.nan
        return RunResult(seeds=list(seeds), cycles=cycles, period=self.period, dt=dt, feedback_per_cycle=feedback,
                         diverged=diverged, diverged_cycle=diverged_cycle, divergence_reason=reasons,
                         target_error=target_error, theta_initial=theta_initial, theta_final=theta.copy(),
                         step_sizes=step_sizes, saved=saved, primitive_names=law.names)

    # ---------------------------------------------------------------- the desired trajectory of a cycle

    def _cycle_plan(self, traj: Cycle, plant: BatchPlant) -> dict:
        """Per-cycle updates: the whole cycle's desired trajectory, ``u_ff`` and feedback references at once."""
        feed = traj if self.config.control.feedforward == "sample" else midpoint(traj, self.dt)
        q_des, v_des, a_des = self._full_configuration(traj)
        q_ff, v_ff, a_ff = (q_des, v_des, a_des) if feed is traj else self._full_configuration(feed)
        return {"q_des": q_des, "v_des": v_des, "u_ff": plant.inverse_dynamics(q_ff, v_ff, a_ff),
                "base": self.law.feedback_base(traj.q, traj.qd), "feed": (q_ff, v_ff, a_ff, feed)}

    def _online_plan(self, n_seeds: int, n_steps: int) -> dict:
        """Online updates: buffers that :meth:`_online_step` fills one control step at a time."""
        nv, n_roles = self.robot.nv, len(self.law.names)
        return {"q_des": np.zeros((n_seeds, n_steps, nv)), "v_des": np.zeros((n_seeds, n_steps, nv)),
                "u_ff": np.zeros((n_seeds, n_steps, nv)), "base": np.zeros((n_seeds, n_steps, n_roles))}

    def _online_step(self, plan: dict, k: int, theta, g, state: PrimitiveState, plant: BatchPlant
                     ) -> PrimitiveState:
        """Fill step ``k`` of an online plan from the primitive's current state and weights; returns the next
        state (the weights held over this step)."""
        primitive = self.primitive
        qdd, dqdd = primitive.sample(theta, g, state, k)
        following = primitive.advance(theta, g, state, k)
        here = Cycle(q=state.q[:, None], qd=state.qd[:, None], qdd=qdd[:, None], dq=state.dq[None],
                     dqd=state.dqd[None], dqdd=dqdd[None], end=following)
        sample_point = self._full_configuration(here)
        q_des, v_des, _ = sample_point
        cycle, feed = here, sample_point
        if self.config.control.feedforward == "midpoint":
            qdd_next, dqdd_next = primitive.sample(theta, g, following, k + 1)
            cycle = midpoint_step(here, qdd_next, dqdd_next, self.dt)
            feed = self._full_configuration(cycle)
        plan["q_des"][:, k] = q_des[:, 0]
        plan["v_des"][:, k] = v_des[:, 0]
        plan["u_ff"][:, k] = plant.inverse_dynamics(*feed)[:, 0]
        plan["base"][:, k] = self.law.feedback_base(state.q[:, None], state.qd[:, None])[:, 0]
        plan["feed_step"] = (*feed, cycle)
        return following

    def forward_trajectory(self, saved: SavedCycle, seed_index: int) -> tuple[np.ndarray, np.ndarray, str]:
        """For Fig. 3: the first learning joint's forward trajectory and system output over a saved cycle [rad],
        and the joint's name."""
        dof = int(self.learn_dofs[0])
        joint = self.law.joints[dof]
        return saved.q_desired[seed_index, :, joint], saved.q[seed_index, :, joint], self.law.names[dof]

    def _full_configuration(self, traj: Cycle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The primitive's ``(q_d, qd_d, qdd_d)`` put into full (S, N, nv) joint vectors."""
        joints = self.law.joints
        shape = traj.q.shape[:2] + (self.robot.nv,)
        full = [np.zeros(shape) for _ in range(3)]
        for array, part in zip(full, (traj.q, traj.qd, traj.qdd)):
            array[:, :, joints] = part
        return full[0], full[1], full[2]

    def _torque_sensitivity(self, q_des, v_des, a_des, traj: Cycle, learn_joints) -> np.ndarray:
        if self.config.learning.gradient == "mass_matrix":
            return torque_sensitivity(self.robot.mass_matrices(q_des), traj.dqdd, learn_joints)
        dfdq, dfdv, mass = self.robot.inverse_dynamics_derivatives(q_des, v_des, a_des)
        return torque_sensitivity(mass, traj.dqdd, learn_joints, dfdq, traj.dq, dfdv, traj.dqd)

    def _cycles_to_save(self, cycles: int) -> set[int]:
        chosen = set()
        for item in self.config.run.save_cycles:
            if item == "first":
                chosen.add(0)
            elif item == "last":
                chosen.add(cycles - 1)
            elif int(item) < cycles:
                chosen.add(int(item))
        return chosen

    def _check_divergence(self, q_log: np.ndarray, q: np.ndarray, v: np.ndarray, stabilizing: np.ndarray,
                          torque: np.ndarray | None = None) -> np.ndarray:
        """Seeds (S,) whose cycle left the meaningful region: a NaN state, a stabilized coordinate farther than
        ``run.max_angle_error`` from its target, a joint far past its URDF limit, or (given the applied ``torque``
        (S, N, nv)) a torque far beyond the URDF effort limit."""
        finite = np.isfinite(q_log).all(axis=(1, 2)) & np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)
        bad = ~finite
        with np.errstate(invalid="ignore"):
            if stabilizing.any():
                y = self.law.coordinates(q_log)[:, :, stabilizing]
                far = np.abs(y - self.law.target[stabilizing]) > self.config.run.max_angle_error
                bad |= far.any(axis=(1, 2))
            bad |= (self._limit_excess(q_log) > 0).any(axis=(1, 2))
            if torque is not None:
                bad |= (self._effort_excess(torque) > 0).any(axis=(1, 2))
        return bad

    def _limit_excess(self, q: np.ndarray) -> np.ndarray:
        """How far (..., nq) each joint is past its URDF limit beyond the allowed overshoot [rad or m]; joints
        without a range (``lower == upper``) count as never past."""
        lower, upper = self.robot.position_limits
        span = upper - lower
        has_range = np.isfinite(span) & (span > 0)
        margin = LIMIT_OVERSHOOT * np.where(has_range, span, 0.0)
        excess = np.maximum(lower - margin - q, q - upper - margin)
        return np.where(has_range, excess, -np.inf)

    def _effort_excess(self, torque: np.ndarray) -> np.ndarray:
        """``|tau| - EFFORT_OVERSHOOT * effort`` (..., nv) [N m]; unactuated (effort 0) joints never count."""
        effort = self.robot.effort_limit
        return np.where(effort > 0, np.abs(torque) - EFFORT_OVERSHOOT * effort, -np.inf)

    def _divergence_reason(self, q_log: np.ndarray, stabilizing: np.ndarray, torque: np.ndarray | None = None
                           ) -> str:
        """Why one seed's cycle (q_log (N, nq), torque (N, nv)) was judged diverged."""
        if not np.isfinite(q_log).all():
            return "the state became NaN/inf (the sampled loop is unstable: lower the gains or raise control.rate_hz)"
        names = self.robot.joint_names
        if stabilizing.any():
            y = self.law.coordinates(q_log)[:, stabilizing]
            deviation = np.abs(y - self.law.target[stabilizing])
            k, j = np.unravel_index(int(np.argmax(deviation)), deviation.shape)
            if deviation[k, j] > self.config.run.max_angle_error:
                name = np.array(self.law.names)[stabilizing][j]
                return (f"stabilized coordinate of '{name}' was {math.degrees(deviation[k, j]):.1f} deg from its "
                        f"target at step {k} (limit run.max_angle_error = {self.config.run.max_angle_error} rad)")
        excess = self._limit_excess(q_log)
        if (excess > 0).any():
            k, i = np.unravel_index(int(np.argmax(excess)), excess.shape)
            lower, upper = self.robot.position_limits
            return (f"joint '{names[i]}' reached {q_log[k, i]:.3g} at step {k}, far past its URDF limits "
                    f"[{lower[i]:.3g}, {upper[i]:.3g}] (allowed overshoot {LIMIT_OVERSHOOT:g} of the range)")
        if torque is not None:
            effort = self.robot.effort_limit
            excess = self._effort_excess(torque)
            if (excess > 0).any():
                k, i = np.unravel_index(int(np.argmax(excess)), excess.shape)
                return (f"joint '{names[i]}' needed a torque of {torque[k, i]:.4g} at step {k}, "
                        f"{abs(torque[k, i]) / effort[i]:.3g} times its URDF effort limit {effort[i]:.4g} "
                        f"(allowed {EFFORT_OVERSHOOT:g} times): lower the gains or slow the motion")
        return "diverged (no single cause found)"


def build_experiment(config: ExperimentConfig, threads: int = 1):
    """The experiment a config describes: a fixed-base robot (:class:`Experiment`) or, with a ``walker`` section, a
    legged robot on the ground (:class:`fel.walker.WalkerExperiment`)."""
    if config.walker is not None:
        from fel.walker import WalkerExperiment

        return WalkerExperiment(config, threads)
    return Experiment(config, threads)
