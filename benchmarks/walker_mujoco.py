"""Benchmark: a walker on MuJoCo's ground (``plant.engine: mujoco``) against fel's own pinned-contact plant.

    PYTHONPATH=. python benchmarks/walker_mujoco.py [--cycles 2]

Prints (a) what MuJoCo's contact settings do to RABBIT's stance foot (fel/walker/mujoco_ground.py), for MuJoCo's
defaults and for fel's: the static sink under the walker's weight [mm], the landing foot's force rise time (10 % to
90 % of the weight, dropped from 1 mm above the floor) [ms] and its peak [N], the standing foot's creep over 0.5 s
[mm]; (b) the same walk (configs/rabbit.yaml, its learning off, 1 seed) on both
grounds: the largest differences of the absolute angles [rad] and of the stance foot's normal force [N] over each
cycle, and each plant's mean feedback [N m]. Prints numbers; asserts nothing (docs/robustness.md keeps them).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import fel.walker.mujoco_ground as ground_module  # noqa: E402
from fel.config.core import load_config  # noqa: E402
from fel.walker.experiment import WalkerExperiment  # noqa: E402

URDF = ROOT / "robots" / "rabbit.urdf"
JOINTS = ["base_x", "base_z", "base_pitch", "left_hip", "left_knee", "right_hip", "right_knee"]
FEET = {"left": "left_foot", "right": "right_foot"}
CANDIDATES = {"MuJoCo's defaults": {"timestep": 2e-3, "solref": (0.02, 1.0), "solimp": (0.9, 0.95, 0.001, 0.5, 2.0)},
              "stiff, critically damped": {"timestep": 2.5e-4, "solref": (0.002, 1.0),
                                           "solimp": (0.9, 0.95, 0.001, 0.5, 2.0)},
              "overdamped, 2 ms (until stop 33)": {"timestep": 2.5e-4, "solref": (0.002, 3.0),
                                                   "solimp": (0.9, 0.95, 0.001, 0.5, 2.0)},
              "fel's (overdamped, 1 ms)": dict(ground_module.SETTINGS)}


def _stand(settings: dict, height: float) -> tuple[float, float, float, float]:
    """RABBIT dropped from ``height`` [m] onto its left foot, joints held by their gravity torques: (sink [mm] after
    0.2 s, the normal force's rise from 10 % to 90 % of the weight [ms] (0: within one MuJoCo step), its peak [N],
    the foot's creep over the next 0.5 s [mm])."""
    saved = ground_module.SETTINGS
    ground_module.SETTINGS = settings
    try:
        ground = ground_module.MujocoGround(URDF.read_text(), JOINTS, FEET, 0.8, 1)
    finally:
        ground_module.SETTINGS = saved
    model = pin.buildModelFromUrdf(str(URDF))
    weight = 9.81 * sum(inertia.mass for inertia in model.inertias)
    q, v = np.zeros(7), np.zeros(7)
    q[1], q[5], q[6] = 0.8 + height, -0.3, 0.6
    tau = pin.rnea(model, model.createData(), q, v, np.zeros(7))
    tau[:3] = 0.0
    ground.reset(0, q, v)
    normal, dt = [], ground.model.opt.timestep
    for _ in range(round(0.2 / dt)):
        normal.append(ground.step(0, q, v, tau, dt).forces[-1, 0, 1])
    normal_array = np.array(normal)
    above = lambda level: int(np.argmax(normal_array >= level * weight))  # noqa: E731
    rise = (above(0.9) - above(0.1)) * dt * 1e3
    sink = (0.8 - q[1]) * 1e3
    foot = pin.Model(model)
    data = foot.createData()
    fid = foot.getFrameId("left_foot")
    pin.framesForwardKinematics(foot, data, q)
    x0 = data.oMf[fid].translation[0]
    for _ in range(round(0.5 / dt)):  # standing on: the foot's creep
        ground.step(0, q, v, tau, dt)
    pin.framesForwardKinematics(foot, data, q)
    return sink, rise, float(normal_array.max()), abs(data.oMf[fid].translation[0] - x0) * 1e3


def contact_table() -> None:
    print(f"(a) MuJoCo's contact on RABBIT's stance foot ({ground_module.FOOT_RADIUS * 1e3:g} mm sphere, friction 0.8, "
          "elliptic cone, implicitfast)")
    print(f"{'settings':26s} {'timestep':>9s} {'solref':>14s} {'sink mm':>8s} {'rise ms':>8s} {'peak N':>8s} "
          f"{'creep mm':>9s}")
    for name, settings in CANDIDATES.items():
        sink, _, _, slide = _stand(settings, 0.0)
        _, rise, peak, _ = _stand(settings, 1e-3)
        print(f"{name:26s} {settings['timestep'] * 1e3:7.2f}ms {str(settings['solref']):>14s} {sink:8.3f} "
              f"{rise:8.2f} {peak:8.0f} {slide:9.3f}")


def same_walk(cycles: int) -> None:
    print(f"(b) configs/rabbit.yaml, learning off, 1 seed x {cycles} cycles: MuJoCo's ground against fel's")
    runs = {}
    for engine in ("pinocchio", "mujoco"):
        config = load_config(ROOT / "configs" / "rabbit.yaml", [f"plant.engine={engine}", "learning.step.eta=1e-12"])
        result = WalkerExperiment(config).run(seeds=[0], cycles=cycles)
        runs[engine] = result
    fel_run, mj_run = runs["pinocchio"], runs["mujoco"]
    a, b = fel_run.extras.rollouts_per_seed, mj_run.extras.rollouts_per_seed
    for c in range(a["angles"].shape[1]):
        angles = np.nanmax(np.abs(a["angles"][0, c] - b["angles"][0, c]))
        force = np.nanmax(np.abs(a["contact_force"][0, c, :, 1] - b["contact_force"][0, c, :, 1]))
        print(f"saved cycle {c}: largest angle difference {angles:.4f} rad, normal force difference {force:.0f} N; "
              f"feedback fel {fel_run.feedback_per_cycle[0, c]:.3f}, MuJoCo {mj_run.feedback_per_cycle[0, c]:.3f} N m")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2)
    args = parser.parse_args()
    contact_table()
    same_walk(args.cycles)


if __name__ == "__main__":
    main()
