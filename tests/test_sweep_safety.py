"""`fel sweep` keeps the promises of `fel run` (docs/errors.md, Sweep folders): --overwrite deletes only what fel
wrote, a point counts as done only when whole and its own, overlapping grid keys are refused, waits are bounded,
damaged files fel reads back are refused without a traceback, and the exit codes and closing sentence are true.

The sweeps here run on an in-process Dask cluster (tests/support/sweeps.py) and write placeholder figures
(tests/support/fuzz_sweeps.py; matplotlib took most of their time); test_sweep.py and test_sweep_cluster.py run the
real worker processes and schedulers, test_sweep.py the real figures."""

from __future__ import annotations

import json
import os
import shutil
import socket
import threading

import pytest

from fel.cli import main
from fel.runs.results import MARKER
from fel.sweeps.folder import SWEEP_MARKER
from fel.sweeps.report import read_csv
from tests.support.fuzz_sweeps import placeholder_figures
from tests.support.sweeps import in_process_client, use_client
from tests.support.waiting import promised_within

KD = ["--grid", "joints.elbow.kd=8,10"]
FAST = ["--seeds", "1", "--cycles", "2", "--no-progress", "--no-viewer-html"]
POINTS = ["kd=10", "kd=8"]


@pytest.fixture(scope="module", autouse=True)
def _placeholder_figures():
    with placeholder_figures():
        yield


@pytest.fixture(scope="module")
def client():
    with in_process_client() as dask_client:
        yield dask_client


@pytest.fixture
def sweep(root, client, monkeypatch):
    """``sweep(out, *extra)``: ``fel sweep configs/arm.yaml --grid joints.elbow.kd=8,10`` (1 seed, 2 cycles)."""
    use_client(monkeypatch, client)

    def run(out, *extra, grid=KD):
        return main(["sweep", str(root / "configs" / "arm.yaml"), *grid, *FAST, "--out", str(out), *extra])

    return run


@pytest.fixture(scope="module")
def done_sweep(tmp_path_factory, client):
    """A finished 2-point sweep folder, copied by each test that tampers with it."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    out = tmp_path_factory.mktemp("done") / "sweep"
    mp = pytest.MonkeyPatch()
    use_client(mp, client)
    try:
        assert main(["sweep", str(root / "configs" / "arm.yaml"), *KD, *FAST, "--out", str(out)]) == 0
    finally:
        mp.undo()
    return out


def copy_of(done_sweep, tmp_path):
    out = tmp_path / "sweep"
    shutil.copytree(done_sweep, out, symlinks=True)
    return out


def listing(folder):
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


# ---------------------------------------------------------------------------------------------- 1. nothing of yours

def test_sweep_overwrite_refuses_a_folder_fel_did_not_mark(sweep, tmp_path, capsys, monkeypatch):
    """The issue's reproducer: `proj/points/photos/a.jpg` survives `--overwrite`, and the refusal does not suggest
    --overwrite."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "proj" / "points" / "photos").mkdir(parents=True)
    (tmp_path / "proj" / "points" / "photos" / "a.jpg").write_text("x")
    before = listing(tmp_path)
    for extra in ((), ("--overwrite",)):
        assert sweep("proj", *extra) == 2
        err = capsys.readouterr().err
        assert "not a fel sweep folder" in err and "--overwrite" not in err and "Traceback" not in err
    assert listing(tmp_path) == before


def test_sweep_overwrite_refuses_a_symlink_a_file_and_the_working_directory(sweep, done_sweep, tmp_path, capsys,
                                                                             monkeypatch):
    out = copy_of(done_sweep, tmp_path)
    (tmp_path / "link").symlink_to(out)
    (tmp_path / "file").write_text("x")
    monkeypatch.chdir(out)
    before = listing(tmp_path)
    for target in (tmp_path / "link", tmp_path / "file", out, tmp_path):
        assert sweep(target, "--overwrite") == 2, target
        assert "Traceback" not in capsys.readouterr().err
    assert listing(tmp_path) == before


