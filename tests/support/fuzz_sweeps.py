"""The sweep, walker and API parts of tests/test_fuzz.py: the property checks and the tampering of sweep folders.

Every check here is the property of docs/errors.md: exit 0, 1 or 2 (or a FelError from the API), no traceback,
nothing written on exit 2, a whole sweep folder on 0 or 1, no file of the user's touched."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
from pathlib import Path

from fel.cli import main
from fel.runs.results import MARKER
from fel.sweeps.folder import SWEEP_MARKER
from fel.sweeps.report import read_csv

FAST = ["--seeds", "1", "--cycles", "2", "--no-progress", "--no-viewer-html"]


def tree(folder: Path) -> dict[str, bytes | None]:
    """Every path under ``folder`` (symlinks not followed): a file's bytes, None for a folder or a link."""
    out: dict[str, bytes | None] = {}
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_symlink():
            out[rel] = f"-> {os.readlink(path)}".encode()
        elif path.is_file():
            out[rel] = path.read_bytes()
        else:
            out[rel] = None
    return out


def run_quiet(argv: list[str]) -> tuple[int, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(argv)
    return code, stderr.getvalue()


def check_sweep(work: Path, argv: list[str], out: Path, mine: dict[str, bytes]) -> int:
    """Run ``fel sweep`` (argv after ``sweep``) in-process and check the property; ``mine``: the user's files under
    ``work`` (relative path: content), which must stay as they are whatever the exit code."""
    before = tree(work)
    code, err = run_quiet(["sweep", *argv, *FAST, "--out", str(out)])
    assert code in (0, 1, 2), f"exit {code}: {err}"
    assert "Traceback" not in err and "internal error" not in err, err
    after = tree(work)
    for name, content in mine.items():
        assert after.get(name) == content, f"the user's {name} changed or vanished: {err}"
    if code == 2:  # nothing written; a stale lock (of a killed sweep, a dead pid) may have been taken over
        stale = {name for name in set(before) - set(after) if name.endswith(".fel-lock")
                 and before[name] == b"999999999"}
        assert after == {k: v for k, v in before.items() if k not in stale}, \
            f"exit 2 changed {sorted(set(after) ^ set(before))[:5]}: {err}"
        return code
    assert not out.is_symlink() and (out / SWEEP_MARKER).is_file() and (out / "sweep.json").is_file(), err
    spec = json.loads((out / "sweep.json").read_text())
    rows = read_csv(out / "sweep.csv")
    assert {r["point"] for r in rows} == set(spec["points"]), err
    for point in spec["points"]:
        folder = out / "points" / point
        assert {MARKER, "config.yaml", "summary.json", "rollouts.npz"} <= {p.name for p in folder.iterdir()}, point
    lock = out.parent / f".{out.name}.fel-lock"
    assert not lock.exists(), "the sweep's lock was left behind"
    new_beside = {p.split("/")[0] for p in set(after) - set(before)} - {str(out.relative_to(work)).split("/")[0]}
    assert not new_beside, f"left beside the sweep folder: {new_beside}"
    return code


# ----------------------------------------------------------------------------------------- tampering a sweep folder

def _truncate(path: Path, fraction: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


def tamper(out: Path, work: Path, kind: str, fraction: float, mine: dict[str, bytes]) -> None:
    """One change to the finished sweep folder ``out`` (points kd=3 and kd=4). A file that the change makes the
    user's goes into ``mine``; a sweep folder behind a symbolic link is the user's as a whole (see
    :func:`users_files`)."""
    point, other = out / "points" / "kd=3", out / "points" / "kd=4"

    def user_file(path: Path, content: bytes = b"the user's") -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content)
        mine[str(Path(os.path.realpath(path)).relative_to(os.path.realpath(work)))] = content  # through a link

    actions = {
        "truncate-sweep-json": lambda: _truncate(out / "sweep.json", fraction),
        "garble-sweep-json": lambda: (out / "sweep.json").write_bytes(b"\xff\xfe\x00[" * 3),
        "list-sweep-json": lambda: (out / "sweep.json").write_text("[]"),
        "null-sweep-json": lambda: (out / "sweep.json").write_text("null"),
        "no-sweep-json": lambda: (out / "sweep.json").unlink(),
        "truncate-summary": lambda: _truncate(point / "summary.json", fraction),
        "list-summary": lambda: (point / "summary.json").write_text("[]"),
        "retyped-summary": lambda: (point / "summary.json").write_text(
            (point / "summary.json").read_text().replace('"feedback_per_cycle"', '"feedback_per_cycle": 1, "x"')),
        "copied-summary": lambda: shutil.copy(other / "summary.json", point / "summary.json"),
        "no-rollouts": lambda: (point / "rollouts.npz").unlink(),
        "truncate-rollouts": lambda: _truncate(point / "rollouts.npz", fraction),
        "no-point-marker": lambda: (point / MARKER).unlink(),
        "no-config": lambda: (point / "config.yaml").unlink(),
        "no-point": lambda: shutil.rmtree(point),
        "no-sweep-marker": lambda: (out / SWEEP_MARKER).unlink(),
        "garble-csv": lambda: (out / "sweep.csv").write_bytes(b"\x00\x01"),
        "user-file-in-sweep": lambda: user_file(out / "notes.txt"),
        "user-folder-in-points": lambda: user_file(out / "points" / "photos" / "a.jpg"),
        "hidden-user-folder-in-points": lambda: user_file(out / "points" / ".thumbs" / "t.png"),
        "point-is-a-symlink": lambda: (shutil.rmtree(point), user_file(work / "elsewhere" / "x.txt"),
                                       point.symlink_to(work / "elsewhere")),
        "point-is-a-file": lambda: (shutil.rmtree(point), user_file(point)),
        "stale-lock": lambda: (out.parent / f".{out.name}.fel-lock").write_text("999999999"),
        "live-lock": lambda: (out.parent / f".{out.name}.fel-lock").write_text(str(os.getppid())),
        "stale-point-lock": lambda: (out / "points" / ".kd=3.fel-lock").write_text("999999999"),
        "stale-staging": lambda: (out / "points" / ".kd=3.abcd_123").mkdir() or
        (out / "points" / ".kd=3.abcd_123" / MARKER).write_text(""),
        "sweep-is-a-symlink": lambda: (out.rename(work / "real"), out.symlink_to(work / "real")),
    }
    actions[kind]()


def users_files(work: Path, mine: dict[str, bytes]) -> dict[str, bytes]:
    """``mine``, and every file of a sweep folder moved behind a symbolic link (``sweep-is-a-symlink``)."""
    real = work / "real"
    if real.is_dir():
        mine = {**mine, **{f"real/{k}": v for k, v in tree(real).items() if v is not None}}
    return mine


TAMPERS = ["truncate-sweep-json", "garble-sweep-json", "list-sweep-json", "null-sweep-json", "no-sweep-json",
           "truncate-summary", "list-summary", "retyped-summary", "copied-summary", "no-rollouts",
           "truncate-rollouts", "no-point-marker", "no-config", "no-point", "no-sweep-marker", "garble-csv",
           "user-file-in-sweep", "user-folder-in-points", "hidden-user-folder-in-points",
           "point-is-a-symlink", "point-is-a-file", "stale-lock", "live-lock", "stale-point-lock", "stale-staging",
           "sweep-is-a-symlink"]


@contextlib.contextmanager
def placeholder_figures():
    """The run folders' and sweep.png's figures as placeholder files: matplotlib takes most of a tiny sweep's time,
    and the figures are fuzzed by the `fel run` tests already (they are drawn from the same results)."""
    import pytest

    import fel.runs.output
    import fel.sweeps.report

    def figures(folder, result, config, experiment) -> None:
        for name in ("fig3_forward_trajectory.png", "fig4_feedback.png"):
            folder.file(name).write_bytes(b"placeholder")

    patch = pytest.MonkeyPatch()
    patch.setattr(fel.runs.output, "write_figures", figures)
    patch.setattr(fel.sweeps.report, "plot_points", lambda path, curves, label: path.write_bytes(b"placeholder"))
    try:
        yield
    finally:
        patch.undo()
