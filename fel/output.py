"""A run folder from a result: the resolved config, ``summary.json``, ``rollouts.npz``, the figures and
``viewer.html`` (see :mod:`fel.results` for the files' contents). Written whole or not at all."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from fel import __version__
from fel.config import ExperimentConfig
from fel.errors import FelError
from fel.experiment import ExperimentBase, RunResult
from fel.results import JointRange, RunFolder, rollout_arrays, summarize

log = logging.getLogger(__name__)


def reserve_run_folder(out: str | Path, overwrite: bool = False) -> RunFolder:
    """A staging folder for ``out``; refuses (FelError) an existing ``out`` unless ``overwrite``."""
    try:
        return RunFolder(out, overwrite=overwrite)
    except FileExistsError as exc:
        raise FelError(str(exc)) from None


def write_run_folder(result: RunResult, config: ExperimentConfig, out: str | Path | RunFolder, *,
                     experiment: ExperimentBase | None = None, wall_s: float = 0.0, overwrite: bool = False,
                     viewer_html: bool = True, metadata: dict[str, Any] | None = None) -> Path:
    """Write ``result`` of ``config`` into the run folder ``out`` (a path, or a folder from
    :func:`reserve_run_folder`) and return its path. ``metadata`` goes into summary.json (e.g. the config file)."""
    from fel.build import build_experiment

    folder = out if isinstance(out, RunFolder) else reserve_run_folder(out, overwrite)
    try:
        experiment = experiment or build_experiment(config)
        summary = summarize(result, wall_s, learning_ranges(experiment))
        summary.update(fel_version=__version__, **(metadata or {}))
        resolved = config.to_dict()
        resolved["run"].update(seeds=len(result.seeds), cycles=result.cycles, seed=int(result.seeds[0]))
        folder.write_yaml("config.yaml", resolved)
        folder.write_json("summary.json", summary)
        folder.write_npz("rollouts.npz", rollout_arrays(result, experiment.robot.joint_names))
        write_figures(folder, result, config, experiment)
        if viewer_html:
            _write_viewer(folder)
        return folder.commit()
    except BaseException:
        folder.abandon()
        raise


def learning_ranges(experiment: ExperimentBase) -> tuple[JointRange, ...]:
    """The URDF ranges of the joints the learning primitive DoFs drive, for the ``drifting`` status of
    :func:`fel.results.seed_status` (a walker's DoFs are absolute angles, not joints: none)."""
    robot = experiment.robot
    lower, upper = robot.position_limits
    ranges = []
    for dof in experiment.learn_dofs:
        name = experiment.primitive_names[dof]
        if name in robot.joint_names:
            index = robot.joint_index(name)
            ranges.append(JointRange(dof=int(dof), name=name, lower=float(lower[index]), upper=float(upper[index])))
    return tuple(ranges)


def write_figures(folder: RunFolder, result: RunResult, config: ExperimentConfig, experiment: ExperimentBase) -> None:
    """fig3_forward_trajectory.png (first and last saved cycle of the first seed) and fig4_feedback.png."""
    from fel import plots

    first, last = min(result.saved), max(result.saved)
    desired_first, actual_first, name = experiment.forward_trajectory(result.saved[first], 0)
    desired_last, actual_last, _ = experiment.forward_trajectory(result.saved[last], 0)
    figure = plots.plot_forward_trajectories(result.saved[first].t, desired_first, actual_first,
                                             result.saved[last].t, desired_last, actual_last,
                                             name, result.seeds[0], (first, last))
    plots.save(figure, folder.file("fig3_forward_trajectory.png"))
    time = (np.arange(result.cycles) + 1) * result.period
    label = "stabilizing feedback" if config.learning.error == "stabilizing" else "summed feedback"
    plots.save(plots.plot_feedback(time, result.feedback_per_cycle, label), folder.file("fig4_feedback.png"))


def _write_viewer(folder: RunFolder) -> None:
    """viewer.html from the staged run folder; a failure costs only the viewer, never the results."""
    from fel.viewer import ViewerError, write_viewer_html

    try:
        write_viewer_html(folder.file(""), folder.file("viewer.html"), title=folder.path.name)
    except (ViewerError, OSError, ValueError) as exc:
        log.warning("no viewer.html (%s)", exc)
