"""Sweeps: one experiment config run over the product of lists of overridden values (gains, step rules, basis
counts, robots), many seeds each, on this machine or on a Dask distributed cluster.

Layout of the output folder ``DIR``:
    sweep.json          what the sweep is (config file, --set overrides, grid, seeds, cycles, batch): a rerun with
                        the same command resumes it; a different sweep is refused
    points/<point>/     an ordinary run folder per grid point (fel.runs.output.write_run_folder; ``fel view`` works)
    sweep.csv           one row per point and seed (see fel.sweeps.report), rewritten after every finished point
    sweep.png           feedback per cycle, median and spread over seeds, one curve per point

Work is one task per (point, batch of seeds); a task runs its batch like ``fel run`` does (fel.runs.runner), and the
batches of a point are joined with RunResult.concatenate. A seed's numbers depend on neither the worker nor the
other seeds of its batch (beyond round-off), and the batches are fixed by ``batch`` alone, so a point gives the same
numbers locally and on a cluster. A point's run folder is written, whole, as soon as its last batch is done: an
interrupted sweep loses only the points in flight, and the same command again runs only the missing points.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import datetime
import functools
import itertools
import logging
import multiprocessing
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fel.config.core import ExperimentConfig, apply_overrides, override_list, parse_config, read_yaml
from fel.errors import FelError, count_argument, seed_list
from fel.experiment import RunResult
from fel.sweeps import cluster
from fel.sweeps.folder import VIEWER_ASSETS, SweepFolder, check_destination, check_out, config_hash, read_json
from fel.sweeps.grid import check_grid, grid_texts, point_names
from fel.sweeps.report import Progress

log = logging.getLogger(__name__)

DEFAULT_BATCH = 10  # seeds per task: a batch runs vectorized (10 seeds cost far less than 10 x 1 seed), as the
# 2 batches of `fel run --jobs 2` over 20 seeds do; smaller batches spread one point over more workers
PROGRESS_TOPIC = "fel-sweep-progress"
MANY_POINTS = 20  # a grid of more points says so before it validates them


@dataclass
class Point:
    """One grid point: its folder name, its grid values (as written), its validated config, seeds and cycles."""

    name: str
    texts: dict[str, str]
    config: ExperimentConfig
    seeds: list[int]
    cycles: int
    batches: list[list[int]] = field(default_factory=list)

    @property
    def values(self) -> dict[str, Any]:
        """The grid values as --set reads them (YAML)."""
        return {key: _yaml_value(text) for key, text in self.texts.items()}


def _yaml_value(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


# --------------------------------------------------------------------------------------------------------------------
# The points


def _base_data(config: ExperimentConfig | str | Path) -> tuple[Any, str, Path]:
    """The config as data to override, its source name and the folder its relative paths start from."""
    if isinstance(config, ExperimentConfig):
        return config.to_dict(), config.source, Path(config.source).resolve().parent
    path = Path(config)
    return read_yaml(path), str(path), path.resolve().parent


def plan_points(config: ExperimentConfig | str | Path, grid: Mapping[str, Sequence[str]],
                overrides: Sequence[str] = (), seeds: int | Sequence[int] | None = None, cycles: int | None = None,
                batch: int = DEFAULT_BATCH, echo=None) -> list[Point]:
    """Every grid point, validated like ``fel run`` validates (config, URDF, gains, cycles, memory) before anything
    runs: a bad key or value in any point raises FelError naming the point. The grid's size is checked first;
    ``echo(text)`` is told when there are many points to validate."""
    from fel.control.memory import check_memory
    from fel.experiment import check_save_cycles
    from fel.runs.build import build_experiment

    cycles = count_argument(cycles, "cycles")
    batch = count_argument(batch, "batch") or DEFAULT_BATCH
    overrides = override_list(overrides)
    check_grid(grid, overrides)
    data, source, base_dir = _base_data(config)
    combos = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())]
    if echo is not None and len(combos) > MANY_POINTS:
        echo(f"fel sweep: validating {len(combos)} points before anything runs (each loads its robot)")
    points = []
    for name, texts in zip(point_names(combos), combos):
        try:
            point_config = parse_config(apply_overrides(data, [*overrides, *(f"{k}={v}" for k, v in texts.items())],
                                                        source), source, base_dir)
            point_cycles = cycles or point_config.run.cycles
            if point_config.learning.skip_cycles >= point_cycles:
                raise FelError(f"--cycles {point_cycles} leaves no cycle to learn in (learning.skip_cycles = "
                               f"{point_config.learning.skip_cycles}); run more cycles")
            check_save_cycles(point_config, point_cycles)
            point_seeds = seed_list(seeds, point_config.run.seed, point_config.run.seeds,
                                    functools.partial(check_memory, point_config, cycles=point_cycles))
            build_experiment(point_config)
        except FelError as exc:
            raise FelError(f"grid point {name}: {exc}") from None
        chunks = np.array_split(np.array(point_seeds), -(-len(point_seeds) // batch))
        points.append(Point(name, dict(texts), point_config, point_seeds, point_cycles,
                            [[int(s) for s in chunk] for chunk in chunks]))
    return points


# --------------------------------------------------------------------------------------------------------------------
# The output folder


def sweep_spec(config: ExperimentConfig | str | Path, grid: Mapping[str, Sequence[str]], overrides: Sequence[str],
               points: list[Point], batch: int) -> dict[str, Any]:
    """What sweep.json holds: enough to tell whether a folder holds this sweep (each point's resolved config too)."""
    source = config.source if isinstance(config, ExperimentConfig) else str(config)
    return {"config_file": str(Path(source).resolve()), "overrides": list(overrides),
            "grid": {k: list(v) for k, v in grid.items()}, "batch": batch,
            "points": {p.name: {"values": p.texts, "seeds": p.seeds, "cycles": p.cycles,
                                "config_sha256": config_hash(p.config)} for p in points}}


# --------------------------------------------------------------------------------------------------------------------
# Running the tasks


def run_task(config: ExperimentConfig, seeds: list[int], cycles: int,
             key: str | None = None) -> tuple[RunResult, float]:
    """One task: ``seeds`` of ``config`` as one batch, as ``fel run`` runs a batch; the result and its wall time [s].
    On a Dask worker it reports each cycle on the topic ``fel-sweep-progress`` (for the sweep's progress bar)."""
    from fel.runs.runner import Timer, run_seeds

    on_cycle: Callable[[int], None] | None = None
    if key is not None:
        with contextlib.suppress(ImportError, ValueError):
            from distributed import get_worker

            worker = get_worker()

            def on_cycle(count: int) -> None:
                worker.log_event(PROGRESS_TOPIC, {"key": key, "count": count})

    with Timer() as timer:
        result = run_seeds(config, seeds, cycles, progress=on_cycle)
    return result, timer.seconds


def execute(client: Any, points: list[Point], write_point, progress: Progress) -> None:
    """Submit one task per (point, batch) in point order, and write each point (``write_point(point, parts)``) as
    soon as its last batch is in. A task lost with a dead worker is rerun by the scheduler; its result is taken
    once. On any error or interrupt the tasks not yet done are cancelled."""
    from distributed import KilledWorker, as_completed
    from distributed.comm.core import CommClosedError

    token = uuid.uuid4().hex[:12]
    tasks: dict[Any, tuple[int, int, str]] = {}
    parts: dict[int, list[Any]] = {i: [None] * len(p.batches) for i, p in enumerate(points)}
    with contextlib.suppress(Exception):  # progress within tasks is a nicety: never fail a sweep over it
        client.subscribe_topic(PROGRESS_TOPIC, progress.on_event)
    try:
        for i, point in enumerate(points):
            for j, seeds in enumerate(point.batches):
                key = f"fel-sweep-{token}-{i}-{j}"
                progress.sizes[key] = len(seeds) * point.cycles
                tasks[client.submit(run_task, point.config, seeds, point.cycles, key, key=key, pure=False)] = \
                    (i, j, key)
        for future in as_completed(list(tasks)):
            i, j, key = tasks.pop(future)
            try:
                parts[i][j] = future.result()  # raises a task's own error as it is
            except KilledWorker as exc:
                raise FelError(f"a task of point {points[i].name} (seeds {points[i].batches[j]}) was on workers that "
                               f"died each time ({exc}); the finished points are kept: run the same command again "
                               f"to resume") from None
            except (concurrent.futures.CancelledError, asyncio.CancelledError, CommClosedError) as exc:
                address = getattr(getattr(client, "scheduler", None), "address", "the scheduler")
                raise FelError(f"lost the Dask scheduler at {address} during the sweep ({type(exc).__name__}); "
                               f"the finished points are kept: run the same command again to resume") from None
            future.release()
            progress.task_done(key)
            progress.refresh()
            if all(part is not None for part in parts[i]):
                write_point(points[i], parts.pop(i))
                progress.point_done()
    finally:
        if tasks:
            client.cancel(list(tasks))
        with contextlib.suppress(Exception):
            client.unsubscribe_topic(PROGRESS_TOPIC)


def _writer(out: Path, metadata: dict[str, Any], viewer_html: bool):
    """``write_point(point, parts)``: the point's run folder from its batches' (result, wall time) in batch order."""
    from fel.runs.output import write_run_folder

    def write_point(point: Point, parts: list[tuple[RunResult, float]]) -> None:
        result = RunResult.concatenate([r for r, _ in parts])
        walls = [wall for (_, wall), seeds in zip(parts, point.batches) for _ in seeds]
        sweep = {"point": point.name, "values": point.texts, "seeds": point.seeds, "wall_s": walls,
                 "batches": point.batches, "config_sha256": config_hash(point.config)}
        write_run_folder(result, point.config, out / "points" / point.name, wall_s=sum(w for _, w in parts),
                         viewer_html=viewer_html, viewer_assets=out / VIEWER_ASSETS,
                         metadata={**metadata, "method": point.config.learning.method, "sweep": sweep})

    return write_point


def report(out: Path, points: list[Point], figure: bool = True) -> tuple[list[dict[str, Any]], str]:
    """sweep.csv (and sweep.png) from the points' run folders written so far; the rows and the summary table."""
    from fel.sweeps import report as sweep_report
    rows, per_point, curves = [], [], []
    for point in points:
        summary_file = out / "points" / point.name / "summary.json"
        if not summary_file.is_file():
            continue
        fix = f"remove {summary_file.parent} (the same command then runs that point again)"
        summary = read_json(summary_file, "summary.json", fix)
        try:
            point_rows, wall, feedback = sweep_report.read_point(point.name, point.values, summary)
        except ValueError as exc:
            raise FelError(f"{summary_file} is not a summary.json fel wrote ({exc}); {fix}") from None
        per_point.append((point.name, point_rows, wall))
        curves.append((point.name, feedback))
        rows += point_rows
    keys = list(points[0].texts) if points else []
    sweep_report.write_csv(out / "sweep.csv", rows, keys)
    if figure and curves:
        label = "stabilizing feedback" if points[0].config.learning.error == "stabilizing" else "summed feedback"
        sweep_report.plot_points(out / "sweep.png", curves, label)
    return rows, sweep_report.table_text(per_point)


@dataclass
class SweepOutcome:
    out: Path
    points: list[Point]
    ran: list[Point]
    rows: list[dict[str, Any]]
    table: str


def run_sweep(config: ExperimentConfig | str | Path, grid: Mapping[str, Any], *, overrides: Sequence[str] = (),
              seeds: int | Sequence[int] | None = None, cycles: int | None = None, scheduler: str = "local",
              out: str | Path | None = None, jobs: int | None = None, batch: int = DEFAULT_BATCH,
              overwrite: bool = False, progress: bool = False, viewer_html: bool = True,
              echo=None, on_written=None) -> SweepOutcome:
    """The whole sweep (see :func:`sweep`); ``echo(text)`` gets the one-line plan before anything runs;
    ``on_written(out)`` is called when the sweep stops on an error or interrupt after it wrote into its folder (with
    points in it, or with an earlier sweep's replaced)."""
    if scheduler == "local" and getattr(multiprocessing.current_process(), "_inheriting", False):
        raise SystemExit("fel.sweep was called while a worker process imported the script that calls it; put the "
                         "call under `if __name__ == \"__main__\":`")  # a worker's start, not a sweep: end it
    if not isinstance(config, (ExperimentConfig, str, Path)):
        raise FelError(f"config must be an ExperimentConfig (from fel.load_config) or the path of a YAML file, got "
                       f"{type(config).__name__}")
    if not isinstance(scheduler, str) or not scheduler:
        raise FelError(f"scheduler must be 'local' or an address tcp://HOST:PORT, got {scheduler!r}")
    if out is not None and not isinstance(out, (str, Path)):
        raise FelError(f"out must be a folder path, got {out!r}")
    jobs = count_argument(jobs, "jobs")
    overrides = override_list(overrides)
    texts = grid_texts(grid)
    points = plan_points(config, texts, overrides, seeds, cycles, batch, echo)
    name = config.name if isinstance(config, ExperimentConfig) else points[0].config.name
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(out) if out is not None else Path("runs") / f"{name}-sweep-{stamp}"
    check_destination(out)  # before the lock, so that a refusal makes nothing
    folder = SweepFolder(out)
    try:
        check_destination(out)  # again, now that no other fel process can race us
        spec = sweep_spec(config, texts, overrides, points, batch)
        todo = check_out(out, spec, points, overwrite)
        n_tasks = sum(len(p.batches) for p in todo)
        if echo is not None:
            echo(f"fel sweep: {len(points)} points ({len(points) - len(todo)} done before, {len(todo)} to run) x "
                 f"{len(points[0].seeds)} seeds x {points[0].cycles} cycles, {n_tasks} tasks on {scheduler} -> {out}")
        if todo:
            _run_points(folder, spec, points, todo, scheduler, jobs, overwrite, progress, viewer_html)
        rows, table = report(out, points)
        return SweepOutcome(out, points, todo, rows, table)
    except BaseException:
        if folder.prepared and (folder.has_points() or folder.was_sweep):  # written, or an old sweep replaced
            if on_written is not None:
                on_written(out)
        else:
            folder.undo()  # nothing written: a new sweep folder goes again
        raise
    finally:
        folder.release()


def _run_points(folder: SweepFolder, spec: dict[str, Any], points: list[Point], todo: list[Point], scheduler: str,
                jobs: int | None, overwrite: bool, progress: bool, viewer_html: bool) -> None:
    out = folder.out
    write = _writer(out, {"config_file": spec["config_file"], "overrides": spec["overrides"]}, viewer_html)

    def write_point(point: Point, parts: list[tuple[RunResult, float]]) -> None:
        write(point, parts)
        report(out, points, figure=False)  # sweep.csv stays current: an interrupted sweep keeps its rows

    bar = Progress(todo, progress)
    try:
        # a scheduler that cannot be reached or has no worker: nothing written
        with cluster.connect(scheduler, jobs, sum(len(p.batches) for p in todo)) as client:
            folder.prepare(spec, overwrite)
            execute(client, todo, write_point, bar)
    except BaseException:
        if folder.has_points():
            with contextlib.suppress(FelError, OSError):
                report(out, points, figure=False)  # the rows of every point written, up to the last one
        raise
    finally:
        bar.close()


def sweep(config: ExperimentConfig | str | Path, grid: Mapping[str, Sequence[Any]],
          seeds: int | Sequence[int] | None = None,
          cycles: int | None = None, scheduler: str = "local", out: str | Path | None = None,
          overrides: Sequence[str] = (), jobs: int | None = None, batch: int = DEFAULT_BATCH,
          overwrite: bool = False, progress: bool = False, viewer_html: bool = True) -> list[dict[str, Any]]:
    """Run ``config`` (a loaded config or a YAML path) at every point of ``grid`` and return sweep.csv's rows.

    Args:
        grid: {dotted key: [values]}; values as text (read as YAML, like ``--set``) or Python values.
        seeds: per point, how many (from run.seed on) or the list of seeds, as for :func:`fel.run`; default
            run.seeds of the config. cycles: per point; default run.cycles.
        scheduler: ``"local"`` (worker processes on this machine, ``jobs`` of them, default one per core) or the
            address of a running Dask scheduler, ``"tcp://HOST:PORT"``.
        out: the sweep folder (default ``runs/<name>-sweep-<date>-<time>``); the same call again resumes it.
        overrides: ``KEY=VALUE`` overrides for every point, as with ``--set``.
        batch: seeds per task (the numbers do not depend on it beyond round-off; a resumed sweep keeps it).
        progress: a progress bar on stderr; viewer_html: write viewer.html into each point's run folder.
    Returns:
        one dict per point and seed: ``point``, the grid values, ``seed``, ``first_feedback``, ``last10_feedback``,
        ``last10_over_first``, ``cycles_to_5pct``, ``cycles_to_1pct``, ``target_error_rad``, ``diverged``,
        ``status``, ``wall_s`` (see :mod:`fel.sweeps.report`).
    """
    return run_sweep(config, grid, overrides=overrides, seeds=seeds, cycles=cycles, scheduler=scheduler, out=out,
                     jobs=jobs, batch=batch, overwrite=overwrite, progress=progress, viewer_html=viewer_html).rows
