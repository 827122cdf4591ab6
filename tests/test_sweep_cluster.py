"""`fel sweep --scheduler tcp://...` against a real Dask cluster on localhost (`dask scheduler` and two `dask worker`
processes, see tests/support/dask_cluster.py): the same numbers as the local sweep, and a worker killed in the middle
of a sweep costs nothing (every point, every seed, once). The figures are placeholder files (they took half of the
sweeps' time; tests/test_sweep.py checks the real ones)."""

from __future__ import annotations

import re
import threading

import pytest

from fel.cli import main
from fel.sweeps.report import read_csv
from tests.support.dask_cluster import dask_cluster
from tests.support.fuzz_sweeps import placeholder_figures
from tests.support.waiting import wait_until

GRID = ["--grid", "joints.elbow.kd=8,10", "--grid", "learning.step.rule=normalized,gauss_newton"]
POINTS = {"kd=8,rule=normalized", "kd=8,rule=gauss_newton", "kd=10,rule=normalized", "kd=10,rule=gauss_newton"}


def _argv(root, out, cycles: int, scheduler: str = "local") -> list[str]:
    return ["sweep", str(root / "configs" / "arm.yaml"), *GRID, "--seeds", "4", "--cycles", str(cycles),
            "--batch", "1", "--out", str(out), "--scheduler", scheduler, "--no-progress", "--no-viewer-html"]


def _numbers(rows: list[dict]) -> list[dict]:
    """The rows without the wall time, the only column that depends on where a task ran."""
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


@pytest.fixture(scope="module", autouse=True)
def _placeholder_figures():
    with placeholder_figures():
        yield


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory):
    """The 2 x 2 grid x 4 seeds sweep run locally, 60 cycles, one seed per task."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    out = tmp_path_factory.mktemp("local") / "sweep"
    code = main(_argv(root, out, 60) + ["--jobs", "2"])
    rows = read_csv(out / "sweep.csv")
    assert code == _exit_code(rows)
    return code, rows


def _exit_code(rows: list[dict]) -> int:
    """What fel sweep exits with for these rows (docs/errors.md): 1 when a seed's status is not a passing one (the
    normalized rule's points stall within 60 cycles), else 0."""
    from fel.experiment.result import PASSING

    return 0 if all(row["status"] in PASSING for row in rows) else 1


# 25 s with its local reference (a Dask scheduler and workers as processes): the slow run's, to keep README's pytest
# under 5 minutes
@pytest.mark.slow
def test_a_cluster_sweep_gives_the_local_numbers(root, tmp_path, local_reference):
    with dask_cluster(tmp_path) as cluster:
        out = tmp_path / "sweep"
        code = main(_argv(root, out, 60, cluster.address))
    rows = read_csv(out / "sweep.csv")
    assert code == local_reference[0]
    assert len(rows) == 16 and {r["point"] for r in rows} == POINTS
    assert _numbers(rows) == _numbers(local_reference[1])  # exactly: the same text, float for float
    assert {p.name for p in (out / "points").iterdir()} == POINTS


# 14 s (a cluster, a worker killed and replaced): the slow run's, to keep README's pytest under 5 minutes
@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_nothing(root, tmp_path, local_reference):
    """SIGKILL one of two workers (nanny and all) while it holds tasks past the first point's: the scheduler reruns
    its tasks on the other worker; every point and seed is there once, with the local numbers."""
    from distributed import Client

    with dask_cluster(tmp_path) as cluster:
        out = tmp_path / "sweep"
        codes: list[int] = []
        sweep = threading.Thread(target=lambda: codes.append(main(_argv(root, out, 60, cluster.address))))
        sweep.start()
        try:
            with Client(cluster.address, timeout="30s") as client:
                victim = next(a for a, w in client.scheduler_info()["workers"].items() if w["name"] == "w0")
                running: tuple = ()

                def past_the_first_point_or_ended() -> bool:
                    nonlocal running
                    running = client.processing(workers=[victim]).get(victim, ())
                    return any(int(key.split("-")[-2]) >= 1 for key in running) or not sweep.is_alive()  # mid-task

                wait_until(past_the_first_point_or_ended, 120, "w0 to hold a task past the first point")
                written = [p for p in (out / "points").glob("*") if not p.name.startswith(".")]
                assert sweep.is_alive() and running and len(written) < 4, "the sweep ended before the kill"
                cluster.kill_worker(0)
        finally:
            sweep.join(timeout=180)
        assert not sweep.is_alive() and codes == [local_reference[0]]
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 16 and len({(r["point"], r["seed"]) for r in rows}) == 16
    assert _numbers(rows) == _numbers(local_reference[1])
    assert re.search(r"Remove worker .* name: w0", (tmp_path / "scheduler.log").read_text())  # it did go
