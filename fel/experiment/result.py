"""What an experiment returns: per-seed results of a batch (:class:`RunResult`), the cycles it recorded, and each seed's
status (:func:`seed_status`).

Shapes: S seeds of the batch, ``cycles`` cycles, N control steps per cycle, nq = nv joints of the robot (every
robot fel simulates has ``nq == nv``), n_dof primitive DoFs, n_basis basis functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

SAVED_ARRAYS = ("q", "v", "q_desired", "v_desired", "u_ff", "u_fb", "error")


@dataclass
class SavedCycle:
    """Everything recorded in one cycle, for every seed of the batch.

    t (N,) [s] from the run's start; q, v (S, N, nv) actual state; q_desired, v_desired (S, N, nv) the desired
    trajectory as a full configuration; u_ff, u_fb (S, N, nv) [N m] (u_fb through the actuation); error (S, N, nv)
    the learning error e [N m]; q_d (S, N, n_dof) the primitives' own output (for the arm: the joints' q_d).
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
    q_d: np.ndarray | None = None

    @staticmethod
    def concatenate(parts: list[SavedCycle]) -> SavedCycle:
        """The same cycle of several batches, joined along the seed axis."""
        first = parts[0]
        arrays = {name: np.concatenate([getattr(p, name) for p in parts], axis=0) for name in SAVED_ARRAYS}
        q_d = None if first.q_d is None else np.concatenate([p.q_d for p in parts], axis=0)
        return SavedCycle(index=first.index, t=first.t, q_d=q_d, **arrays)


@dataclass
class Extras:
    """Results only one kind of experiment has (the walker's contact and step statistics), typed by how they merge.

    summary_per_seed: summary.json entries, each a list with one JSON-ready item per seed.
    summary_shared: summary.json entries that are the same for every batch (JSON-ready).
    rollouts_per_seed: rollouts.npz arrays with leading axis S (per saved cycle: (S, C, N, ...)).
    rollouts_shared: rollouts.npz arrays that are the same for every batch (names, labels).
    """

    summary_per_seed: dict[str, list[Any]] = field(default_factory=dict)
    summary_shared: dict[str, Any] = field(default_factory=dict)
    rollouts_per_seed: dict[str, np.ndarray] = field(default_factory=dict)
    rollouts_shared: dict[str, np.ndarray] = field(default_factory=dict)

    @staticmethod
    def concatenate(parts: list[Extras]) -> Extras:
        """Several batches' extras: per-seed entries joined in batch order, shared ones from the first."""
        first = parts[0]
        return Extras(summary_per_seed={k: [x for p in parts for x in p.summary_per_seed[k]]
                                        for k in first.summary_per_seed},
                      summary_shared=dict(first.summary_shared),
                      rollouts_per_seed={k: np.concatenate([p.rollouts_per_seed[k] for p in parts], axis=0)
                                         for k in first.rollouts_per_seed},
                      rollouts_shared=dict(first.rollouts_shared))


