"""How each learning rule fares on a plant that is not its model: the arm, the heavy arm and the UR5, against mass
scalings, a payload, joint friction, latency, measurement noise and a payload picked up during the run.

    python benchmarks/robustness.py                       # 20 seeds x 60 cycles, every robot, case and rule
    python benchmarks/robustness.py --seeds 4 --robots arm --figure docs/figures/payload_pickup_ur5.png

Rules: the paper's (Eq. 10 as written: ``configs/arm_paper.yaml``'s learning section), fel's second-order rule (the
shipped default), ILC (``learning.method: ilc``) and the second-order rule with the model learned as well
(``learning.model.learn``), and with joint friction learned too (``learning.model.friction``). Columns per rule:
cycles to 5 % and to 1 % of the first cycle's feedback (median over
seeds; ``>N`` where some seeds never got there, with the count), the floor (median last-10 / first), the largest
forward-trajectory error over seeds [rad], and divergences. ``--figure`` also draws the UR5's feedback around the
payload picked up at cycle 40, plan alone against model and plan.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = {  # name: (config, payload at the arm's end, friction magnitude [N m s/rad and N m])
    "arm": ("configs/arm.yaml", "{frame: tip, mass: 0.3, com: [0, 0, 0]}", 0.2),
    "arm_heavy": ("configs/arm_heavy.yaml", "{frame: tip, mass: 6.0, com: [0, 0, 0]}", 4.0),
    "ur5": ("configs/ur5.yaml", "{frame: tool0, mass: 1.5, com: [0, 0, 0.08]}", 0.5),
}
RULES = {
    "paper": ["learning.gradient=mass_matrix", "learning.step.rule=normalized", "learning.step.eta=0.5",
              "learning.target_weight=0.0", "control.feedforward=sample"],
    "second_order": [],
    "ilc": ["learning.method=ilc"],
    "model+plan": ["learning.model.learn=true"],
    "model+friction+plan": ["learning.model.learn=true", "learning.model.friction=true"],
}


def cases(robot: str) -> dict[str, list[str]]:
    _, payload, friction = ROBOTS[robot]
    return {
        "mass +30 %": ["plant.mass_scale={'*': 1.3}"],
        "mass -30 %": ["plant.mass_scale={'*': 0.7}"],
        "payload": [f"plant.payload={payload}"],
        "viscous friction": [f"plant.friction={{'*': {{viscous: {friction}}}}}"],
        "Coulomb friction": [f"plant.friction={{'*': {{coulomb: {friction}}}}}", "plant.friction_smoothing=0.1"],
        "latency 1": ["plant.latency_steps=1"],
        "latency 2": ["plant.latency_steps=2"],
        "noise": ["plant.noise={q_std: 1e-3, v_std: 1e-2}"],
        "payload at cycle 40": [f"plant.changes=[{{cycle: 40, payload: {payload}}}]"],
    }


def cycles_to(ratio: np.ndarray, level: float, start: int = 0) -> str:
    reached = [int(start + np.argmax(r[start:] < level)) for r in ratio if (r[start:] < level).any()]
    if len(reached) == len(ratio):
        return f"{np.median(reached):g}"
    return f">{ratio.shape[1] - 1} ({len(ratio) - len(reached)})"


def measure(robot: str, case: list[str], rule: list[str], seeds: int, cycles: int) -> dict[str, str]:
    from fel.config.core import load_config
    from fel.errors import FelError
    from fel.runs.runner import run_seeds

    try:
        config = load_config(ROOT / ROBOTS[robot][0], [f"run.cycles={cycles}"] + case + rule)
        result = run_seeds(config, list(range(seeds)), cycles, jobs=2)
    except FelError as exc:
        return {"refused": str(exc).split(": ", 1)[-1][:60]}
    feedback = result.feedback_per_cycle
    ratio = feedback / feedback[:, :1]
    change = 40 if "changes" in " ".join(case) else 0
    last10 = np.nanmean(feedback[:, -10:], axis=1) / feedback[:, 0]
    return {"5 %": cycles_to(ratio, 0.05, change), "1 %": cycles_to(ratio, 0.01, change),
            "floor": f"{np.nanmedian(last10):.2g}", "fwd [rad]": f"{np.nanmax(result.target_error):.3g}",
            "div": str(int(result.diverged.sum()))}


def pickup_figure(path: Path, seeds: int) -> None:
    """The UR5's feedback (cycles 30-60, relative to the first cycle) around a 2 kg payload picked up at cycle 40."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fel.config.core import load_config
    from fel.runs.runner import run_seeds

    change = ["run.cycles=61", "plant.changes=[{cycle: 40, payload: {frame: tool0, mass: 2.0, com: [0, 0, 0.08]}}]"]
    figure, ax = plt.subplots(figsize=(6.5, 3.6))
    for label, rule, color in (("plan alone (second order)", [], "C3"), ("model and plan", RULES["model+plan"], "C0")):
        result = run_seeds(load_config(ROOT / "configs/ur5.yaml", change + rule), list(range(seeds)), 61, jobs=2)
        ratio = result.feedback_per_cycle / result.feedback_per_cycle[:, :1]
        cycles = np.arange(30, 61)
        ax.semilogy(cycles, np.median(ratio[:, 30:], axis=0), color=color, label=f"{label}, median")
        ax.fill_between(cycles, ratio[:, 30:].min(axis=0), ratio[:, 30:].max(axis=0), color=color, alpha=0.2)
        print(f"pick-up, {label}: median ratio at cycles 41, 45, 50, 60: "
              f"{np.round(np.median(ratio[:, [41, 45, 50, 60]], axis=0), 5).tolist()}")
    ax.axvline(40, color="k", lw=0.8, ls=":")
    ax.axhline(0.01, color="k", lw=0.8, ls="--")
    ax.set_xlabel("cycle (2 kg picked up at cycle 40)")
    ax.set_ylabel("feedback / first cycle's")
    ax.set_title(f"UR5 picking up a payload ({seeds} seeds: median and range)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    print(f"figure: {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--cycles", type=int, default=60)
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    parser.add_argument("--rules", nargs="+", default=list(RULES), choices=list(RULES))
    parser.add_argument("--figure", type=Path, default=None, help="also draw the UR5 pick-up figure here")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    for robot in args.robots:
        print(f"\n## {robot} ({args.seeds} seeds x {args.cycles} cycles)\n")
        print("| case | " + " | ".join(args.rules) + " |")
        print("| --- |" + " --- |" * len(args.rules))
        for name, case in cases(robot).items():
            cells = []
            for rule in args.rules:
                m = measure(robot, case, RULES[rule], args.seeds, args.cycles)
                cells.append(m["refused"] if "refused" in m else
                             f"{m['5 %']} / {m['1 %']}, {m['floor']}, {m['fwd [rad]']}"
                             + (f", {m['div']} div" if m["div"] != "0" else ""))
            print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
    if args.figure is not None:
        pickup_figure(args.figure, args.seeds)
    print(f"\nwall {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
