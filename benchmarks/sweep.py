"""Benchmark: the wall time of a sweep against the sum of its points run one by one, locally and on a Dask cluster.

    python benchmarks/sweep.py [--seeds 20] [--cycles 200] [--batch 10] [--out /tmp/fel-sweep-bench]

The sweep: the arm, ``joints.elbow.kd`` in 8, 10, 12 x ``learning.step.rule`` in normalized, gauss_newton (6 points).
Measured, in this order:
    single runs   each point as ``fel run --jobs 2`` would run it (fel.run, 2 processes), and its run folder written
    local sweep   fel.sweep(scheduler="local", jobs=2): 2 worker processes on this machine
    cluster sweep a ``dask scheduler`` and two one-thread ``dask worker`` processes on 127.0.0.1, started first (their
                  start-up is reported, not counted), then fel.sweep(scheduler="tcp://...")
The overhead is a sweep's wall time over the sum of the single runs' (simulation and run folder), minus one.
Prints numbers and checks that the two sweeps' sweep.csv agree (wall times aside); asserts no timing.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import fel  # noqa: E402
from fel.sweeps.report import read_csv  # noqa: E402
from tests.support.dask_cluster import dask_cluster  # noqa: E402

CONFIG = ROOT / "configs" / "arm.yaml"
GRID = {"joints.elbow.kd": ["8", "10", "12"], "learning.step.rule": ["normalized", "gauss_newton"]}


def single_runs(out: Path, seeds: int, cycles: int) -> tuple[float, float]:
    """Each point run alone, 2 processes: the summed simulation wall time and the summed time with its folder."""
    simulate = total = 0.0
    for kd in GRID["joints.elbow.kd"]:
        for rule in GRID["learning.step.rule"]:
            start = time.perf_counter()
            config = fel.load_config(CONFIG, [f"joints.elbow.kd={kd}", f"learning.step.rule={rule}"])
            result = fel.run(config, seeds=seeds, cycles=cycles, jobs=2)
            ran = time.perf_counter() - start
            fel.write_run_folder(result, config, out / f"kd={kd},rule={rule}", wall_s=ran)
            done = time.perf_counter() - start
            print(f"  single run kd={kd}, rule={rule}: {ran:.2f} s simulating, {done:.2f} s with its run folder")
            simulate += ran
            total += done
    return simulate, total


def timed_sweep(out: Path, scheduler: str, seeds: int, cycles: int, batch: int) -> float:
    start = time.perf_counter()
    fel.sweep(CONFIG, GRID, seeds=seeds, cycles=cycles, scheduler=scheduler, out=out, jobs=2, batch=batch)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--cycles", type=int, default=200)
    parser.add_argument("--batch", type=int, default=10, help="seeds per task (10: the batches of fel run --jobs 2)")
    parser.add_argument("--out", default="/tmp/fel-sweep-bench")
    args = parser.parse_args()
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; 6 points x {args.seeds} seeds x "
          f"{args.cycles} cycles of {CONFIG.name}, batch {args.batch}")
    simulate, single = single_runs(out / "single", args.seeds, args.cycles)
    print(f"sum of the single runs: {single:.2f} s ({simulate:.2f} s simulating)")
    local = timed_sweep(out / "local", "local", args.seeds, args.cycles, args.batch)
    print(f"local sweep (2 worker processes): {local:.2f} s, overhead {local / single - 1:+.1%}")
    start = time.perf_counter()
    with dask_cluster(out) as cluster:
        print(f"cluster started in {time.perf_counter() - start:.2f} s at {cluster.address} (not counted)")
        remote = timed_sweep(out / "cluster", cluster.address, args.seeds, args.cycles, args.batch)
    print(f"cluster sweep (2 one-thread workers on localhost): {remote:.2f} s, overhead {remote / single - 1:+.1%}")

    def numbers(path: Path) -> list[dict]:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in read_csv(path / "sweep.csv")]

    same = numbers(out / "local") == numbers(out / "cluster")
    print(f"local and cluster sweep.csv agree (wall times aside): {same}")
    if not same:
        sys.exit(1)


if __name__ == "__main__":
    main()
