"""What :class:`fel.Controller` checks around each control step: its arguments, the measured state, its lifecycle (one
owner thread, closed once), the torque limits and the ticks of a cycle (docs/real-robot.md, docs/errors.md).

Everything here refuses before anything changes: a refused call leaves the controller as it was.
"""

from __future__ import annotations

import logging
import math
import operator
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fel.config.core import ExperimentConfig, load_config
from fel.errors import MAX_SEED, ControllerError, FelError, MeasurementError, count_argument

log = logging.getLogger(__name__)

__all__ = ["CycleBook", "CycleReport", "Lifecycle", "TickCounter", "TorqueLimit", "controller_arguments",
           "measured_state"]


def controller_arguments(config: object, seed: object, cycles: object, synchronous: object
                         ) -> tuple[ExperimentConfig, int, int, bool]:
    """``Controller(config, seed, cycles, synchronous)`` checked as ``fel.run`` checks its own (a :class:`FelError`
    naming the argument and the fix): the config loaded, the seed, the cycles (``run.cycles`` for None) and the mode."""
    from fel.control.memory import check_memory

    if isinstance(config, (str, Path)):
        config = load_config(config)
    if not isinstance(config, ExperimentConfig):
        raise FelError(f"config must be an ExperimentConfig (from fel.load_config) or the path of a YAML file, got "
                       f"{type(config).__name__}; load it with fel.load_config(path, overrides)")
    if seed is None:
        raise FelError("seed=None would draw fresh entropy, so the controller's initial weights could not be "
                       f"repeated; give an integer seed from 0 to {MAX_SEED} (fel run uses run.seed)")
    if isinstance(seed, bool) or not hasattr(seed, "__index__") or not 0 <= operator.index(seed) <= MAX_SEED:
        raise FelError(f"seed: {seed!r} is not a seed: give an integer from 0 to {MAX_SEED}")
    number = count_argument(cycles, "cycles") or config.run.cycles
    if config.learning.skip_cycles >= number:
        raise FelError(f"cycles = {number} leaves no cycle to learn in (learning.skip_cycles = "
                       f"{config.learning.skip_cycles}); give more cycles")
    if not isinstance(synchronous, (bool, np.bool_)):
        raise FelError(f"synchronous must be True or False, got {synchronous!r}")
    check_memory(config, 1, number)
    return config, operator.index(seed), number, bool(synchronous)


def measured_state(q: object, v: object, t: object, nv: int) -> tuple[np.ndarray, np.ndarray, float | None]:
    """``q, v`` as (nv,) float arrays and the time stamp ``t`` [s] (or None), or a :class:`MeasurementError`: not
    numbers, not of shape (nv,), not finite."""
    arrays = []
    for name, value in (("q", q), ("v", v)):
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise MeasurementError(f"the measured {name} is not an array of numbers ({type(value).__name__}); give "
                                   f"the joint {'positions' if name == 'q' else 'velocities'} as ({nv},) floats: the "
                                   "sample was refused, the controller is unchanged") from None
        if array.shape != (nv,):
            raise MeasurementError(f"the measured {name} has shape {array.shape}, not ({nv},); give one value per "
                                   "velocity coordinate: the sample was refused, the controller is unchanged")
        if not np.isfinite(array).all():
            bad = np.flatnonzero(~np.isfinite(array)).tolist()
            raise MeasurementError(f"the measured {name} is not finite at {bad} ({array[bad].tolist()}); a sensor "
                                   "read failed: read it again (the sample was refused, the controller is unchanged)")
        arrays.append(array)
    if t is not None:
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not math.isfinite(t):
            raise MeasurementError(f"the time stamp t must be a finite number of seconds or None, got {t!r}: the "
                                   "sample was refused, the controller is unchanged")
        t = float(t)
    return arrays[0], arrays[1], t


