"""The sweep, walker and API parts of tests/test_fuzz.py: the property checks and the tampering of sweep folders.

Every check here is the property of docs/errors.md: exit 0, 1 or 2 (or a FelError from the API), no traceback,
nothing written on exit 2, a whole sweep folder on 0 or 1, no file of the user's touched; and the exit code the
case was classified with (:func:`check_sweep`'s ``expect``; a tampered folder's by :func:`tamper_expect`)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
from pathlib import Path

from fel.cli import main
from fel.experiment.result import PASSING
from fel.runs.results import MARKER
from fel.sweeps.folder import SWEEP_MARKER
from fel.sweeps.report import read_csv
from tests.support.fuzz_inputs import Expect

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


def check_sweep(work: Path, argv: list[str], out: Path, mine: dict[str, bytes], expect: Expect) -> int:
    """Run ``fel sweep`` (argv after ``sweep``) in-process and check the property and ``expect``: invalid
    (``expect.names``), exit 2 with a message naming one of them; valid, 0 if every seed of every point in sweep.csv
    is ``ok`` or ``still learning``, else 1. ``mine``: the user's files under ``work`` (relative path: content),
    which must stay as they are whatever the exit code."""
    before = tree(work)
    code, err = run_quiet(["sweep", *argv, *FAST, "--out", str(out)])
    assert "Traceback" not in err and "internal error" not in err, err
    if expect.names:
        assert code == 2, f"expected exit 2 naming {expect.names} ({expect.why}), got {code}: {err}"
        assert any(name in err for name in expect.names), f"the message names none of {expect.names}: {err}"
    else:
        assert code in (0, 1), f"valid ({expect.why}) but exit {code}: {err}"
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
    statuses = [r["status"] for r in rows]
    assert code == (0 if all(s in PASSING for s in statuses) else 1), f"exit {code} for {statuses}: {err}"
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


def tamper(out: Path, work: Path, kind: str, fraction: float, mine: dict[str, bytes], name: str = "kd=3") -> None:
    """One change to the finished sweep folder ``out`` (points kd=3 and kd=4); a change of one point's folder to
    the point ``name`` (``copied-summary``: the other point's summary.json copied into it). A file that the change
    makes the user's goes into ``mine``; a sweep folder behind a symbolic link is the user's as a whole (see
    :func:`users_files`)."""
    point = out / "points" / name
    other = out / "points" / ("kd=4" if name == "kd=3" else "kd=3")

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

# What each change of the sweep folder does to a rerun (fel/sweeps/folder.py check_destination, SweepFolder, check_out
# and point_problem; the checks in that order). A point's folder becomes: gone (run again), not a run folder fel
# wrote (no marker, a link, a file: refused with or without --overwrite), or a run folder that is not this point's
# whole one (refused on resuming, replaced by --overwrite). sweep.csv is rewritten from the points, the user's files
# and folders in the sweep folder are left alone, and fel's own leftovers (a stale lock, a killed point's staging
# folder and lock) are taken over or removed: those resume.
SWEEP_JSON = {"truncate-sweep-json", "garble-sweep-json", "list-sweep-json", "null-sweep-json", "no-sweep-json"}
POINT_GONE = {"no-point"}
POINT_FOREIGN = {"no-point-marker", "point-is-a-symlink", "point-is-a-file"}
POINT_DAMAGED = {"truncate-summary", "list-summary", "retyped-summary", "copied-summary", "no-rollouts",
                 "truncate-rollouts", "no-config"}
POINT_TAMPERS = POINT_GONE | POINT_FOREIGN | POINT_DAMAGED
COMMANDS = {"same": (["--grid", "joints.elbow.kd=3,4"], ["kd=3", "kd=4"]),
            "overwrite": (["--grid", "joints.elbow.kd=3,4", "--overwrite"], ["kd=3", "kd=4"]),
            "other-grid": (["--grid", "joints.elbow.kd=3,2"], ["kd=3", "kd=2"]),
            "other-seeds": (["--grid", "joints.elbow.kd=3,4", "--batch", "3"], ["kd=3", "kd=4"])}


def point_targets(kinds: list[str]) -> list[tuple[str, str]]:
    """``(kind, point)`` in the order applied: the first change of a point's folder to kd=3, the second to kd=4."""
    names = iter(["kd=3", "kd=4"])
    return [(kind, next(names) if kind in POINT_TAMPERS else "kd=3") for kind in kinds]


def point_state(targets: list[tuple[str, str]], name: str) -> str:
    """What the changes make of point ``name``'s folder: "whole", "gone", "foreign" or "damaged". A summary.json
    copied from the other point when that one has none (gone, a file, a link to a folder without one) is not
    copied: the point stays whole."""
    kind = next((k for k, n in targets if n == name and k in POINT_TAMPERS), None)
    if kind is None:
        return "whole"
    if kind == "copied-summary" and any(k in POINT_GONE | {"point-is-a-file", "point-is-a-symlink"}
                                        for k, n in targets if n != name):
        return "whole"
    return "gone" if kind in POINT_GONE else "foreign" if kind in POINT_FOREIGN else "damaged"


def tamper_expect(kinds: list[str], command: str, out: Path) -> Expect:
    """What ``fel sweep`` with ``command`` (COMMANDS) must do with the finished sweep folder ``out`` changed by
    ``kinds`` in that order: exit 2 naming the folder or file the first failing check finds, or resume (or, with
    --overwrite, run again) and exit as the statuses say."""
    def refused(name: str, why: str) -> Expect:
        return Expect(names=(name,), why=f"{why}: {kinds}, {command}")

    locks = [k for k in kinds if k in ("stale-lock", "live-lock")]
    if "sweep-is-a-symlink" in kinds:
        return refused(f"output path {out} is a symbolic link", "a link at --out")
    if "no-sweep-marker" in kinds:  # "looks like a sweep folder from before fel marked ..."
        return refused(f"output folder {out} ", "an unmarked folder at --out")
    if locks and locks[-1] == "live-lock":
        return refused(f"is writing {out};", "a live lock")
    if command != "overwrite" and SWEEP_JSON & set(kinds):
        return refused(f"{out / 'sweep.json'} is", "an unreadable sweep.json")
    if command in ("other-grid", "other-seeds"):
        return refused(f"{out} holds a different sweep", "another sweep")
    targets = point_targets(kinds)
    for name in COMMANDS[command][1]:
        state = point_state(targets, name)
        if state == "foreign" and command == "overwrite":
            return refused(f"{out / 'points' / name} is not a run folder fel wrote", "a point fel did not write")
        if state in ("foreign", "damaged") and command != "overwrite":
            return refused(f"{out / 'points' / name} is not a complete run folder", f"a {state} point")
    return Expect(why=f"resumed: {kinds}, {command}")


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