@dataclass
class RunResult:
    """The outcome of an experiment over a batch of seeds.

    feedback_per_cycle (S, cycles) [N m]: mean over the cycle's control steps of the summed absolute learning error
    ``sum_j |mask_j u_fb,j|`` (the stabilizing feedback for a fully actuated robot); NaN after a divergence.
    diverged (S,), diverged_cycle (S,) (-1 if not), divergence_reason (S,) ('' if not).
    target_error (S,) [rad]: over the last cycle simulated, the largest distance of a stabilized coordinate evaluated on
    the forward trajectory from its target (the arm: ``|q1_d + q2_d - pi/2|``); NaN for a diverged seed.
    theta_initial, theta_final (S, n_dof, n_basis): the weights before and after learning.
    step_sizes (S, cycles): the step ``alpha_h`` of each cycle's update, 0 where none was made.
    joint_ranges: the URDF ranges of the joints the learning DoFs drive (for the ``drifting`` status; none for a
    walker, whose DoFs are absolute angles).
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
    step_sizes: np.ndarray
    saved: dict[int, SavedCycle] = field(default_factory=dict)
    primitive_names: tuple[str, ...] = ()  # what each primitive DoF drives (the arm: joint names)
    extras: Extras = field(default_factory=Extras)
    joint_ranges: tuple[JointRange, ...] = ()
    config_sha256: str | None = None  # of the config it was run with (fel.runs.build.config_sha256), if known

    @property
    def reduction(self) -> np.ndarray:
        """Per seed (S,), summary.json's ``reduction``: the mean feedback of the last 10 cycles (all, if fewer) over
        the first cycle's [1] (for a walker with ``walker.start_ramp``, which brings the start's error in over its
        first cycles, over the largest of those cycles': :attr:`reference_cycles`); NaN for a diverged seed."""
        tail = min(10, self.cycles)
        with np.errstate(invalid="ignore", divide="ignore"):
            last10 = np.where(self.diverged, np.nan, self.feedback_per_cycle[:, -tail:].mean(axis=1))
            return last10 / self.feedback_per_cycle[:, :self.reference_cycles].max(axis=1)

    @property
    def reference_cycles(self) -> int:
        """How many first cycles the feedback is measured against (their largest): 1, or for a walker with
        ``walker.start_ramp`` the cycles the ramp spans (summary_shared ``walker.start_ramp_cycles``)."""
        ramp = self.extras.summary_shared.get("walker", {}).get("start_ramp_cycles", 0)
        return max(1, min(int(ramp or 0), self.cycles))

    @property
    def status(self) -> list[str]:
        """Per seed, summary.json's ``status``, one of ``STATUSES``: ``ok`` (converged), ``still learning``,
        ``stalled``, ``off target``, ``not learning``, ``drifting``, ``diverged``, ``fell``, ``slipped`` or
        ``lifted off`` (:func:`fel.experiment.result.seed_status`)."""
        return seed_status(self, self.joint_ranges)[0]

    @property
    def status_reason(self) -> list[str]:
        """Per seed, summary.json's ``status_reason``: why the seed is not ``ok`` (``""`` if it is)."""
        return seed_status(self, self.joint_ranges)[1]

    @property
    def control_steps(self) -> int:
        """Control steps simulated over all seeds (a diverged seed stops counting)."""
        steps_per_cycle = int(round(self.period / self.dt))
        finished = np.where(self.diverged, self.diverged_cycle + 1, self.cycles)
        return int(finished.sum() * steps_per_cycle)

    @staticmethod
    def concatenate(results: list[RunResult]) -> RunResult:
        """Batch results joined along the seed axis, in the order given."""
        if len(results) == 1:
            return results[0]
        first = results[0]

        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(r, name) for r in results], axis=0)

        saved = {cycle: SavedCycle.concatenate([r.saved[cycle] for r in results]) for cycle in first.saved}
        return RunResult(seeds=[s for r in results for s in r.seeds], cycles=first.cycles, period=first.period,
                         dt=first.dt, feedback_per_cycle=cat("feedback_per_cycle"), diverged=cat("diverged"),
                         diverged_cycle=cat("diverged_cycle"),
                         divergence_reason=[x for r in results for x in r.divergence_reason],
                         target_error=cat("target_error"), theta_initial=cat("theta_initial"),
                         theta_final=cat("theta_final"), step_sizes=cat("step_sizes"), saved=saved,
                         primitive_names=first.primitive_names,
                         extras=Extras.concatenate([r.extras for r in results]), joint_ranges=first.joint_ranges)


# ------------------------------------------------------------------------------------------------------ status

CONVERGED_RATIO = 0.01  # "ok" needs the last 10 cycles' feedback at most this fraction of the first cycle's [1]
TARGET_TOLERANCE_RAD = 0.02  # ... and the last cycle's forward trajectory at most this far from its target [rad]
OFF_TARGET_RAD = 0.1  # a last cycle's forward trajectory farther than this from its target is "off target" [rad]
OFF_TARGET_CYCLES = 10  # the target is judged in runs of at least this many cycles (before, the plan is on its way)
NOT_LEARNING_GROWTH = 3.0  # last-10 feedback over the first cycle's above which a seed is "not learning"
STALL_WINDOW = 10  # "stalled" compares the last this many cycles' feedback with the as many before them
# The one vocabulary of a seed's status (summary.json, RunResult.status, every table, sweep.csv): "ok" first.
STOPPED = ("diverged", "fell", "slipped", "lifted off")  # the seed's run was stopped (a walker falls or slips)
STATUSES = ("ok", "still learning", "stalled", "off target", "not learning", "drifting", *STOPPED)
PASSING = ("ok", "still learning")  # `fel run` and `fel sweep` exit 0 when every seed has one of these, 1 otherwise


