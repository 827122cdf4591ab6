"""The per-call time of ``fel.Controller.command`` under a robot-like loop: p50, p99, max [ms].

    python benchmarks/controller_latency.py                  # arm and UR5 at 100 Hz, Panda at 1 kHz, paced
    python benchmarks/controller_latency.py --unpaced        # as fast as the loop goes (a worst case: see below)
    python benchmarks/controller_latency.py --robots arm --cycles 20
    python benchmarks/controller_latency.py --robots arm --set learning.model.learn=true   # the model learns too

The loop measures, calls ``command`` (asynchronous learning, the default), and steps fel's own Pinocchio engine
(one copy) with the torque; only the ``command`` call is timed (``time.perf_counter``). Paced, it sleeps to the next
tick of the control period, as a robot's loop does, so the worker thread computes the update between calls.
Unpaced, the loop runs a cycle in milliseconds and the worker competes with every call for the interpreter (GIL).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = {"arm": "configs/arm.yaml", "ur5": "configs/ur5.yaml", "panda": "configs/panda.yaml"}


def measure(path: Path, cycles: int, paced: bool, overrides: list[str] | None = None) -> dict:
    import fel
    from fel.plant.pinocchio_plant import PinocchioEngine

    config = fel.load_config(path, overrides or [])
    with fel.Controller(config, seed=0, cycles=cycles) as controller:
        engine = PinocchioEngine(controller.experiment.robot.model, 1, None, None, config.plant.friction_smoothing)
        q, v = (x[None].copy() for x in controller.initial_state())
        calls = cycles * controller.steps_per_cycle + 1
        times = np.empty(calls)
        tick = time.perf_counter()
        for n in range(calls):
            start = time.perf_counter()
            tau = controller.command(q[0], v[0])
            times[n] = time.perf_counter() - start
            engine.step(q, v, tau[None], controller.dt, config.control.substeps)
            if paced:
                tick += controller.dt
                time.sleep(max(0.0, tick - time.perf_counter()))
        boundary = times[controller.steps_per_cycle::controller.steps_per_cycle]
        feedback = controller.feedback_per_cycle
        return {"rate": 1.0 / controller.dt, "calls": calls, "p50": np.percentile(times, 50) * 1e3,
                "p99": np.percentile(times, 99) * 1e3, "max": times.max() * 1e3,
                "boundary_median": np.median(boundary) * 1e3, "updates": controller.updates,
                "ratio": feedback[-1] / feedback[0]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    parser.add_argument("--cycles", type=int, default=8)
    parser.add_argument("--unpaced", action="store_true")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override")
    args = parser.parse_args(argv)
    print(f"command() per call [ms], {'unpaced' if args.unpaced else 'paced at the control rate'}, "
          f"{args.cycles} cycles, asynchronous learning")
    for name in args.robots:
        r = measure(ROOT / ROBOTS[name], args.cycles, not args.unpaced, args.set)
        print(f"{name:6s} {r['rate']:6.0f} Hz  p50 {r['p50']:.3f}  p99 {r['p99']:.3f}  max {r['max']:.3f}  "
              f"(boundary calls: median {r['boundary_median']:.3f}; {r['calls']} calls, {r['updates']} updates, "
              f"last/first cycle feedback {r['ratio']:.2e})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
