"""Sweeps: one experiment config run over the product of lists of overridden values (gains, step rules, basis
counts, robots), many seeds each, on this machine or on a Dask distributed cluster.

Layout of the output folder ``DIR``:
    sweep.json          what the sweep is (config file, --set overrides, grid, seeds, cycles, batch): a rerun with
                        the same command resumes it; a different sweep is refused
    points/<point>/     an ordinary run folder per grid point (fel.output.write_run_folder; ``fel view`` works)
    sweep.csv           one row per point and seed (see fel.sweep_report), rewritten after every finished point
    sweep.png           feedback per cycle, median and spread over seeds, one curve per point

Work is one task per (point, batch of seeds); a task runs its batch like ``fel run`` does (fel.runner), and the
batches of a point are joined with RunResult.concatenate. A seed's numbers depend on neither the worker nor the
other seeds of its batch (beyond round-off), and the batches are fixed by ``batch`` alone, so a point gives the same
numbers locally and on a cluster. A point's run folder is written, whole, as soon as its last batch is done: an
interrupted sweep loses only the points in flight, and the same command again runs only the missing points.
"""

from __future__ import annotations

import contextlib
import datetime
import hashlib
import itertools
import json
import logging
import os
import shutil
import signal
import sys
import threading
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fel import __version__
from fel.config import ExperimentConfig, apply_overrides, parse_config, read_yaml
from fel.errors import FelError
from fel.experiment import RunResult
from fel.sweep_grid import grid_texts, point_names

log = logging.getLogger(__name__)

DEFAULT_BATCH = 10  # seeds per task: a batch runs vectorized (10 seeds cost far less than 10 x 1 seed), as the
# 2 batches of `fel run --jobs 2` over 20 seeds do; smaller batches spread one point over more workers
PROGRESS_TOPIC = "fel-sweep-progress"
CONNECT_TIMEOUT = "10s"  # to reach a --scheduler address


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
                overrides: Sequence[str] = (), seeds: int | None = None, cycles: int | None = None,
                batch: int = DEFAULT_BATCH) -> list[Point]:
    """Every grid point, validated like ``fel run`` validates (config, URDF, gains, cycles) before anything runs:
    a bad key or value in any point raises FelError naming the point."""
    from fel.build import build_experiment
    from fel.experiment import check_save_cycles

    for name, value in (("seeds", seeds), ("cycles", cycles), ("batch", batch)):
        if value is not None and value < 1:
            raise FelError(f"--{name} must be at least 1, got {value}")
    data, source, base_dir = _base_data(config)
    combos = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())]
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
            build_experiment(point_config)
        except FelError as exc:
            raise FelError(f"grid point {name}: {exc}") from None
        n_seeds = seeds or point_config.run.seeds
        point_seeds = [point_config.run.seed + i for i in range(n_seeds)]
        chunks = np.array_split(np.array(point_seeds), -(-n_seeds // batch))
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
                                "config_sha256": _config_hash(p.config)} for p in points}}


def _config_hash(config: ExperimentConfig) -> str:
    """A point's resolved config, hashed: an edit of the config file (or another config object) is another sweep."""
    return hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True).encode()).hexdigest()


def _point_folder_ok(path: Path, point: Point) -> bool:
    summary = path / "summary.json"
    if not summary.is_file():
        return False
    data = json.loads(summary.read_text())
    return data.get("seeds") == point.seeds and data.get("cycles") == point.cycles


def check_out(out: Path, spec: dict[str, Any], points: list[Point], overwrite: bool) -> list[Point]:
    """The points still to run in ``out``, writing nothing: all of them for a new sweep (or ``overwrite``), the ones
    without a complete run folder for a rerun of the same sweep. Refuses another sweep's folder (FelError)."""
    if overwrite:
        return list(points)
    spec_file = out / "sweep.json"
    if spec_file.is_file():
        old = json.loads(spec_file.read_text())
        old.pop("fel_version", None)
        if old != spec:
            raise FelError(f"{out} holds a different sweep (its sweep.json differs: the config or its file, --set, "
                           f"--grid, seeds, cycles or batch); choose another --out or pass --overwrite")
    elif out.exists() and any(out.iterdir()):
        raise FelError(f"output folder {out} exists and is not a sweep; choose another --out or pass --overwrite")
    for point in points:
        folder = out / "points" / point.name
        if folder.exists() and not _point_folder_ok(folder, point):
            raise FelError(f"{folder} is not a complete run folder of this sweep; remove it or pass --overwrite")
    return [p for p in points if not (out / "points" / p.name).exists()]


