"""Reading a run folder written by ``fel run``, and picking the seed and cycles to show.

A run folder holds ``config.yaml`` (the resolved config: the robot), ``rollouts.npz`` (the saved motions) and
``summary.json`` (the period). The robot's URDF and mesh folders are resolved by the robot layer's loader,
:func:`fel.model.urdf.resolve_urdf`, the one ``fel run`` uses, so every ``robot.urdf`` form it accepts (a path, or
``example-robot-data:<name>``) opens here too.
"""

from __future__ import annotations

import json
import logging
import os
import zipfile
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from fel.errors import FelError
from fel.model.urdf import resolve_urdf
from fel.viewer.errors import ViewerError

_log = logging.getLogger(__name__)

_EXPECTED = "a run folder written by `fel run`, holding config.yaml and rollouts.npz (and summary.json)"
_REQUIRED_ARRAYS = ("seeds", "cycles", "t", "q", "q_desired", "joint_names")


@dataclass(frozen=True)
class RunRollouts:
    """The saved rollouts of a run folder and the robot they belong to (arrays read-only).

    Shapes: S saved seeds, C saved cycles per seed, N samples per cycle, nq / nv configuration / velocity sizes.
    """

    run_dir: Path
    urdf: Path
    package_dirs: tuple[Path, ...]
    root_joint: str | None
    seeds: np.ndarray  # (S,) int: the seed values that were saved
    cycles: np.ndarray  # (S, C) int: 0-based cycle indices saved for each seed
    t: np.ndarray  # (S, C, N) [s]
    q: np.ndarray  # (S, C, N, nq) actual configuration, fel's coordinates in Pinocchio's joint order (a continuous
    # joint's angle, not its cos/sin: fel.model.coordinates)
    q_desired: np.ndarray  # (S, C, N, nq) desired configuration (q_d in a full configuration)
    joint_names: tuple[str, ...]  # (nq,) joint name of each configuration entry
    stance_foot: np.ndarray | None = None  # (S, C, N) int index into contact_frames; walkers only
    contact_frames: tuple[str, ...] = ()
    period_s: float | None = None

    @property
    def is_walker(self) -> bool:
        return self.stance_foot is not None


def robot_files(
    urdf: str | os.PathLike,
    package_dirs: Iterable[str | os.PathLike] = (),
    base_dir: Path | None = None,
    source: str | None = None,
) -> tuple[Path, tuple[Path, ...]]:
    """The URDF file and the mesh folders of a robot, as :func:`fel.model.urdf.resolve_urdf` resolves ``robot.urdf``.

    ``example-robot-data:<name>`` becomes the installed URDF, and that package's ``share`` folder joins the package
    dirs. With ``base_dir``, relative paths are taken beside it when they exist there, else against the working
    directory. ``source`` names the file the values come from, for messages. Raises ViewerError.
    """
    try:
        path, extra_dirs = resolve_urdf(str(urdf), source)
    except FelError as exc:  # an unknown example-robot-data name, the package missing: one line, as the viewer reports
        raise ViewerError("; ".join(line.strip() for line in str(exc).splitlines() if line.strip())) from exc
    dirs = [Path(p) for p in package_dirs]
    if base_dir is not None:
        path = _resolve_path(path, base_dir)
        dirs = [_resolve_path(p, base_dir) for p in dirs]
    return path, tuple(dict.fromkeys([*dirs, *(Path(p) for p in extra_dirs)]))


def _resolve_path(value, base_dir: Path) -> Path:
    path = Path(str(value)).expanduser()
    if path.is_absolute():
        return path
    beside = base_dir / path
    return beside if beside.exists() else path.resolve()


def _read_only(array: np.ndarray) -> np.ndarray:
    array = np.array(array)
    array.setflags(write=False)
    return array


