"""Where FEL wins and ILC loses: what each learned on the light arm is worth on the heavy one, and ILC with a wrong
model.

    python benchmarks/ilc_transfer.py [--seeds 20] [--cycles 100]

1. Transfer. Both methods learn for ``--cycles`` cycles on configs/arm.yaml (1 kg links). What they learned is then
   run, without further learning, on configs/arm_heavy.yaml (15 kg / 40 kg, its own gains; the same seeds, so the
   same random initial elbow weights): FEL's learned weights theta as the heavy arm's primitive, ILC's learned torque
   added to the heavy arm's feedforward (theta as initialized). Printed: the heavy arm's stabilizing feedback in its
   third cycle (after the start-up), as a fraction of the same cycle with nothing learned, median and worst seed.
2. A wrong model. ILC on both arms with its linearization's accelerations (da/dq, da/dv, M^-1) scaled by f: the model
   believes the robot is 1/f times as heavy. Printed: cycles to 1 % of the first cycle (median / worst; "-" never).

Prints numbers; asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import fel.experiment.base as base  # noqa: E402
from fel.config.core import load_config  # noqa: E402
from fel.experiment import FixedBaseExperiment  # noqa: E402
from fel.learning.ilc import IlcLearner  # noqa: E402
from fel.model.robot import Robot  # noqa: E402

MEASURE = 3  # cycles run on the heavy arm without learning; the last one is measured


class PresetWeights(FixedBaseExperiment):
    """An experiment whose seeds start from given weights (learned elsewhere) instead of their own draw."""

    def __init__(self, config, weights: dict[int, np.ndarray]):
        self.preset = weights
        super().__init__(config)

    def initial_weights(self, seed):
        theta, g = super().initial_weights(seed)
        return (self.preset[seed] if seed in self.preset else theta), g


def heavy_feedback(seeds, theta=None, torque=None) -> np.ndarray:
    """(S,) the heavy arm's feedback in cycle MEASURE - 1, no learning, from learned weights or an added torque."""
    config = load_config(ROOT / "configs" / "arm_heavy.yaml",
                         [f"learning.skip_cycles={MEASURE}", *(["learning.method=ilc"] if torque is not None else [])])
    weights = {} if theta is None else {seed: theta[i] for i, seed in enumerate(seeds)}
    original = base.build_learner

    def preset_learner(*args, **kwargs):
        learner = original(*args, **kwargs)
        if torque is not None:
            learner.torque = torque
        return learner

    base.build_learner = preset_learner
    try:
        result = PresetWeights(config, weights).run(seeds, MEASURE)
    finally:
        base.build_learner = original
    return result.feedback_per_cycle[:, -1]


def transfer(seeds, cycles) -> None:
    fel = FixedBaseExperiment(load_config(ROOT / "configs" / "arm.yaml")).run(seeds, cycles)
    ilc_config = load_config(ROOT / "configs" / "arm.yaml", ["learning.method=ilc"])
    ilc_experiment = FixedBaseExperiment(ilc_config)
    captured = {}
    original = base.build_learner

    def capture(*args, **kwargs):
        captured["learner"] = original(*args, **kwargs)
        return captured["learner"]

    base.build_learner = capture
    try:
        ilc = ilc_experiment.run(seeds, cycles)
    finally:
        base.build_learner = original
    learned: IlcLearner = captured["learner"]
    nothing = heavy_feedback(seeds)
    rows = [("nothing learned", nothing),
            ("FEL's theta from the light arm", heavy_feedback(seeds, theta=fel.theta_final)),
            ("ILC's torque from the light arm", heavy_feedback(seeds, torque=learned.torque))]
    light = {"FEL": fel.feedback_per_cycle[:, -1] / fel.feedback_per_cycle[:, 0],
             "ILC": ilc.feedback_per_cycle[:, -1] / ilc.feedback_per_cycle[:, 0]}
    print(f"light arm after {cycles} cycles, last / first: FEL median {np.median(light['FEL']):.1e}, "
          f"ILC median {np.median(light['ILC']):.1e}")
    print(f"heavy arm, cycle {MEASURE - 1}, no learning ({len(seeds)} seeds): feedback [N m] and fraction of "
          "'nothing learned'")
    for name, feedback in rows:
        ratio = feedback / nothing
        print(f"  {name:34s} median {np.median(feedback):7.2f} N m  ratio median {np.median(ratio):.3f} "
              f"worst {np.max(ratio):.3f}")


def wrong_model(seeds, cycles) -> None:
    derivatives = Robot.forward_dynamics_derivatives
    for scale in (0.5, 2.0, 3.0):
        def scaled(self, q, v, tau, scale=scale):
            return tuple(scale * np.asarray(x) for x in derivatives(self, q, v, tau))

        Robot.forward_dynamics_derivatives = scaled  # the learner's model only: the plant integrates with ABA itself
        try:
            cells = []
            for name in ("arm", "arm_heavy"):
                config = load_config(ROOT / "configs" / f"{name}.yaml", ["learning.method=ilc"])
                result = FixedBaseExperiment(config).run(seeds, cycles)
                ratio = result.feedback_per_cycle / result.feedback_per_cycle[:, :1]
                below = ratio < 0.01
                reach = np.where(below.any(axis=1), below.argmax(axis=1), np.inf)
                cells.append(f"{name}: 1 % in {np.median(reach):g} / {np.max(reach):g}, "
                             f"diverged {int(result.diverged.sum())}")
        finally:
            Robot.forward_dynamics_derivatives = derivatives
        print(f"model scale f = {scale}: " + "; ".join(cells).replace("inf", "-"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--cycles", type=int, default=100)
    args = parser.parse_args()
    seeds = list(range(args.seeds))
    transfer(seeds, args.cycles)
    wrong_model(seeds, min(args.cycles, 60))


if __name__ == "__main__":
    main()
