"""The walkers' rule for a change that reorders floating-point sums (issue 27, item 6): run it on two commits, compare.

    python benchmarks/walker_reorder.py OUT_DIR [--seeds 20] [--cycles 20]   # OUT_DIR/<walker>.npz
    python benchmarks/walker_reorder.py --compare A B                        # the rule, walker by walker

The rule: every seed's per-cycle feedback moves by at most 1e-9 of its first cycle's, every weight by at most 1e-9
(absolute), and every seed's status, diverged cycle and number of touchdowns stay the same. ``--compare`` prints the
largest of each and whether the rule holds; it exits 1 if it does not. ``benchmarks/fingerprint.py`` (bit-identity,
every kind of experiment) has the biped and the hip-only walker for a few cycles; this has every shipped walker, RABBIT
too, for as many seeds and cycles as asked.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
WALKERS = ("biped", "biped_hip_only", "rabbit")
FEEDBACK_BOUND = 1e-9  # of the seed's first cycle's feedback
WEIGHT_BOUND = 1e-9  # absolute, on theta


def capture(out: Path, seeds: int, cycles: int) -> None:
    from fel.config.core import load_config
    from fel.runs.runner import run_seeds

    out.mkdir(parents=True, exist_ok=True)
    for name in WALKERS:
        result = run_seeds(load_config(ROOT / "configs" / f"{name}.yaml"), list(range(seeds)), cycles, jobs=1)
        touchdowns = result.extras.summary_per_seed.get("touchdowns")
        np.savez(out / f"{name}.npz", feedback=result.feedback_per_cycle, theta=result.theta_final,
                 status=np.array(result.status), diverged_cycle=result.diverged_cycle,
                 touchdowns=np.array(touchdowns if touchdowns is not None else [-1] * seeds))  # -1: clock switch
        print(f"{name}: statuses {sorted(set(result.status))}, last-cycle feedback "
              f"{np.round(result.feedback_per_cycle[:, -1], 4).tolist()}", flush=True)


def compare(a: Path, b: Path) -> int:
    holds = True
    for name in WALKERS:
        x, y = np.load(a / f"{name}.npz"), np.load(b / f"{name}.npz")
        first = np.abs(x["feedback"][:, :1])
        with np.errstate(invalid="ignore"):
            feedback = float(np.nanmax(np.abs(x["feedback"] - y["feedback"]) / first))
            weights = float(np.nanmax(np.abs(x["theta"] - y["theta"])))
        same = {key: bool(np.array_equal(x[key], y[key])) for key in ("status", "diverged_cycle", "touchdowns")}
        nan_alike = bool(np.array_equal(np.isnan(x["feedback"]), np.isnan(y["feedback"])))
        ok = feedback <= FEEDBACK_BOUND and weights <= WEIGHT_BOUND and all(same.values()) and nan_alike
        holds &= ok
        print(f"{name:15} feedback {feedback:.2e} of the first cycle's, weights {weights:.2e}, "
              f"{x['feedback'].shape[0]} seeds x {x['feedback'].shape[1]} cycles, "
              + ", ".join(f"{k} {'alike' if v else 'DIFFER'}" for k, v in same.items())
              + f": {'within' if ok else 'OUTSIDE'} the rule")
    print("the rule holds" if holds else "the rule does NOT hold")
    return 0 if holds else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="+", type=Path)
    parser.add_argument("--compare", action="store_true")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--cycles", type=int, default=20)
    args = parser.parse_args(argv)
    if args.compare:
        return compare(*args.paths[:2])
    capture(args.paths[0], args.seeds, args.cycles)
    return 0


if __name__ == "__main__":
    sys.exit(main())
