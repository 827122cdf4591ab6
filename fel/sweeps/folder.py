"""The sweep folder ``DIR``: marked, locked, checked before anything runs, and read back only through guards.

- **Marked.** Every sweep folder holds the marker file ``.fel-sweep``. ``--overwrite`` replaces only a marked folder,
  and in it only what fel wrote (sweep.json, sweep.csv, sweep.png, the run folders under ``points/`` and the staging
  folders fel named and marked there, the points' shared viewer files in ``viewer-assets/``); anything else at
  ``--out`` is refused, with or without ``--overwrite``.
- **Locked.** ``.DIR.fel-lock`` beside the folder holds the pid of the sweep writing it: a second sweep (or run) into
  ``DIR`` is refused while the first is alive; a lock left by a killed sweep is taken over.
- **Resumed point by point.** A point counts as done only if its folder is a marked run folder with its config,
  ``summary.json`` and a whole ``rollouts.npz``, written for this point of this sweep (its name, seeds, cycles and the
  hash of its resolved config in ``summary.json``).
- **Nothing written on a refusal.** A sweep that stops before its first point is written removes the folder (and
  the parents) it created.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import re
import shutil
import zipfile
from pathlib import Path
from typing import Any

from fel import __version__
from fel.config.core import ExperimentConfig
from fel.errors import FelError
from fel.runs.results import MARKER, alive, check_output_path, is_run_folder, lock_owner
from fel.sweeps.report import read_point

log = logging.getLogger(__name__)

SWEEP_MARKER = ".fel-sweep"
SWEEP_FILES = ("sweep.json", "sweep.csv", "sweep.png", ".sweep.csv.partial")
_STAGING = re.compile(r"\.(.+)\.(old\.)?[a-z0-9_]{8}")  # fel.runs.results.RunFolder's staging names
_LOCK = re.compile(r"\.(.+)\.fel-lock")
VIEWER_ASSETS = "viewer-assets"  # the points' viewer.html share meshcat's library and the meshes here
_ASSET = re.compile(r"[0-9a-f]{24}\.js|\.[0-9a-f]{24}\.js\.[0-9]+\.partial")  # fel.viewer.shared_assets' files


def config_hash(config: ExperimentConfig) -> str:
    """A point's resolved config, hashed: an edit of the config file (or another config object) is another sweep."""
    return hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True).encode()).hexdigest()


def read_json(path: Path, what: str, fix: str) -> Any:
    """``path`` parsed as JSON; a file that cannot be read or parsed is a FelError naming it and ``fix``."""
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        problem = exc.strerror or str(exc)
    except UnicodeDecodeError as exc:
        problem = f"not UTF-8 (byte {exc.start})"
    except (ValueError, RecursionError) as exc:
        problem = f"not JSON ({str(exc)[:80]})"
    raise FelError(f"{path} is not a readable {what}: {problem}; {fix}")


def is_sweep_folder(path: Path) -> bool:
    """Whether ``path`` is a folder that fel wrote as a sweep: a real folder holding the marker file."""
    return not path.is_symlink() and path.is_dir() and (path / SWEEP_MARKER).is_file()


def check_destination(out: Path) -> None:
    """Refuse (FelError) an ``--out`` that is not a new path, an empty folder or a fel sweep folder."""
    if not check_output_path(out, "sweep folder", FelError):
        return
    if is_sweep_folder(out) or not any(out.iterdir()):
        return
    if (out / "sweep.json").is_file():
        raise FelError(f"output folder {out} looks like a sweep folder from before fel marked its sweep folders (no "
                       f"{SWEEP_MARKER} file), so fel will not write into it: delete it yourself if it is no longer "
                       "needed, or choose another --out")
    raise FelError(f"output folder {out} exists and is not a fel sweep folder (no {SWEEP_MARKER} marker); fel writes "
                   "only into folders it made, so it leaves this one alone: choose another --out")


