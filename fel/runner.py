"""Running an experiment for many seeds: split into batches over worker processes, with progress, then merged.

Each worker simulates its seeds as one batch (see :mod:`fel.experiment`); a seed's result does not depend on how the
seeds were split, so ``jobs`` changes the wall time only.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import queue as queue_module
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Callable

import numpy as np

from fel.config import ExperimentConfig
from fel.experiment import RunResult, SavedCycle, build_experiment

log = logging.getLogger(__name__)


def default_jobs(n_seeds: int) -> int:
    """One worker per core, with at least 5 seeds per worker (a worker costs about a second to start)."""
    return max(1, min(-(-n_seeds // 5), os.cpu_count() or 1))


def _run_batch(config: ExperimentConfig, seeds: list[int], cycles: int, progress_queue) -> RunResult:
    experiment = build_experiment(config)

    def report(cycle: int) -> None:
        if progress_queue is not None:
            progress_queue.put(len(seeds))

    return experiment.run(seeds, cycles, report)


def merge(results: list[RunResult]) -> RunResult:
    """Concatenate batch results along the seed axis."""
    if len(results) == 1:
        return results[0]
    first = results[0]

    def cat(name):
        return np.concatenate([getattr(r, name) for r in results], axis=0)

    saved = {}
    for cycle in first.saved:
        parts = [r.saved[cycle] for r in results]
        saved[cycle] = SavedCycle(index=cycle, t=parts[0].t, **{
            name: np.concatenate([getattr(p, name) for p in parts], axis=0)
            for name in ("q", "v", "q_desired", "v_desired", "u_ff", "u_fb", "error")},
            q_d=None if parts[0].q_d is None else np.concatenate([p.q_d for p in parts], axis=0))
    return RunResult(seeds=[s for r in results for s in r.seeds], cycles=first.cycles, period=first.period,
                     dt=first.dt, feedback_per_cycle=cat("feedback_per_cycle"), diverged=cat("diverged"),
                     diverged_cycle=cat("diverged_cycle"),
                     divergence_reason=[x for r in results for x in r.divergence_reason],
                     target_error=cat("target_error"), theta_initial=cat("theta_initial"),
                     theta_final=cat("theta_final"), step_sizes=cat("step_sizes"), saved=saved,
                     primitive_names=first.primitive_names,
                     extra_summary=_merge_extra([r.extra_summary for r in results]),
                     extra_rollouts={k: _merge_array([r.extra_rollouts[k] for r in results],
                                                     [len(r.seeds) for r in results])
                                     for k in first.extra_rollouts})


def _merge_array(parts: list[np.ndarray], sizes: list[int]) -> np.ndarray:
    """Per-seed arrays (numeric, leading axis = the batch's seeds) are concatenated; the others (names, e.g. the
    walker's ``contact_frames``) are the same in every batch and taken from the first."""
    if parts[0].dtype.kind not in "US" and all(p.ndim >= 1 and p.shape[0] == n for p, n in zip(parts, sizes)):
        return np.concatenate(parts, axis=0)
    return parts[0]


def _merge_extra(parts: list[dict]) -> dict:
    """Per-seed lists are concatenated; other values are taken from the first batch."""
    merged = {}
    for key, value in parts[0].items():
        merged[key] = [x for p in parts for x in p[key]] if isinstance(value, list) else value
    return merged


def run_seeds(config: ExperimentConfig, seeds: list[int], cycles: int, jobs: int = 1,
              progress: Callable[[int], None] | None = None,
              on_step: Callable[[np.ndarray, np.ndarray], None] | None = None, experiment=None) -> RunResult:
    """Run ``seeds`` for ``cycles`` cycles in ``jobs`` processes; ``progress(n)`` is called with the number of
    seed-cycles completed since its last call. ``on_step(q, q_desired)`` (S, nq) after every control step (e.g. a
    live viewer) needs ``jobs = 1``. ``experiment``: an already built experiment of ``config`` to reuse (jobs = 1)."""
    jobs = max(1, min(jobs, len(seeds)))
    if on_step is not None and jobs != 1:
        raise ValueError("on_step needs jobs = 1")
    if jobs == 1:
        experiment = experiment or build_experiment(config)
        return experiment.run(seeds, cycles, (lambda _: progress(len(seeds))) if progress else None, on_step)
    batches = [list(chunk) for chunk in np.array_split(np.array(seeds), jobs)]
    context = multiprocessing.get_context("spawn")
    with context.Manager() as manager:
        progress_queue = manager.Queue()
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
            futures = [pool.submit(_run_batch, config, [int(s) for s in batch], cycles, progress_queue)
                       for batch in batches]
            while not all(f.done() for f in futures):
                try:
                    count = progress_queue.get(timeout=0.2)
                    if progress:
                        progress(count)
                except queue_module.Empty:
                    pass
            while progress:
                try:
                    progress(progress_queue.get_nowait())
                except queue_module.Empty:
                    break
            results = [f.result() for f in futures]
    return merge(results)


class Timer:
    """Wall clock of a block [s]."""

    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.start
        return False
