"""Benchmark: control steps per second and the wall time of the full arm experiment (20 seeds x 500 cycles).

    python benchmarks/arm.py [--config configs/arm.yaml] [--seeds 20] [--cycles 500] [--jobs N]

Prints numbers; asserts nothing (the issue's target: the full run within 60 s on a 2-core machine).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fel.config.core import load_config  # noqa: E402
from fel.experiment import FixedBaseExperiment  # noqa: E402
from fel.runs.runner import default_jobs, run_seeds  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "configs" / "arm.yaml"))
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--cycles", type=int, default=500)
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args()
    config = load_config(args.config)
    jobs = args.jobs or default_jobs(args.seeds)

    experiment = FixedBaseExperiment(config)
    start = time.perf_counter()
    one = experiment.run([0], 20)
    single = time.perf_counter() - start
    steps_single = one.control_steps
    print(f"machine: {os.cpu_count()} cores; config {args.config}")
    print(f"one seed, one process: {steps_single / single:,.0f} control steps/s ({single:.2f} s for "
          f"{steps_single} steps, includes the learner)")

    start = time.perf_counter()
    result = run_seeds(config, list(range(args.seeds)), args.cycles, jobs)
    wall = time.perf_counter() - start
    print(f"full run: {args.seeds} seeds x {args.cycles} cycles, {jobs} processes: wall {wall:.1f} s, "
          f"{result.control_steps:,} control steps, {result.control_steps / wall:,.0f} control steps/s")
    reduction = result.feedback_per_cycle[:, -10:].mean(axis=1) / result.feedback_per_cycle[:, 0]
    print(f"worst last10/first over seeds: {reduction.max():.3g}; diverged: {int(result.diverged.sum())}")


if __name__ == "__main__":
    main()