class SweepFolder:
    """``out`` reserved for one sweep: its parents made, its lock taken (refused, FelError, while another live fel
    process holds it). :meth:`release` gives the lock back; :meth:`undo` also removes what this sweep made if no
    point is in the folder."""

    def __init__(self, out: Path):
        self.out = out
        self.existed = out.exists()
        self.was_sweep = is_sweep_folder(out)
        self.prepared = False  # set once this sweep has written into the folder
        self.created: list[Path] = []
        parent = out.parent
        while not parent.exists():
            self.created.append(parent)
            parent = parent.parent
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self._remove_parents()
            raise FelError(f"cannot make the sweep folder {out}: {exc.strerror or exc}; choose another --out") from None
        self.lock = out.parent / f".{out.name}.fel-lock"
        self._take_lock()

    def _take_lock(self) -> None:
        for _ in range(2):
            try:
                fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                owner = lock_owner(self.lock)
                if alive(owner):
                    self._remove_parents()
                    raise FelError(f"another fel process (pid {owner}) is writing {self.out}; wait for it to end "
                                   "or choose another --out") from None
                self.lock.unlink(missing_ok=True)  # stale: its sweep was killed
                continue
            except OSError as exc:
                self._remove_parents()
                raise FelError(f"cannot lock {self.out} ({self.lock}): {exc.strerror or exc}; choose another --out") \
                    from None
            with os.fdopen(fd, "w") as stream:
                stream.write(str(os.getpid()))
            return
        self._remove_parents()
        raise FelError(f"cannot lock {self.out}: {self.lock} keeps reappearing; choose another --out")

    def _remove_parents(self) -> None:
        for parent in self.created:
            try:
                parent.rmdir()
            except OSError:
                break

    def release(self) -> None:
        if lock_owner(self.lock) == os.getpid():
            self.lock.unlink(missing_ok=True)

    def has_points(self) -> bool:
        points = self.out / "points"
        return points.is_dir() and any(is_run_folder(p) for p in points.iterdir() if not p.name.startswith("."))

    def undo(self) -> None:
        """Remove what this sweep wrote into a folder that was not a sweep folder, if no point is in it: nothing
        written, as before it started."""
        self.release()
        if not self.prepared or self.was_sweep or self.has_points() or not is_sweep_folder(self.out):
            if not self.out.exists():
                self._remove_parents()
            return
        points = self.out / "points"
        if points.is_dir() and not any(points.iterdir()):
            points.rmdir()
        for name in (*SWEEP_FILES, SWEEP_MARKER):
            (self.out / name).unlink(missing_ok=True)
        remove_viewer_assets(self.out)
        if not self.existed:
            try:
                self.out.rmdir()
            except OSError:
                return
        self._remove_parents()

    def prepare(self, spec: dict[str, Any], overwrite: bool) -> None:
        """The folder ready to write points into: marked, sweep.json written; with ``overwrite`` an earlier sweep's
        files removed (only what fel wrote); fel's staging folders left by a killed sweep removed."""
        out = self.out
        points = out / "points"
        self.prepared = True
        if overwrite and is_sweep_folder(out):
            for name in SWEEP_FILES:
                (out / name).unlink(missing_ok=True)
            remove_viewer_assets(out)
            for entry in points.iterdir() if points.is_dir() else ():
                if not entry.name.startswith(".") and is_run_folder(entry):
                    shutil.rmtree(entry)
        points.mkdir(parents=True, exist_ok=True)
        (out / SWEEP_MARKER).write_text("a sweep folder written by fel; fel sweep --overwrite may replace it\n")
        remove_stale_staging(points)
        (out / "sweep.json").write_text(json.dumps({**spec, "fel_version": __version__}, indent=1))


def remove_viewer_assets(out: Path) -> None:
    """The shared viewer files of the sweep folder ``out`` (only the files fel names so; the folder if then empty)."""
    assets = out / VIEWER_ASSETS
    if assets.is_symlink() or not assets.is_dir():
        return
    for entry in assets.iterdir():
        if _ASSET.fullmatch(entry.name) and entry.is_file() and not entry.is_symlink():
            entry.unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        assets.rmdir()


