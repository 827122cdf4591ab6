"""The experiment core: one cycle skeleton that every kind of experiment (fixed-base arm, walker) shares.

One run simulates a batch of seeds for ``cycles`` periods of the primitive; each cycle is::

    primitive -> feedforward u_ff -> N control steps (u_fb, plant) -> learning error e -> update of theta
              -> divergence -> saving

:meth:`ExperimentBase.run` owns that order, the weights ``theta`` (S, n_dof, n_basis), the learner
(:mod:`fel.learning.learner`), the per-cycle feedback, the saved cycles and the result. A kind supplies only what
differs. Its stepping interface is public: ``start_rollout`` (its plant and logs), ``begin_cycle`` (the cycle's
desired trajectory and ``u_ff``), ``control_step`` (feedback, actuation, plant, stops), ``end_cycle`` (the cycle's
learning error and statistics), ``shift_primitive`` (shared by the kinds, here) and ``learn_model`` (the model's
update from a closed cycle); :meth:`ExperimentBase.run`'s loop and :class:`fel.Controller` (one seed, one control step
per call) both drive a kind through it. The rest is the run's own: the hooks ``_save_cycle``, ``_target_error`` and
``_extras``.

Seed ``s`` is the integer fed to ``numpy.random.default_rng``; it draws the random initial weights and any noise in a
demonstration, so a seed gives the same run whatever other seeds run beside it.
"""

from __future__ import annotations

import abc
import logging
from collections.abc import Callable
from typing import Any

import numpy as np

from fel.check.sampled_loop import LoopEstimate
from fel.check.validation import GainReport
from fel.config.core import ExperimentConfig
from fel.config.joints import CsvDemo, JointConfig
from fel.errors import ConfigError
from fel.experiment.result import SAVED_ARRAYS, Extras, JointRange, RunResult, SavedCycle
from fel.learning.learner import CycleOutcome, Learner, StepSignal
from fel.learning.registry import build_learner
from fel.model.robot import Robot
from fel.plant.world import check_changes
from fel.primitive.demonstration import resolve_period, sample_demonstration
from fel.primitive.imitation import fit_fourier, imitate
from fel.primitive.rhythmic import PrimitiveParameters, RhythmicPrimitive

log = logging.getLogger(__name__)

# on_step(q, q_desired, stance_foot) after every control step: (S, nq), (S, nq), (S,) contact index or None
StepCallback = Callable[[np.ndarray, np.ndarray, "np.ndarray | None"], None]


class SeedStatus:
    """Which seeds of a batch still run, and for the others when and why they stopped (diverged or fell)."""

    def __init__(self, seeds: list[int]):
        self.seeds = list(seeds)
        self.active = np.ones(len(seeds), dtype=bool)
        self.stopped_cycle = np.full(len(seeds), -1)
        self.reasons = [""] * len(seeds)

    def stop(self, index: int, cycle: int, reason: str) -> None:
        """Seed number ``index`` of the batch stops in ``cycle``; it is recorded, never raised."""
        self.active[index] = False
        self.stopped_cycle[index] = cycle
        self.reasons[index] = reason
        log.warning("seed %d stopped in cycle %d: %s", self.seeds[index], cycle, reason)


def park_non_finite(theta: np.ndarray, g: np.ndarray, status: SeedStatus) -> None:
    """Park the seeds whose initial weights are not finite, before the first cycle (in place).

    A seed whose initial primitive is not finite (an extreme basis width, huge demonstration values) has diverged
    before its first cycle: it is recorded as diverged in cycle 0 (``status.stop``) and parked at zero weights, which
    simulate safely.

    Args:
        theta: (S, n_dof, n_basis) the batch's initial weights; a non-finite seed's row is set to 0.
        g: (S, n_dof) [rad] their baselines; likewise.
        status: the batch's seeds (S of them), where the stop is recorded.
    """
    for i in range(len(status.seeds)):
        if not (np.isfinite(theta[i]).all() and np.isfinite(g[i]).all()):
            status.stop(i, 0, "the primitive's initial weights are not finite (NaN/inf): the demonstration's values "
                              "or primitive.width are too extreme to fit")
            theta[i] = 0.0
            g[i] = 0.0


