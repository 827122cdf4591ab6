"""Figures of the walker on its ground, from run folders of `fel run` (docs/biped.md, "On a floor").

    PYTHONPATH=. python benchmarks/walker_ground.py RUN [--slope UP DOWN] [--out docs/figures]

RUN: a run folder of configs/biped_hip_only.yaml; writes walker_contact.png (per cycle, over the seeds: the smallest
normal force [N] and the largest friction ratio |f_t|/f_n of any control step). With --slope, two run folders with
walker.changes at 30 s (any number): walker_slope_change.png (the summed feedback per cycle, mean and range
over the seeds) and a printed table of the recovery.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def contact_figure(run: Path, out: Path) -> None:
    rollouts = np.load(run / "rollouts.npz")
    normal, ratio = rollouts["min_normal_force_per_cycle"], rollouts["max_friction_per_cycle"]
    t = np.arange(1, normal.shape[1] + 1)
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a.fill_between(t, np.nanmin(normal, 0), np.nanmax(normal, 0), alpha=0.3)
    a.plot(t, np.nanmin(normal, 0), label="smallest over the seeds")
    a.axhline(0.0, color="k", lw=0.8)
    a.set_ylabel("min normal force [N]")
    a.legend()
    b.fill_between(t, np.nanmin(ratio, 0), np.nanmax(ratio, 0), alpha=0.3)
    b.plot(t, np.nanmax(ratio, 0), label="largest over the seeds")
    b.axhline(0.8, color="r", lw=0.8, label="mu = 0.8")
    b.set_ylabel("max |f_t| / f_n")
    b.set_xlabel("cycle ending at t [s]")
    b.legend()
    fig.tight_layout()
    fig.savefig(out / "walker_contact.png", dpi=110)
    print(f"min normal force {np.nanmin(normal):.1f} N, max friction ratio {np.nanmax(ratio):.3f}")


def slope_figure(runs: list[Path], out: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        change = summary["walker"]["ground"]["changes"][0]
        identify = (summary["walker"].get("identify_slope") is not None
                    or "identify_slope" in " ".join(summary.get("overrides", [])))
        label = f"slope {change['slope']:+g} at {change['time']:g} s" + (", identified" if identify else "")
        feedback = np.array(summary["feedback_per_cycle"], dtype=float)
        t = np.arange(1, feedback.shape[1] + 1)
        ax.plot(t, feedback.mean(0), label=label)
        ax.fill_between(t, feedback.min(0), feedback.max(0), alpha=0.2)
        before = feedback[:, 25:30].mean(1)  # the 5 cycles before the change, per seed
        after = feedback[:, 30:]
        back = [int(np.argmax(row <= 1.5 * b)) if (row <= 1.5 * b).any() else None for row, b in zip(after, before)]
        failures = [x for x in summary["contact_failure"] if x is not None]
        worst = "never" if any(b is None for b in back) else max(b for b in back if b is not None)
        print(f"{run}: falls {sum(summary['fell'])}, contact failures {len(failures)}; feedback before "
              f"{before.mean():.3f} N m, peak after {after.max(1).mean():.3f} (worst {after.max():.3f}); back "
              f"within 1.5x after {worst} cycles (worst seed); last 10 cycles {feedback[:, -10:].mean():.3f} N m; "
              f"min normal {min(summary['min_normal_force_N']):.1f} N, max ratio "
              f"{max(summary['max_friction_ratio']):.3f}")
    ax.axvline(30, color="k", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("cycle ending at t [s]")
    ax.set_ylabel("summed |feedback| [N m]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "walker_slope_change.png", dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--slope", type=Path, nargs="+")
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    contact_figure(args.run, args.out)
    if args.slope:
        slope_figure(args.slope, args.out)


if __name__ == "__main__":
    main()