def test_sweep_overwrite_removes_only_what_fel_wrote(sweep, done_sweep, tmp_path):
    out = copy_of(done_sweep, tmp_path)
    (out / "notes.txt").write_text("mine")
    (out / "points" / ".photos").mkdir()
    (out / "points" / ".photos" / "a.jpg").write_text("x")
    (out / "points" / "old-point").mkdir()  # fel's? no marker: not fel's
    (out / "points" / "old-point" / "summary.json").write_text("{}")
    stale = out / "points" / ".kd=6.abcd_123"  # a staging folder fel named and marked, left by a killed sweep
    stale.mkdir()
    (stale / MARKER).write_text("")
    (out / "points" / "kd=8" / "from-the-old-sweep").write_text("")  # inside fel's run folder: replaced with it
    assert sweep(out, "--overwrite") == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "points" / ".photos" / "a.jpg").read_text() == "x"
    assert (out / "points" / "old-point" / "summary.json").read_text() == "{}"
    assert not stale.exists()
    assert not (out / "points" / "kd=8" / "from-the-old-sweep").exists()  # the point's run folder was rewritten
    assert (out / "points" / "kd=8" / "summary.json").is_file()
    assert (out / SWEEP_MARKER).is_file()


def test_resuming_removes_only_fels_staging_folders(sweep, done_sweep, tmp_path):
    out = copy_of(done_sweep, tmp_path)
    shutil.rmtree(out / "points" / "kd=8")  # as if killed while kd=8 was in flight:
    staging = out / "points" / ".kd=8.x1y2z3_4"
    staging.mkdir()
    (staging / MARKER).write_text("")
    (out / "points" / ".kd=8.fel-lock").write_text("999999999")  # a dead pid
    (out / "points" / ".thumbnails").mkdir()  # the user's hidden folder
    (out / "points" / ".thumbnails" / "t.png").write_text("x")
    assert sweep(out) == 0
    assert not staging.exists() and (out / "points" / ".thumbnails" / "t.png").read_text() == "x"
    assert sorted(p.name for p in (out / "points").iterdir()) == [".thumbnails", *POINTS]


# -------------------------------------------------------------------------------------- 2. not silently wrong

@pytest.mark.parametrize("grid, fragment", [
    (["--grid", "joints.elbow={kp: 40, kd: 4},{kp: 50, kd: 5}", "--grid", "joints.elbow.kd=8,10"], "overlap"),
    (["--grid", "joints.elbow.kd=8,10", "--grid", "joints..elbow.kd=6"], "overlap"),
])
def test_overlapping_grid_keys_are_refused(sweep, tmp_path, capsys, grid, fragment):
    assert sweep(tmp_path / "s", grid=grid) == 2
    assert fragment in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_set_key_inside_a_grid_key_is_refused(sweep, tmp_path, capsys):
    assert sweep(tmp_path / "s", "--set", "joints.elbow.kd=3") == 2
    assert "would do nothing" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def _retyped_summary(path):
    """A summary.json of this point whose feedback per cycle is a number: resuming would not report it."""
    summary = json.loads(path.read_text())
    path.write_text(json.dumps({**summary, "feedback_per_cycle": 1}))


def _copied_summary(out):
    shutil.copy(out / "points" / "kd=10" / "summary.json", out / "points" / "kd=8" / "summary.json")


@pytest.mark.parametrize("tamper, fragment", [
    (lambda out: (out / "points" / "kd=8" / "rollouts.npz").unlink(), "rollouts.npz is missing"),
    (lambda out: (out / "points" / "kd=8" / "rollouts.npz").write_bytes(b"PK\x03\x04 cut"),
     "rollouts.npz is not whole"),
    (_copied_summary, "not this point's"),
    (lambda out: (out / "points" / "kd=8" / MARKER).unlink(), "no .fel-run marker"),
    (lambda out: (out / "points" / "kd=8" / "summary.json").write_text('{"sweep": '), "not JSON"),
    (lambda out: (out / "points" / "kd=8" / "summary.json").write_text("[]"), "not this point's"),
    (lambda out: _retyped_summary(out / "points" / "kd=8" / "summary.json"), "not one fel wrote (TypeError"),
])
def test_a_point_is_done_only_when_whole_and_its_own(sweep, done_sweep, tmp_path, capsys, tamper, fragment):
    out = copy_of(done_sweep, tmp_path)
    tamper(out)
    before = listing(tmp_path)
    assert sweep(out) == 2
    err = capsys.readouterr().err
    assert "kd=8 is not a complete run folder" in err and fragment in err and "Traceback" not in err
    assert listing(tmp_path) == before


