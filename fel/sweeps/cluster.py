"""The Dask cluster of a sweep: worker processes on this machine (``--scheduler local``), or a running scheduler
reached at its address, probed and waited on within CONNECT_TIMEOUT and WORKER_TIMEOUT so that a wrong address or a
scheduler without workers is a FelError, not a hang."""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

from fel.errors import FelError

CONNECT_TIMEOUT = "10s"  # to reach a --scheduler address and hear it answer
WORKER_TIMEOUT = "30s"  # for a --scheduler to have a worker


@contextlib.contextmanager
def connect(scheduler: str, jobs: int | None, n_tasks: int) -> Iterator[Any]:
    """A Dask client: ``local`` starts ``jobs`` worker processes on this machine (default one per core, at most
    one per task); otherwise ``scheduler`` is the address of a running scheduler (``tcp://HOST:PORT``)."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        from fel.runs.runner import BLAS_THREADS

        workers = max(1, min(jobs or os.cpu_count() or 1, n_tasks))
        env = {name: os.environ.get(name, "1") for name in BLAS_THREADS}  # the workers are the parallelism
        with _quiet_dask():
            with _ignoring_sigint():  # the workers inherit it: Ctrl-C stops the sweep, which then closes them
                try:
                    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                           silence_logs=logging.ERROR, env=env)
                except Exception as exc:  # noqa: BLE001  # e.g. a script without a __main__ guard
                    raise FelError(f"cannot start the local worker processes ({type(exc).__name__}: {exc}); from a "
                                   f"script, call fel.sweep under `if __name__ == \"__main__\":` (each worker "
                                   f"process imports the script)") from None
            with cluster, Client(cluster) as client:
                yield client
        return
    probe_scheduler(scheduler)
    with _quiet_dask(remote=True):
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except Exception as exc:  # noqa: BLE001  # whatever the peer did: it is not a scheduler fel can use
            raise FelError(f"cannot reach the Dask scheduler at {scheduler} ({type(exc).__name__}: {exc}); start "
                           f"one with `dask scheduler` or use --scheduler local") from None
        try:
            _wait_for_workers(client, scheduler)
            yield client
        finally:
            client.close()


def _seconds(text: str) -> float:
    from dask.utils import parse_timedelta

    return float(parse_timedelta(text))


def probe_scheduler(scheduler: str) -> None:
    """Ask ``scheduler`` who it is, within CONNECT_TIMEOUT: a silent peer, one that is not a Dask scheduler (a
    banner read as a message) or an unreachable address is a FelError naming the address and what was expected."""
    import asyncio

    from distributed.comm import connect as dask_connect

    limit = _seconds(CONNECT_TIMEOUT)

    async def identity() -> Any:
        comm = await dask_connect(scheduler, timeout=limit)  # an unreachable address: OSError after ``limit``
        try:
            await comm.write({"op": "identity", "reply": True})
            return await asyncio.wait_for(comm.read(), limit)
        finally:
            comm.abort()

    fix = "start one with `dask scheduler` (it prints its address) or use --scheduler local"
    try:  # the bound over all: a silent peer can hold Dask's handshake past its own timeout
        answer = asyncio.run(asyncio.wait_for(identity(), 2 * limit + 1))
    except (TimeoutError, asyncio.TimeoutError):
        raise FelError(f"no answer from {scheduler} within {CONNECT_TIMEOUT}: expected a Dask scheduler there; "
                       f"{fix}") from None
    except OSError as exc:  # a refused connection, an unknown host
        raise FelError(f"cannot reach the Dask scheduler at {scheduler} ({type(exc).__name__}: {str(exc)[:200]}); "
                       f"{fix}") from None
    except Exception as exc:  # noqa: BLE001  # a bad address, or a peer that is not Dask (a banner read as a frame)
        raise FelError(f"{scheduler} did not answer as a Dask scheduler ({type(exc).__name__}: {str(exc)[:120]}); "
                       f"{fix}") from None
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        raise FelError(f"{scheduler} answered, but not as a Dask scheduler ({str(answer)[:80]!r}); {fix}")


def _wait_for_workers(client: Any, scheduler: str) -> None:
    """At least one worker within WORKER_TIMEOUT, or a FelError: a scheduler without workers runs nothing."""
    try:
        client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
    except (TimeoutError, OSError) as exc:
        raise FelError(f"the Dask scheduler at {scheduler} has no worker (waited {WORKER_TIMEOUT}: {exc}); start "
                       f"workers with `dask worker {scheduler}`") from None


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
def _quiet_dask(remote: bool = False) -> Iterator[None]:
    """The in-process scheduler's INFO chatter off (warnings stay), unless fel logs verbosely. With ``remote``, the
    client's own complaints when the scheduler goes away (heartbeats, reconnects) are off too: fel reports that."""
    loggers = [logging.getLogger("distributed")]
    if remote:
        loggers += [logging.getLogger(name) for name in ("distributed.client", "distributed.core",
                                                          "distributed.comm", "distributed.batched")]
    levels = [logger.level for logger in loggers]
    if not logging.getLogger("fel").isEnabledFor(logging.INFO):
        loggers[0].setLevel(logging.WARNING)
        for logger in loggers[1:]:
            logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)