def _fill_unsimulated(saved: dict[int, SavedCycle], save: set[int], template: SavedCycle, period: float) -> None:
    """The cycles to save that were never simulated (every seed stopped first) as NaN records, so that batches
    merge and the run folder says truthfully that nothing was simulated there."""
    for cycle in sorted(save - set(saved)):
        arrays = {name: np.full_like(getattr(template, name), np.nan, dtype=float) for name in SAVED_ARRAYS}
        q_d = None if template.q_d is None else np.full_like(template.q_d, np.nan, dtype=float)
        saved[cycle] = SavedCycle(index=cycle, t=template.t + (cycle - template.index) * period, q_d=q_d, **arrays)


def check_save_cycles(config: ExperimentConfig, cycles: int) -> None:
    """``run.save_cycles`` and ``plant.changes`` must name cycles that a run of ``cycles`` cycles has; a walker's push
    after the run's end is warned about (it would never happen)."""
    from fel.config.walker_checks import warn_late_push

    check_changes(config, cycles)
    warn_late_push(config, cycles)
    beyond = [int(c) for c in config.run.save_cycles if c not in ("first", "last") and int(c) >= cycles]
    if beyond:
        raise ConfigError(config.source, "run.save_cycles", f"cycle indices {beyond} are past the last cycle "
                                                            f"({cycles - 1}) of a {cycles}-cycle run",
                          "use indices below the number of cycles, or 'first'/'last'")


