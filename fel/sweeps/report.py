"""What a sweep reports: one row per point and seed (``sweep.csv``, the table :func:`fel.sweep` returns), the summary
printed at the end, and ``sweep.png`` (feedback per cycle, median and 10-90 % spread over seeds, one curve per point).

Every row comes from a point's run folder (its ``summary.json``), so a resumed sweep reports the points it skipped
with the same numbers as when they ran.

Row keys (units): ``point`` (the folder name under ``points/``), one key per grid key (its value, parsed as YAML as
with ``--set``), ``seed``, ``first_feedback`` and ``last10_feedback`` [N m] (first cycle, mean of the last 10),
``last10_over_first``, ``cycles_to_5pct`` and ``cycles_to_1pct`` (the first cycle, 1-based, whose feedback is below
5 % / 1 % of the first cycle's; None if never), ``target_error_rad`` (forward-trajectory error of the last cycle),
``diverged``, ``status`` (one of ``fel.experiment.result.STATUSES``, as in summary.json), ``wall_s`` (the wall time of
the task, a batch of seeds, this seed ran in).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import sys
import threading
import warnings
from pathlib import Path
from typing import Any

import numpy as np

FIXED_COLUMNS = ("seed", "first_feedback", "last10_feedback", "last10_over_first", "cycles_to_5pct",
                 "cycles_to_1pct", "target_error_rad", "diverged", "status", "wall_s")


def cycles_below(feedback: list[float | None], fraction: float) -> int | None:
    """The first cycle (1-based) whose feedback is below ``fraction`` of the first cycle's; None if none is."""
    if not feedback or feedback[0] is None:
        return None
    for index, value in enumerate(feedback):
        if value is not None and value < fraction * feedback[0]:
            return index + 1
    return None


def point_rows(name: str, values: dict[str, Any], summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The rows of one point from its summary.json (see the module docstring)."""
    sweep = summary.get("sweep", {})
    wall = dict(zip(sweep.get("seeds", []), sweep.get("wall_s", [])))
    rows = []
    for i, seed in enumerate(summary["seeds"]):
        feedback = summary["feedback_per_cycle"][i]
        rows.append({"point": name, **values, "seed": int(seed),
                     "first_feedback": summary["first_cycle_feedback"][i],
                     "last10_feedback": summary["last10_feedback"][i],
                     "last10_over_first": summary["reduction"][i],
                     "cycles_to_5pct": cycles_below(feedback, 0.05), "cycles_to_1pct": cycles_below(feedback, 0.01),
                     "target_error_rad": summary["target_error_rad"][i], "diverged": bool(summary["diverged"][i]),
                     "status": str(summary["status"][i]), "wall_s": wall.get(seed)})
    return rows


def read_point(name: str, values: dict[str, Any], summary: Any) -> tuple[list[dict[str, Any]], float, list[Any]]:
    """A point's rows, its wall time [s] and its feedback per cycle (per seed) from its parsed summary.json; a summary
    that lacks one or holds it in another form raises ValueError saying which."""
    try:
        return point_rows(name, values, summary), float(summary["wall_s"]), list(summary["feedback_per_cycle"])
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise ValueError(f"{type(exc).__name__}: {exc}") from None


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if isinstance(value, float):
        return repr(value)  # shortest text that reads back to the same float
    return json.dumps(value)  # true/false, integers, lists: as --set would read them


def write_csv(path: Path, rows: list[dict[str, Any]], keys: list[str]) -> None:
    """``sweep.csv`` (written to a temporary file and renamed, so a reader never sees half of it)."""
    columns = ["point", *keys, *FIXED_COLUMNS]
    partial = path.with_name(f".{path.name}.partial")
    with partial.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_text(row[c]) for c in columns])
    os.replace(partial, path)


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """``sweep.csv`` as text rows (for comparing two sweeps)."""
    with Path(path).open(newline="") as stream:
        return list(csv.DictReader(stream))


def _median(values: list[Any], spec: str) -> str:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return format(float(np.median(finite)), spec) if finite else "-"


def table_text(points: list[tuple[str, list[dict[str, Any]], float]]) -> str:
    """The summary printed at the end of a sweep: one line per point (name, rows, compute wall time [s]), medians
    over its seeds."""
    width = max([5] + [len(name) for name, _, _ in points])
    lines = [f"{'point':<{width}} {'seeds':>5} {'last10/first':>12} {'worst':>9} {'to 5 %':>7} {'to 1 %':>7} "
             f"{'target err [rad]':>16} {'diverged':>8} {'wall [s]':>9}"]
    for name, rows, wall in points:
        ratios = [r["last10_over_first"] for r in rows if r["last10_over_first"] is not None]
        worst = format(max(ratios), "9.4f") if ratios else f"{'-':>9}"
        lines.append(f"{name:<{width}} {len(rows):>5} {_median(ratios, '12.4f'):>12} {worst} "
                     f"{_median([r['cycles_to_5pct'] for r in rows], '7.0f'):>7} "
                     f"{_median([r['cycles_to_1pct'] for r in rows], '7.0f'):>7} "
                     f"{_median([r['target_error_rad'] for r in rows], '16.4f'):>16} "
                     f"{sum(r['diverged'] for r in rows):>8} "
                     f"{wall:>9.1f}")
    lines.append("medians over seeds; to 5 % / 1 %: cycles until the feedback is below that share of the first "
                 "cycle's (medians over the seeds that got there)")
    return "\n".join(lines)


def plot_points(path: Path, curves: list[tuple[str, list[list[float | None]]]], label: str) -> None:
    """``sweep.png``: per point, the median over seeds of the feedback per cycle and its 10-90 % band, log scale."""
    from fel.runs import plots
    figure, ax = plots.plt.subplots(figsize=(8, 4.5))
    for index, (name, feedback) in enumerate(curves):
        data = np.array([[np.nan if x is None else x for x in row] for row in feedback], dtype=float)
        cycle = np.arange(1, data.shape[1] + 1)
        with warnings.catch_warnings():  # cycles where every seed diverged stay NaN, unplotted
            warnings.simplefilter("ignore", RuntimeWarning)
            median = np.nanmedian(data, axis=0)
            low, high = np.nanpercentile(data, [10, 90], axis=0)
        color = f"C{index % 10}"
        ax.plot(cycle, median, color=color, label=name, linestyle="-" if index < 10 else "--")
        ax.fill_between(cycle, np.maximum(low, 1e-12), high, color=color, alpha=0.15)
    ax.set_yscale("log")
    ax.set_xlabel("cycle")
    ax.set_ylabel(f"{label} [N m]")
    ax.set_title("feedback per cycle: median over seeds, 10-90 % band")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=7)
    figure.tight_layout()
    plots.save(figure, path)


class Progress:
    """The sweep's progress bar (tqdm on stderr): seed-cycles done, points done, rate and time left. Finished tasks
    count exactly; running ones by the cycles their workers report (capped at their size)."""

    def __init__(self, points: list[Any], enabled: bool):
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