@dataclass(frozen=True)
class JointRange:
    """The URDF range [rad or m] of the joint that a learning primitive DoF drives (its forward trajectory)."""

    dof: int  # index of the primitive DoF (into ``q_d``'s last axis)
    name: str
    lower: float
    upper: float


def status_label(status: str, reduction: float | None, diverged_cycle: int | None) -> str:
    """A status as the tables print it: the word, with its number for ``stalled`` (the last 10 cycles' feedback in
    % of the first cycle's) and a stopped seed (its cycle)."""
    if status == "stalled" and reduction is not None:
        return f"stalled at {100 * reduction:.3g} % of its first cycle"
    if status in STOPPED and diverged_cycle is not None:
        return f"{status} in cycle {diverged_cycle}"
    return status


def seed_status(result: RunResult, ranges: tuple[JointRange, ...] = ()) -> tuple[list[str], list[str]]:
    """Each seed's status (one of ``STATUSES``) and the reason, the first that applies of:

    ``diverged``, ``fell``, ``slipped``, ``lifted off``: stopped (its ``divergence_reason``): by the divergence check,
    or a walker's fall or contact failure (the walker's ``fell`` and ``contact_failure`` summary entries);
    ``drifting``: in a saved cycle (``run.save_cycles``) the forward trajectory ``q_d`` of a learning DoF left the URDF
    range of the joint it drives (``ranges``; a joint whose ``lower == upper`` has none);
    ``not learning``: the feedback grew: the mean over the last 10 cycles (all, if fewer) is more than
    ``NOT_LEARNING_GROWTH`` = 3 times the first cycle's (here and below, for a walker with ``walker.start_ramp``, the
    largest of the ramp's cycles': :attr:`RunResult.reference_cycles`);
    ``off target``: in a run of at least ``OFF_TARGET_CYCLES`` = 10 cycles, for a seed whose primitives learned (the
    ILC baseline learns a torque, not a plan), the last cycle's forward trajectory ends more than ``OFF_TARGET_RAD`` =
    0.1 rad from its target (``target_error_rad``), or more than ``TARGET_TOLERANCE_RAD`` = 0.02 rad once the feedback
    has converged (the plan's updates are driven by the feedback: it no longer moves);
    ``ok``: converged: the last 10 cycles' feedback at most ``CONVERGED_RATIO`` = 1 % of the first cycle's and the
    forward trajectory within 0.02 rad of its target (NaN, nothing stabilized, or no plan learned: not judged);
    ``stalled``: not converged, and in a run of at least 2 ``STALL_WINDOW`` = 20 cycles, at the rate the feedback fell
    from the 10 cycles before the last 10 to the last 10 it would not reach 1 % within as many cycles again as the
    run has (or it did not fall);
    ``still learning``: not converged, and not stalled (or the run is too short to tell).
    The reason is ``""`` for ``ok``.
    """
    statuses, reasons = [], []
    for s in range(len(result.seeds)):
        status, reason = _one_status(result, s, ranges)
        statuses.append(status)
        reasons.append(reason)
    return statuses, reasons


def _stopped_kind(result: RunResult, seed: int) -> str:
    """How seed number ``seed`` was stopped: a walker's contact failure or fall (its summary entries), else
    ``diverged``."""
    per_seed = result.extras.summary_per_seed
    failure = per_seed.get("contact_failure", [None] * (seed + 1))[seed]
    if failure in STOPPED:
        return str(failure)
    return "fell" if per_seed.get("fell", [False] * (seed + 1))[seed] else "diverged"