# ---------------------------------------------------------------------------------------------- 3. bounded

def _server(banner: bytes | None):
    """A TCP server on 127.0.0.1 that accepts and then says nothing (``banner`` None) or sends ``banner``."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    held = []

    def serve():
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            held.append(conn)
            if banner:
                conn.sendall(banner)

    threading.Thread(target=serve, daemon=True).start()
    return server, f"tcp://127.0.0.1:{server.getsockname()[1]}"


@pytest.mark.parametrize("banner, fragment", [(None, "no answer from"),
                                              (b"SSH-2.0-OpenSSH_8.9\r\n" * 4, "did not answer as a Dask scheduler")])
def test_a_silent_or_foreign_scheduler_is_refused_within_the_timeout(sweep, tmp_path, capsys, monkeypatch, banner,
                                                                     fragment):
    monkeypatch.setattr("fel.sweeps.cluster.CONNECT_TIMEOUT", "1s")
    server, address = _server(banner)
    try:
        with promised_within(20, "refused within the 1 s connection timeout"):  # the behaviour named: kept
            assert sweep(tmp_path / "s", "--scheduler", address) == 2
    finally:
        server.close()
    err = capsys.readouterr().err
    assert fragment in err and address in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_a_scheduler_without_workers_is_refused(sweep, tmp_path, capsys, monkeypatch):
    from distributed import LocalCluster

    monkeypatch.setattr("fel.sweeps.cluster.WORKER_TIMEOUT", "1s")
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as cluster:
        assert sweep(tmp_path / "s", "--scheduler", cluster.scheduler_address) == 2
    err = capsys.readouterr().err
    assert "has no worker" in err and "dask worker" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("grid", [["--grid", "joints.elbow.kd=" + ",".join(str(8 + i) for i in range(1000)),
                                   "--grid", "joints.shoulder.kd=" + ",".join(str(8 + i) for i in range(1000))],
                                  ["--grid", f"joints.elbow.kd={','.join(str(i) for i in range(2000))}",
                                   "--grid", f"joints.shoulder.kd={','.join(str(i) for i in range(2000))}",
                                   "--grid", f"joints.elbow.kp={','.join(str(i) for i in range(175))}"]])
def test_a_huge_grid_is_refused_before_any_point_is_made(sweep, tmp_path, capsys, monkeypatch, grid):
    """Counted, not listed: the grid's product is never formed (1e6 and 7e8 points), and nothing is written."""
    import types

    import fel.sweeps.sweep

    def product(*lists):
        raise AssertionError(f"the points of a grid of {' x '.join(str(len(v)) for v in lists)} were listed")

    monkeypatch.setattr(fel.sweeps.sweep, "itertools", types.SimpleNamespace(product=product))
    assert sweep(tmp_path / "s", grid=grid) == 2
    err = capsys.readouterr().err
    assert "more than the 10,000 a sweep runs" in err and "were listed" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_too_big_for_memory_is_refused_with_the_figure(sweep, tmp_path, capsys):
    assert sweep(tmp_path / "s", "--set", "control.rate_hz=1e8") == 2
    assert "GiB of memory, more than the limit" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------- 4. one at a time

def test_a_sweep_folder_another_sweep_is_writing_is_refused(sweep, done_sweep, tmp_path, capsys):
    out = copy_of(done_sweep, tmp_path)
    lock = tmp_path / ".sweep.fel-lock"
    lock.write_text(str(os.getppid()))  # a live process holds it
    before = listing(tmp_path)
    assert sweep(out, "--overwrite") == 2
    assert "another fel process" in capsys.readouterr().err
    assert listing(tmp_path) == before
    lock.write_text("999999999")  # a killed one: taken over
    assert sweep(out) == 0
    assert not lock.exists()


# ---------------------------------------------------------------------------------------------- 5. no traceback