def make_out(out: Path, spec: dict[str, Any], overwrite: bool) -> None:
    """``out`` ready to write points into: an earlier sweep's files gone if ``overwrite``, the staging folders of
    points in flight when a sweep was killed removed, sweep.json written."""
    if overwrite:
        for name in ("points", "sweep.csv", "sweep.png", "sweep.json"):
            target = out / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    (out / "points").mkdir(parents=True, exist_ok=True)
    for stale in (out / "points").glob(".*"):
        shutil.rmtree(stale, ignore_errors=True)
    (out / "sweep.json").write_text(json.dumps({**spec, "fel_version": __version__}, indent=1))


# --------------------------------------------------------------------------------------------------------------------
# Running the tasks


def run_task(config: ExperimentConfig, seeds: list[int], cycles: int,
             key: str | None = None) -> tuple[RunResult, float]:
    """One task: ``seeds`` of ``config`` as one batch, as ``fel run`` runs a batch; the result and its wall time [s].
    On a Dask worker it reports each cycle on the topic ``fel-sweep-progress`` (for the sweep's progress bar)."""
    from fel.runner import Timer, run_seeds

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


@contextlib.contextmanager
def connect(scheduler: str, jobs: int | None, n_tasks: int) -> Iterator[Any]:
    """A Dask client: ``local`` starts ``jobs`` worker processes on this machine (default one per core, at most
    one per task); otherwise ``scheduler`` is the address of a running scheduler (``tcp://HOST:PORT``)."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        from fel.runner import BLAS_THREADS

        workers = max(1, min(jobs or os.cpu_count() or 1, n_tasks))
        env = {name: os.environ.get(name, "1") for name in BLAS_THREADS}  # the workers are the parallelism
        with _quiet_dask():
            with _ignoring_sigint():  # the workers inherit it: Ctrl-C stops the sweep, which then closes them
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR, env=env)
            with cluster, Client(cluster) as client:
                yield client
        return
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise FelError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with `dask scheduler` "
                       f"or use --scheduler local") from None
    try:
        yield client
    finally:
        client.close()


@contextlib.contextmanager
def _ignoring_sigint() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """The in-process scheduler's INFO chatter off (warnings stay), unless fel logs verbosely."""
    logger = logging.getLogger("distributed")
    level = logger.level
    if not logging.getLogger("fel").isEnabledFor(logging.INFO):
        logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(level)


class Progress:
    """The sweep's progress bar (tqdm on stderr): seed-cycles done, points done, rate and time left. Finished tasks
    count exactly; running ones by the cycles their workers report (capped at their size)."""

    def __init__(self, points: list[Point], enabled: bool):
        from tqdm import tqdm

        self.points_total = len(points)
        self.points_done = 0
        self.sizes: dict[str, int] = {}
        self.partial: dict[str, int] = {}
        self.lock = threading.RLock()  # events come in on the client's thread, task results on the caller's
        total = sum(len(p.seeds) * p.cycles for p in points)
        self.bar = tqdm(total=total, unit="seed-cycle", disable=not enabled or None, file=sys.stderr,
                        dynamic_ncols=True)
        self._postfix()

    def _postfix(self) -> None:
        self.bar.set_postfix_str(f"points {self.points_done}/{self.points_total}")

    def on_event(self, event: Any) -> None:
        """Handler of the workers' progress events (runs in the client's thread)."""
        message = event[1] if isinstance(event, tuple) else event
        with self.lock, contextlib.suppress(KeyError, TypeError):
            key = message["key"]
            if key in self.sizes:
                self.partial[key] = min(self.partial.get(key, 0) + message["count"], self.sizes[key])
                self.refresh()

    def task_done(self, key: str) -> None:
        with self.lock:
            self.partial[key] = self.sizes.pop(key, self.partial.get(key, 0))

    def point_done(self) -> None:
        with self.lock:
            self.points_done += 1
            self._postfix()

    @property
    def done(self) -> int:
        """Seed-cycles done so far."""
        with self.lock:
            return sum(self.partial.values())

    def refresh(self) -> None:
        with self.lock:
            self.bar.update(self.done - self.bar.n)

    def close(self) -> None:
        self.refresh()
        self.bar.close()


def execute(client: Any, points: list[Point], write_point, progress: Progress) -> None:
    """Submit one task per (point, batch) in point order, and write each point (``write_point(point, parts)``) as
    soon as its last batch is in. A task lost with a dead worker is rerun by the scheduler; its result is taken
    once. On any error or interrupt the tasks not yet done are cancelled."""
    from distributed import KilledWorker, as_completed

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
    from fel.output import write_run_folder

    def write_point(point: Point, parts: list[tuple[RunResult, float]]) -> None:
        result = RunResult.concatenate([r for r, _ in parts])
        walls = [wall for (_, wall), seeds in zip(parts, point.batches) for _ in seeds]
        sweep = {"point": point.name, "values": point.texts, "seeds": point.seeds, "wall_s": walls,
                 "batches": point.batches}
        write_run_folder(result, point.config, out / "points" / point.name, wall_s=sum(w for _, w in parts),
                         viewer_html=viewer_html,
                         metadata={**metadata, "method": point.config.learning.method, "sweep": sweep})

    return write_point


