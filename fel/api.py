"""The Python face of fel: load a config, override keys, run seeds, get the result, write a run folder.

Symbols used throughout (per seed; arrays carry a leading seed axis):
    q_d, qd_d, qdd_d  the primitives' desired trajectory [rad, rad/s, rad/s^2]
    u_ff              feedforward torque, the robot's inverse dynamics at the desired trajectory [N m]
    u_fb              PD feedback torque, tracking or stabilizing per joint [N m]
    theta             the primitives' weights, (n_dof, n_basis)

Example::

    import fel
    config = fel.load_config("configs/arm.yaml", ["run.cycles=30"])
    result = fel.run(config, seeds=[0, 1])
    print(result.feedback_per_cycle[:, -1])  # [N m] per seed, last cycle
    fel.write_run_folder(result, config, "runs/arm-notebook")
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from fel.config import ExperimentConfig, load_config
from fel.experiment import RunResult
from fel.output import write_run_folder
from fel.runner import run_seeds

__all__ = ["load_config", "run", "write_run_folder"]


def run(config: ExperimentConfig | str | Path, seeds: Iterable[int] | int | None = None, cycles: int | None = None,
        jobs: int = 1, progress: Callable[[int], None] | None = None) -> RunResult:
    """Run ``config`` (a loaded config or a YAML path) for ``seeds`` and return the :class:`RunResult`.

    Args:
        seeds: the seed integers, or how many seeds from ``run.seed`` on; default ``run.seeds`` of the config.
        cycles: cycles per seed; default ``run.cycles``.
        jobs: worker processes (seeds are split into batches; results do not depend on it).
        progress: called with the number of seed-cycles completed since its last call.
    """
    if not isinstance(config, ExperimentConfig):
        config = load_config(config)
    if seeds is None:
        seeds = config.run.seeds
    if isinstance(seeds, int):
        seeds = [config.run.seed + i for i in range(seeds)]
    return run_seeds(config, list(seeds), cycles or config.run.cycles, jobs, progress)
