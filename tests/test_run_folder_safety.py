"""Run folders are the only thing fel replaces, and the output is checked and reserved before anything is simulated
(docs/errors.md): --overwrite never deletes a user's folder, a file, a symlink or the working directory; two runs
never share a folder; a failed or interrupted run leaves nothing behind; a run whose every seed diverges is recorded.
"""

from __future__ import annotations

import json
import os

import pytest

from fel.cli import main
from fel.runs.results import MARKER

FAST = ["--seeds", "1", "--cycles", "2", "--jobs", "1", "--no-progress", "--no-viewer-html"]


@pytest.fixture
def arm(root):
    return str(root / "configs" / "arm.yaml")


def run(arm, *extra):
    return main(["run", arm, *FAST, *extra])


def listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_every_run_folder_is_marked_and_only_marked_folders_are_replaced(arm, tmp_path, capsys):
    out = tmp_path / "run"
    assert run(arm, "--out", str(out)) == 0
    assert (out / MARKER).is_file()
    assert run(arm, "--out", str(out)) == 2
    assert "--overwrite" in capsys.readouterr().err  # a run folder: --overwrite is the way
    assert run(arm, "--out", str(out), "--overwrite") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_overwrite_refuses_a_folder_of_user_files(arm, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    for extra in ((), ("--overwrite",)):
        assert run(arm, "--out", str(mine), *extra) == 2
        err = capsys.readouterr().err
        assert "not a fel run folder" in err and "--overwrite" not in err.split("not a fel run folder")[1]
    assert (mine / "thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


def test_overwrite_of_the_working_directory_is_refused(arm, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("keep")
    assert run(arm, "--out", ".", "--overwrite") == 2
    assert "working directory" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_file_a_symlink_and_a_dangling_symlink_are_refused_before_simulating(arm, tmp_path, capsys, monkeypatch):
    import fel.runs.runner

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated before the output was checked")

    monkeypatch.setattr(fel.runs.runner, "run_seeds", no_simulation)
    (tmp_path / "file").write_text("x")
    (tmp_path / "target").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "target")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    before = listing(tmp_path)
    for name in ("file", "link", "dangling"):
        for extra in ((), ("--overwrite",)):
            assert run(arm, "--out", str(tmp_path / name), *extra) == 2, name
            assert "Traceback" not in capsys.readouterr().err
    assert listing(tmp_path) == before


def test_a_folder_another_run_is_writing_is_refused(arm, tmp_path, capsys):
    lock = tmp_path / ".run.fel-lock"
    lock.write_text(str(os.getppid()))  # a live process holds it
    assert run(arm, "--out", str(tmp_path / "run")) == 2
    assert "another fel run" in capsys.readouterr().err
    lock.write_text("999999999")  # a dead one (killed with SIGKILL): its lock is stale and taken over,
    staging = tmp_path / ".run.abcd_123"  # and the staging folder it left is removed
    staging.mkdir()
    (staging / MARKER).write_text("")
    look_alike = tmp_path / ".run.not-ours"  # but nothing that fel did not name and mark
    look_alike.mkdir()
    assert run(arm, "--out", str(tmp_path / "run")) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run.not-ours", "run"]


def test_default_names_started_in_the_same_second_get_their_own_folders(arm, tmp_path, monkeypatch):
    import datetime

    class Frozen(datetime.datetime):
        @classmethod
        def now(cls, tz=None):
            return datetime.datetime(2026, 1, 2, 3, 4, 5)

    monkeypatch.setattr(datetime, "datetime", Frozen)
    monkeypatch.chdir(tmp_path)
    assert run(arm) == 0 and run(arm) == 0
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["arm-20260102-030405", "arm-20260102-030405-2"]


def test_a_failed_run_removes_the_parent_folders_it_created(arm, tmp_path, monkeypatch):
    import fel.runs.runner

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(fel.runs.runner, "run_seeds", boom)
    assert run(arm, "--out", str(tmp_path / "a" / "b" / "run")) == 130
    assert list(tmp_path.iterdir()) == []


def test_a_failed_viewer_leaves_no_partial_file_in_the_run_folder(arm, tmp_path, monkeypatch):
    from pathlib import Path

    write_text = Path.write_text

    def full_disk(self, text, *args, **kwargs):
        if not self.name.endswith(".partial"):
            return write_text(self, text, *args, **kwargs)
        write_text(self, text[:10])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full_disk)
    assert main(["run", arm, *FAST[:-1], "--out", str(tmp_path / "run")]) == 0
    assert not [p for p in (tmp_path / "run").iterdir() if p.name.endswith(".partial")]


def test_every_seed_diverging_in_its_first_cycle_is_recorded_and_stops_the_run(arm, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", arm, "--seeds", "2", "--cycles", "5", "--jobs", "1", "--no-progress", "--out", str(out),
                 "--set", "joints.shoulder.init.imitate.sine.amplitude=1e200"])
    assert code == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["diverged"] == [True, True] and summary["cycles_simulated"] == 1
    assert summary["control_steps"] == 2 * 100  # one cycle each, not five
    assert "the run stopped there" in capsys.readouterr().err


@pytest.mark.parametrize("override", ["primitive.alpha_z=1e300", "joints.shoulder.init.imitate.sine.amplitude=1e307"])
def test_a_non_finite_primitive_is_that_seeds_divergence(arm, tmp_path, override):
    """(``primitive.width=1e300`` was a case here: since the von Mises basis shifts an underflowing row's exponents
    its kernels stay finite at any width, tests/test_primitive.py.)"""
    for rule in ("gauss_newton", "normalized"):
        out = tmp_path / rule
        assert main(["run", arm, *FAST, "--out", str(out), "--set", override,
                     "--set", f"learning.step.rule={rule}"]) == 1
        assert json.loads((out / "summary.json").read_text())["diverged"] == [True]


@pytest.mark.parametrize("override", ["primitive.period=1e6", "control.rate_hz=1e8", "primitive.n_basis=100000000",
                                      "run.cycles=10000000000"])
def test_a_run_too_big_for_memory_is_refused_with_the_figure(arm, tmp_path, capsys, override):
    assert main(["run", arm, "--seeds", "1", "--out", str(tmp_path / "run"), "--set", override]) == 2
    err = capsys.readouterr().err
    assert "GiB of memory, more than the limit" in err
    assert list(tmp_path.iterdir()) == []


def test_an_unmarked_folder_of_run_files_is_not_replaced(arm, tmp_path, capsys):
    old = tmp_path / "old"
    assert run(arm, "--out", str(old)) == 0
    (old / MARKER).unlink()  # as written before run folders were marked, or the user's own look-alike
    assert run(arm, "--out", str(old), "--overwrite") == 2
    err = capsys.readouterr().err
    assert "before fel marked" in err and "--overwrite" not in err
    assert not (old / MARKER).exists()
