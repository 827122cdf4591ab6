"""A run folder from a result: the resolved config, ``summary.json``, ``rollouts.npz``, the figures and
``viewer.html`` (see :mod:`fel.runs.results` for the files' contents). Written whole or not at all."""

from __future__ import annotations

import errno
import logging
from pathlib import Path
from typing import Any

import numpy as np

from fel import __version__
from fel.config.core import ExperimentConfig
from fel.errors import FelError
from fel.experiment import ExperimentBase, RunResult
from fel.runs.results import RunFolder, rollout_arrays, summarize

log = logging.getLogger(__name__)


def reserve_run_folder(out: str | Path, overwrite: bool = False, unique: bool = False) -> RunFolder:
    """A staging folder for ``out``, reserved before anything is simulated. Refuses (FelError) a path that is not a
    fel run folder (a file, a symlink, a folder of other files, the working directory), an existing run folder
    unless ``overwrite``, and a folder another fel run is writing. ``unique`` (the default name of ``fel run``):
    an ``out`` that exists or is being written becomes ``out-2``, ``out-3``, ... instead."""
    out = Path(out)
    for attempt in range(1, 1000 if unique else 2):
        candidate = out if attempt == 1 else out.with_name(f"{out.name}-{attempt}")
        try:
            return RunFolder(candidate, overwrite=overwrite)
        except FileExistsError as exc:
            if not unique:
                raise FelError(str(exc)) from None
        except OSError as exc:
            raise FelError(f"cannot write the run folder {candidate}: {environment_refusal(exc)}") from None
        except ValueError as exc:  # e.g. an embedded NUL byte in the path
            raise FelError(f"cannot write the run folder {candidate!r}: {exc}") from None
    raise FelError(f"no free run folder name next to {out}: choose --out")


def environment_refusal(exc: OSError) -> str:
    """What the environment refused, in words (a read-only folder, a full disk, no permission)."""
    reason = exc.strerror or str(exc)
    where = f" ({exc.filename})" if exc.filename else ""
    hints = {errno.ENOSPC: "free some space or write elsewhere", errno.EDQUOT: "free some space or write elsewhere",
             errno.EROFS: "the file system is read-only: write elsewhere with --out",
             errno.EACCES: "no permission: write elsewhere with --out, or fix the folder's permissions",
             errno.EPERM: "no permission: write elsewhere with --out, or fix the folder's permissions"}
    hint = hints.get(exc.errno or 0)
    return f"{reason}{where}" + (f"; {hint}" if hint else "")


def write_run_folder(result: RunResult, config: ExperimentConfig, out: str | Path | RunFolder, *,
                     experiment: ExperimentBase | None = None, wall_s: float = 0.0, overwrite: bool = False,
                     viewer_html: bool = True, metadata: dict[str, Any] | None = None,
                     viewer_assets: str | Path | None = None) -> Path:
    """Write ``result`` of ``config`` into the run folder ``out`` (a path, or a folder from
    :func:`reserve_run_folder`) and return its path. ``metadata`` goes into summary.json (e.g. the config file).
    ``viewer_assets``: a folder where viewer.html keeps meshcat's library and the robot's meshes, shared with other
    run folders' viewers (a sweep's points); default none, one self-contained viewer.html."""
    from fel.runs.build import build_experiment, config_sha256

    if not isinstance(result, RunResult):
        raise FelError(f"write_run_folder needs the RunResult of fel.run, got {type(result).__name__}")
    if not isinstance(config, ExperimentConfig):
        raise FelError(f"write_run_folder needs the ExperimentConfig the result was run with (fel.load_config), got "
                       f"{type(config).__name__}")
    if result.config_sha256 is not None and result.config_sha256 != config_sha256(config):
        raise FelError("write_run_folder: the config is not the one the result was run with (their resolved configs "
                       "differ, run.seeds, run.cycles and run.seed aside), so its config.yaml would not describe the "
                       "run; pass the config given to fel.run")
    if not isinstance(out, (str, Path, RunFolder)):
        raise FelError(f"write_run_folder needs a folder path to write, got {out!r}")
    if viewer_assets is not None and not isinstance(viewer_assets, (str, Path)):
        raise FelError(f"viewer_assets must be a folder path or None, got {viewer_assets!r}")
    folder = out if isinstance(out, RunFolder) else reserve_run_folder(out, overwrite)
    try:
        experiment = experiment or build_experiment(config)
        summary = summarize(result, wall_s)
        summary.update(fel_version=__version__, **(metadata or {}))
        resolved = config.to_dict()
        resolved["run"].update(seeds=len(result.seeds), cycles=result.cycles, seed=int(result.seeds[0]))
        folder.write_yaml("config.yaml", resolved)
        folder.write_json("summary.json", summary)
        folder.write_npz("rollouts.npz", rollout_arrays(result, experiment.robot.joint_names))
        write_figures(folder, result, config, experiment)
        if viewer_html:
            _write_viewer(folder, None if viewer_assets is None else Path(viewer_assets))
        return folder.commit()
    except BaseException:
        folder.abandon()
        raise


def write_figures(folder: RunFolder, result: RunResult, config: ExperimentConfig, experiment: ExperimentBase) -> None:
    """fig3_forward_trajectory.png (first and last saved cycle of the first seed, a row per learning joint),
    fig4_feedback.png, and with model learning model_masses.png."""
    from fel.runs import plots
    first, last = min(result.saved), max(result.saved)
    figure = plots.plot_forward_trajectories(result.saved[first].t,
                                             experiment.forward_trajectories(result.saved[first], 0),
                                             result.saved[last].t,
                                             experiment.forward_trajectories(result.saved[last], 0),
                                             result.seeds[0], (first, last))
    plots.save(figure, folder.file("fig3_forward_trajectory.png"))
    time = (np.arange(result.cycles) + 1) * result.period
    label = "stabilizing feedback" if config.learning.error == "stabilizing" else "summed feedback"
    plots.save(plots.plot_feedback(time, result.feedback_per_cycle, label), folder.file("fig4_feedback.png"))
    masses = result.extras.rollouts_per_seed.get("model_mass")
    if masses is not None:  # learning.model: the identified masses over the cycles
        names = [str(n) for n in result.extras.rollouts_shared["model_bodies"]]
        plots.save(plots.plot_model_masses(masses, names), folder.file("model_masses.png"))


def _write_viewer(folder: RunFolder, assets: Path | None) -> None:
    """viewer.html from the staged run folder (its meshes in ``assets`` when given, shared with other pages); a
    failure costs only the viewer, never the results."""
    from fel.viewer import ViewerError, write_viewer_html

    try:
        write_viewer_html(folder.file(""), folder.file("viewer.html"), title=folder.path.name, shared_assets=assets)
    except (ViewerError, OSError, ValueError) as exc:
        log.warning("no viewer.html (%s)", exc)