class ExperimentBase(abc.ABC):
    """Everything a config describes, built, and the shared cycle skeleton (see the module docstring).

    Attributes:
        config, robot, dt [s] (control period), period [s], params, primitive.
        learn_dofs: (n_learn,) the primitive DoFs whose weights learn.
        primitive_names: what each primitive DoF drives.
        loops: the sampled PD loop of each role (fixed base, see :mod:`fel.check.sampled_loop`); empty for a walker.
        gain_report: the coupled sampled-loop check of all roles together (fixed base), or None.
        contact_frames: frames the ``stance_foot`` of a step indexes into; empty for a fixed base.
    """

    learn_dofs: np.ndarray
    primitive_names: tuple[str, ...]

    def __init__(self, config: ExperimentConfig):
        self.config = config
        self.robot = Robot(config.robot.urdf, config.robot.package_dirs, config.robot.root_joint, config.source)
        self.dt = 1.0 / config.control.rate_hz
        self.period = resolve_period(config)
        p = config.primitive
        self.params = PrimitiveParameters(period=self.period, n_basis=p.n_basis, alpha_z=p.alpha_z,
                                          beta_z=p.beta_z, width=p.width)
        self.primitive = RhythmicPrimitive(self.params, self.dt)
        self.loops: list[LoopEstimate] = []
        self.gain_report: GainReport | None = None  # the coupled sampled-loop check (fixed base)
        self.contact_frames: tuple[str, ...] = ()
        self._csv_imitations: dict[int, tuple[float, np.ndarray]] = {}  # initial_weights' fits of CSV demonstrations

    @property
    def steps_per_cycle(self) -> int:
        return self.primitive.steps

    def initial_weights(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """``(theta, g)`` of one seed: (n_dof, n_basis) and (n_dof,) [rad]."""
        rng = np.random.default_rng(seed)
        p = self.params
        n_dof = len(self.config.joints)
        theta = np.zeros((n_dof, p.n_basis))
        g = np.zeros(n_dof)
        for i, joint in enumerate(self.config.joints):
            init = joint.init
            if init.kind == "imitate":
                g[i], theta[i] = self._imitated(i, joint, rng)
            elif init.kind == "random":
                g[i] = init.baseline
                theta[i] = p.alpha_z * p.beta_z * init.std * rng.standard_normal(p.n_basis)
            else:
                g[i] = init.baseline
        return theta, g

    def _imitated(self, i: int, joint: JointConfig, rng: np.random.Generator) -> tuple[float, np.ndarray]:
        """``(g, theta)`` of primitive DoF ``i`` imitating its demonstration: the least-squares fit of its Fourier
        series (imitation.py). A CSV demonstration draws nothing from ``rng``, so its fit is the same for every seed
        and is made once per experiment; a sine's noise is each seed's own."""
        cache = self._csv_imitations
        if i in cache:
            return cache[i]  # the caller copies it into its own arrays
        p = self.params
        t, q = sample_demonstration(joint, self.period, self.dt, rng, self.config.source)
        series = fit_fourier(t, q, self.period, max(1, p.n_basis // 2))
        times = self.primitive.times
        q_demo, qd_demo, qdd_demo = series.evaluate(times)
        g = joint.init.baseline if joint.init.baseline is not None else float(series.constant[0])
        theta = imitate(p, times, q_demo, qd_demo, qdd_demo, np.array([g]))[0]
        if isinstance(joint.init.demo, CsvDemo):
            cache[i] = (g, theta)
        return g, theta

    def cycles_to_save(self, cycles: int) -> set[int]:
        """The cycle indices ``run.save_cycles`` names in a run of ``cycles`` cycles."""
        chosen = set()
        for item in self.config.run.save_cycles:
            if item == "first":
                chosen.add(0)
            elif item == "last":
                chosen.add(cycles - 1)
            elif int(item) < cycles:
                chosen.add(int(item))
        return chosen

    def run(self, seeds: list[int], cycles: int | None = None, progress: Callable[[int], None] | None = None,
            on_step: StepCallback | None = None) -> RunResult:
        """Simulate ``cycles`` periods for each seed (as one batch) with learning; ``progress(cycle)`` after each
        cycle, ``on_step(q, q_desired, stance_foot)`` after each control step (a live viewer)."""
        cycles = cycles or self.config.run.cycles
        initial = [self.initial_weights(seed) for seed in seeds]
        theta = np.stack([w for w, _ in initial])
        g = np.stack([b for _, b in initial])
        theta_initial = theta.copy()
        learner = build_learner(self.config.learning, self.learn_dofs, self.error_projection(), len(seeds), cycles,
                                self.target_stiffness(), self.period)
        status = SeedStatus(seeds)
        park_non_finite(theta, g, status)
        rollout = self.start_rollout(theta, g, status, learner, cycles)
        feedback = np.full((len(seeds), cycles), np.nan)
        save, saved = self.cycles_to_save(cycles), {}
        target_error = np.full(len(seeds), np.nan)
        n_steps = self.steps_per_cycle
        for cycle in range(cycles):
            learner.start_cycle(cycle)
            self.begin_cycle(rollout, theta, g, cycle)
            for k in range(n_steps):
                step = self.control_step(rollout, theta, g, cycle, k)
                if on_step is not None:
                    on_step(step.q, step.q_desired, step.stance_foot)
                if learner.online:
                    learner.observe(theta, step, status.active, k == n_steps - 1)
            outcome = self.end_cycle(rollout, cycle)
            feedback[:, cycle] = outcome.feedback
            before = theta.copy() if learner.shifts_primitive else None
            learner.finish_cycle(theta, outcome, status.active)
            if before is not None:
                self.shift_primitive(rollout, theta - before)
            self.learn_model(rollout, cycle)
            if cycle in save:
                saved[cycle] = self._save_cycle(rollout, cycle)
            if cycle == cycles - 1:
                target_error = self._target_error(rollout)
            if progress is not None:
                progress(cycle)
            if not status.active.any() and cycle < cycles - 1:  # every seed has stopped: nothing left to simulate
                _fill_unsimulated(saved, save, self._save_cycle(rollout, cycle), self.period)
                log.warning("every seed stopped by cycle %d of %d: the run stops there", cycle, cycles)
                break
        extras = self._extras(rollout, feedback, status, cycles)
        extras.summary_per_seed.update(learner.summary_per_seed())
        learned_torque = learner.feedforward_offset()
        if learned_torque is not None:  # a torque learner (ILC): what it learned, for the run folder
            extras.rollouts_per_seed["ilc_torque"] = learned_torque
        target_error[~status.active] = np.nan
        return RunResult(seeds=list(seeds), cycles=cycles, period=self.period, dt=self.dt,
                         feedback_per_cycle=feedback, diverged=~status.active, diverged_cycle=status.stopped_cycle,
                         divergence_reason=status.reasons, target_error=target_error, theta_initial=theta_initial,
                         theta_final=theta.copy(), step_sizes=learner.step_sizes, saved=saved,
                         primitive_names=self.primitive_names, extras=extras, joint_ranges=self.learning_ranges())

    def shared_state(self) -> Any:
        """What the workers of a run may take from this experiment instead of computing it again (picklable; None:
        nothing). A walker: its orbit and LQR."""
        return None

    def learning_ranges(self) -> tuple[JointRange, ...]:
        """The URDF ranges of the joints the learning primitive DoFs drive, for the ``drifting`` status (a walker's
        DoFs are absolute angles, not joints: none)."""
        lower, upper = self.robot.position_limits
        ranges = []
        for dof in self.learn_dofs:
            name = self.primitive_names[dof]
            if name in self.robot.joint_names:
                index = self.robot.joint_index(name)
                ranges.append(JointRange(dof=int(dof), name=name, lower=float(lower[index]),
                                         upper=float(upper[index])))
        return tuple(ranges)

    # ---------------------------------------------------------------- what a kind supplies

    def target_stiffness(self) -> np.ndarray | None:
        """(n_stab,) [N m/rad] the Kp of the stabilizing roles, in the order of the target residual; None if the
        kind offers no target residual."""
        return None

    @abc.abstractmethod
    def error_projection(self) -> np.ndarray:
        """P (nv, nv): the orthogonal projector onto the torque directions of the learning error."""

    @abc.abstractmethod
    def forward_trajectory(self, saved: SavedCycle, seed_index: int) -> tuple[np.ndarray, np.ndarray, str]:
        """For Figs. 3 and 6: a learning DoF's forward trajectory and system output over a saved cycle [rad] (N,),
        and its name."""

    def forward_trajectories(self, saved: SavedCycle, seed_index: int) -> list[tuple[np.ndarray, np.ndarray, str]]:
        """:meth:`forward_trajectory` of every learning DoF (Fig. 3 has a row for each); one unless overridden."""
        return [self.forward_trajectory(saved, seed_index)]

    # ---------------------------------------------------------------- the stepping interface

    @abc.abstractmethod
    def start_rollout(self, theta: np.ndarray, g: np.ndarray, status: SeedStatus, learner: Learner,
                      cycles: int) -> Any:
        """The kind's rollout state for a batch (plant, primitive state, logs); ``learner.online`` says whether
        ``theta`` changes within a cycle, and ``learner.feedforward_offset()`` adds to ``u_ff``. The rollout's
        ``state`` is the primitive's :class:`~fel.primitive.rhythmic.PrimitiveState` at the next step."""

    @abc.abstractmethod
    def begin_cycle(self, rollout: Any, theta: np.ndarray, g: np.ndarray, cycle: int) -> None:
        """Prepare a cycle (for per-cycle learning: its whole desired trajectory and ``u_ff``)."""

    @abc.abstractmethod
    def control_step(self, rollout: Any, theta: np.ndarray, g: np.ndarray, cycle: int, k: int) -> StepSignal:
        """Control step ``k``: desired state, ``u_ff``, ``u_fb``, the plant's motion; stop seeds that fell."""

    @abc.abstractmethod
    def end_cycle(self, rollout: Any, cycle: int) -> CycleOutcome:
        """Close a cycle: its learning error and feedback; stop seeds that diverged."""

    def shift_primitive(self, rollout: Any, change: np.ndarray) -> None:
        """Move the primitive's state at the cycle boundary (``rollout.state``) onto the limit cycle of the changed
        weights (``change`` (S, n_dof, n_basis)), for learners with ``shifts_primitive``. The periodic solution of
        Eq. 1 is linear in theta, and the state's sensitivities are those of the limit cycle at phase 0: adding them
        times the change puts the primitive on the new limit cycle, with no transient (a jump of ``q_d`` and ``qd_d``
        at the boundary instead of a spike of ``qdd_d`` after it)."""
        state = rollout.state
        state.q = state.q + change @ state.dq_dtheta
        state.qd = state.qd + change @ state.dqd_dtheta

    # ---------------------------------------------------------------- the run's own hooks

    @abc.abstractmethod
    def _save_cycle(self, rollout: Any, cycle: int) -> SavedCycle:
        """The record of the cycle just closed."""

    @abc.abstractmethod
    def _target_error(self, rollout: Any) -> np.ndarray:
        """(S,) [rad] the stabilized coordinates of the cycle just closed, on the forward trajectory, from their
        targets (largest over the cycle)."""

    def learn_model(self, rollout: Any, cycle: int) -> None:
        """Update the controller's model from the cycle just closed (``learning.model.learn``); by default the model
        does not learn."""
        return None

    def _extras(self, rollout: Any, feedback: np.ndarray, status: SeedStatus, cycles: int) -> Extras:
        """The kind's own results, after the last cycle."""
        return Extras()