def load_run(run_dir: str | os.PathLike) -> RunRollouts:
    """Read a run folder written by ``fel run``: ``config.yaml`` (the robot) and ``rollouts.npz`` (the motions)."""
    run_dir = Path(run_dir)
    _check_folder(run_dir)
    urdf, package_dirs, root_joint = _read_robot(run_dir)
    arrays = _read_arrays(run_dir)
    stance = arrays.get("stance_foot")
    return RunRollouts(
        run_dir=run_dir,
        urdf=urdf,
        package_dirs=package_dirs,
        root_joint=root_joint,
        seeds=_read_only(arrays["seeds"].astype(int)),
        cycles=_read_only(arrays["cycles"].astype(int)),
        t=_read_only(arrays["t"].astype(float)),
        q=_read_only(arrays["q"].astype(float)),
        q_desired=_read_only(arrays["q_desired"].astype(float)),
        joint_names=tuple(str(n) for n in arrays["joint_names"]),
        stance_foot=None if stance is None else _read_only(stance.astype(int)),
        contact_frames=tuple(str(n) for n in arrays.get("contact_frames", ())),
        period_s=_read_period(run_dir),
    )


def _check_folder(run_dir: Path) -> None:
    if not run_dir.exists():
        raise ViewerError(f"run folder {run_dir} does not exist: expected {_EXPECTED}")
    if not run_dir.is_dir():
        raise ViewerError(f"{run_dir} is not a folder: expected {_EXPECTED}")
    missing = [name for name in ("config.yaml", "rollouts.npz") if not (run_dir / name).is_file()]
    if missing and ((run_dir / ".fel-sweep").is_file() or (run_dir / "sweep.json").is_file()):
        points = sorted(p.name for p in (run_dir / "points").glob("*") if not p.name.startswith(".")) \
            if (run_dir / "points").is_dir() else []
        example = run_dir / "points" / (points[0] if points else "<point>")
        count = f" ({len(points)} points in {run_dir / 'points'})" if points else ""
        raise ViewerError(f"{run_dir} is a sweep folder (fel sweep), not a run folder; view one of its points, e.g. "
                          f"fel view {example}{count}")
    if missing:
        raise ViewerError(f"{run_dir} is not a run folder: {' and '.join(missing)} missing; expected {_EXPECTED}")


