"""A robot loop that is not fel's, driving ``fel.Controller``: the pattern of a real robot's control loop.

The "robot" here is a stand-in written in this file: the arm's URDF in Pinocchio, integrated by this file's own RK4
on ``pin.aba`` at a finer step than the controller's (``--substeps`` per control period). On a real robot, replace
``Robot.measure`` and ``Robot.hold`` by the driver's state read and torque write; nothing else changes.

    python examples/real_robot_loop.py                       # configs/arm.yaml, 20 cycles
    python examples/real_robot_loop.py --cycles 30 --realtime  # paced at the control rate, as a robot would be
    python examples/real_robot_loop.py --lockstep            # unpaced, the worker waited for at each boundary

Prints the feedback of each cycle [N m] and the command's per-call time.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import fel

ROOT = Path(__file__).resolve().parents[1]


class Robot:
    """The stand-in robot: state ``q, v`` (nv,) [rad, rad/s], torque held over each control period [N m]."""

    def __init__(self, urdf: Path, q: np.ndarray, v: np.ndarray, substeps: int):
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        self.q, self.v = q.copy(), v.copy()
        self.substeps = substeps

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.v.copy()

    def hold(self, tau: np.ndarray, dt: float) -> None:
        """Integrate ``dt`` [s] under the constant torque ``tau`` by classical RK4 on ABA."""
        h = dt / self.substeps

        def f(q, v):
            return v, pin.aba(self.model, self.data, q, v, tau)

        for _ in range(self.substeps):
            q, v = self.q, self.v
            k1q, k1v = f(q, v)
            k2q, k2v = f(q + 0.5 * h * k1q, v + 0.5 * h * k1v)
            k3q, k3v = f(q + 0.5 * h * k2q, v + 0.5 * h * k2v)
            k4q, k4v = f(q + h * k3q, v + h * k3v)
            self.q = q + h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
            self.v = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)


def run(config_path: Path, cycles: int, substeps: int, realtime: bool, seed: int = 0,
        lockstep: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Drive the controller for ``cycles`` cycles; returns its ``feedback_per_cycle`` (cycles,) [N m] and the
    per-call times of ``command`` [s]. ``lockstep``: before each call that starts a cycle, wait for the controller's
    worker (``Controller.wait_for_worker``), as a paced loop leaves it the time to finish: the updates land as they
    would on a robot, and the run is the same whatever the machine's load."""
    config = fel.load_config(config_path)
    with fel.Controller(config, seed=seed, cycles=cycles) as controller:
        robot = Robot(config.robot.urdf, *controller.initial_state(), substeps)
        calls = cycles * controller.steps_per_cycle + 1  # the last call closes the last cycle
        times = np.empty(calls)
        tick = time.perf_counter()
        for n in range(calls):
            q, v = robot.measure()
            if lockstep and n and n % controller.steps_per_cycle == 0:
                controller.wait_for_worker()
            start = time.perf_counter()
            tau = controller.command(q, v)
            times[n] = time.perf_counter() - start
            robot.hold(tau, controller.dt)
            if realtime:
                tick += controller.dt
                time.sleep(max(0.0, tick - time.perf_counter()))
        return controller.feedback_per_cycle, times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "arm.yaml")
    parser.add_argument("--cycles", type=int, default=20)
    parser.add_argument("--substeps", type=int, default=4, help="RK4 steps of the stand-in robot per control period")
    parser.add_argument("--realtime", action="store_true", help="pace the loop at the control rate")
    parser.add_argument("--lockstep", action="store_true", help="wait for the learning worker at each boundary")
    args = parser.parse_args(argv)
    feedback, times = run(args.config, args.cycles, args.substeps, args.realtime, lockstep=args.lockstep)
    for cycle, value in enumerate(feedback):
        print(f"cycle {cycle:3d}: feedback {value:.6f} N m ({value / feedback[0]:.2e} of the first)")
    below = np.flatnonzero(feedback <= 0.01 * feedback[0])
    print("1 % of the first cycle reached in cycle", int(below[0]) if below.size else "never")
    p50, p99 = np.percentile(times, [50, 99]) * 1e3
    print(f"command: p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {times.max() * 1e3:.3f} ms over {times.size} calls")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
