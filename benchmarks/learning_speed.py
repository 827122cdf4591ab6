"""How fast each learning rule learns: cycles until the learning error is below 5 % and 1 % of its first cycle's,
the final forward-trajectory error and the wall time, for each robot and rule over the same seeds.

    python benchmarks/learning_speed.py                       # every robot and rule, 20 seeds (several minutes)
    python benchmarks/learning_speed.py --robots arm --seeds 4 --out /tmp/speed

Rules: ``paper`` (Eq. 10 as written: M dqdd/dtheta, feedforward at the sample, normalized step), ``normalized``
(full gradient, midpoint feedforward, normalized step: fel's first-order rule), ``second_order`` (the shipped
configs: Levenberg-Marquardt on the closed-loop model), ``ilc`` (the ILC baseline, where the robot supports it) and,
for the biped, ``online_newton`` (the damped Newton step of every control step on the quasi-static model, the walker's
rule before its cycle had a model). On the biped the first-order rules run online, as they were measured before.
Prints a markdown table; writes ``learning_speed.md`` and one figure per robot (feedback per cycle, log scale, median
and the 10-90 % spread over seeds) into ``--out``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

ROBOTS = {  # config, cycles for the first-order rules, cycles for the second-order ones
    "arm": ("configs/arm.yaml", 500, 40),
    "arm_heavy": ("configs/arm_heavy.yaml", 500, 40),
    "ur5": ("configs/ur5.yaml", 500, 40),
    "biped": ("configs/biped.yaml", 60, 60),
    "three_link_arm": ("configs/three_link_arm.yaml", 500, 30),
    "panda": ("configs/panda.yaml", 200, 15),
}
DEFAULT_ROBOTS = ["arm", "arm_heavy", "ur5", "biped"]  # the table in docs/learning-speed.md
FIRST_ORDER = ["learning.step.rule=normalized", "learning.step.eta=0.5", "learning.target_weight=0"]
RULES = {
    "paper": FIRST_ORDER + ["learning.gradient=mass_matrix", "control.feedforward=sample"],
    "normalized": FIRST_ORDER + ["learning.gradient=full", "control.feedforward=midpoint"],
    "second_order": [],
    "ilc": ["learning.method=ilc"],
    "online_newton": ["learning.update=online", "learning.step.eta=0.25"],  # the walker's online form, for comparison
}
WALKER_ONLINE = ["learning.update=online", "learning.step.rest_below=null"]  # the first-order rules are online there
# the biped's start as these rules were measured from (configs/biped.yaml has since a start ramp, learned from cycle 0,
# on mu = 0.8: the speeds here are counted from the unramped first cycle's feedback)
WALKER_START = ["walker.start_ramp=0", "learning.skip_cycles=1", "walker.contact.friction=2.0"]


def cycles_below(feedback: np.ndarray, fraction: float) -> list[int | None]:
    """Per seed: the first cycle (1-based) whose feedback is below ``fraction`` of the first cycle's."""
    out: list[int | None] = []
    for row in feedback / feedback[:, :1]:
        hits = np.flatnonzero(row < fraction)
        out.append(int(hits[0]) + 1 if hits.size else None)
    return out


def describe(values: list[int | None], limit: int) -> str:
    reached = [v for v in values if v is not None]
    if not reached:
        return f"none in {limit}"
    worst = str(max(reached)) if len(reached) == len(values) else f"{len(values) - len(reached)} not in {limit}"
    return f"{np.median(reached):g} / {worst}"


def measure(robot: str, rule: str, seeds: int) -> dict | None:
    from fel.config.core import load_config
    from fel.errors import ConfigError
    from fel.runs.runner import default_jobs, run_seeds

    path, first_order_cycles, second_order_cycles = ROBOTS[robot]
    overrides = list(RULES[rule])
    if robot == "biped" and rule not in ("second_order", "online_newton"):
        overrides = [o for o in overrides if not o.startswith("learning.target_weight")]
    if robot == "biped" and rule != "second_order":
        overrides = WALKER_ONLINE + overrides
    if robot == "biped":
        overrides = WALKER_START + overrides
    elif rule == "online_newton":
        return None  # a walker's form
    try:
        config = load_config(ROOT / path, overrides)
    except ConfigError as exc:
        print(f"  {robot}/{rule}: not available ({exc.problem})", file=sys.stderr)
        return None
    cycles = second_order_cycles if rule in ("second_order", "ilc") else first_order_cycles
    start = time.perf_counter()
    result = run_seeds(config, list(range(seeds)), cycles, jobs=default_jobs(seeds))
    wall = time.perf_counter() - start
    feedback = result.feedback_per_cycle
    return {"robot": robot, "rule": rule, "cycles": cycles, "feedback": feedback, "wall_s": wall,
            "to5": cycles_below(feedback, 0.05), "to1": cycles_below(feedback, 0.01),
            "last_over_first": feedback[:, -1] / feedback[:, 0], "target_error": result.target_error,
            "diverged": int(result.diverged.sum())}


def table(rows: list[dict]) -> str:
    lines = ["| robot | rule | cycles | to 5 % (median / worst) | to 1 % (median / worst) | last/first (worst) | "
             "forward error [rad] (worst) | diverged | wall [s] |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['robot']} | {r['rule']} | {r['cycles']} | {describe(r['to5'], r['cycles'])} | "
                     f"{describe(r['to1'], r['cycles'])} | {np.nanmax(r['last_over_first']):.2g} | "
                     f"{np.nanmax(r['target_error']):.3g} | {r['diverged']} | {r['wall_s']:.1f} |")
    return "\n".join(lines)


def figure(robot: str, rows: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, r in enumerate(rows):
        ratio = r["feedback"] / r["feedback"][:, :1]
        cycles = np.arange(1, ratio.shape[1] + 1)
        with np.errstate(invalid="ignore"):
            low, mid, high = np.nanpercentile(ratio, [10, 50, 90], axis=0)
        ax.semilogy(cycles, mid, color=f"C{i}", label=r["rule"])
        ax.fill_between(cycles, low, high, color=f"C{i}", alpha=0.2)
    ax.axhline(0.01, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel("cycle")
    ax.set_ylabel("feedback / first cycle's")
    ax.set_title(f"{robot}: median and 10-90 % over seeds")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / f"learning_speed_{robot}.png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", nargs="+", default=DEFAULT_ROBOTS, choices=list(ROBOTS))
    parser.add_argument("--rules", nargs="+", default=list(RULES), choices=list(RULES))
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for robot in args.robots:
        robot_rows = [r for r in (measure(robot, rule, args.seeds) for rule in args.rules) if r is not None]
        for r in robot_rows:
            print(f"  {robot}/{r['rule']}: {r['wall_s']:.1f} s", file=sys.stderr)
        figure(robot, robot_rows, args.out)
        rows.extend(robot_rows)
    text = table(rows)
    print(text)
    (args.out / "learning_speed.md").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
