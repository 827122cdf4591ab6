"""Benchmark: what a learning run costs against the plant it runs on, every shipped config, in one process and sitting.

    python benchmarks/throughput.py [--seeds 20] [--configs arm ur5 ...] [--cycles arm=100 ...] [--no-mujoco]

Prints, per config: (a) fel's batched plant alone (``Engine.step`` on S copies, one control period, us per
copy-step; for a walker its contact plant, ``WalkerPlant.step_many`` on S walkers), (b) a full learning run
(``fel.run``, one process, S seeds: its wall time less the experiment's build, which it repeats, over its control
steps, us per seed-step) and their ratio; then
the arm as MuJoCo's ``rollout`` integrates it (RK4, S copies, open loop: us per copy-step); the time to build each
experiment (the walkers' zero-dynamics orbit and LQR are found there); the start-up of a process (``import fel``,
``fel --help``); and writing the run folder (with and without viewer.html). The ratios are what issue 20 asks about:
at most 3 times the plant for the arm, a walker seed-step at most 3 times an arm seed-step. Prints numbers; asserts
nothing (docs/performance.md keeps a table and the profile behind it).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fel.api import run  # noqa: E402
from fel.config.core import load_config  # noqa: E402
from fel.plant.world import engine_factory  # noqa: E402
from fel.runs.build import build_experiment  # noqa: E402
from fel.runs.output import write_run_folder  # noqa: E402

CONFIGS = ("arm", "arm_heavy", "arm_paper", "arm_ilc", "ur5", "three_link_arm", "panda", "biped", "biped_hip_only",
           "rabbit")
DEFAULT_CYCLES = {"arm": 100, "arm_heavy": 100, "arm_paper": 100, "arm_ilc": 100, "ur5": 40, "three_link_arm": 30,
                  "panda": 3, "biped": 60, "biped_hip_only": 60, "rabbit": 60}


def plant_cost(config, robot, copies: int, steps: int = 200) -> float:
    """(a): one ``Engine.step`` per robot copy [us], ``copies`` copies about gravity compensation near neutral."""
    engine = engine_factory(config, robot, copies)(config.plant.initial)
    rng = np.random.default_rng(0)
    q = robot.neutral() + rng.uniform(-0.3, 0.3, (copies, robot.nv))
    v = rng.uniform(-0.3, 0.3, (copies, robot.nv))
    tau = robot.inverse_dynamics_batch(q, np.zeros_like(v), np.zeros_like(v))
    dt, substeps = 1.0 / config.control.rate_hz, config.control.substeps
    engine.step(q, v, tau, dt, substeps)  # warm
    start = time.perf_counter()
    for _ in range(steps):
        engine.step(q, v, tau, dt, substeps)
    return (time.perf_counter() - start) / steps / copies * 1e6


def walker_plant_cost(config, experiment, copies: int, steps: int = 200) -> float:
    """(a) for a walker: one ``WalkerPlant.step_many`` control step per walker [us], ``copies`` walkers standing on
    the stance foot about the first sample of their gait (each step starts again from there)."""
    pinned, stance = experiment.pinned, experiment.walker.first_stance
    rng = np.random.default_rng(0)
    q, v = np.empty((copies, pinned.nv)), np.empty((copies, pinned.nv))
    n = experiment.n_angles  # the LQR walkers about their orbit's first sample, the PD biped about its start
    start = experiment.orbit.th[0] if experiment.orbit is not None else np.array([-0.17, 0.17, 0.5])
    for i in range(copies):
        state = pinned.state(rng.uniform(-0.05, 0.05, n) + start, rng.uniform(-0.1, 0.1, n), np.zeros(n), stance,
                             np.zeros(2))
        q[i], v[i] = state.q, state.v
    tau = np.zeros_like(q)
    dt, substeps, seeds = 1.0 / config.control.rate_hz, config.control.substeps, list(range(copies))
    experiment.plant.step_many(q.copy(), v.copy(), tau, seeds, stance, dt, substeps)  # warm
    start = time.perf_counter()
    for _ in range(steps):
        experiment.plant.step_many(q.copy(), v.copy(), tau, seeds, stance, dt, substeps)
    return (time.perf_counter() - start) / steps / copies * 1e6


def mujoco_rollout_cost(config, robot, copies: int, steps: int = 1000) -> float | None:
    """MuJoCo's ``rollout`` of the same URDF (fel's torque-driven twin, RK4 at the config's substep), open loop under
    a constant gravity-compensating torque [us per copy-step]; None without MuJoCo."""
    try:
        import mujoco
        from mujoco import rollout
    except ImportError:
        return None
    from fel.plant.mujoco_plant import build_model

    model, qadr, vadr = build_model(robot.urdf.read_text(), robot.joint_names)
    model.opt.timestep = 1.0 / config.control.rate_hz / config.control.substeps
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    q = robot.neutral() + rng.uniform(-0.3, 0.3, (copies, robot.nv))
    tau = robot.inverse_dynamics_batch(q, np.zeros_like(q), np.zeros_like(q))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    initial = np.zeros((copies, mujoco.mj_stateSize(model, spec)))
    for i in range(copies):
        data.qpos[qadr], data.qvel[:] = q[i], 0.0
        mujoco.mj_getState(model, data, initial[i], spec)
    steps *= config.control.substeps  # MuJoCo steps: the same number of control periods as fel's plant
    control = np.zeros((copies, steps, model.nv))
    control[:, :, vadr] = tau[:, None, :]
    rollout.rollout(model, data, initial, control[:, :10], control_spec=mujoco.mjtState.mjSTATE_QFRC_APPLIED)
    start = time.perf_counter()
    rollout.rollout(model, data, initial, control, control_spec=mujoco.mjtState.mjSTATE_QFRC_APPLIED)
    return (time.perf_counter() - start) / steps * config.control.substeps / copies * 1e6  # per control period


def start_up() -> tuple[float, float]:
    """Wall time [s] of ``python -c 'import fel'`` and of ``python -m fel --help`` (fresh processes, best of 3)."""
    def best(argv: list[str]) -> float:
        times = []
        for _ in range(3):
            start = time.perf_counter()
            subprocess.run(argv, check=True, capture_output=True, cwd=ROOT)
            times.append(time.perf_counter() - start)
        return min(times)

    return best([sys.executable, "-c", "import fel"]), best([sys.executable, "-m", "fel", "--help"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--configs", nargs="*", default=list(CONFIGS), choices=CONFIGS)
    parser.add_argument("--cycles", nargs="*", default=[], help="NAME=CYCLES, e.g. panda=2")
    parser.add_argument("--no-mujoco", action="store_true", help="skip MuJoCo's rollout")
    args = parser.parse_args()
    cycles = dict(DEFAULT_CYCLES, **{k: int(v) for k, v in (item.split("=") for item in args.cycles)})
    os.environ.setdefault("MPLBACKEND", "Agg")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; {args.seeds} seeds, one process")
    print(f"{'config':<16} {'cycles':>6} {'build s':>8} {'run s':>7} {'us/seed-step':>13} {'plant us':>9} "
          f"{'run/plant':>9} {'run/arm run':>11}")
    arm_run_cost = None
    kept = {}
    for name in args.configs:
        config = load_config(ROOT / "configs" / f"{name}.yaml", [f"run.cycles={cycles[name]}"])
        start = time.perf_counter()
        experiment = build_experiment(config)
        build = time.perf_counter() - start
        start = time.perf_counter()
        result = run(config, seeds=args.seeds)
        wall = time.perf_counter() - start
        per_step = max(wall - build, 0.0) / result.control_steps * 1e6  # fel.run builds the experiment again
        plant = (walker_plant_cost(config, experiment, args.seeds) if config.walker is not None
                 else plant_cost(config, experiment.robot, args.seeds))
        if name == "arm":
            arm_run_cost = per_step
            kept = {"config": config, "result": result, "experiment": experiment}
        ratio = "-" if plant is None else f"{per_step / plant:.1f}"
        versus_arm = "-" if arm_run_cost is None else f"{per_step / arm_run_cost:.1f}"
        print(f"{name:<16} {cycles[name]:>6} {build:>8.2f} {wall:>7.2f} {per_step:>13.1f} "
              f"{'-' if plant is None else f'{plant:.1f}':>9} {ratio:>9} {versus_arm:>11}", flush=True)
    if kept and not args.no_mujoco:
        cost = mujoco_rollout_cost(kept["config"], kept["experiment"].robot, args.seeds)
        print("MuJoCo rollout of the arm (RK4, open loop): " +
              ("not installed" if cost is None else f"{cost:.1f} us per copy-step"))
    import_s, help_s = start_up()
    print(f"start-up: import fel {import_s:.2f} s, fel --help {help_s:.2f} s")
    if kept:
        with tempfile.TemporaryDirectory() as folder:
            write_run_folder(kept["result"], kept["config"], Path(folder) / "warm", experiment=kept["experiment"],
                             viewer_html=False)  # matplotlib's first figure loads its fonts
            for viewer in (False, True):
                start = time.perf_counter()
                write_run_folder(kept["result"], kept["config"], Path(folder) / f"run-{viewer}",
                                 experiment=kept["experiment"], viewer_html=viewer)
                print(f"writing the arm's run folder ({args.seeds} seeds x {cycles['arm']} cycles"
                      f"{', with viewer.html' if viewer else ''}): {time.perf_counter() - start:.2f} s")


if __name__ == "__main__":
    main()