def remove_stale_staging(points: Path) -> None:
    """The staging folders of points in flight when a sweep was killed: hidden folders named as
    :class:`fel.runs.results.RunFolder` names them, holding its marker, whose lock is not held by a live process; and
    the stale locks. Nothing else in ``points/`` is touched."""
    for entry in list(points.iterdir()):
        lock = _LOCK.fullmatch(entry.name)
        if lock and entry.is_file() and not entry.is_symlink() and not alive(lock_owner(entry)):
            entry.unlink(missing_ok=True)
    for entry in list(points.iterdir()):
        staging = _STAGING.fullmatch(entry.name)
        if not staging or entry.is_symlink() or not entry.is_dir():
            continue
        if alive(lock_owner(points / f".{staging.group(1)}.fel-lock")):
            continue
        if (entry / MARKER).is_file() or (entry / "run" / MARKER).is_file():
            shutil.rmtree(entry, ignore_errors=True)
            log.info("removed %s, left by a sweep that was killed", entry)


def check_out(out: Path, spec: dict[str, Any], points: list[Any], overwrite: bool) -> list[Any]:
    """The points (:class:`fel.sweeps.sweep.Point`) still to run in ``out``, writing
    nothing: all of them for a new sweep
    (or ``overwrite``), the ones without a complete run folder for a rerun of the same sweep. Refuses another sweep's
    folder and a point folder that is not this point's whole run folder (FelError)."""
    spec_file = out / "sweep.json"
    if not overwrite and is_sweep_folder(out):
        fix = "choose another --out, or pass --overwrite to discard that sweep"
        old = read_json(spec_file, "sweep.json", fix) if spec_file.exists() else None
        if not isinstance(old, dict):
            raise FelError(f"{spec_file} is missing or not a mapping, so {out} cannot be resumed; {fix}")
        old.pop("fel_version", None)
        if old != spec:
            raise FelError(f"{out} holds a different sweep (its sweep.json differs: the config or its file, --set, "
                           f"--grid, seeds, cycles or batch); choose another --out or pass --overwrite")
    todo = []
    for point in points:
        folder = out / "points" / point.name
        if not (folder.exists() or folder.is_symlink()):
            todo.append(point)
        elif overwrite and is_run_folder(folder):
            todo.append(point)
        elif overwrite:
            raise FelError(f"{folder} is not a run folder fel wrote, so --overwrite leaves it alone and the point "
                           f"cannot be written there; move it away or choose another --out")
        else:
            problem = point_problem(folder, point.name, point.seeds, point.cycles, config_hash(point.config))
            if problem:
                raise FelError(f"{folder} is not a complete run folder of this point of the sweep ({problem}); "
                               "remove it (the same command then runs that point again) or choose another --out")
    return todo


def point_problem(folder: Path, name: str, seeds: list[int], cycles: int, sha256: str) -> str | None:
    """Why ``folder`` is not the complete run folder of this point of this sweep, or None if it is."""
    if folder.is_symlink() or not folder.is_dir():
        return "it is not a folder"
    if not (folder / MARKER).is_file():
        return f"it has no {MARKER} marker (fel did not write it)"
    for file in ("config.yaml", "summary.json", "rollouts.npz"):
        if not (folder / file).is_file():
            return f"its {file} is missing"
    try:
        summary = read_json(folder / "summary.json", "summary.json", "")
    except FelError as exc:
        return str(exc).split(";")[0]
    sweep = summary.get("sweep") if isinstance(summary, dict) else None
    if not isinstance(sweep, dict) or sweep.get("point") != name:
        return "its summary.json is not this point's"
    if summary.get("seeds") != seeds or summary.get("cycles") != cycles or sweep.get("config_sha256") != sha256:
        return "its summary.json is of other seeds, cycles or another config"
    try:  # what the report reads of it: a point taken as done must be one the report can read
        read_point(name, {}, summary)
    except ValueError as exc:
        return f"its summary.json is not one fel wrote ({exc})"
    try:
        with zipfile.ZipFile(folder / "rollouts.npz") as archive:
            whole = "feedback_per_cycle.npy" in archive.namelist()
    except (zipfile.BadZipFile, OSError, ValueError):
        whole = False
    if not whole:
        return "its rollouts.npz is not whole"
    page = folder / "viewer.html"
    if page.exists() or page.is_symlink():
        from fel.viewer.shared_assets import page_asset_problem  # the viewer loads meshcat only when drawing

        return page_asset_problem(page, folder.parent.parent / VIEWER_ASSETS)
    return None