def _read_robot(run_dir: Path) -> tuple[Path, tuple[Path, ...], str | None]:
    """URDF, package dirs and root joint from the run's ``config.yaml``."""
    config_path = run_dir / "config.yaml"
    try:
        config = yaml.safe_load(config_path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ViewerError(f"{config_path} is not valid YAML: {exc}") from exc
    robot = config.get("robot") if isinstance(config, dict) else None
    if not isinstance(robot, dict) or not robot.get("urdf"):
        raise ViewerError(f"{config_path} has no robot.urdf: expected the resolved config of `fel run`")
    urdf, package_dirs = robot_files(robot["urdf"], robot.get("package_dirs") or (), run_dir, str(config_path))
    return urdf, package_dirs, robot.get("root_joint")


def _read_arrays(run_dir: Path) -> dict[str, np.ndarray]:
    """The arrays of ``rollouts.npz``, their presence and shapes checked."""
    npz_path = run_dir / "rollouts.npz"
    try:
        with np.load(npz_path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:  # truncated, not a zip
        raise ViewerError(f"cannot read {npz_path} (truncated or not written by fel run?): {exc}") from exc
    absent = [name for name in _REQUIRED_ARRAYS if name not in arrays]
    if absent:
        raise ViewerError(f"{npz_path} lacks {', '.join(absent)}; it holds {', '.join(sorted(arrays)) or 'nothing'}")
    problems = _shape_problems(arrays)
    if problems:
        raise ViewerError(f"{npz_path} has unexpected shapes: {'; '.join(problems)}")
    return arrays


def _shape_problems(arrays: dict[str, np.ndarray]) -> list[str]:
    seeds, cycles, t, q, q_desired = (arrays[k] for k in ("seeds", "cycles", "t", "q", "q_desired"))
    if seeds.ndim != 1 or cycles.shape != (len(seeds), cycles.shape[-1]) or cycles.ndim != 2:
        return [f"seeds {seeds.shape} and cycles {cycles.shape} should be (S,) and (S, C)"]
    if t.shape != cycles.shape + t.shape[2:] or t.ndim != 3:
        return [f"t {t.shape} should be (S, C, N) = {cycles.shape + ('N',)}"]
    if q.ndim != 4 or q.shape[:3] != t.shape or q_desired.shape != q.shape:
        return [f"q {q.shape} and q_desired {q_desired.shape} should both be (S, C, N, nq) with (S, C, N) = {t.shape}"]
    if arrays["joint_names"].shape != (q.shape[3],):
        return [f"joint_names {arrays['joint_names'].shape} should be (nq,) = ({q.shape[3]},)"]
    problems = []
    stance = arrays.get("stance_foot")
    if stance is not None:
        if stance.shape != t.shape:
            problems.append(f"stance_foot {stance.shape} should be (S, C, N) = {t.shape}")
        if not tuple(arrays.get("contact_frames", ())):
            problems.append("stance_foot is saved but contact_frames is missing or empty")
    return problems


def _read_period(run_dir: Path) -> float | None:
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        return None
    try:
        period_s = json.loads(summary_path.read_text()).get("period_s")
    except (ValueError, AttributeError):
        _log.warning("ignoring unreadable %s", summary_path)
        return None
    return None if period_s is None else float(period_s)


@dataclass(frozen=True)
class Selection:
    """One saved seed and some of its saved cycles, in the order they will play."""

    seed: int
    seed_index: int  # position in RunRollouts.seeds
    cycles: tuple[int, ...]  # cycle indices (values of RunRollouts.cycles)
    cycle_positions: tuple[int, ...]  # their positions along axis 1 of RunRollouts.cycles

    def labels(self, run: RunRollouts) -> tuple[str, ...]:
        saved = run.cycles[self.seed_index]
        words = {int(saved.min()): "first", int(saved.max()): "last"} if len(set(saved)) > 1 else {}
        return tuple(f"cycle {c}" + (f" ({words[c]})" if c in words else "") for c in self.cycles)


def select_rollout(run: RunRollouts, seed: int | None = None,
                   cycles: Iterable[str | int] | None = ("first", "last")) -> Selection:
    """Pick a saved seed (default: the first saved) and saved cycles: "first", "last" or cycle indices N.

    ``cycles=None`` takes every saved cycle. Repeated picks are dropped (with one cycle saved, first = last).
    """
    saved_seeds = [int(s) for s in run.seeds]
    seed_index = _seed_index(run, saved_seeds, seed)
    saved = [int(c) for c in run.cycles[seed_index]]
    wanted = list(saved) if cycles is None else _wanted_cycles(cycles, saved, saved_seeds[seed_index])
    unique = tuple(dict.fromkeys(wanted))
    return Selection(
        seed=saved_seeds[seed_index],
        seed_index=seed_index,
        cycles=unique,
        cycle_positions=tuple(saved.index(c) for c in unique),
    )


def _seed_index(run: RunRollouts, saved_seeds: list[int], seed) -> int:
    if seed is None:
        return 0
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        raise ViewerError(f"seed {seed!r} is not an integer; saved seeds: {_listing(saved_seeds)}") from None
    if seed not in saved_seeds:
        raise ViewerError(f"seed {seed} was not saved in {run.run_dir}; saved seeds: {_listing(saved_seeds)}")
    return saved_seeds.index(seed)


def _wanted_cycles(cycles: Iterable[str | int], saved: list[int], seed: int) -> list[int]:
    wanted = []
    for item in cycles:
        text = str(item).strip().lower()
        if text == "first":
            wanted.append(min(saved))
        elif text == "last":
            wanted.append(max(saved))
        else:
            try:
                index = int(text)
            except ValueError:
                raise ViewerError(
                    f"cycle {item!r} is neither first, last nor a cycle index; saved cycles of seed "
                    f"{seed}: {_listing(saved)}"
                ) from None
            if index not in saved:
                raise ViewerError(
                    f"cycle {index} was not saved for seed {seed}; saved cycles: {_listing(saved)} "
                    f"(or say first / last)"
                )
            wanted.append(index)
    if not wanted:
        raise ViewerError(f"no cycle asked for; saved cycles: {_listing(saved)} (or say first / last)")
    return wanted


def _listing(values: Sequence[int]) -> str:
    return ", ".join(str(v) for v in values) if values else "none"
