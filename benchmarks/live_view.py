"""Benchmark: how much `fel run --view` (the live meshcat view) slows the simulation.

    python benchmarks/live_view.py [--config configs/arm.yaml] [--seeds 2] [--cycles 200] [--repeats 3]

Runs the same experiment in one process with and without a LiveView attached to every control step (the first seed
drawn, throttled by fel.viewer.LiveView) and prints the wall times and the relative slowdown (issue target: < 10 %).
Then, on the real clock, what tests/test_viewer.py checks on a test clock: the cost of a throttled ``show`` (one
clock read: ~0.2-0.3 us on the 2-core development machine, was asserted < 3 us) and drawing's share of the wall
time of a 0.6 s "simulation" of ~20 us steps (at most max_overhead = 3 %; was asserted < 10 %).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fel.config.core import load_config  # noqa: E402
from fel.experiment import FixedBaseExperiment  # noqa: E402
from fel.viewer import LiveView  # noqa: E402


def timed(experiment: FixedBaseExperiment, seeds: list[int], cycles: int, live: LiveView | None) -> float:
    on_step = (lambda q, q_desired, _stance_foot: live.show(q[0], q_desired[0])) if live else None
    start = time.perf_counter()
    experiment.run(seeds, cycles, on_step=on_step)
    return time.perf_counter() - start


def throttle_costs(robot) -> None:
    """Print the wall time of a throttled LiveView.show and the drawing's share of a busy loop's wall time."""
    q = np.zeros(robot.nq)
    with LiveView(robot.urdf, robot.package_dirs, None, min_interval_s=1000.0) as live:
        live.show(q, q)  # the first call draws
        n = 100_000
        start = time.perf_counter()
        for _ in range(n):
            live.show(q, q)
        per_call = (time.perf_counter() - start) / n
    with LiveView(robot.urdf, robot.package_dirs, None, min_interval_s=0.05) as live:
        start = time.perf_counter()
        calls = 0
        while time.perf_counter() - start < 0.6:  # a 0.6 s "simulation" with ~20 us steps
            spin = time.perf_counter() + 20e-6
            while time.perf_counter() < spin:
                pass
            live.show(q, q)
            calls += 1
        elapsed = time.perf_counter() - start
        share = 100 * live.draw_time_s / elapsed
        print(f"throttled show: {per_call * 1e6:.2f} us a call; drawing: {live.frames_drawn} frames in {calls} calls, "
              f"{share:.2f} % of {elapsed:.2f} s (max_overhead {100 * live.max_overhead:g} %)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "configs" / "arm.yaml"))
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--cycles", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    experiment = FixedBaseExperiment(load_config(args.config))
    seeds = list(range(args.seeds))
    robot = experiment.robot
    plain, viewed = [], []
    with LiveView(robot.urdf, robot.package_dirs, None) as live:
        print(f"live view at {live.url}")
        for _ in range(args.repeats):
            plain.append(timed(experiment, seeds, args.cycles, None))
            viewed.append(timed(experiment, seeds, args.cycles, live))
    a, b = statistics.median(plain), statistics.median(viewed)
    steps = args.seeds * args.cycles * experiment.steps_per_cycle
    print(f"{steps} control steps; without view: median {a:.2f} s, with view: median {b:.2f} s; "
          f"slowdown {100 * (b / a - 1):+.1f} % (runs: {[f'{x:.2f}' for x in plain]} / {[f'{x:.2f}' for x in viewed]})")
    throttle_costs(robot)


if __name__ == "__main__":
    main()
