"""A real Dask cluster on localhost for the sweep tests: ``dask scheduler`` and ``dask worker`` as their own
processes (each in its own session, so a test can kill one worker, nanny and all), torn down on exit."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from tests.support.waiting import wait_until

DASK = [sys.executable, "-m", "dask"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
       "MPLBACKEND": "Agg"}


@dataclass
class Cluster:
    address: str
    scheduler: subprocess.Popen
    workers: list[subprocess.Popen] = field(default_factory=list)
    logs: list[Path] = field(default_factory=list)

    def kill_worker(self, index: int) -> None:
        """SIGKILL one ``dask worker`` (its nanny and its worker process: the whole session)."""
        _kill(self.workers[index], signal.SIGKILL)


def _kill(process: subprocess.Popen, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(process.pid, sig)


def _start(args: list[str], log: Path) -> subprocess.Popen:
    with log.open("w") as stream:
        return subprocess.Popen(DASK + args, stdout=stream, stderr=subprocess.STDOUT, env=ENV,
                                start_new_session=True)


@contextlib.contextmanager
def dask_cluster(folder: Path, n_workers: int = 2, timeout_s: float = 60.0) -> Iterator[Cluster]:
    """A scheduler on 127.0.0.1 (a free port, from --scheduler-file) and ``n_workers`` one-thread workers."""
    from distributed import Client

    scheduler_file = folder / "scheduler.json"
    processes: list[subprocess.Popen] = []
    logs = [folder / "scheduler.log"]
    try:
        processes.append(_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                 "--scheduler-file", str(scheduler_file)], logs[0]))
        try:
            wait_until(scheduler_file.is_file, timeout_s, "the scheduler's file", interval_s=0.1)
        except AssertionError as exc:
            raise AssertionError(f"{exc}: {logs[0].read_text()}") from None
        for i in range(n_workers):
            logs.append(folder / f"worker{i}.log")
            processes.append(_start(["worker", "--scheduler-file", str(scheduler_file), "--nthreads", "1",
                                     "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard",
                                     "--memory-limit", "0", "--death-timeout", "30", "--name", f"w{i}"], logs[-1]))
        with Client(scheduler_file=str(scheduler_file), timeout="30s") as client:
            client.wait_for_workers(n_workers, timeout=timeout_s)
            address = client.scheduler.address
        yield Cluster(address, processes[0], processes[1:], logs)
    finally:
        for process in reversed(processes):
            _kill(process, signal.SIGTERM)
        for process in reversed(processes):
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                _kill(process, signal.SIGKILL)
                process.wait(timeout=15)
