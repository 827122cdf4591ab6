"""Running an experiment for many seeds: split into batches over worker processes, with progress, then merged.

Each worker simulates its seeds as one batch (see :mod:`fel.experiment`); a seed's result does not depend on how the
seeds were split, so ``jobs`` changes the wall time only.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import queue as queue_module
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from fel.config.core import ExperimentConfig
from fel.experiment import ExperimentBase, RunResult
from fel.experiment.base import StepCallback
from fel.runs.build import build_experiment, config_sha256

log = logging.getLogger(__name__)


def default_jobs(n_seeds: int) -> int:
    """One worker per core, with at least 5 seeds per worker (a worker costs about a second to start)."""
    return max(1, min(-(-n_seeds // 5), os.cpu_count() or 1))


_progress_queue = None  # in a worker: where it reports its seed-cycles (set by _start_worker)


def _start_worker(progress_queue, parent: int) -> None:
    """A worker process's start: its progress queue (a plain multiprocessing queue, inherited at spawn, so that no
    manager process is needed that could outlive a killed run), no SIGINT (Ctrl-C reaches the whole process group:
    the parent stops the workers), and an end with its parent."""
    global _progress_queue
    _progress_queue = progress_queue
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_with_parent(parent)


def _run_batch(config: ExperimentConfig, seeds: list[int], cycles: int, shared: Any = None) -> RunResult:
    experiment = build_experiment(config, shared=shared)

    def report(cycle: int) -> None:
        if _progress_queue is not None:
            _progress_queue.put(len(seeds))

    return experiment.run(seeds, cycles, report)


def _exit_with_parent(parent: int) -> None:
    """In a worker: end this process when its parent (pid ``parent``, given by the parent: the worker may start after
    the parent has died) is gone, killed with SIGKILL, which it cannot pass on; no worker outlives its run."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="fel-parent-watch").start()


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Take the workers down now (the parent was interrupted or terminated): no worker outlives its run."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=5)


BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _one_blas_thread_per_worker():
    """Workers spawned in this block run their linear algebra (the ILC's lifted solves) on one BLAS thread: the
    workers are the parallelism, and a BLAS pool per worker on the same cores made a 20-seed ILC run 10x slower.
    The caller's own environment is restored afterwards; a value the caller set is kept."""
    saved = {name: os.environ.get(name) for name in BLAS_THREADS}
    for name in BLAS_THREADS:
        os.environ.setdefault(name, "1")
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def run_seeds(config: ExperimentConfig, seeds: list[int], cycles: int, jobs: int = 1,
              progress: Callable[[int], None] | None = None,
              on_step: StepCallback | None = None, experiment: ExperimentBase | None = None) -> RunResult:
    """Run ``seeds`` for ``cycles`` cycles in ``jobs`` processes; ``progress(n)`` is called with the number of
    seed-cycles completed since its last call. ``on_step(q, q_desired, stance_foot)`` after every control step (e.g.
    a live viewer) needs ``jobs = 1``. ``experiment``: an already built experiment of ``config`` to reuse (jobs = 1)."""
    result = _run_seeds(config, seeds, cycles, jobs, progress, on_step, experiment)
    result.config_sha256 = config_sha256(config)  # what it was run with: write_run_folder checks its config
    return result


def _run_seeds(config: ExperimentConfig, seeds: list[int], cycles: int, jobs: int,
               progress: Callable[[int], None] | None, on_step: StepCallback | None,
               experiment: ExperimentBase | None) -> RunResult:
    jobs = max(1, min(jobs, len(seeds)))
    if on_step is not None and jobs != 1:
        raise ValueError("on_step needs jobs = 1")
    if jobs == 1:
        experiment = experiment or build_experiment(config)
        return experiment.run(seeds, cycles, (lambda _: progress(len(seeds))) if progress else None, on_step)
    batches = [list(chunk) for chunk in np.array_split(np.array(seeds), jobs)]
    context = multiprocessing.get_context("spawn")
    progress_queue = context.Queue()
    with _one_blas_thread_per_worker():
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_start_worker,
                                   initargs=(progress_queue, os.getpid()))
        try:
            shared = None if experiment is None else experiment.shared_state()  # e.g. a walker's orbit, found once
            futures = [pool.submit(_run_batch, config, [int(s) for s in batch], cycles, shared) for batch in batches]
            _follow(futures, progress_queue, progress)
            results = [f.result() for f in futures]
        except BaseException:
            _stop_workers(pool)
            raise
        pool.shutdown()
    progress_queue.close()
    return RunResult.concatenate(results)


def _follow(futures, progress_queue, progress: Callable[[int], None] | None) -> None:
    """Pass the workers' progress on until every batch is done."""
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


class Timer:
    """Wall clock of a block [s]."""

    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.start
        return False
