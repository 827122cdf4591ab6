"""Fast sweeps for the tests: an in-process Dask cluster (threads, one worker) in place of ``--scheduler local``'s
worker processes, so a sweep of tiny points takes a fraction of a second after the cluster's start."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def in_process_client() -> Iterator[Any]:
    """A Dask client of a one-worker, one-thread cluster in this process."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def use_client(monkeypatch, client: Any) -> None:
    """``fel.sweeps.cluster.connect`` yields ``client`` for ``local``
    (a remote address is still connected to for real)."""
    import fel.sweeps.cluster

    real = fel.sweeps.cluster.connect

    @contextlib.contextmanager
    def connect(scheduler: str, jobs, n_tasks) -> Iterator[Any]:
        if scheduler != "local":
            with real(scheduler, jobs, n_tasks) as remote:
                yield remote
            return
        yield client

    monkeypatch.setattr(fel.sweeps.cluster, "connect", connect)
