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

from fel.config.core import ExperimentConfig, load_config
from fel.errors import FelError, count_argument, seed_list
from fel.experiment import RunResult
from fel.runs.output import write_run_folder
from fel.runs.runner import run_seeds

__all__ = ["load_config", "run", "write_run_folder"]


def run(config: ExperimentConfig | str | Path, seeds: Iterable[int] | int | None = None, cycles: int | None = None,
        jobs: int = 1, progress: Callable[[int], None] | None = None) -> RunResult:
    """Run ``config`` (a loaded config or a YAML path) for ``seeds`` and return the :class:`RunResult`.

    The arguments are checked as ``fel run`` checks its options (a :class:`~fel.errors.FelError` for a bad one),
    and so is the memory the run needs (docs/errors.md, Sizes).

    Args:
        seeds: the seed integers (each in [0, 2^32)), or how many seeds from ``run.seed`` on (at least 1); default
            ``run.seeds`` of the config.
        cycles: cycles per seed (at least 1); default ``run.cycles``.
        jobs: worker processes (seeds are split into batches; results do not depend on it).
        progress: called with the number of seed-cycles completed since its last call.
    """
    from fel.control.memory import check_memory
    from fel.experiment import check_save_cycles

    config = _config(config)
    cycles = count_argument(cycles, "cycles") or config.run.cycles
    seed_values = seed_list(seeds, config.run.seed, config.run.seeds, lambda n: check_memory(config, n, cycles))
    jobs = count_argument(jobs, "jobs") or 1
    if progress is not None and not callable(progress):
        raise FelError(f"progress must be a function of the seed-cycles done, or None; got {progress!r}")
    if config.learning.skip_cycles >= cycles:
        raise FelError(f"cycles = {cycles} leaves no cycle to learn in (learning.skip_cycles = "
                       f"{config.learning.skip_cycles}); run more cycles")
    check_save_cycles(config, cycles)  # and plant.changes inside the run, before any worker starts
    return run_seeds(config, seed_values, cycles, jobs, progress)


def _config(config: object) -> ExperimentConfig:
    if isinstance(config, ExperimentConfig):
        return config
    if isinstance(config, (str, Path)):
        return load_config(config)
    raise FelError(f"config must be an ExperimentConfig (from fel.load_config) or the path of a YAML file, got "
                   f"{type(config).__name__}; load it with fel.load_config(path, overrides)")
