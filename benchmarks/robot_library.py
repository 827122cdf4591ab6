"""Benchmark: every fixed-base robot of example-robot-data through fel, by a minimal config and the CLI alone.

    python benchmarks/robot_library.py [--only NAME ...] [--cycles 3] [--timeout 900] [--out table.md]

For every robot `fel robots` lists that example-robot-data's own loaders build without a free flyer (its
``robots_loader.py``: ``free_flyer = False``; robots without a loader are classed by what they are, a legged or a flying
robot being floating; see ``FLOATING``), the script writes the minimal config a new user would (``minimal_config``),
then, as that user would, runs

1. ``fel check --suggest-gains`` with placeholder gains (kp = 10, kd = 1) and takes the gains it prints,
2. ``fel check`` with those gains,
3. ``fel run --seeds 1 --cycles 3`` (no viewer),

and prints a markdown table (docs/add-your-robot.md holds a measured one): whether the robot *learns* (the check
passes, the seed did not diverge, and its last cycle's feedback is below its first's) and otherwise the reason fel
gives (its first ``error:`` line, or the seed's status and reason). Each command runs in its own process with a
timeout. Asserts nothing.

The minimal config: every movable joint tracks a constant at the middle of its URDF range (0 without a range);
the first joint stirs, a 1 s sine of amplitude ``min(0.2, range / 4)``; the second joint is stabilized at its
middle and learns (``init: random``, std 0.1). 100 Hz, 10 basis functions, the stabilizing error, the full gradient,
the Gauss-Newton rule as configs/ur5.yaml has them.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fel.model.library import EXAMPLE_ROBOT_DATA, LibraryRobot, library_robots  # noqa: E402

# Robots with a floating base: example-robot-data's loaders build them with free_flyer = True, or (no loader in the
# installed version) they are legged, humanoid or flying robots. fel drives a fixed base; a legged robot needs its
# floating base as joints of its URDF and a walker section (docs/biped.md).
FLOATING = {
    "a1", "anymal-kinova", "anymal_b_simple/anymal", "anymal_c_simple/anymal", "b1", "b1-z1", "bolt",
    "borinot_flying_arm_2", "go1", "go2", "hextilt_flying_arm_5", "hyq_no_sensors", "icub", "icub_reduced", "iris",
    "iris_simple", "laikago", "pr2", "quadrotor_base", "quadruped", "romeo", "simple_humanoid",
    "simple_humanoid_classical", "solo", "solo12", "talos_full_v2", "talos_full_v2_box", "talos_reduced",
    "talos_reduced_box", "talos_reduced_corrected",
    # no loader: legged, humanoid or a human model
    "alexander_v1.lowerBodyOnly", "centauro", "g1_29dof_rev_1_0", "g1_29dof_with_hand_rev_1_0", "human",
    "romeo_laas_small", "romeo_small",
}
PLACEHOLDER = {"kp": 10.0, "kd": 1.0}


def joint_ranges(robot: LibraryRobot) -> dict[str, tuple[float, float]]:
    """Each movable joint's URDF ``<limit lower upper>`` [rad or m] ((0, 0) without one, as a continuous joint)."""
    ranges = {}
    for joint in ElementTree.parse(robot.path).getroot().iter("joint"):
        name = joint.get("name")
        if name not in robot.joints:
            continue
        limit = joint.find("limit")
        try:
            lower, upper = float(limit.get("lower", 0.0)), float(limit.get("upper", 0.0))  # type: ignore[union-attr]
        except (AttributeError, ValueError):
            lower = upper = 0.0
        ranges[str(name)] = (lower, upper) if joint.get("type") != "continuous" else (0.0, 0.0)
    return ranges


def minimal_config(robot: LibraryRobot, cycles: int) -> dict:
    """The config of the module docstring for ``robot``."""
    ranges = joint_ranges(robot)
    joints: dict[str, dict] = {}
    for i, name in enumerate(robot.joints):
        lower, upper = ranges.get(name, (0.0, 0.0))
        middle, width = ((lower + upper) / 2, upper - lower) if upper > lower else (0.0, 0.0)
        if i == 0:
            amplitude = round(min(0.2, width / 4) if width else 0.2, 4)
            init = {"imitate": {"sine": {"offset": round(middle, 4), "amplitude": amplitude}}}
            joints[name] = {"role": "track", **PLACEHOLDER, "init": init}
        elif i == 1:
            joints[name] = {"role": "stabilize", "target": {"angle": round(middle, 4)}, **PLACEHOLDER,
                            "init": {"random": {"std": 0.1, "baseline": round(middle, 4)}}, "learn": True}
        else:
            joints[name] = {"role": "track", **PLACEHOLDER, "init": {"constant": {"baseline": round(middle, 4)}}}
    return {"name": robot.name.replace("/", "_"), "robot": {"urdf": f"{EXAMPLE_ROBOT_DATA}{robot.name}"},
            "primitive": {"period": 1.0, "n_basis": 10}, "joints": joints,
            "control": {"rate_hz": 100, "substeps": 1, "feedforward": "midpoint"},
            "learning": {"error": "stabilizing", "gradient": "full", "skip_cycles": 1,
                         "step": {"rule": "gauss_newton", "max_change": 0.2}, "target_weight": 0.01},
            "run": {"cycles": cycles, "seeds": 1, "seed": 0}}


