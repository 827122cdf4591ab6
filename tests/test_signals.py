"""`kill PID` stops a run as Ctrl-C does, workers and all, and leaves nothing behind; a closed output pipe costs
only the printed lines (docs/errors.md)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")


def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        parent = todo.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                children = (task / "children").read_text().split()
            except OSError:
                continue
            for child in map(int, children):
                if child not in found:
                    found.add(child)
                    todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigterm_takes_the_workers_down_and_leaves_nothing(root, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    process = subprocess.Popen([sys.executable, "-m", "fel", "run", str(root / "configs" / "arm.yaml"), "--seeds", "4",
                                "--jobs", "2", "--cycles", "500", "--no-progress", "--out", str(tmp_path / "run")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=tmp_path)
    workers: set[int] = set()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(workers) < 3:  # the manager and two workers
        time.sleep(0.2)
        workers = _descendants(process.pid)
    assert len(workers) >= 3, "the workers never started"
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err.decode()
    assert "interrupted; nothing written" in err.decode() and "Traceback" not in err.decode()
    time.sleep(0.5)
    assert not [pid for pid in workers if _alive(pid)], "workers outlived their run"
    assert list(tmp_path.iterdir()) == []  # no run folder, no hidden staging folder, no lock


def test_a_closed_pipe_is_quiet_and_the_run_folder_is_written(root, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    process = subprocess.Popen([sys.executable, "-m", "fel", "run", str(root / "configs" / "arm.yaml"), "--seeds", "2",
                                "--jobs", "1", "--cycles", "3", "--no-progress", "--no-viewer-html",
                                "--out", str(tmp_path / "run")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=tmp_path)
    process.stdout.readline()  # like `| head -1`
    process.stdout.close()
    err = process.stderr.read().decode()
    process.wait(timeout=60)
    assert process.returncode == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err and "nothing written" not in err, err
    assert (tmp_path / "run" / "summary.json").is_file()


def test_a_second_run_into_the_same_out_is_refused_while_the_first_runs(root, tmp_path, capsys):
    from fel.cli import main

    out = tmp_path / "run"
    env = dict(os.environ, MPLBACKEND="Agg")
    first = subprocess.Popen([sys.executable, "-m", "fel", "run", str(root / "configs" / "arm.yaml"), "--seeds", "1",
                              "--jobs", "1", "--cycles", "500", "--no-progress", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / ".run.fel-lock").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert main(["run", str(root / "configs" / "arm.yaml"), "--seeds", "1", "--cycles", "2", "--no-progress",
                     "--out", str(out)]) == 2
        assert "another fel run" in capsys.readouterr().err
    finally:
        first.send_signal(signal.SIGTERM)
        first.wait(timeout=60)
    assert list(tmp_path.iterdir()) == []


def test_workers_end_when_their_parent_is_killed_outright(root, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    process = subprocess.Popen([sys.executable, "-m", "fel", "run", str(root / "configs" / "arm.yaml"), "--seeds", "4",
                                "--jobs", "2", "--cycles", "500", "--no-progress", "--out", str(tmp_path / "run")],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp_path)
    workers: set[int] = set()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(workers) < 3:
        time.sleep(0.2)
        workers = _descendants(process.pid)
    assert len(workers) >= 3, "the workers never started"
    time.sleep(1.0)
    process.kill()  # SIGKILL: no handler runs in the parent
    process.wait(timeout=30)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and [pid for pid in workers if _alive(pid)]:
        time.sleep(0.2)
    assert not [pid for pid in workers if _alive(pid)], "processes outlived their killed parent"
