"""Writing a run folder: the resolved config, ``summary.json``, ``rollouts.npz`` and the figures.

A run folder is written whole or not at all: everything goes to a temporary sibling folder that is renamed at the
end, so an interrupted or failed run leaves nothing half-written behind. Every run folder holds the marker file
``.fel-run``; ``overwrite`` replaces only a folder that holds it (see :func:`check_destination`).

``summary.json`` keys (per-seed lists are in the order of ``seeds``):
    seeds, cycles, period_s, dt_s, wall_s (the whole run's wall clock), control_steps (over all seeds),
    feedback_per_cycle [N m] (mean over each cycle of the summed absolute learning error; null after a divergence),
    diverged, diverged_cycle (null if not), divergence_reason, cycles_simulated (fewer than cycles when every seed
    had diverged: the run stops there; the cycles after it are null, their saved rollouts NaN),
    first_cycle_feedback (null for a seed that stopped in cycle 0: no cycle completed, e.g. a walker that slipped
    at t = 0), last10_feedback [N m] (mean over the last 10 cycles), reduction (last10 / first; for a walker with
    ``walker.start_ramp``, last10 over the largest of the ramp's cycles: ``RunResult.reference_cycles``),
    target_error_rad (last cycle, the stabilized coordinates on the forward trajectory against their targets),
    status, status_reason (per seed; see :func:`fel.experiment.result.seed_status`),
    and from the command line fel_version, config_file, overrides and method (``learning.method``: fel or ilc).

``rollouts.npz`` arrays (S saved seeds, C saved cycles, N steps per cycle):
    seeds (S,), cycles (S, C), t (S, C, N) [s], q, q_desired (S, C, N, nq), v (S, C, N, nv),
    q_d (S, C, N, n_dof) the primitives' forward trajectory with primitive_names (n_dof,),
    u_ff, u_fb, error (S, C, N, nv) [N m], joint_names (nq,), feedback_per_cycle (S, cycles),
    theta_initial, theta_final (S, n_dof, n_basis) the primitive weights before and after learning,
    step_sizes (S, cycles) the step alpha_h of each cycle's update (0: no update; ILC: its gain),
    ilc_torque (S, N, nv) [N m] with ``learning.method: ilc`` only: the learned torque of the last cycle.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fel.experiment.result import JointRange, RunResult, seed_status

log = logging.getLogger(__name__)


def _finite_or_none(value: float) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def summarize(result: RunResult, wall_s: float, ranges: tuple[JointRange, ...] | None = None) -> dict[str, Any]:
    """The JSON summary of a run (see the module docstring); ``ranges``: the joints the learning DoFs drive, for the
    ``drifting`` status (default: the result's own, ``RunResult.joint_ranges``)."""
    feedback = result.feedback_per_cycle
    stopped_at_once = np.asarray(result.diverged, dtype=bool) & (np.asarray(result.diverged_cycle) == 0)
    first = np.where(stopped_at_once, np.nan, feedback[:, 0])  # no cycle completed: no first cycle's feedback
    tail = min(10, result.cycles)
    with np.errstate(invalid="ignore"):
        last10 = np.where(result.diverged, np.nan, feedback[:, -tail:].mean(axis=1))
        reference = np.where(stopped_at_once, np.nan, feedback[:, :result.reference_cycles].max(axis=1))
        reduction = last10 / reference  # the first cycle's, or a start ramp's largest (RunResult.reference_cycles)
    status, status_reason = seed_status(result, result.joint_ranges if ranges is None else ranges)
    return {
        "seeds": [int(s) for s in result.seeds],
        "cycles": int(result.cycles),
        "period_s": float(result.period),
        "dt_s": float(result.dt),
        "wall_s": float(wall_s),
        "control_steps": result.control_steps,
        "feedback_per_cycle": [[_finite_or_none(x) for x in row] for row in feedback],
        "diverged": [bool(d) for d in result.diverged],
        "cycles_simulated": _cycles_simulated(result),
        "diverged_cycle": [int(c) if c >= 0 else None for c in result.diverged_cycle],
        "divergence_reason": list(result.divergence_reason),
        "first_cycle_feedback": [_finite_or_none(x) for x in first],
        "last10_feedback": [_finite_or_none(x) for x in last10],
        "reduction": [_finite_or_none(x) for x in reduction],
        "target_error_rad": [_finite_or_none(x) for x in result.target_error],
        "status": status,
        "status_reason": status_reason,
        **result.extras.summary_per_seed,
        **result.extras.summary_shared,
    }


def _cycles_simulated(result: RunResult) -> int:
    """The cycles a run simulated: all of them, unless every seed had stopped (diverged) before the last one."""
    if len(result.diverged) and all(result.diverged):
        return min(int(result.cycles), int(max(result.diverged_cycle)) + 1)
    return int(result.cycles)


def rollout_arrays(result: RunResult, joint_names: list[str]) -> dict[str, np.ndarray]:
    """The arrays of ``rollouts.npz``: every seed, the saved cycles in increasing order."""
    cycles = sorted(result.saved)
    stack = {name: np.stack([getattr(result.saved[c], name) for c in cycles], axis=1)
             for name in ("q", "q_desired", "v", "u_ff", "u_fb", "error")}
    n_seeds = len(result.seeds)
    times = np.stack([result.saved[c].t for c in cycles])
    return {
        "seeds": np.array(result.seeds, dtype=int),
        "cycles": np.tile(np.array(cycles, dtype=int), (n_seeds, 1)),
        "t": np.tile(times[None], (n_seeds, 1, 1)),
        **stack,
        "joint_names": np.array(joint_names, dtype=str),
        **({"q_d": np.stack([result.saved[c].q_d for c in cycles], axis=1),
            "primitive_names": np.array(result.primitive_names, dtype=str)}
           if all(result.saved[c].q_d is not None for c in cycles) else {}),
        "feedback_per_cycle": result.feedback_per_cycle,
        "theta_initial": result.theta_initial,
        "theta_final": result.theta_final,
        "step_sizes": result.step_sizes,
        **result.extras.rollouts_per_seed,
        **result.extras.rollouts_shared,
    }


MARKER = ".fel-run"  # written into every run folder: fel replaces (--overwrite) only folders that hold it
RUN_FILES = frozenset({MARKER, "config.yaml", "summary.json", "rollouts.npz", "fig3_forward_trajectory.png",
                       "fig4_feedback.png", "fig6_forward_trajectory.png", "viewer.html",
                       "model_masses.png"})


class RunFolderRefused(FileExistsError):
    """``out`` cannot be (re)placed by a run folder; the message says why and what to do."""


def is_run_folder(path: Path) -> bool:
    """Whether ``path`` is a folder that fel wrote: a real folder holding the marker file."""
    return not path.is_symlink() and path.is_dir() and (path / MARKER).is_file()


def _looks_like_an_unmarked_run_folder(path: Path) -> bool:
    """A run folder written before run folders were marked: summary.json, config.yaml and only run-folder files."""
    names = {p.name for p in path.iterdir()}
    return {"summary.json", "config.yaml"} <= names and names <= RUN_FILES


def check_output_path(path: Path, kind: str, refuse: Callable[[str], Exception]) -> bool:
    """The checks of every output path fel writes a ``kind`` of folder to (``"run folder"``, ``"sweep folder"``):
    raise ``refuse(message)`` for a path with a NUL byte, a symbolic link (dangling or not), a file, the working
    directory or a folder that holds it. Returns whether ``path`` exists (then it is a real folder)."""
    if "\0" in str(path):
        raise refuse(f"output path {str(path)!r} contains a NUL byte; choose another --out")
    if path.is_symlink():
        raise refuse(f"output path {path} is a symbolic link (to {os.readlink(path)}); fel writes a {kind} only to a "
                     "real path: choose another --out")
    if not path.exists():
        return False
    if not path.is_dir():
        raise refuse(f"output path {path} exists and is a file, not a {kind}; fel will not replace it: choose "
                     "another --out")
    here = Path.cwd().resolve()
    if path.resolve() == here or path.resolve() in here.parents:
        raise refuse(f"output folder {path} is the working directory or holds it; fel will not write a {kind} "
                     "there: choose another --out")
    return True


def check_destination(path: Path, overwrite: bool) -> None:
    """Refuse (:class:`RunFolderRefused`) a destination that a run folder must not replace."""
    if not check_output_path(path, "run folder", RunFolderRefused):
        return
    if not is_run_folder(path) and _looks_like_an_unmarked_run_folder(path):
        raise RunFolderRefused(f"output folder {path} looks like a run folder from before fel marked its run folders "
                               f"(no {MARKER} file), so fel will not replace it: delete it yourself if it is no "
                               "longer needed, or choose another --out")
    if not is_run_folder(path):
        raise RunFolderRefused(f"output folder {path} exists and is not a fel run folder (no {MARKER} marker); fel "
                               "replaces only folders it wrote, so it leaves this one alone: choose another --out")
    if not overwrite:
        raise RunFolderRefused(f"output folder {path} exists (a run folder); choose another --out or pass "
                               "--overwrite to replace it")


class _Lock:
    """``.<name>.fel-lock`` beside a run folder being written, holding the writer's pid: a second run into the same
    folder is refused while the first is alive; a lock left by a killed run is taken over."""

    def __init__(self, path: Path):
        self.path = path.parent / f".{path.name}.fel-lock"
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                if alive(lock_owner(self.path)):
                    raise RunFolderRefused(f"another fel run (pid {lock_owner(self.path)}) is writing {path}; choose "
                                           "another --out") from None
                self.path.unlink(missing_ok=True)  # stale: its run was killed
                _remove_stale_staging(path)
                continue
            with os.fdopen(fd, "w") as lock:
                lock.write(str(os.getpid()))
            return
        raise RunFolderRefused(f"cannot lock {path}: {self.path} keeps reappearing; choose another --out")

    def release(self) -> None:
        if lock_owner(self.path) == os.getpid():
            self.path.unlink(missing_ok=True)


def _remove_stale_staging(path: Path) -> None:
    """The staging (and replaced) folders that a killed run into ``path`` left behind: hidden siblings named as
    :class:`RunFolder` names them, that hold the marker. Called only with the lock of ``path`` taken over."""
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(old\.)?[a-z0-9_]{{8}}")
    for sibling in path.parent.iterdir():
        if not pattern.fullmatch(sibling.name) or sibling.is_symlink() or not sibling.is_dir():
            continue
        if (sibling / MARKER).is_file() or (sibling / "run" / MARKER).is_file():
            shutil.rmtree(sibling, ignore_errors=True)
            log.info("removed %s, left by a run that was killed", sibling)


def lock_owner(path: Path) -> int | None:
    """The pid a lock file ``path`` holds; None if it cannot be read (gone, empty, not a number)."""
    try:
        return int(path.read_text().strip() or "0")
    except (OSError, ValueError):
        return None


def alive(pid: int | None) -> bool:
    """Whether process ``pid`` is alive (one of another user counts as alive); None or 0: no."""
    if not pid:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunFolder:
    """A run folder being written: files go to a temporary folder, moved into place by :meth:`commit`.

    The destination is checked and reserved when the folder is made (before anything is simulated): an existing
    path that is not a fel run folder is refused, even with ``overwrite``; the parents it creates are removed again
    by :meth:`abandon`."""

    def __init__(self, path: str | Path, overwrite: bool = False):
        self.path = Path(path)
        self.overwrite = overwrite
        check_destination(self.path, overwrite)
        self._created = _make_parents(self.path.parent)
        try:
            self._lock = _Lock(self.path)
        except BaseException:
            _remove_empty(self._created)
            raise
        try:
            check_destination(self.path, overwrite)  # again, now that no other fel run can race us
            self._staging = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
            umask = os.umask(0)
            os.umask(umask)
            self._staging.chmod(0o777 & ~umask)  # mkdtemp makes it private; a run folder is an ordinary folder
            (self._staging / MARKER).write_text("a run folder written by fel; fel run --overwrite may replace it\n")
        except BaseException:
            self._lock.release()
            if hasattr(self, "_staging"):
                shutil.rmtree(self._staging, ignore_errors=True)
            _remove_empty(self._created)
            raise

    def file(self, name: str) -> Path:
        return self._staging / name

    def write_yaml(self, name: str, data: Any) -> None:
        self.file(name).write_text(yaml.safe_dump(data, sort_keys=False))

    def write_json(self, name: str, data: Any) -> None:
        self.file(name).write_text(json.dumps(data, indent=1))

    def write_npz(self, name: str, arrays: dict[str, np.ndarray]) -> None:
        np.savez_compressed(self.file(name), **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as bool

    def commit(self) -> Path:
        """Move the staged folder into place (replacing a run folder with ``overwrite``, checked again here)."""
        for partial in self._staging.glob("*.partial"):  # a file whose writing failed is not part of the run
            partial.unlink()
        check_destination(self.path, self.overwrite)
        old = None
        if self.path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.old.", dir=self.path.parent))
            self.path.rename(old / "run")
        try:
            self._staging.rename(self.path)
        except BaseException:
            if old is not None:
                (old / "run").rename(self.path)
                shutil.rmtree(old, ignore_errors=True)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self._lock.release()
        log.info("wrote %s", self.path)
        return self.path

    def abandon(self) -> None:
        shutil.rmtree(self._staging, ignore_errors=True)
        self._lock.release()
        _remove_empty(self._created)


def _make_parents(parent: Path) -> list[Path]:
    """``mkdir -p parent``; the folders it created, innermost first."""
    missing = []
    while not parent.exists() and not parent.is_symlink() and parent != parent.parent:
        missing.append(parent)
        parent = parent.parent
    created: list[Path] = []
    try:
        for folder in reversed(missing):
            folder.mkdir()
            created.insert(0, folder)
    except BaseException:
        _remove_empty(created)
        raise
    return created


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            break
