"""`kill PID` stops a run as Ctrl-C does, workers and all, and leaves nothing behind; a closed output pipe costs
only the printed lines (docs/errors.md).

A run is signalled once its workers have simulated a cycle: its progress bar, on a pseudo-terminal (the bar shows
only on a terminal), has counted a seed-cycle; not after a sleep."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import signal
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest

from tests.support.waiting import read_until, wait_until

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


def _start_long_run(root, tmp_path) -> tuple[subprocess.Popen, int, set[int]]:
    """`fel run` of 4 seeds x 500 cycles on 2 workers, its stdout and stderr on a pseudo-terminal; returned once a
    worker has reported a seed-cycle (the bar's count is above 0): the process, the terminal's master fd and the
    run's descendant processes (the two workers and the multiprocessing helpers)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 160, 0, 0))  # a width: tqdm draws no bar in 0
    env = dict(os.environ, MPLBACKEND="Agg")
    process = subprocess.Popen([sys.executable, "-m", "fel", "run", str(root / "configs" / "arm.yaml"), "--seeds", "4",
                                "--jobs", "2", "--cycles", "500", "--out", str(tmp_path / "run")],
                               stdin=subprocess.DEVNULL, stdout=slave, stderr=slave, env=env, cwd=tmp_path)
    os.close(slave)
    try:
        seen = read_until(master, "seed-cycle", 60, "the progress bar")
        while not re.search(r"\| *[1-9]\d*/2000 ", seen):  # a bar that has counted a seed-cycle
            seen += read_until(master, "seed-cycle", 60, "a seed-cycle counted")
    except AssertionError:
        process.kill()
        process.wait(timeout=30)
        raise

    def started() -> set[int] | None:
        found = _descendants(process.pid)
        return found if len(found) >= 3 else None

    workers = wait_until(started, 10, "the two workers and the manager")
    return process, master, workers


def _all_read(master: int) -> str:
    """What the terminal still holds (the child has exited)."""
    chunks = []
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the child's side is closed and everything was read
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    return b"".join(chunks).decode(errors="replace")


def test_sigterm_takes_the_workers_down_and_leaves_nothing(root, tmp_path):
    process, master, workers = _start_long_run(root, tmp_path)
    process.send_signal(signal.SIGTERM)
    try:
        process.wait(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=30)
    err = _all_read(master)
    assert process.returncode == 130, err
    assert "interrupted; nothing written" in err and "Traceback" not in err
    wait_until(lambda: not [pid for pid in workers if _alive(pid)], 10, "the workers to end with their run")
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
        wait_until((tmp_path / ".run.fel-lock").exists, 60, "the first run's lock", interval_s=0.05)
        assert main(["run", str(root / "configs" / "arm.yaml"), "--seeds", "1", "--cycles", "2", "--no-progress",
                     "--out", str(out)]) == 2
        assert "another fel run" in capsys.readouterr().err
    finally:
        first.send_signal(signal.SIGTERM)
        first.wait(timeout=60)
    assert list(tmp_path.iterdir()) == []


def test_workers_end_when_their_parent_is_killed_outright(root, tmp_path):
    process, master, workers = _start_long_run(root, tmp_path)
    process.kill()  # SIGKILL: no handler runs in the parent
    process.wait(timeout=30)
    _all_read(master)
    wait_until(lambda: not [pid for pid in workers if _alive(pid)], 10, "the workers to end with their killed parent")