def report(out: Path, points: list[Point], figure: bool = True) -> tuple[list[dict[str, Any]], str]:
    """sweep.csv (and sweep.png) from the points' run folders written so far; the rows and the summary table."""
    from fel import sweep_report

    rows, per_point, curves = [], [], []
    for point in points:
        summary_file = out / "points" / point.name / "summary.json"
        if not summary_file.is_file():
            continue
        summary = json.loads(summary_file.read_text())
        point_rows = sweep_report.point_rows(point.name, point.values, summary)
        rows += point_rows
        per_point.append((point.name, point_rows, float(summary["wall_s"])))
        curves.append((point.name, summary["feedback_per_cycle"]))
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
              seeds: int | None = None, cycles: int | None = None, scheduler: str = "local",
              out: str | Path | None = None, jobs: int | None = None, batch: int = DEFAULT_BATCH,
              overwrite: bool = False, progress: bool = False, viewer_html: bool = True,
              echo=None) -> SweepOutcome:
    """The whole sweep (see :func:`sweep`); ``echo(text)`` gets the one-line plan before anything runs."""
    texts = grid_texts(grid)
    points = plan_points(config, texts, overrides, seeds, cycles, batch)
    name = config.name if isinstance(config, ExperimentConfig) else points[0].config.name
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(out) if out is not None else Path("runs") / f"{name}-sweep-{stamp}"
    spec = sweep_spec(config, texts, overrides, points, batch)
    todo = check_out(out, spec, points, overwrite)
    n_tasks = sum(len(p.batches) for p in todo)
    if echo is not None:
        echo(f"fel sweep: {len(points)} points ({len(points) - len(todo)} done before, {len(todo)} to run) x "
             f"{len(points[0].seeds)} seeds x {points[0].cycles} cycles, {n_tasks} tasks on {scheduler} -> {out}")
    metadata = {"config_file": spec["config_file"], "overrides": list(overrides)}
    write = _writer(out, metadata, viewer_html)

    def write_point(point: Point, parts: list[tuple[RunResult, float]]) -> None:
        write(point, parts)
        report(out, points, figure=False)  # sweep.csv stays current: an interrupted sweep keeps its rows

    if todo:
        bar = Progress(todo, progress)
        try:
            with connect(scheduler, jobs, n_tasks) as client:  # an unreachable scheduler: nothing written
                make_out(out, spec, overwrite)
                execute(client, todo, write_point, bar)
        except KeyboardInterrupt:
            if (out / "points").is_dir():
                report(out, points, figure=False)  # the rows of every point written, up to the last one
            raise
        finally:
            bar.close()
    rows, table = report(out, points)
    return SweepOutcome(out, points, todo, rows, table)


def sweep(config: ExperimentConfig | str | Path, grid: Mapping[str, Sequence[Any]], seeds: int | None = None,
          cycles: int | None = None, scheduler: str = "local", out: str | Path | None = None,
          overrides: Sequence[str] = (), jobs: int | None = None, batch: int = DEFAULT_BATCH,
          overwrite: bool = False, progress: bool = False, viewer_html: bool = True) -> list[dict[str, Any]]:
    """Run ``config`` (a loaded config or a YAML path) at every point of ``grid`` and return sweep.csv's rows.

    Args:
        grid: {dotted key: [values]}; values as text (read as YAML, like ``--set``) or Python values.
        seeds, cycles: per point; default run.seeds / run.cycles of the config.
        scheduler: ``"local"`` (worker processes on this machine, ``jobs`` of them, default one per core) or the
            address of a running Dask scheduler, ``"tcp://HOST:PORT"``.
        out: the sweep folder (default ``runs/<name>-sweep-<date>-<time>``); the same call again resumes it.
        overrides: ``KEY=VALUE`` overrides for every point, as with ``--set``.
        batch: seeds per task (the numbers do not depend on it beyond round-off; a resumed sweep keeps it).
        progress: a progress bar on stderr; viewer_html: write viewer.html into each point's run folder.
    Returns:
        one dict per point and seed: ``point``, the grid values, ``seed``, ``first_feedback``, ``last10_feedback``,
        ``last10_over_first``, ``cycles_to_5pct``, ``cycles_to_1pct``, ``target_error_rad``, ``diverged``,
        ``wall_s`` (see :mod:`fel.sweep_report`).
    """
    return run_sweep(config, grid, overrides=overrides, seeds=seeds, cycles=cycles, scheduler=scheduler, out=out,
                     jobs=jobs, batch=batch, overwrite=overwrite, progress=progress, viewer_html=viewer_html).rows
