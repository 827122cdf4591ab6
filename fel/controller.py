"""A step API for a real robot: ``fel.Controller``, one control step per call, learning at the cycle boundaries.

The robot's own loop owns time and the plant; fel maps a measured state to a torque (docs/real-robot.md)::

    with fel.Controller(config, seed=0) as controller:
        q, v = controller.initial_state()             # (nv,) [rad, rad/s]: bring the robot here, at rest
        while running:                                # every dt [s] (controller.dt)
            tau = controller.command(q_meas, v_meas)  # (nv,) [N m]: hold it for dt

Underneath, :meth:`Controller.command` drives :class:`fel.experiment.FixedBaseExperiment` through its public stepping
interface (``start_rollout``, ``begin_cycle``, ``control_step``, ``end_cycle``, ``shift_primitive``: what
:meth:`fel.experiment.ExperimentBase.run`'s loop steps a batch with; and ``plan_cycle``, to plan a cycle ahead) with
one seed (S = 1) on a world whose ``measure()`` returns the state handed to ``command`` and whose ``apply(tau)``
keeps the torque to return (:class:`MeasuredWorld`): the batched simulation and the controller share every line of
control and learning code. Each call is one control step ``k`` of the current cycle (N = T / dt steps): ``u_fb``
from the measured state, ``tau = u_ff + B u_fb``. The call that starts a new cycle first closes the last one with the
measured state (its learning error, feedback and divergence check, ``end_cycle``: on the worker, by default).

Learning (per-cycle rules: the second-order rule, Eq. 10, ILC): ``synchronous=True`` computes the update in the call
that closes the cycle (blocking, as ``fel run`` does: the same numbers). The default hands the closed cycle to a worker
thread (``end_cycle``, then ``learner.finish_cycle``: the rule's linearization and solve, then the next cycle's
desired motion for the new weights) and applies the new weights at the first cycle boundary after the worker has
finished; until then the controller keeps running the current weights. A cycle run while an update was being
computed is measured (its feedback is recorded) but not learned from: its data belong to the weights being replaced;
so is a cycle with a clipped torque or missed ticks. Online rules (``learning.update: online``) learn at every
control step, inside ``command``, as in simulation. See docs/real-robot.md.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
from concurrent.futures import Future, ThreadPoolExecutor, wait
from pathlib import Path

import numpy as np

from fel.config.core import ExperimentConfig
from fel.config.plant import PlantConfig
from fel.control.learning_thread import FeedforwardOffset, ModelHandoff, on_worker, same_offset, with_own_robot_data
from fel.control.step_guard import CycleBook, CycleReport, Lifecycle, TorqueLimit, controller_arguments, measured_state
from fel.errors import ConfigError, ControllerError
from fel.experiment.base import SeedStatus, park_non_finite
from fel.experiment.fixed_base import FixedBaseExperiment
from fel.experiment.fixed_base_cycle import FixedBaseRollout
from fel.learning.learner import CycleOutcome
from fel.learning.registry import build_learner
from fel.plant.world import World

log = logging.getLogger(__name__)

__all__ = ["Controller", "MeasuredWorld"]

class MeasuredWorld(World):
    """The world of a robot that fel does not simulate: one copy (S = 1) whose state is whatever was measured.

    ``hold(q, v)`` stores the state handed to :meth:`Controller.command`, ``measure()`` returns it (1, nv), and
    ``apply(tau)`` keeps the torque (1, nv) [N m] instead of stepping an engine. ``reset`` and ``park`` cannot move a
    real robot: they do nothing (the robot's owner puts it at :meth:`Controller.initial_state`)."""

    def __init__(self, nv: int):  # no engine, no noise, no latency: the robot has its own
        self.nv = nv
        self.q = np.zeros((1, nv))
        self.v = np.zeros((1, nv))
        self.tau = np.zeros((1, nv))

    def hold(self, q: np.ndarray, v: np.ndarray) -> None:
        """The measured state of this step, ``q, v`` (nv,) [rad, rad/s]."""
        self.q[0] = q
        self.v[0] = v

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        return None

    def park(self, stopped: np.ndarray, q: np.ndarray, v: np.ndarray) -> None:
        return None

    def begin_cycle(self, cycle: int, steps: int) -> None:
        return None

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q, self.v

    def apply(self, tau: np.ndarray) -> None:
        self.tau = tau


class _MeasuredExperiment(FixedBaseExperiment):
    """The fixed-base experiment acting on a :class:`MeasuredWorld` instead of the ``plant:`` section's world."""

    def __init__(self, config: ExperimentConfig):
        super().__init__(config)
        self.measured = MeasuredWorld(self.robot.nv)

    def make_world(self, seeds: list[int], cycles: int) -> World:
        return self.measured


def _check_config(config: ExperimentConfig) -> None:
    if config.walker is not None:
        raise ConfigError(config.source, "walker", "fel.Controller drives fixed-base robots only, and this config "
                                                   "describes a walker (a floating base on the ground)",
                          "remove the walker: section (a robot bolted to the world), or run the walker in "
                          "simulation with fel run")
    if config.plant != PlantConfig():
        log.warning("%s: the plant: section is ignored by fel.Controller: its world is the robot that calls "
                    "command()", config.source)


class Controller:
    """One seed of a fixed-base experiment as a controller: measured state in, torque out (module docstring).

    Args:
        config: a loaded config or a YAML path (no ``walker`` section).
        seed: the seed of the initial weights (``numpy.random.default_rng(seed)``, as in ``fel run``), an integer in
            [0, 2^32); None is refused (fresh entropy would make the run unrepeatable).
        cycles: the cycles the learner learns over (default ``run.cycles``; the last only measures, as in a run);
            after them the controller holds its weights and keeps measuring.
        synchronous: compute each update inside the ``command`` call that closes the cycle (blocking; the numbers
            of ``fel run``) instead of on the worker thread.

    Attributes:
        dt: control period [s]; steps_per_cycle: N; nv: velocity coordinates.
        cycle: the index of the cycle the next ``command`` belongs to; updates: the updates applied so far.

    Lifecycle: built, active from the first ``command`` (whose thread owns the controller: another thread's call
    raises :class:`~fel.errors.ControllerError` at once, refused rather than serialized, since two writers in a robot
    loop are a bug to report), closed by ``close()`` or the end of its one ``with`` block (docs/real-robot.md).
    """

    def __init__(self, config: ExperimentConfig | str | Path, seed: int = 0, cycles: int | None = None,
                 synchronous: bool = False):
        config, seed, cycles, synchronous = controller_arguments(config, seed, cycles, synchronous)
        _check_config(config)
        self._life = Lifecycle()
        self.config = config
        self.experiment = experiment = _MeasuredExperiment(config)
        self.world = experiment.measured
        self.nv, self.dt, self.steps_per_cycle = experiment.robot.nv, experiment.dt, experiment.steps_per_cycle
        self.cycles = cycles
        self._limit, self._book = TorqueLimit(experiment.robot.effort_limit), CycleBook(self.dt, self.steps_per_cycle)
        self.synchronous = synchronous
        theta, g = experiment.initial_weights(seed)
        self._theta, self._g = theta[None].copy(), g[None].copy()
        self._learner = build_learner(config.learning, experiment.learn_dofs, experiment.error_projection(), 1,
                                      self.cycles, experiment.target_stiffness(), experiment.period)
        self._status = SeedStatus([seed])
        park_non_finite(self._theta, self._g, self._status)
        self._rollout: FixedBaseRollout = experiment.start_rollout(self._theta, self._g, self._status, self._learner,
                                                            self.cycles)
        self._offset = FeedforwardOffset(self._learner)
        self._rollout.learner = self._offset  # type: ignore[assignment]
        self._asynchronous = not synchronous and not self._learner.online
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="fel-learning") if self._asynchronous else None
        self._learning = with_own_robot_data(experiment) if self._asynchronous else experiment
        self._model = ModelHandoff(self._rollout, self._learning.robot, self._asynchronous)
        self._pending: Future | None = None  # the update on the worker
        self._plan: Future | None = None  # the next cycle's motion with the current weights, on the worker
        self._closing: list[Future] = []  # the ends of closed cycles on the worker, in order
        self._feedback: list[float] = []
        self.cycle, self._k, self.updates = 0, 0, 0
        self._open_cycle()

    # ---------------------------------------------------------------- the robot's side

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the robot should start, ``(q, v)`` (nv,) each [rad, rad/s]: the state the simulated experiment
        starts in (:func:`fel.control.feedback.initial_plant_state` of the primitive settled on its limit cycle)."""
        return self._rollout.q0[0].copy(), self._rollout.v0[0].copy()

    def command(self, q: np.ndarray, v: np.ndarray, t: float | None = None) -> np.ndarray:
        """One control step: the measured state ``q, v`` (nv,) [rad, rad/s] in, the torque ``tau`` (nv,) [N m] to hold
        for ``dt`` out (``u_ff + B u_fb``, clipped to the URDF's effort limits). The call that starts a cycle first
        closes the last one. ``t`` [s], optional: the measurement's time on the robot's clock, to count missed ticks.

        Raises :class:`~fel.errors.MeasurementError` for a sample that is not finite, not of shape (nv,) or whose
        ``t`` does not advance (nothing of the controller changes: the next good sample goes on as if this one never
        came), and :class:`~fel.errors.ControllerError` after ``close()``, from a second thread, and when the torque
        comes out non-finite (a fault: every later call raises too)."""
        self._life.enter_command()
        try:
            return self._command(q, v, t)
        finally:
            self._life.lock.release()

    def _command(self, q: object, v: object, t: object) -> np.ndarray:
        q, v, t = measured_state(q, v, t, self.nv)
        self._book.check(t)
        self.world.hold(q, v)
        if self._k != self.steps_per_cycle:
            self._book.sample(t)
        else:
            self._book.close(self.cycle, t)
            job = self._close_cycle()
            self.cycle += 1
            self._open_cycle()
            if job is not None:  # the closed cycle's end (and update, for the boundary after this new cycle)
                closed, learn, model = job
                holder = copy.copy(self._rollout)
                holder.state = copy.copy(self._rollout.trajectory.end)
                future = self._executor.submit(on_worker, self._finish, closed, self.cycle - 1, (learn, model),
                                               self._theta.copy(), self.cycle, holder)
                for done in [f for f in self._closing if f.done()]:
                    done.result()  # an error on the worker surfaces here
                self._closing = [f for f in self._closing if not f.done()]
                self._closing.append(future)
                if learn:
                    self._pending = future
        experiment, rollout = self.experiment, self._rollout
        step = experiment.control_step(rollout, self._theta, self._g, self.cycle, self._k)
        self._k += 1
        tau, saturated = self._limit.clip(self.world.tau[0])
        if not np.isfinite(tau).all():
            self._life.fault = f"the torque of cycle {self.cycle}, step {self._k - 1} came out {tau.tolist()}"
            raise ControllerError(f"{self._life.fault} from the finite measurement q = {q.tolist()}, v = "
                                  f"{v.tolist()}: far out of range; this controller stops here, build a new one")
        self._book.saturated += saturated
        if self._learner.online and self.cycle < self.cycles:  # a saturated step is not learned from
            self._learner.observe(self._theta, step, self._status.active & (not saturated),
                                  self._k == self.steps_per_cycle)
        return tau

    @property
    def feedback_per_cycle(self) -> np.ndarray:
        """(cycles completed,) [N m]: each completed cycle's mean absolute stabilizing feedback (the learning error
        through the actuators), as ``feedback_per_cycle`` of summary.json; NaN after a divergence. Asynchronous: a
        cycle is closed on the worker (its error, feedback and divergence check), so this waits for the worker to
        close the cycles already ended (never call it from the control path)."""
        for future in list(self._closing):
            future.result()
        return np.array(self._feedback)

    @property
    def reports(self) -> list[CycleReport]:
        """One :class:`~fel.control.step_guard.CycleReport` per closed cycle: its feedback, samples, ticks, the steps
        whose torque was clipped, and whether it was learned from (and why not). Waits as ``feedback_per_cycle``."""
        feedback = self.feedback_per_cycle
        return [dataclasses.replace(r, feedback=float(feedback[r.cycle])) for r in self._book.reports]

    @property
    def diverged(self) -> str | None:
        """Why the controller stopped learning (the cycle left the meaningful region), or None while it has not."""
        return None if self._status.active[0] else self._status.reasons[0]

    @property
    def theta(self) -> np.ndarray:
        """The weights in use, (n_dof, n_basis) (a copy)."""
        return self._theta[0].copy()

    def wait_for_worker(self, timeout: float | None = None) -> bool:
        """Block until the worker has finished every job handed to it so far (each ended cycle's closing and update,
        the next cycle's plan), at most ``timeout`` [s]; True if it has. What a loop paced at the control rate gives
        the worker between two boundaries, without the wall clock: a simulation or test that calls it before each
        call that starts a cycle sees every update land at the next boundary but one, the same numbers every run.
        Errors of the jobs still surface in ``command``; synchronous, there is no worker (True at once). Never call
        it from a robot's control path."""
        jobs = [f for f in (*self._closing, self._pending, self._plan) if f is not None]
        return not wait(jobs, timeout).not_done

    def close(self) -> None:
        """End the controller's life: later ``command`` calls raise :class:`~fel.errors.ControllerError`. Waits (at
        most 1 s) for a ``command`` in progress on another thread, then stops the worker thread (an update in
        progress is finished and dropped). The results (``feedback_per_cycle``, ``reports``, ``theta``) stay readable;
        a second ``close()`` does nothing."""
        self._life.closed = True
        if self._life.lock.acquire(timeout=1.0):
            self._life.lock.release()
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    def __enter__(self) -> Controller:
        """Enter the controller's one ``with`` block (leaving it closes the controller): entering a closed
        controller, or one whose block is open, raises :class:`~fel.errors.ControllerError`."""
        self._life.enter_block()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- the cycle boundary

    def _learns(self, cycle: int) -> bool:
        return cycle < self.cycles

    def _open_cycle(self) -> None:
        if self._learns(self.cycle) and not self._asynchronous:
            self._learner.start_cycle(self.cycle)
        self.experiment.begin_cycle(self._rollout, self._theta, self._g, self.cycle)
        self._k = 0
        if self._executor is not None:  # the next cycle's desired motion and u_ff, off the control path
            self._plan = self._executor.submit(on_worker, self._learning.plan_cycle,
                                               copy.copy(self._rollout.trajectory.end), self._theta.copy(), self._g,
                                               self._model.plan_dynamics)

    def _close_cycle(self) -> tuple[FixedBaseRollout, bool, bool] | None:
        """``ExperimentBase.run``'s end of a cycle: synchronous (or online), closed and learned from now;
        asynchronous, the rollout of the closed cycle returned for the worker to close (and to learn from, if the
        cycle ran with the weights the learner's state belongs to), after any finished update is applied. A cycle
        with a clipped torque or missed ticks (``self._skip``) is measured only."""
        rollout, cycle = self._rollout, self.cycle
        learns = self._learns(cycle) and not self._book.skip
        if not self._asynchronous:
            outcome = self.experiment.end_cycle(rollout, cycle)
            self._closed(outcome, cycle)
            if learns:
                before = self._theta.copy()
                self._learner.finish_cycle(self._theta, outcome, self._status.active)
                self._applied(before, self._learner.feedforward_offset())
                self.experiment.learn_model(rollout, cycle)
            self._book.record(cycle, learns)
            return None
        self._model.sync(self._rollout)
        self._rollout = copy.copy(rollout)  # the closed cycle's logs stay with the worker; new ones for the next
        for name in ("q_log", "v_log", "fb_log"):
            setattr(self._rollout, name, np.zeros_like(getattr(rollout, name)))
        self._rollout.state = rollout.trajectory.end  # what end_cycle sets for the next cycle (per-cycle learners)
        rollout.world = MeasuredWorld(self.nv)  # the state the cycle ended in, for the worker
        rollout.world.hold(self.world.q[0], self.world.v[0])
        rollout.dynamics = self._model.worker_dynamics  # the worker's own model (its own Pinocchio Data)
        clean = self._pending is None  # the cycle ran with the weights the learner's state belongs to
        changed = False
        if self._pending is not None and self._pending.done():
            clean, changed = self._apply_update(cycle)
        plan, self._plan = self._plan, None
        if not changed and plan is not None and plan.done():
            self._rollout.planned = plan.result()
        if not clean and learns:
            self._book.skip = "it ran while an update was computed: its data belong to the weights being replaced"
        self._book.record(cycle, clean and learns)
        return rollout, clean and learns, learns and self._model.learner is not None

    def _closed(self, outcome: CycleOutcome, cycle: int) -> None:
        self._feedback.append(float(outcome.feedback[0]))
        if not self._status.active[0] and self._status.stopped_cycle[0] == cycle:
            log.error("cycle %d left the meaningful region (%s): learning stops, the weights stay", cycle,
                      self._status.reasons[0])

    def _apply_update(self, cycle: int) -> tuple[bool, bool]:
        """The worker's update is done: its weights and learned torque take over at this boundary, with the
        primitive shifted and the next cycle planned by the worker if it planned for this boundary. Returns whether
        the closed cycle ran with the new weights' (a measuring update changed nothing) and whether they changed."""
        theta, offset, target, holder, plan = self._pending.result()
        self._pending = None
        before, offset_before = self._theta.copy(), self._offset.offset
        changed = not (np.array_equal(before, theta) and same_offset(offset_before, offset))
        self._theta[...] = theta
        if target == cycle:  # the worker shifted the primitive and planned from this boundary's state
            self._rollout.state = holder.state
            self._rollout.planned = plan if changed else None
            self._applied(before, offset, shifted=True)
        else:
            log.debug("the update finished after cycle %d: shifted and planned on the control path", target)
            self._applied(before, offset)
        return not changed, changed

    def _finish(self, rollout: FixedBaseRollout, cycle: int, learn: tuple[bool, bool], theta: np.ndarray,
                target: int, holder: FixedBaseRollout) -> tuple | None:
        """On the worker thread (the only thread using the learner, the model learner and the seed's status in
        asynchronous mode): close ``cycle`` of ``rollout`` (``end_cycle``: error, feedback, divergence) and, if
        ``learn[0]``, the learner's update from it, then the primitive shifted onto the new weights' limit cycle from
        the state at the end of cycle ``target`` (``holder.state``) and the cycle after it planned; if ``learn[1]``,
        the model learns from the cycle (after the plan's update, as in ``fel run``) and is published."""
        outcome = self._learning.end_cycle(rollout, cycle)
        self._closed(outcome, cycle)
        if not learn[0]:
            if learn[1]:
                self._model.learn(self._learning, rollout, cycle)
            return None
        before = theta.copy()
        self._learner.start_cycle(cycle)
        self._learner.finish_cycle(theta, outcome, self._status.active.copy())
        if self._learner.shifts_primitive:
            self._learning.shift_primitive(holder, theta - before)
        if learn[1]:
            self._model.learn(self._learning, rollout, cycle)
        plan = self._learning.plan_cycle(holder.state, theta, self._g, self._model.plan_dynamics)
        return theta, self._learner.feedforward_offset(), target, holder, plan


    def _applied(self, before: np.ndarray, offset: np.ndarray | None, shifted: bool = False) -> None:
        """New weights are in ``self._theta`` (``before``: the old ones) and ``offset`` is the learned torque
        (S, N, nv) [N m] or None: put the primitive onto the weights' limit cycle (learners with
        ``shifts_primitive``; unless the worker did) and hold the torque for the coming cycles."""
        if self._learner.shifts_primitive and not shifted:
            self.experiment.shift_primitive(self._rollout, self._theta - before)
        if not (np.array_equal(before, self._theta) and same_offset(self._offset.offset, offset)):
            self.updates += 1
        self._offset.offset = offset
