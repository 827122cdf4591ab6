"""How fast a run's feedback fell: cycles to 5 % and 1 % of each seed's first-cycle feedback, from run folders.

    fel run configs/arm.yaml --seeds 20 --cycles 100 --out runs/fel-arm
    fel run configs/arm.yaml --seeds 20 --cycles 100 --set learning.method=ilc --out runs/ilc-arm
    python benchmarks/convergence.py runs/fel-arm runs/ilc-arm

Reads each folder's summary.json (``feedback_per_cycle``). "Cycles to x" is the index of the first cycle whose
feedback is below x times that seed's cycle-0 feedback (cycle 0 is the start-up cycle, which never learns); a seed
that never gets there counts as never ("-"). Prints, per folder: the method, seeds, diverged seeds, cycles to 5 % and
1 % (median and worst seed, and how many seeds got there), and the last cycle's feedback [N m] and its ratio to the
first (median and worst).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np


def cycles_to(feedback: np.ndarray, fraction: float) -> np.ndarray:
    """Per seed (rows of ``feedback`` (S, cycles)), the first cycle below ``fraction`` of cycle 0; inf if none."""
    ratio = feedback / feedback[:, :1]
    below = ratio < fraction
    return np.where(below.any(axis=1), below.argmax(axis=1), np.inf)


def describe(values: np.ndarray) -> str:
    def one(x: float) -> str:
        return "-" if math.isinf(x) else f"{x:g}"

    reached = int(np.isfinite(values).sum())
    return f"{one(float(np.median(values)))} / {one(float(np.max(values)))} ({reached} of {len(values)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run folders written by fel run")
    args = parser.parse_args()
    print("| run | method | seeds | diverged | cycles to 5 % (median / worst, seeds there) "
          "| cycles to 1 % (median / worst, seeds there) | last cycle [N m] (median / worst) "
          "| last / first (median / worst) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for folder in args.runs:
        summary = json.loads((Path(folder) / "summary.json").read_text())
        feedback = np.array([[np.nan if x is None else x for x in row] for row in summary["feedback_per_cycle"]])
        last = feedback[:, -1]
        print(f"| {Path(folder).name} | {summary.get('method', 'fel')} | {len(summary['seeds'])} | "
              f"{sum(summary['diverged'])} | {describe(cycles_to(feedback, 0.05))} | "
              f"{describe(cycles_to(feedback, 0.01))} | {np.nanmedian(last):.2g} / {np.nanmax(last):.2g} | "
              f"{np.nanmedian(last / feedback[:, 0]):.1e} / {np.nanmax(last / feedback[:, 0]):.1e} |")


if __name__ == "__main__":
    main()