@pytest.mark.parametrize("content", [b'{"config_file": ', b"\xff\xfe not utf-8", b"[]", b"null"])
def test_a_damaged_sweep_json_is_refused_without_traceback(sweep, done_sweep, tmp_path, capsys, content):
    out = copy_of(done_sweep, tmp_path)
    (out / "sweep.json").write_bytes(content)
    before = listing(tmp_path)
    assert sweep(out) == 2
    err = capsys.readouterr().err
    assert "sweep.json" in err and "--overwrite" in err and "Traceback" not in err
    assert listing(tmp_path) == before
    assert sweep(out, "--overwrite") == 0  # the folder is marked: fel's to replace


def test_a_scheduler_lost_mid_sweep_keeps_the_finished_points(sweep, tmp_path, capsys, monkeypatch):
    """The first point is written; then the scheduler goes (FutureCancelledError, as when it is killed): exit 1, the
    message says where the finished point is, and the same command again runs only the rest."""
    from distributed.client import Future, FutureCancelledError

    real = Future.result
    calls = []

    def lost_after_one(self, *args, **kwargs):
        calls.append(1)
        if len(calls) > 1:
            raise FutureCancelledError(self.key, "scheduler-connection-lost")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Future, "result", lost_after_one)
    out = tmp_path / "s"
    assert sweep(out, "--batch", "1") == 1
    err = capsys.readouterr().err
    assert "lost the Dask scheduler" in err and f"the finished points are in {out}" in err and "Traceback" not in err
    assert [r["point"] for r in read_csv(out / "sweep.csv")] == ["kd=8"]
    monkeypatch.setattr(Future, "result", real)
    assert sweep(out, "--batch", "1") == 0
    assert "(1 done before, 1 to run)" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------ 6. true exit codes

def test_a_full_disk_after_a_point_exits_1_and_says_where_the_points_are(sweep, tmp_path, capsys, monkeypatch):
    import fel.runs.output

    real = fel.runs.output.write_run_folder
    written = []

    def full_after_one(*args, **kwargs):
        if written:
            raise OSError(28, "No space left on device")
        written.append(real(*args, **kwargs))
        return written[-1]

    monkeypatch.setattr(fel.runs.output, "write_run_folder", full_after_one)
    out = tmp_path / "s"
    assert sweep(out) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "nothing written" not in err and f"points are in {out}" in err
    assert [r["point"] for r in read_csv(out / "sweep.csv")] == ["kd=8"]


def test_a_full_disk_before_any_point_exits_2_and_leaves_nothing(sweep, tmp_path, capsys, monkeypatch):
    import fel.runs.output

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(fel.runs.output, "write_run_folder", full)
    assert sweep(tmp_path / "a" / "s") == 2
    assert "nothing written" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_seeds_that_are_not_ok_make_the_sweep_exit_1_with_a_status_column(root, sweep, tmp_path, capsys):
    """The arm with the elbow's URDF range narrowed to [-1, 1]: at baseline 1.2 the forward trajectory leaves it
    ("drifting", as in test_status.py), at 0.0 it does not."""
    import yaml

    urdf = (root / "robots" / "two_link_arm.urdf").read_text()
    elbow = '<limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>\n  </joint>\n  <joint name="tip_joint"'
    (tmp_path / "robot.urdf").write_text(urdf.replace(elbow, elbow.replace('lower="-6.2832" upper="6.2832"',
                                                                           'lower="-1" upper="1"')))
    data = yaml.safe_load((root / "configs" / "arm.yaml").read_text())
    data["robot"]["urdf"] = "robot.urdf"
    data["joints"]["elbow"]["init"] = {"random": {"std": 0.3, "baseline": 1.2}}
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "s"
    code = main(["sweep", str(tmp_path / "config.yaml"), "--grid", "joints.elbow.init.random.baseline=0.0,1.2",
                 *FAST, "--out", str(out)])
    assert code == 1
    assert "error: seeds are drifting at points ['baseline=1.2']" in capsys.readouterr().err
    rows = {r["point"]: r["status"] for r in read_csv(out / "sweep.csv")}
    assert rows == {"baseline=0.0": "still learning", "baseline=1.2": "drifting"}  # a short run: not converged
    summary = json.loads((out / "points" / "baseline=1.2" / "summary.json").read_text())
    assert summary["status"] == ["drifting"]