def _one_status(result: RunResult, s: int, ranges: tuple[JointRange, ...]) -> tuple[str, str]:
    """Seed number ``s``'s status and reason (:func:`seed_status`)."""
    if result.diverged[s]:
        return _stopped_kind(result, s), result.divergence_reason[s]
    drift = _drift(result, s, ranges)
    if drift:
        return "drifting", drift
    feedback = result.feedback_per_cycle[s]
    tail, start = min(10, result.cycles), result.reference_cycles
    first, last = float(feedback[:start].max()), float(feedback[-tail:].mean())
    ratio = last / first if first > 0 else 0.0
    if last > NOT_LEARNING_GROWTH * first:
        against = "in the first" if start == 1 else f"at most in the first {start} (the start ramp)"
        return "not learning", (f"the feedback grew {last / first:.3g} times: {last:.4g} N m over the last {tail} "
                                f"cycles against {first:.4g} N m {against} (more than {NOT_LEARNING_GROWTH:g} times "
                                "counts as not learning)")
    off = float(result.target_error[s])
    learned = not np.array_equal(result.theta_initial[s], result.theta_final[s])  # ILC learns no plan
    judged = learned and math.isfinite(off)
    converged = ratio <= CONVERGED_RATIO
    if judged and result.cycles >= OFF_TARGET_CYCLES and (off > OFF_TARGET_RAD
                                                          or (converged and off > TARGET_TOLERANCE_RAD)):
        limit = OFF_TARGET_RAD if off > OFF_TARGET_RAD else TARGET_TOLERANCE_RAD
        return "off target", (f"the forward trajectory of the last cycle ends {off:.3g} rad from its target (more "
                              f"than {limit:g} rad counts as off target"
                              + ("" if limit == OFF_TARGET_RAD else ", once the feedback has converged: the plan no "
                                 f"longer moves; the last {tail} cycles' feedback is {100 * ratio:.3g} % of the "
                                 "first's") + "): the learned plan is not the physical motion")
    if converged and not (judged and off > TARGET_TOLERANCE_RAD):
        return "ok", ""
    return _learning_or_stalled(result, s, ratio, off if judged else math.nan)


def _learning_or_stalled(result: RunResult, s: int, ratio: float, off: float) -> tuple[str, str]:
    """A seed not converged (``ratio``: last 10 over first [1]; ``off`` [rad] its target error, NaN if not judged):
    ``still learning`` or ``stalled`` (:func:`seed_status`), with the numbers."""
    tail = min(10, result.cycles)
    target = "" if not math.isfinite(off) or off <= TARGET_TOLERANCE_RAD else \
        f"; its forward trajectory ends {off:.3g} rad from its target (ok needs {TARGET_TOLERANCE_RAD:g} rad)"
    reference = "the first cycle's" if result.reference_cycles == 1 else \
        f"the largest of the start ramp's {result.reference_cycles} cycles'"
    now = (f"the last {tail} cycles' feedback is {100 * ratio:.3g} % of {reference} (ok needs at most "
           f"{100 * CONVERGED_RATIO:g} %){target}")
    w = STALL_WINDOW
    if ratio <= CONVERGED_RATIO:  # the feedback has converged, the plan not yet (a run too short to judge it)
        return "still learning", now
    if result.cycles < 2 * w:
        return "still learning", f"{now}; too few cycles to tell whether it stalls (judged from {2 * w})"
    feedback = result.feedback_per_cycle[s]
    before, last = float(feedback[-2 * w:-w].mean()), float(feedback[-w:].mean())
    rate = (last / before) ** (1.0 / w) if 0 < last < before else 1.0  # per cycle, over the last 2 w cycles
    needed = math.log(CONVERGED_RATIO / ratio) / math.log(rate) if rate < 1.0 else math.inf
    trend = (f"over the last {w} cycles it fell {100 * (1 - last / before):.3g} % from the {w} before" if rate < 1.0
             else f"it did not fall over the last {w} cycles ({last:.4g} N m against {before:.4g} N m before)")
    if needed <= result.cycles:
        return "still learning", f"{now}; {trend}: at that rate about {math.ceil(needed)} more cycles reach it"
    return "stalled", f"{now}; {trend}: at that rate it needs more than the {result.cycles} cycles run so far again"


def _drift(result: RunResult, seed: int, ranges: tuple[JointRange, ...]) -> str:
    """Why seed number ``seed``'s forward trajectory left a joint's range in a saved cycle, or ``""``."""
    for cycle in sorted(result.saved):
        q_d = result.saved[cycle].q_d
        if q_d is None:
            continue
        for joint in ranges:
            if joint.lower >= joint.upper:
                continue
            path = q_d[seed, :, joint.dof]
            outside = (path < joint.lower) | (path > joint.upper)
            if outside.any():
                k = int(np.argmax(outside))
                return (f"the forward trajectory of '{joint.name}' reached {path[k]:.4g} at step {k} of cycle {cycle}, "
                        f"outside its URDF range [{joint.lower:.4g}, {joint.upper:.4g}]")
    return ""
