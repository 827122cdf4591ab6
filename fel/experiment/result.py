"""What an experiment returns: per-seed results of a batch (:class:`RunResult`) and the cycles it recorded.

Shapes: S seeds of the batch, ``cycles`` cycles, N control steps per cycle, nq = nv joints of the robot (every
robot fel simulates has ``nq == nv``), n_dof primitive DoFs, n_basis basis functions.
"""

from __future__ import annotations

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

    @property
    def reduction(self) -> np.ndarray:
        """Per seed (S,), summary.json's ``reduction``: the mean feedback of the last 10 cycles (all, if fewer) over
        the first cycle's [1]; NaN for a diverged seed. (``status``: :func:`fel.results.seed_status`.)"""
        tail = min(10, self.cycles)
        with np.errstate(invalid="ignore", divide="ignore"):
            last10 = np.where(self.diverged, np.nan, self.feedback_per_cycle[:, -tail:].mean(axis=1))
            return last10 / self.feedback_per_cycle[:, 0]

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
                         extras=Extras.concatenate([r.extras for r in results]))
