"""Fingerprints of fixed runs, to check that a refactoring left the numbers alone: run it on two commits and diff.

    python benchmarks/fingerprint.py OUT_DIR          # writes OUT_DIR/<case>.npz (feedback, final theta, target error)
    python benchmarks/fingerprint.py --compare A B    # largest relative difference per case and array

The cases pin the first-order settings every shipped config had before the second-order rule (so a fingerprint taken
on any commit since the restructuring compares): arm (per cycle, online, paper-style gradient and feedforward), heavy
arm, UR5 and the biped (online and per cycle, torso started about its target); then the shipped configs as they are
(cases ``*_shipped``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIRST_ORDER = ["learning.step.rule=normalized", "learning.step.eta=0.5"]
BIPED = ["learning.step.rule=normalized", "learning.step.eta=0.25", "joints.torso.init.random.baseline=pi/6",
         "learning.update=online", "learning.step.rest_below=null",  # the online first-order walker it always pinned
         "walker.contact.friction=2.0", "walker.start_ramp=0", "learning.skip_cycles=1"]  # the start it had
CASES = {  # name: (config, overrides, seeds, cycles)
    "arm": ("configs/arm.yaml", FIRST_ORDER, 6, 100),
    "arm_online": ("configs/arm.yaml", FIRST_ORDER + ["learning.update=online"], 2, 30),
    "arm_paper": ("configs/arm.yaml", FIRST_ORDER + ["learning.gradient=mass_matrix", "control.feedforward=sample"],
                  3, 60),
    "arm_heavy": ("configs/arm_heavy.yaml", FIRST_ORDER, 6, 100),
    "ur5": ("configs/ur5.yaml", FIRST_ORDER, 3, 40),
    "biped": ("configs/biped.yaml", BIPED, 2, 20),
    "biped_percycle": ("configs/biped.yaml", BIPED + ["learning.update=per_cycle"], 2, 10),  # the later key wins
    # the shipped configs as they are (second-order rule, ILC, the hip-only walker's LQR)
    "arm_shipped": ("configs/arm.yaml", [], 4, 30),
    "arm_heavy_shipped": ("configs/arm_heavy.yaml", [], 2, 20),
    "arm_ilc_shipped": ("configs/arm_ilc.yaml", [], 2, 20),
    "ur5_shipped": ("configs/ur5.yaml", [], 2, 10),
    "three_link_shipped": ("configs/three_link_arm.yaml", [], 2, 15),
    "biped_shipped": ("configs/biped.yaml", [], 2, 6),
    "hip_only_shipped": ("configs/biped_hip_only.yaml", [], 2, 4),
}


def capture(out: Path) -> None:
    from fel.config.core import load_config
    from fel.runs.runner import run_seeds

    out.mkdir(parents=True, exist_ok=True)
    for name, (path, overrides, n_seeds, cycles) in CASES.items():
        result = run_seeds(load_config(ROOT / path, overrides), list(range(n_seeds)), cycles, jobs=1)
        np.savez(out / f"{name}.npz", feedback=result.feedback_per_cycle, theta=result.theta_final,
                 target=result.target_error)
        print(f"{name}: last-cycle feedback {np.round(result.feedback_per_cycle[:, -1], 5).tolist()}")


def compare(a: Path, b: Path) -> int:
    worst = 0.0
    for name in CASES:
        x, y = np.load(a / f"{name}.npz"), np.load(b / f"{name}.npz")
        for key in x.files:
            scale = np.maximum(np.abs(x[key]), 1e-300)
            diff = float(np.nanmax(np.abs(x[key] - y[key]) / scale)) if x[key].size else 0.0
            same_nan = bool(np.array_equal(np.isnan(x[key]), np.isnan(y[key])))
            worst = max(worst, diff)
            print(f"{name:16} {key:9} largest relative difference {diff:.3e}  NaNs alike {same_nan}")
    print(f"largest relative difference over all cases: {worst:.3e}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="+", type=Path)
    parser.add_argument("--compare", action="store_true")
    args = parser.parse_args(argv)
    if args.compare:
        return compare(*args.paths[:2])
    capture(args.paths[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
