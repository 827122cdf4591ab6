"""`fel sweep` on this machine: the grid, validation before anything is written, the outputs, resuming an interrupted
sweep without recomputing its finished points. The cluster tests are in tests/test_sweep_cluster.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

import fel
from fel.cli import main
from fel.errors import FelError
from fel.sweeps.grid import parse_grid, point_names, split_values
from fel.sweeps.report import cycles_below, read_csv
from tests.support.signals import default_sigint
from tests.support.waiting import wait_until

GRID = ["--grid", "joints.elbow.kd=8,10", "--grid", "learning.step.rule=normalized,gauss_newton"]
# ``python -m fel`` (fel/__main__.py) with placeholder figures: for a subprocess whose figures nothing checks.
PLACEHOLDER_FIGURES_MAIN = (
    "import sys\n"
    "from fel.cli import main\n"
    "from tests.support.fuzz_sweeps import placeholder_figures\n"
    "with placeholder_figures():\n"
    "    code = main(sys.argv[1:])\n"
    "sys.exit(code)\n"
)


def test_grid_values_split_outside_brackets_and_quotes():
    assert split_values("8,10") == ["8", "10"]
    assert split_values("[0, -1, 0],[1,0,0]") == ["[0, -1, 0]", "[1,0,0]"]
    assert split_values("'a,b',c") == ["'a,b'", "c"]
    assert parse_grid(["a.b=1,2", "c=x"]) == {"a.b": ["1", "2"], "c": ["x"]}
    for bad in (["novalue"], ["=1,2"], ["a=1,,2"], ["a=1", "a=2"], []):
        with pytest.raises(FelError):
            parse_grid(bad)


def test_point_names_are_short_unique_and_path_safe():
    points = [{"joints.elbow.kd": "5", "joints.shoulder.kd": "pi/2"}]
    assert point_names(points) == ["elbow.kd=5,shoulder.kd=pi_2"]
    clash = [{"k": "a/b"}, {"k": "a_b"}]
    assert point_names(clash) == ["0-k=a_b", "1-k=a_b"]


def test_cycles_below_counts_from_one():
    assert cycles_below([10.0, 1.0, 0.4, 0.05], 0.05) == 3
    assert cycles_below([10.0, 1.0, 0.6], 0.05) is None
    assert cycles_below([None, 1.0], 0.05) is None


@pytest.mark.parametrize("grid, fragment", [
    (["--grid", "joints.elbow.kd=8,10", "--grid", "learning.step.rule=normalized,bogus"], "rule=bogus"),
    (["--grid", "joints.elbow.kdd=8,10"], "kdd"),
    (["--grid", "joints.elbow.kd=8,-3"], "kd=-3"),
])
def test_a_bad_point_exits_2_and_writes_nothing(root, tmp_path, capsys, grid, fragment):
    out = tmp_path / "sweep"
    code = main(["sweep", str(root / "configs" / "arm.yaml"), *grid, "--seeds", "1", "--cycles", "3",
                 "--out", str(out), "--no-progress"])
    assert code == 2
    assert fragment in capsys.readouterr().err
    assert not out.exists()


def test_an_unreachable_scheduler_exits_2_and_writes_nothing(root, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("fel.sweeps.cluster.CONNECT_TIMEOUT", "1s")
    out = tmp_path / "sweep"
    code = main(["sweep", str(root / "configs" / "arm.yaml"), "--grid", "joints.elbow.kd=8,10", "--seeds", "1",
                 "--cycles", "3", "--out", str(out), "--scheduler", "tcp://127.0.0.1:1", "--no-progress"])
    assert code == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:1" in capsys.readouterr().err
    assert not out.exists()


def test_local_sweep_writes_points_csv_figure_and_resumes(root, tmp_path, capsys):
    """A 2 x 2 grid: one run folder per point (fel view reads it), sweep.csv with a row per point and seed whose numbers
    match a plain fel.run of that point, sweep.png, the table; the same command again runs nothing."""
    out = tmp_path / "sweep"
    argv = ["sweep", str(root / "configs" / "arm.yaml"), *GRID, "--seeds", "3", "--cycles", "12", "--out", str(out),
            "--jobs", "2", "--batch", "2", "--no-progress", "--no-viewer-html"]
    assert main(argv) == 1  # the first-order points' plans end off target in 12 cycles: exit 1, said per seed
    captured = capsys.readouterr()
    printed = captured.out
    assert "4 points (0 done before, 4 to run)" in printed and "kd=10,rule=gauss_newton" in printed
    assert "off target at points ['kd=10,rule=normalized', 'kd=8,rule=normalized']" in captured.err
    points = sorted(p.name for p in (out / "points").iterdir())
    assert points == ["kd=10,rule=gauss_newton", "kd=10,rule=normalized", "kd=8,rule=gauss_newton",
                      "kd=8,rule=normalized"]
    assert (out / "sweep.png").stat().st_size > 10_000
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 12 and {(r["point"], r["seed"]) for r in rows} == {(p, s) for p in points for s in "012"}
    assert list(rows[0])[:4] == ["point", "joints.elbow.kd", "learning.step.rule", "seed"]
    summary = json.loads((out / "points" / "kd=10,rule=gauss_newton" / "summary.json").read_text())
    assert summary["sweep"]["values"] == {"joints.elbow.kd": "10", "learning.step.rule": "gauss_newton"}
    config = fel.load_config(root / "configs" / "arm.yaml", ["joints.elbow.kd=10", "learning.step.rule=gauss_newton"])
    plain = fel.RunResult.concatenate([fel.run(config, seeds=[0, 1], cycles=12), fel.run(config, seeds=[2], cycles=12)])
    mine = [r for r in rows if r["point"] == "kd=10,rule=gauss_newton"]
    for i, row in enumerate(mine):  # the same batches (--batch 2) as plain runs: the same numbers, exactly
        assert float(row["target_error_rad"]) == plain.target_error[i]
        assert float(row["first_feedback"]) == plain.feedback_per_cycle[i, 0]
        assert float(row["last10_feedback"]) == plain.feedback_per_cycle[i, -10:].mean()
    assert all(r["cycles_to_5pct"] for r in mine)  # the second-order rule gets there in 12 cycles
    assert {r["status"] for r in mine} == {"still learning"}  # not converged: the last 10 of 12 cycles are not 1 %
    assert {r["status"] for r in rows if "normalized" in r["point"]} == {"off target"}

    assert main(["view", str(out / "points" / "kd=8,rule=normalized"), "--html", str(tmp_path / "v.html")]) == 0
    assert (tmp_path / "v.html").stat().st_size > 100_000  # fel view plays a point's run folder

    csv_before = (out / "sweep.csv").read_text()
    assert main(argv) == 1  # resumed: nothing runs, and the statuses are still those of the points
    assert "4 points (4 done before, 0 to run)" in capsys.readouterr().out
    assert (out / "sweep.csv").read_text() == csv_before
    assert main([*argv[:-4], "--seeds", "2", "--no-progress"]) == 2  # another sweep in the same folder: refused
    assert "holds a different sweep" in capsys.readouterr().err


def test_python_sweep_returns_the_table(root, tmp_path):
    rows = fel.sweep(root / "configs" / "arm.yaml", {"joints.elbow.kd": [8.0, 10.0]}, seeds=2, cycles=4,
                     out=tmp_path / "s", jobs=1, viewer_html=False)
    assert [(r["point"], r["seed"]) for r in rows] == [("kd=8.0", 0), ("kd=8.0", 1), ("kd=10.0", 0), ("kd=10.0", 1)]
    assert rows[0]["joints.elbow.kd"] == 8.0 and rows[0]["diverged"] is False
    assert isinstance(rows[0]["last10_over_first"], float) and rows[0]["wall_s"] > 0
    again = fel.sweep(root / "configs" / "arm.yaml", {"joints.elbow.kd": [8.0]}, seeds=1, cycles=4,
                      out=tmp_path / "s", jobs=1, viewer_html=False, overwrite=True)  # another sweep, same folder
    assert [(r["point"], r["seed"]) for r in again] == [("kd=8.0", 0)]
    assert sorted(p.name for p in (tmp_path / "s" / "points").iterdir()) == ["kd=8.0"]
    assert again[0]["last10_over_first"] == pytest.approx(rows[0]["last10_over_first"], rel=1e-12, abs=0)


def test_progress_counts_reported_cycles_capped_and_finished_tasks_exactly():
    from fel.sweeps.sweep import Progress

    class FakePoint:
        seeds, cycles = [0, 1], 10

    progress = Progress([FakePoint()], enabled=False)
    progress.sizes.update(a=10, b=10)
    progress.on_event((0.0, {"key": "a", "count": 1}))
    progress.on_event({"key": "a", "count": 1})
    progress.on_event({"key": "other-sweep", "count": 5})  # another sweep's task on the same cluster: ignored
    assert progress.done == 2
    for _ in range(15):  # a rerun after a lost worker reports its cycles again: never more than the task's size
        progress.on_event({"key": "b", "count": 1})
    assert progress.done == 12
    progress.task_done("a")
    progress.on_event({"key": "a", "count": 1})  # late events of a finished task change nothing
    progress.refresh()
    assert progress.done == 20
    progress.close()


# 19 s (a sweep stopped and resumed in subprocesses): the slow run's, to keep README's pytest under 5 minutes
@pytest.mark.slow
def test_an_interrupted_sweep_resumes_without_recomputing_finished_points(root, tmp_path):
    """Ctrl-C (SIGINT to the sweep's process group) once a point is written; the rerun keeps the finished points'
    folders untouched (same inode and mtime) and runs only the rest. The sweep starts with SIGINT at its default
    (a shell's background job, as a CI harness may run the tests, starts with it ignored). The sweep's process is
    ``python -m fel`` but for the figures, which it writes as placeholder files (tests/support/fuzz_sweeps.py): they
    took two thirds of its time; test_local_sweep_writes_points_csv_figure_and_resumes checks the real ones."""
    out = tmp_path / "sweep"
    argv = [sys.executable, "-c", PLACEHOLDER_FIGURES_MAIN, "sweep", str(root / "configs" / "arm.yaml"), *GRID,
            "--seeds", "2", "--cycles", "100", "--batch", "1", "--jobs", "1", "--out", str(out), "--no-progress",
            "--no-viewer-html"]
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PYTHONPATH": os.pathsep.join([str(root), *filter(None, [os.environ.get("PYTHONPATH")])])}
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                               start_new_session=True, preexec_fn=default_sigint)
    try:
        def finished_or_ended():
            done = [p for p in (out / "points").glob("*") if not p.name.startswith(".")] if out.exists() else []
            return done or process.poll() is not None

        wait_until(finished_or_ended, 90, "a finished point", interval_s=0.05)
        assert process.poll() is None, "no point finished before the sweep ended"
        os.killpg(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=30)
    assert process.returncode == 130 and "interrupted; " in err, f"exit {process.returncode}: {err[-3000:]}"
    finished = {p.name: (p / "summary.json").stat() for p in (out / "points").iterdir() if not p.name.startswith(".")}
    assert 1 <= len(finished) < 4
    rows_before = read_csv(out / "sweep.csv")
    assert {r["point"] for r in rows_before} == set(finished)  # the csv holds the finished points already

    rerun = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=180)
    assert rerun.returncode == 1, rerun.stderr  # the first-order rule's points stall at a few % in 100 cycles
    errors = [line for line in rerun.stderr.splitlines() if line.startswith("error: ")]
    assert errors and all("stalled at points" in line and "gauss_newton" not in line for line in errors), errors
    assert f"({len(finished)} done before, {4 - len(finished)} to run)" in rerun.stdout
    for name, stat in finished.items():
        again = (out / "points" / name / "summary.json").stat()
        assert (again.st_ino, again.st_mtime_ns) == (stat.st_ino, stat.st_mtime_ns), f"{name} was recomputed"
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 8 and len({(r["point"], r["seed"]) for r in rows}) == 8
    assert [r for r in rows if r["point"] in finished] == rows_before
    assert not [p for p in (out / "points").iterdir() if p.name.startswith(".")]  # no staging folder left