def fel(args: list[str], timeout: float) -> tuple[int, str, str]:
    """``python -m fel ARGS`` in a process of its own: (exit code, stdout, stderr); a timeout is exit code -1."""
    try:
        done = subprocess.run([sys.executable, "-m", "fel", *args], capture_output=True, text=True, timeout=timeout,
                              env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return -1, "", f"error: timed out after {timeout:.0f} s"
    return done.returncode, done.stdout, done.stderr


def first_error(stderr: str) -> str:
    """fel's first ``error:`` line (the config's path removed), else the last line of stderr."""
    lines = [line for line in stderr.splitlines() if line.startswith("error:")] or stderr.strip().splitlines()[-1:]
    text = lines[0] if lines else "no message"
    return re.sub(r"^error: (\S+\.yaml: )?", "", text)


def suggested_gains(stdout: str) -> dict[str, dict]:
    """The YAML patch ``fel check --suggest-gains`` prints (``joints: {NAME: {kp: ..., kd: ...}}``), as a mapping
    from joint name to gains; empty when it printed none. The patch is merged into the config file, as a user pastes
    it (``--set`` cannot name a joint with a dot in its name, as the Allegro hand's ``joint_0.0``)."""
    lines = stdout.splitlines()
    if "joints:" not in lines:
        return {}
    block = []
    for line in lines[lines.index("joints:"):]:
        if line.startswith("#"):
            break
        block.append(line)
    patch = yaml.safe_load("\n".join(block)) or {}
    return dict(patch.get("joints") or {})


def try_robot(robot: LibraryRobot, cycles: int, timeout: float, folder: Path) -> dict:
    """Check and run ``robot`` (module docstring); a row of the table."""
    start = time.perf_counter()
    row = {"robot": robot.name, "joints": len(robot.joints), "learns": False, "ratio": None}
    path = folder / f"{robot.name.replace('/', '_')}.yaml"
    path.write_text(yaml.safe_dump(minimal_config(robot, cycles), sort_keys=False))
    code, out, err = fel(["check", str(path), "--suggest-gains"], timeout)
    gains = suggested_gains(out)
    if not gains:  # the check stopped before the gains, or --suggest-gains found none (it says why)
        why = next((line.split(": ", 1)[1] for line in out.splitlines()
                    if line.startswith("# fel check --suggest-gains: no ")), None)
        return {**row, "reason": why or first_error(err), "stage": "check", "seconds": time.perf_counter() - start}
    config = yaml.safe_load(path.read_text())
    for name, values in gains.items():
        config["joints"][name].update(values)
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    code, out, err = fel(["check", str(path)], timeout)
    if code != 0:
        return {**row, "reason": first_error(err), "stage": "check",
                "seconds": time.perf_counter() - start}
    run_dir = folder / f"run_{path.stem}"
    code, out, err = fel(["run", str(path), "--seeds", "1", "--cycles", str(cycles), "--out",
                          str(run_dir), "--overwrite", "--no-viewer-html", "--no-progress"], timeout)
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        return {**row, "reason": first_error(err), "stage": "run", "seconds": time.perf_counter() - start}
    summary = json.loads(summary_path.read_text())
    feedback = summary["feedback_per_cycle"][0]
    status, reason = summary["status"][0], summary["status_reason"][0]
    ratio = feedback[-1] / feedback[0] if len(feedback) == cycles and feedback[0] > 0 else None
    learns = not summary["diverged"][0] and ratio is not None and ratio < 1.0
    why = "" if learns else (f"{status}: {reason}" if reason else f"{status}; feedback grew")
    return {**row, "learns": learns, "ratio": ratio, "reason": why, "stage": "run",
            "seconds": time.perf_counter() - start}


def table(rows: list[dict], cycles: int) -> str:
    lines = [f"| robot | joints | learns | feedback cycle {cycles} / cycle 1 | reason fel gives | time [s] |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        ratio = "" if r["ratio"] is None else f"{r['ratio']:.3g}"
        reason = r["reason"].replace("|", "\\|")
        lines.append(f"| `{r['robot']}` | {r['joints']} | {'yes' if r['learns'] else 'no'} | {ratio} | {reason} "
                     f"| {r['seconds']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="these robots only (names as `fel robots` lists)")
    parser.add_argument("--cycles", type=int, default=3)
    parser.add_argument("--timeout", type=float, default=900.0, help="per fel command [s]")
    parser.add_argument("--out", default=None, help="also write the table to this file")
    args = parser.parse_args()
    robots = [r for r in library_robots() if r.name not in FLOATING and (args.only is None or r.name in args.only)]
    skipped = [r.name for r in robots if not r.joints]
    robots = [r for r in robots if r.joints]
    start = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory(prefix="fel_robot_library_") as folder:
        for robot in robots:
            row = try_robot(robot, args.cycles, args.timeout, Path(folder))
            print(f"{row['robot']}: {'learns' if row['learns'] else 'no'} ({row['seconds']:.1f} s) {row['reason']}",
                  file=sys.stderr, flush=True)
            rows.append(row)
    text = table(rows, args.cycles)
    total = time.perf_counter() - start
    footer = (f"\n\n{sum(r['learns'] for r in rows)} of {len(rows)} learn; skipped without a movable joint: "
              f"{', '.join(skipped) or 'none'}; {total:.0f} s on {os.cpu_count()} cores")
    print(text + footer)
    if args.out:
        Path(args.out).write_text(text + footer + "\n")


if __name__ == "__main__":
    main()
