"""Benchmark: the shipped configs on fel's engine and on MuJoCo (plant.engine: mujoco), 20 seeds each.

    python benchmarks/mujoco_agreement.py [--seeds 20] [--cycles arm=100 ur5=50 panda=3 arm_perturbed=50]

For each case prints the largest relative difference of feedback_per_cycle between the engines, and the wall time of
each run (one process). ``arm_perturbed`` is the arm with a payload, a mass scaling and joint friction in its plant.
Then the cost of one engine step per robot copy (``Engine.step`` on S = 20 copies, one control period, the config's
substeps). Prints numbers; asserts nothing (tests/test_mujoco_plant.py holds the 1e-6 acceptance on a few seeds).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fel.api import run  # noqa: E402
from fel.config.core import load_config  # noqa: E402
from fel.model.robot import Robot  # noqa: E402
from fel.plant.world import engine_factory  # noqa: E402

PERTURBED = ["plant.payload={frame: upper_link, mass: 0.5, com: [1.0, 0, 0]}", "plant.mass_scale={lower_link: 1.2}",
             "plant.friction={'*': {viscous: 0.2, coulomb: 0.3}}", "plant.friction_smoothing=0.05"]
CASES = {"arm": ("arm.yaml", []), "ur5": ("ur5.yaml", []), "panda": ("panda.yaml", []),
         "arm_perturbed": ("arm.yaml", PERTURBED)}
DEFAULT_CYCLES = {"arm": 100, "ur5": 50, "panda": 3, "arm_perturbed": 50}


def step_cost(config, copies: int = 20, steps: int = 200) -> float:
    """Wall time of one ``Engine.step`` per robot copy [us], on ``copies`` copies near the neutral configuration."""
    robot = Robot(config.robot.urdf, source=config.source)
    engine = engine_factory(config, robot, copies)(config.plant.initial)
    rng = np.random.default_rng(0)
    q = robot.neutral() + rng.uniform(-0.3, 0.3, (copies, robot.nv))
    v = rng.uniform(-0.3, 0.3, (copies, robot.nv))
    tau = robot.inverse_dynamics_batch(q, np.zeros_like(v), np.zeros_like(v))  # about gravity compensation
    dt, substeps = 1.0 / config.control.rate_hz, config.control.substeps
    start = time.perf_counter()
    for _ in range(steps):
        engine.step(q, v, tau, dt, substeps)
    return (time.perf_counter() - start) / steps / copies * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--cycles", nargs="*", default=[], help="NAME=CYCLES per case, e.g. panda=2")
    parser.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    args = parser.parse_args()
    cycles = dict(DEFAULT_CYCLES, **{k: int(v) for k, v in (item.split("=") for item in args.cycles)})
    print(f"machine: {os.cpu_count()} cores; {args.seeds} seeds; one process per run")
    print(f"{'case':<14} {'cycles':>6} {'max rel diff':>13} {'pinocchio s':>12} {'mujoco s':>9} "
          f"{'us/copy-step pin':>17} {'mujoco':>7}")
    for name in args.cases:
        file, overrides = CASES[name]
        path = ROOT / "configs" / file
        results, walls, costs = {}, {}, {}
        for engine in ("pinocchio", "mujoco"):
            chosen = ["plant.engine=mujoco"] if engine == "mujoco" else []  # fel's engine: the default
            config = load_config(path, [*overrides, *chosen, f"run.cycles={cycles[name]}"])
            start = time.perf_counter()
            results[engine] = run(config, seeds=args.seeds).feedback_per_cycle
            walls[engine] = time.perf_counter() - start
            costs[engine] = step_cost(config)
        reference = results["pinocchio"]
        relative = np.abs(results["mujoco"] - reference) / np.abs(reference)
        print(f"{name:<14} {cycles[name]:>6} {np.nanmax(relative):>13.2e} {walls['pinocchio']:>12.2f} "
              f"{walls['mujoco']:>9.2f} {costs['pinocchio']:>17.1f} {costs['mujoco']:>7.1f}")


if __name__ == "__main__":
    main()