class Lifecycle:
    """One owner and one life: built, active from the first ``command`` (its thread becomes the owner), closed for
    good by ``close()``; a fault (a non-finite torque) ends it too. A ``with`` block may be entered once.

    ``command`` holds ``lock`` (taken without waiting: a second thread calling at the same time is refused at once
    rather than serialized, since a robot loop with two writers is a bug to report, not to hide)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.owner: int | None = None
        self.closed = False
        self.entered = False
        self.fault = ""

    def enter_command(self) -> None:
        """Take the lock for one ``command`` call, or raise :class:`ControllerError` (and hold nothing)."""
        if not self.lock.acquire(blocking=False):
            raise ControllerError("fel.Controller.command was called from two threads at once; one thread (the "
                                  "robot's control loop) must own a controller")
        try:
            self.check_usable()
            me = threading.get_ident()
            if self.owner is None:
                self.owner = me
            elif self.owner != me:
                raise ControllerError(f"fel.Controller.command was called from thread {threading.current_thread().name}"
                                      ", but another thread made the first call and owns this controller; call it "
                                      "from that thread only (or build one controller per thread)")
        except BaseException:
            self.lock.release()
            raise

    def check_usable(self) -> None:
        if self.fault:
            raise ControllerError(f"this controller stopped on a fault ({self.fault}); build a new fel.Controller")
        if self.closed:
            raise ControllerError("this controller is closed; build a new fel.Controller for another run")

    def enter_block(self) -> None:
        self.check_usable()
        if self.entered:
            raise ControllerError("this controller's with block is already open; enter it once")
        self.entered = True


@dataclass
class CycleReport:
    """One closed cycle of the controller.

    Attributes:
        cycle: its index; feedback: its mean absolute stabilizing feedback [N m] (NaN after a divergence);
        samples: the ``command`` calls it had (N); ticks: the control periods they spanned, from the time stamps
            ``t`` (None without them): N when no tick was missed;
        saturated: the steps whose torque was clipped to the effort limits;
        learned: whether the learners (the plan's, the model's) were given the cycle; skipped: why not ("" if so).
    """

    cycle: int
    feedback: float
    samples: int
    ticks: int | None
    saturated: int
    learned: bool
    skipped: str


class TorqueLimit:
    """``|tau_i| <= effort_i``, the URDF's ``<limit effort>`` [N m or N]; an effort of 0 (or none) is no limit."""

    def __init__(self, effort: np.ndarray):
        limited = np.isfinite(effort) & (effort > 0)
        self.upper = np.where(limited, effort, np.inf)
        self.lower = -self.upper

    def clip(self, tau: np.ndarray) -> tuple[np.ndarray, bool]:
        """The torque clipped to the limits (a new array), and whether any joint was clipped."""
        clipped = np.minimum(np.maximum(tau, self.lower), self.upper)
        return clipped, bool((clipped != tau).any())


class TickCounter:
    """The control periods ``dt`` [s] a cycle's samples span, from the time stamps of successive ``command`` calls:
    the gap from one sample to the next counts ``round(gap / dt)`` ticks (1 on time, 2 after a missed tick, 0 for two
    samples in one tick). The gap after a cycle's last sample belongs to that cycle; a gap without both time stamps
    makes the cycle's count unknown (None)."""

    def __init__(self, dt: float):
        self.dt = dt
        self.last: float | None = None
        self.started = False
        self.ticks: int | None = 0

    def check(self, t: float | None) -> None:
        """Refuse (:class:`MeasurementError`) a time stamp that does not advance."""
        if t is not None and self.last is not None and t <= self.last:
            raise MeasurementError(f"the time stamp t = {t!r} s does not advance past the last sample's {self.last!r}"
                                   " s; give the time of the measurement on the robot's clock (the sample was "
                                   "refused, the controller is unchanged)")

    def step(self, t: float | None) -> None:
        """Count the gap before the sample at ``t`` into the current cycle."""
        if not self.started:
            self.started, self.ticks = True, 0 if t is not None else None
        elif self.ticks is not None:
            self.ticks = None if t is None or self.last is None else self.ticks + int(round((t - self.last) / self.dt))
        self.last = t

    def restart(self, t: float | None) -> int | None:
        """Close the current cycle at the sample ``t`` (its gap counted first) and start the next; returns the closed
        cycle's ticks."""
        self.step(t)
        ticks, self.ticks = self.ticks, 0 if t is not None else None
        return ticks


class CycleBook:
    """The controller's account of its cycles: the time stamps' ticks, the clipped steps of the current cycle, why
    the cycle closing now is measured only (``skip``: clipped torques, missed ticks; "" if it may be learned from),
    and the :class:`CycleReport` of every closed cycle."""

    def __init__(self, dt: float, steps: int):
        self.dt, self.steps, self.ticks = dt, steps, TickCounter(dt)
        self.saturated, self.skip = 0, ""
        self.closing_ticks: int | None = None
        self.reports: list[CycleReport] = []

    def check(self, t: float | None) -> None:
        self.ticks.check(t)

    def sample(self, t: float | None) -> None:
        self.ticks.step(t)

    def close(self, cycle: int, t: float | None) -> None:
        """The boundary sample ``t`` closes ``cycle``: its ticks counted and its ``skip`` reason found (logged)."""
        ticks = self.closing_ticks = self.ticks.restart(t)
        n = self.steps
        reasons = [f"{self.saturated} of its {n} steps had a torque clipped to the effort limits"] if self.saturated \
            else []
        if ticks is not None and ticks != n:
            reasons.append(f"its {n} samples spanned {ticks} ticks of {self.dt:g} s (the loop "
                           f"{'missed ticks' if ticks > n else 'sampled faster than the control rate'})")
        self.skip = "; ".join(reasons)
        if reasons:
            log.warning("cycle %d is measured, not learned from: %s", cycle, self.skip)

    def record(self, cycle: int, learned: bool) -> None:
        """The report of the cycle just closed (its feedback comes later, from the worker)."""
        skipped = "" if learned else (self.skip or "no learning in it (learning.skip_cycles, or past the cycles)")
        self.reports.append(CycleReport(cycle=cycle, feedback=float("nan"), samples=self.steps,
                                        ticks=self.closing_ticks, saturated=self.saturated, learned=learned,
                                        skipped=skipped))
        self.saturated = 0
