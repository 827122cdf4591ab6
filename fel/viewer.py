"""Browser viewer: watch a run's rollouts through meshcat, served live or packed into one offline HTML file.

Data flow: run folder (``config.yaml``, ``rollouts.npz``, written by ``fel run``) -> :class:`RunRollouts`
-> :func:`select_rollout` (one seed, some cycles) -> :class:`RobotScene` (Pinocchio model + URDF visuals)
-> meshcat scene: the actual motion ``q`` solid in the URDF colours, the desired motion ``q_d`` (the primitive's
forward trajectory) as a translucent green ghost, on top of it or beside it -> one meshcat ``Animation`` frame per saved
sample, played at real time in a loop -> a meshcat server (:func:`serve_run`) or a self-contained HTML file
(:func:`write_viewer_html`). :class:`LiveView` shows a running simulation, throttled.

Walkers (rollouts with ``stance_foot``) get a floor at z = 0 with a 0.5 m grid, the stance foot marked by a red sphere,
and each cycle shifted along x so that its mean base position is at x = 0 (the base still moves within a cycle).

World frame: z up, gravity -z; the robots of ``fel`` move in the x-z plane, so the camera looks along +y.
Pinocchio and meshcat are imported in this module only.
"""

from __future__ import annotations

import atexit
import json
import logging
import math
import os
import queue
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import umsgpack
import yaml
import zmq

with warnings.catch_warnings():  # meshcat 0.3.2's server module imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation, AnimationClip, AnimationTrack
    from meshcat.servers.tree import SceneTree
    from meshcat.servers.zmqserver import ZMQWebSocketBridge
    from meshcat.visualizer import ViewerWindow

__all__ = [
    "DESIRED_MODES",
    "LiveView",
    "MeshcatServer",
    "Playback",
    "PortBusyError",
    "RobotScene",
    "RunRollouts",
    "Selection",
    "ViewerError",
    "load_run",
    "offline_visualizer",
    "select_rollout",
    "serve_run",
    "show_rollout",
    "start_server",
    "write_viewer_html",
]

_log = logging.getLogger(__name__)

DESIRED_MODES = ("ghost", "beside", "none")
"""How the desired motion ``q_d`` is drawn: translucent on top of the actual robot, translucent beside it, or not."""

ROOT_JOINTS = ("freeflyer", "planar")
"""Values of the config's ``robot.root_joint`` understood here (besides null = fixed base), case-insensitive."""

GHOST_RGBA = (0.15, 0.75, 0.3, 0.35)  # desired motion q_d: translucent green
MARKER_RGBA = (0.9, 0.1, 0.1, 1.0)  # stance foot marker
MARKER_RADIUS_M = 0.035
FLOOR_RGBA = (0.78, 0.78, 0.76, 1.0)
FLOOR_GRID_M = 0.5  # spacing of the floor's grid lines [m]
FLOOR_THICKNESS_M = 0.02
ROOT = "/meshcat/fel"  # every node this module draws lives under this path


class ViewerError(Exception):
    """A run folder, a selection or a server that cannot be shown. The message says what is wrong and the fix."""


class PortBusyError(ViewerError):
    """The web port asked for is taken by another process."""

    def __init__(self, port: int, host: str, detail: str = ""):
        self.port = port
        self.host = host
        super().__init__(
            f"port {port} on {host} is busy (another meshcat server or program uses it){': ' + detail if detail else ''}; "
            f"pick another with --port, or leave --port out to take the next free port from 7000"
        )


# ----------------------------------------------------------------------------------------------------------------------
# Run folder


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
    q: np.ndarray  # (S, C, N, nq) actual configuration, Pinocchio order
    q_desired: np.ndarray  # (S, C, N, nq) desired configuration (q_d in a full configuration)
    joint_names: tuple[str, ...]  # (nq,) Pinocchio joint name of each configuration entry
    stance_foot: np.ndarray | None = None  # (S, C, N) int index into contact_frames; walkers only
    contact_frames: tuple[str, ...] = ()
    period_s: float | None = None

    @property
    def is_walker(self) -> bool:
        return self.stance_foot is not None


def _read_only(array: np.ndarray) -> np.ndarray:
    array = np.array(array)
    array.setflags(write=False)
    return array


def load_run(run_dir: str | os.PathLike) -> RunRollouts:
    """Read a run folder written by ``fel run``: ``config.yaml`` (the robot) and ``rollouts.npz`` (the motions)."""
    run_dir = Path(run_dir)
    expected = "a run folder written by `fel run`, holding config.yaml and rollouts.npz (and summary.json)"
    if not run_dir.exists():
        raise ViewerError(f"run folder {run_dir} does not exist: expected {expected}")
    if not run_dir.is_dir():
        raise ViewerError(f"{run_dir} is not a folder: expected {expected}")
    missing = [name for name in ("config.yaml", "rollouts.npz") if not (run_dir / name).is_file()]
    if missing:
        raise ViewerError(f"{run_dir} is not a run folder: {' and '.join(missing)} missing; expected {expected}")

    try:
        config = yaml.safe_load((run_dir / "config.yaml").read_text())
    except yaml.YAMLError as exc:
        raise ViewerError(f"{run_dir / 'config.yaml'} is not valid YAML: {exc}") from exc
    robot = config.get("robot") if isinstance(config, dict) else None
    if not isinstance(robot, dict) or not robot.get("urdf"):
        raise ViewerError(f"{run_dir / 'config.yaml'} has no robot.urdf: expected the resolved config of `fel run`")
    urdf = _resolve_path(robot["urdf"], run_dir)
    package_dirs = tuple(_resolve_path(p, run_dir) for p in (robot.get("package_dirs") or ()))
    root_joint = robot.get("root_joint")

    try:
        with np.load(run_dir / "rollouts.npz", allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (OSError, ValueError) as exc:
        raise ViewerError(f"cannot read {run_dir / 'rollouts.npz'}: {exc}") from exc
    required = ("seeds", "cycles", "t", "q", "q_desired", "joint_names")
    absent = [name for name in required if name not in arrays]
    if absent:
        raise ViewerError(
            f"{run_dir / 'rollouts.npz'} lacks {', '.join(absent)}; it holds {', '.join(sorted(arrays)) or 'nothing'}"
        )
    seeds, cycles, t, q, q_desired = (arrays[k] for k in ("seeds", "cycles", "t", "q", "q_desired"))
    S, C, N = t.shape if t.ndim == 3 else (None, None, None)
    problems = []
    if seeds.ndim != 1 or cycles.shape != (len(seeds), cycles.shape[-1]) or cycles.ndim != 2:
        problems.append(f"seeds {seeds.shape} and cycles {cycles.shape} should be (S,) and (S, C)")
    elif t.shape != cycles.shape + t.shape[2:] or t.ndim != 3:
        problems.append(f"t {t.shape} should be (S, C, N) = {cycles.shape + ('N',)}")
    elif q.ndim != 4 or q.shape[:3] != t.shape or q_desired.shape != q.shape:
        problems.append(f"q {q.shape} and q_desired {q_desired.shape} should both be (S, C, N, nq) with (S, C, N) = {t.shape}")
    elif arrays["joint_names"].shape != (q.shape[3],):
        problems.append(f"joint_names {arrays['joint_names'].shape} should be (nq,) = ({q.shape[3]},)")
    stance = arrays.get("stance_foot")
    contact_frames = tuple(str(n) for n in arrays.get("contact_frames", ()))
    if stance is not None and not problems:
        if stance.shape != t.shape:
            problems.append(f"stance_foot {stance.shape} should be (S, C, N) = {t.shape}")
        if not contact_frames:
            problems.append("stance_foot is saved but contact_frames is missing or empty")
    if problems:
        raise ViewerError(f"{run_dir / 'rollouts.npz'} has unexpected shapes: {'; '.join(problems)}")

    period_s = None
    if (run_dir / "summary.json").is_file():
        try:
            period_s = json.loads((run_dir / "summary.json").read_text()).get("period_s")
        except (ValueError, AttributeError):
            _log.warning("ignoring unreadable %s", run_dir / "summary.json")
    return RunRollouts(
        run_dir=run_dir,
        urdf=urdf,
        package_dirs=package_dirs,
        root_joint=root_joint,
        seeds=_read_only(seeds.astype(int)),
        cycles=_read_only(cycles.astype(int)),
        t=_read_only(t.astype(float)),
        q=_read_only(q.astype(float)),
        q_desired=_read_only(q_desired.astype(float)),
        joint_names=tuple(str(n) for n in arrays["joint_names"]),
        stance_foot=None if stance is None else _read_only(stance.astype(int)),
        contact_frames=contact_frames,
        period_s=None if period_s is None else float(period_s),
    )


def _resolve_path(value, run_dir: Path) -> Path:
    path = Path(str(value)).expanduser()
    if path.is_absolute():
        return path
    beside = run_dir / path
    return beside if beside.exists() else path.resolve()


@dataclass(frozen=True)
class Selection:
    """One saved seed and some of its saved cycles, in the order they will play."""

    seed: int
    seed_index: int  # position in RunRollouts.seeds
    cycles: tuple[int, ...]  # cycle indices (values of RunRollouts.cycles)
    cycle_positions: tuple[int, ...]  # their positions along axis 1 of RunRollouts.cycles

    def labels(self, run: RunRollouts) -> tuple[str, ...]:
        saved = run.cycles[self.seed_index]
        words = {int(saved.min()): "first", int(saved.max()): "last"}
        return tuple(f"cycle {c}" + (f" ({words[c]})" if c in words and len(set(saved)) > 1 else "") for c in self.cycles)


def select_rollout(run: RunRollouts, seed: int | None = None, cycles: Iterable[str | int] | None = ("first", "last")) -> Selection:
    """Pick a saved seed (default: the first saved) and saved cycles: "first", "last" or cycle indices N.

    ``cycles=None`` takes every saved cycle. Repeated picks are dropped (with one cycle saved, first = last).
    """
    saved_seeds = [int(s) for s in run.seeds]
    if seed is None:
        seed_index = 0
    else:
        try:
            seed = int(seed)
        except (TypeError, ValueError):
            raise ViewerError(f"seed {seed!r} is not an integer; saved seeds: {_listing(saved_seeds)}") from None
        if seed not in saved_seeds:
            raise ViewerError(f"seed {seed} was not saved in {run.run_dir}; saved seeds: {_listing(saved_seeds)}")
        seed_index = saved_seeds.index(seed)
    saved = [int(c) for c in run.cycles[seed_index]]
    if cycles is None:
        wanted = list(saved)
    else:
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
                        f"{saved_seeds[seed_index]}: {_listing(saved)}"
                    ) from None
                if index not in saved:
                    raise ViewerError(
                        f"cycle {index} was not saved for seed {saved_seeds[seed_index]}; saved cycles: "
                        f"{_listing(saved)} (or say first / last)"
                    )
                wanted.append(index)
        if not wanted:
            raise ViewerError(f"no cycle asked for; saved cycles: {_listing(saved)} (or say first / last)")
    unique = tuple(dict.fromkeys(wanted))
    return Selection(
        seed=saved_seeds[seed_index],
        seed_index=seed_index,
        cycles=unique,
        cycle_positions=tuple(saved.index(c) for c in unique),
    )


def _listing(values: Sequence[int]) -> str:
    return ", ".join(str(v) for v in values) if values else "none"


# ----------------------------------------------------------------------------------------------------------------------
# Robot: Pinocchio model and visual geometry


def _root_joint_model(root_joint):
    if root_joint is None:
        return None
    if isinstance(root_joint, pin.JointModel) or type(root_joint).__name__.startswith("JointModel"):
        return root_joint
    key = str(root_joint).strip().lower().replace("_", "").replace("-", "")
    if key in ("freeflyer", "jointmodelfreeflyer", "free"):
        return pin.JointModelFreeFlyer()
    if key in ("planar", "jointmodelplanar"):
        return pin.JointModelPlanar()
    if key in ("", "none", "null", "fixed"):
        return None
    raise ViewerError(f"unknown robot.root_joint {root_joint!r}: use null (fixed base) or one of {', '.join(ROOT_JOINTS)}")


class RobotScene:
    """A robot's Pinocchio model and visual geometry, and the world placement of each visual for a configuration.

    Args:
        urdf: path of the URDF.
        package_dirs: folders that ``package://`` and relative mesh paths resolve against.
        root_joint: None (fixed base, or a base made of ordinary joints in the URDF), "freeflyer" or "planar".
    """

    def __init__(self, urdf: str | os.PathLike, package_dirs: Iterable[str | os.PathLike] = (), root_joint=None):
        self.urdf = Path(urdf)
        self.package_dirs = tuple(str(p) for p in package_dirs)
        if not self.urdf.is_file():
            raise ViewerError(f"URDF {self.urdf} not found (robot.urdf of the run's config.yaml)")
        joint = _root_joint_model(root_joint)
        try:
            if joint is None:
                self.model = pin.buildModelFromUrdf(str(self.urdf))
            else:
                self.model = pin.buildModelFromUrdf(str(self.urdf), joint)
        except (ValueError, RuntimeError) as exc:
            raise ViewerError(f"cannot load URDF {self.urdf}: {exc}") from exc
        try:
            self.visual_model = pin.buildGeomFromUrdf(
                self.model, str(self.urdf), pin.GeometryType.VISUAL, package_dirs=list(self.package_dirs)
            )
        except (ValueError, RuntimeError) as exc:
            raise ViewerError(
                f"cannot load the visual geometry of {self.urdf} with package_dirs {list(self.package_dirs)}: {exc}. "
                f"One missing mesh fails the whole load: package_dirs must hold the folder that package:// and "
                f"relative mesh paths refer to"
            ) from exc
        self.data = self.model.createData()
        self.visual_data = pin.GeometryData(self.visual_model)
        self.geometry_names = tuple(g.name for g in self.visual_model.geometryObjects)
        self._centres, self._radii = self._bounding_spheres()
        if not self.geometry_names:
            _log.warning("%s has no <visual> elements: only markers and the floor will be drawn", self.urdf)

    def _bounding_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre (G, 3) in each visual's frame and radius (G,) [m] of a sphere around each visual."""
        centres, radii = [], []
        for geometry_object in self.visual_model.geometryObjects:
            scale = np.asarray(geometry_object.meshScale, dtype=float)
            try:
                geometry_object.geometry.computeLocalAABB()
                centre = np.asarray(geometry_object.geometry.aabb_center, dtype=float) * scale
                radius = float(geometry_object.geometry.aabb_radius) * float(np.max(np.abs(scale)))
            except (AttributeError, RuntimeError):
                centre, radius = np.zeros(3), 0.1
            centres.append(centre)
            radii.append(radius)
        return np.array(centres).reshape(-1, 3), np.array(radii)

    def bounds(self, placements: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World box (lo, hi) [m] around the visuals at placements (..., G, 4, 4) from :meth:`placements`."""
        placements = np.asarray(placements).reshape(-1, len(self._radii), 4, 4)
        if placements.size == 0:
            return np.full(3, -0.5), np.full(3, 0.5)
        centres = np.einsum("fgij,gj->fgi", placements[:, :, :3, :3], self._centres) + placements[:, :, :3, 3]
        lo = (centres - self._radii[:, None]).reshape(-1, 3).min(axis=0)
        hi = (centres + self._radii[:, None]).reshape(-1, 3).max(axis=0)
        return lo, hi

    @property
    def config_joint_names(self) -> tuple[str, ...]:
        """The Pinocchio joint name of each configuration entry, as ``rollouts.npz`` stores them."""
        names = []
        for j in range(1, self.model.njoints):
            names += [self.model.names[j]] * self.model.nqs[j]
        return tuple(names)

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            valid = [f.name for f in self.model.frames]
            raise ViewerError(f"frame {name!r} is not in {self.urdf.name}; its frames: {', '.join(valid)}")
        return self.model.getFrameId(name)

    def _kinematics(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.visual_data)

    def placements(self, q: np.ndarray, frame_ids: Sequence[int] = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World placements for configuration q (nq,).

        Returns (G, 4, 4) homogeneous placements of the visuals, (len(frame_ids), 3) frame positions [m] and the
        (3,) position of the first joint (the base of a floating or walking robot) [m].
        """
        self._kinematics(q)
        visuals = np.array([m.homogeneous for m in self.visual_data.oMg]).reshape(-1, 4, 4)
        if len(frame_ids):
            pin.updateFramePlacements(self.model, self.data)
        frames = np.array([self.data.oMf[i].translation for i in frame_ids]).reshape(-1, 3)
        base = self.data.oMi[1].translation.copy() if self.model.njoints > 1 else np.zeros(3)
        return visuals, frames, base


def _color_int(rgba) -> int:
    r, g, b = (int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba[:3])
    return (r << 16) + (g << 8) + b


def _material(rgba) -> mg.MeshPhongMaterial:
    alpha = float(rgba[3])
    return mg.MeshPhongMaterial(color=_color_int(rgba), opacity=alpha, transparent=alpha < 1.0)


def _with_intrinsic(geometry, matrix: np.ndarray):
    """Give a meshcat geometry a fixed transform inside its node (meshcat writes it flattened, read column-major)."""
    column_major = np.asarray(matrix, dtype=float).T.copy()
    geometry.intrinsic_transform = lambda: column_major
    return geometry


_Z_TO_Y = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # three.js shapes are along y


def _meshcat_object(geometry_object, rgba, keep_file_materials: bool):
    """The meshcat object for one Pinocchio visual, or None (logged) when its shape cannot be drawn."""
    shape = geometry_object.geometry
    kind = type(shape).__name__
    mesh_path = geometry_object.meshPath
    suffix = Path(mesh_path).suffix.lower() if mesh_path else ""
    scale = np.diag(np.r_[np.asarray(geometry_object.meshScale, dtype=float), 1.0])
    geometry = None
    if kind == "Box":
        geometry = mg.Box(list(2.0 * np.asarray(shape.halfSide)))
    elif kind == "Sphere":
        geometry = mg.Sphere(float(shape.radius))
    elif kind == "Ellipsoid":
        geometry = mg.Ellipsoid(list(np.asarray(shape.radii)))
    elif kind == "Cylinder":
        geometry = _with_intrinsic(mg.Cylinder(2.0 * float(shape.halfLength), float(shape.radius)), _Z_TO_Y)
    elif kind == "Cone":
        geometry = _with_intrinsic(
            mg.Cylinder(2.0 * float(shape.halfLength), radiusTop=0.0, radiusBottom=float(shape.radius)), _Z_TO_Y
        )
    elif kind == "Capsule":  # drawn as a cylinder as long as the capsule, caps included
        length = 2.0 * float(shape.halfLength) + 2.0 * float(shape.radius)
        geometry = _with_intrinsic(mg.Cylinder(length, float(shape.radius)), _Z_TO_Y)
    elif suffix in (".stl", ".obj", ".dae"):
        if suffix == ".dae" and keep_file_materials:
            try:
                from pinocchio.visualize.meshcat_visualizer import DaeMeshGeometry as PinDae
            except ImportError:
                PinDae = None
            if PinDae is not None:
                dae = PinDae(mesh_path)  # keeps the file's own materials and textures
                dae.set_scale(np.diag(scale)[:3])
                dae.intrinsic_transform = dae.intrinsic_transform.T.copy()
                return dae
        loader = {".stl": mg.StlMeshGeometry, ".obj": mg.ObjMeshGeometry, ".dae": mg.DaeMeshGeometry}[suffix]
        geometry = _with_intrinsic(loader.from_file(mesh_path), scale)
    if geometry is None:
        _log.warning("visual %r (%s, %r) cannot be drawn: skipped", geometry_object.name, kind, mesh_path)
        return None
    return mg.Mesh(geometry, _material(rgba))


def _draw_robot(vis: meshcat.Visualizer, robot: RobotScene, name: str, ghost: bool) -> list[str]:
    """Put the robot's visuals under ROOT/name; returns the node path of each visual (None where not drawn)."""
    paths = []
    for geometry_object in robot.visual_model.geometryObjects:
        path = f"{ROOT}/{name}/{geometry_object.name}"
        if ghost:
            obj = _meshcat_object(geometry_object, GHOST_RGBA, keep_file_materials=False)
        else:
            rgba = np.asarray(geometry_object.meshColor, dtype=float)
            keep = not geometry_object.overrideMaterial  # a URDF <material> overrides the mesh file's colours
            obj = _meshcat_object(geometry_object, rgba, keep_file_materials=keep)
        if obj is None:
            paths.append(None)
            continue
        if isinstance(obj, mg.Object):
            vis[path].set_object(obj)
        else:  # pinocchio's DaeMeshGeometry sends itself
            obj.path = vis[path].path
            vis.window.send(obj)
        paths.append(path)
    return paths


def _draw_floor(vis: meshcat.Visualizer, x_range: tuple[float, float], width_m: float = 2.0) -> None:
    """A floor whose top is at z = 0 (just below, so the grid lines show), spanning x_range, with its own grid."""
    x0 = math.floor(x_range[0] / FLOOR_GRID_M) * FLOOR_GRID_M - 1.0
    x1 = math.ceil(x_range[1] / FLOOR_GRID_M) * FLOOR_GRID_M + 1.0
    length = x1 - x0
    box = mg.Box([length, width_m, FLOOR_THICKNESS_M])
    vis[f"{ROOT}/floor/slab"].set_object(mg.Mesh(box, _material(FLOOR_RGBA)))
    slab = np.eye(4)
    slab[:3, 3] = [(x0 + x1) / 2, 0.0, -FLOOR_THICKNESS_M / 2 - 0.003]
    vis[f"{ROOT}/floor/slab"].set_transform(slab)
    xs = np.arange(x0, x1 + 1e-9, FLOOR_GRID_M)
    ys = np.arange(-width_m / 2, width_m / 2 + 1e-9, FLOOR_GRID_M)
    segments = [[x, -width_m / 2, 0.0, x, width_m / 2, 0.0] for x in xs]
    segments += [[x0, y, 0.0, x1, y, 0.0] for y in ys]
    points = np.array(segments, dtype=np.float32).reshape(-1, 3).T
    vis[f"{ROOT}/floor/grid"].set_object(
        mg.LineSegments(mg.PointsGeometry(points), mg.LineBasicMaterial(color=_color_int((0.45, 0.45, 0.45))))
    )


def _frame_content(vis: meshcat.Visualizer, lo: np.ndarray, hi: np.ndarray, walker: bool) -> np.ndarray:
    """Bring the box [lo, hi] (world, m) into view; returns the shift applied to everything drawn here.

    meshcat 0.3.2's camera always orbits the origin, so the content moves instead: ROOT (and meshcat's grid and axes,
    to stay with the robot) shifts by -centre, and the camera looks along +y from far enough to see the box.
    """
    centre = (lo + hi) / 2
    _shift_content(vis, -centre, walker)
    half = np.maximum(hi - lo, 0.2) / 2
    # three.js default camera of meshcat: 75 deg vertical field of view, so the half height seen at distance d is
    # 0.77 d; the half width is that times the window's aspect ratio (assume at least 1.2).
    distance = 1.05 * max(half[0] / 0.92, half[2] / 0.77, 0.5) + half[1]
    # The camera sits in /Cameras/default/rotated (y up): (x, y, z) there is (x, -z, y) in the world.
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.12 * distance, distance])
    return -centre


def _shift_content(vis: meshcat.Visualizer, shift: np.ndarray, walker: bool) -> None:
    move = np.eye(4)
    move[:3, 3] = shift
    vis[ROOT].set_transform(move)
    if walker:  # the floor carries its own grid; meshcat's axes would wander around the walker
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
    else:
        vis["/Grid"].set_transform(move)
        vis["/Axes"].set_transform(move)


# ----------------------------------------------------------------------------------------------------------------------
# Animation of saved rollouts


@dataclass(frozen=True)
class Playback:
    """What an animation plays: one frame per saved sample, at ``fps`` (real time)."""

    n_frames: int
    fps: float
    segments: tuple[tuple[str, float, float], ...]  # (label, start [s], end [s]) on the animation clock
    nodes: tuple[str, ...]  # meshcat paths that are animated

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps

    def describe(self) -> str:
        return "; ".join(f"{label}: {start:.2f}-{end:.2f} s" for label, start, end in self.segments)


def _finite_rows(q: np.ndarray, what: str) -> np.ndarray:
    """Replace non-finite samples by the last finite one (a diverged rollout would otherwise vanish)."""
    bad = ~np.isfinite(q).all(axis=1)
    if not bad.any():
        return q
    _log.warning("%s has %d non-finite samples: holding the last finite pose there", what, int(bad.sum()))
    q = q.copy()
    good = np.flatnonzero(~bad)
    if good.size == 0:
        return np.zeros_like(q)
    for i in np.flatnonzero(bad):
        previous = good[good < i]
        q[i] = q[previous[-1]] if previous.size else q[good[0]]
    return q


def _quaternions_xyzw(rotations: np.ndarray) -> np.ndarray:
    return np.array([pin.Quaternion(r).coeffs() for r in rotations.reshape(-1, 3, 3)]).reshape(rotations.shape[:-2] + (4,))


def _check_joint_names(robot: RobotScene, run: RunRollouts) -> None:
    expected = robot.config_joint_names
    if tuple(run.joint_names) != expected:
        raise ViewerError(
            f"rollouts.npz joint_names {list(run.joint_names)} do not match the configuration of {robot.urdf.name} "
            f"(root_joint {run.root_joint!r}): {list(expected)}"
        )


def show_rollout(
    vis: meshcat.Visualizer,
    run: RunRollouts,
    selection: Selection,
    *,
    desired: str = "ghost",
    robot: RobotScene | None = None,
    loop: bool = True,
) -> Playback:
    """Draw the robot (and its desired ghost) on ``vis`` and set an animation of the selected rollout.

    One animation frame per saved sample; the selected cycles play one after the other at real time, in a loop.
    """
    if desired not in DESIRED_MODES:
        raise ViewerError(f"unknown desired mode {desired!r}: use one of {', '.join(DESIRED_MODES)}")
    robot = robot or RobotScene(run.urdf, run.package_dirs, run.root_joint)
    _check_joint_names(robot, run)
    s = selection.seed_index
    contact_ids = [robot.frame_id(name) for name in run.contact_frames] if run.is_walker else []

    actual, ghost, marker, marker_on, counts = [], [], [], [], []
    labels = selection.labels(run)
    dts = []
    for position, label in zip(selection.cycle_positions, labels):
        t = run.t[s, position]
        what = f"seed {selection.seed} {label}"
        q = _finite_rows(run.q[s, position], what + " q")
        poses, bases, feet = [], [], []
        for i in range(len(t)):
            visuals, frames, base = robot.placements(q[i], contact_ids)
            poses.append(visuals)
            bases.append(base)
            feet.append(frames)
        poses = np.array(poses).reshape(len(t), -1, 4, 4)
        if desired != "none":
            qd = _finite_rows(run.q_desired[s, position], what + " q_desired")
            poses_d = np.array([robot.placements(qd[i])[0] for i in range(len(t))]).reshape(len(t), -1, 4, 4)
        if run.is_walker:  # centre the cycle's mean base x on 0; the base still moves within the cycle
            shift = -float(np.mean(np.array(bases)[:, 0]))
            poses[:, :, 0, 3] += shift
            if desired != "none":
                poses_d[:, :, 0, 3] += shift
            stance = run.stance_foot[s, position]
            feet = np.array(feet).reshape(len(t), len(contact_ids), 3)
            on = (stance >= 0) & (stance < len(contact_ids))
            where = np.zeros((len(t), 3))
            where[on] = feet[np.flatnonzero(on), stance[on]]
            where[:, 0] += shift
            marker.append(where)
            marker_on.append(on)
        actual.append(poses)
        if desired != "none":
            ghost.append(poses_d)
        dt = np.diff(t)
        dts.extend(dt[np.isfinite(dt) & (dt > 0)])
        counts.append(len(t))
    dt = float(np.median(dts)) if dts else 1.0 / 30
    fps = 1.0 / dt
    starts = np.concatenate([[0], np.cumsum(counts)]) / fps
    segments = tuple((label, float(starts[k]), float(starts[k + 1])) for k, label in enumerate(labels))
    actual = np.concatenate(actual)
    ghost = np.concatenate(ghost) if desired != "none" else None
    n_frames = actual.shape[0]

    if desired == "beside":  # shift the ghost along +x, clear of the actual robot's reach
        reach = np.ptp(actual[:, :, 0, 3]) if actual.shape[1] else 1.0
        ghost = ghost.copy()
        ghost[:, :, 0, 3] += reach + 0.6

    vis[ROOT].delete()
    actual_paths = _draw_robot(vis, robot, "actual", ghost=False)
    ghost_paths = _draw_robot(vis, robot, "desired", ghost=True) if desired != "none" else []
    tracks = [(p, actual[:, g]) for g, p in enumerate(actual_paths) if p is not None]
    tracks += [(p, ghost[:, g]) for g, p in enumerate(ghost_paths) if p is not None]

    points = list(robot.bounds(actual))
    if desired != "none":
        points += list(robot.bounds(ghost))
    marker_track = None
    if run.is_walker:
        marker = np.concatenate(marker)
        marker_on = np.concatenate(marker_on)
        vis[f"{ROOT}/stance_foot"].set_object(mg.Mesh(mg.Sphere(MARKER_RADIUS_M), _material(MARKER_RGBA)))
        homogeneous = np.tile(np.eye(4), (n_frames, 1, 1))
        homogeneous[:, :3, 3] = marker
        marker_track = (f"{ROOT}/stance_foot", homogeneous)
        tracks.append(marker_track)
        points.append(marker)
    points = np.vstack(points)
    lo, hi = points.min(axis=0) - 0.1, points.max(axis=0) + 0.1
    if run.is_walker:
        _draw_floor(vis, (float(lo[0]), float(hi[0])))
        lo[2] = min(lo[2], 0.0)
    _frame_content(vis, lo, hi, run.is_walker)

    for path, poses in tracks:  # the first frame, for a browser that is not playing the animation
        vis[path].set_transform(poses[0])

    animation = Animation(default_framerate=fps)
    frames = list(range(n_frames))
    for path, poses in tracks:
        clip = AnimationClip(fps=fps)
        clip.tracks["position"] = AnimationTrack("position", "vector3", frames, poses[:, :3, 3].tolist())
        clip.tracks["quaternion"] = AnimationTrack(
            "quaternion", "quaternion", frames, _quaternions_xyzw(poses[:, :3, :3]).tolist()
        )
        animation.clips[vis[path].path] = clip
    if marker_track is not None and not marker_on.all():
        visible = [bool(v) for v in marker_on]
        animation.clips[vis[marker_track[0]].path].tracks["visible"] = AnimationTrack("visible", "bool", frames, visible)
    vis.set_animation(animation, play=True, repetitions=math.inf if loop else 1)
    _log.info(
        "animation of %s seed %d: %d frames at %.1f fps over %d visuals (%s)",
        run.run_dir, selection.seed, n_frames, fps, len(tracks), "; ".join(label for label, _, _ in segments),
    )
    return Playback(n_frames=n_frames, fps=fps, segments=segments, nodes=tuple(p for p, _ in tracks))


# ----------------------------------------------------------------------------------------------------------------------
# Offline scene -> static HTML


class _Reply:
    def __init__(self):
        self.messages = []

    def send(self, message: bytes) -> None:
        self.messages.append(message)


class _OfflineWindow:
    """Stands in for meshcat's ViewerWindow: keeps the scene as meshcat's server does, in this process, no sockets.

    The commands go through meshcat's own server code (``ZMQWebSocketBridge.handle_zmq``), so ``static_html()``
    returns what a real server would.
    """

    def __init__(self):
        self._bridge = ZMQWebSocketBridge.__new__(ZMQWebSocketBridge)
        self._bridge.tree = SceneTree()
        self._bridge.websocket_pool = set()
        self._bridge.zmq_socket = self._reply = _Reply()
        self.web_url = None

    def _request(self, frames: list[bytes]) -> bytes:
        self._bridge.handle_zmq(frames)
        return self._reply.messages.pop()

    def send(self, command) -> None:
        data = command.lower()
        reply = self._request([data["type"].encode("utf-8"), data["path"].encode("utf-8"), umsgpack.packb(data)])
        if reply != b"ok":
            raise ViewerError(f"meshcat refused a {data['type']} command: {reply.decode('utf-8', 'replace')}")

    def get_scene(self) -> str:
        return self._request([b"get_scene"]).decode("utf-8")

    def close(self) -> None:
        pass


def offline_visualizer() -> meshcat.Visualizer:
    """A meshcat Visualizer without a server, for building a scene and calling ``static_html()`` on it."""
    return meshcat.Visualizer(window=_OfflineWindow())


def _caption_html(run: RunRollouts, selection: Selection, playback: Playback, desired: str,
                  title: str | None = None) -> str:
    legend = "solid: actual motion q"
    if desired != "none":
        legend += f"; translucent green{' (beside it)' if desired == 'beside' else ''}: desired motion q_d"
    if run.is_walker:
        legend += "; red sphere: stance foot"
    head = f"{title or run.run_dir.name} - seed {selection.seed} - {legend}"
    data = json.dumps({"head": head, "segments": playback.segments}).replace("</", "<\\/")
    return f"""
<div id="fel-caption" style="position:absolute;left:8px;bottom:8px;max-width:70vw;padding:4px 8px;
  font:13px sans-serif;color:#222;background:rgba(255,255,255,0.75);border-radius:4px;pointer-events:none"></div>
<script>
(function () {{
  var info = {data};
  var el = document.getElementById("fel-caption");
  var shown = null;
  function update() {{
    var t = (typeof viewer !== "undefined" && viewer.animator) ? viewer.animator.time : 0, now = "";
    info.segments.forEach(function (s) {{ if (t >= s[1] && t < s[2] + 1e-9) now = s[0]; }});
    var text = info.head + (now ? "  |  now: " + now : "");
    if (text !== shown) {{ el.textContent = text; shown = text; }}
    requestAnimationFrame(update);
  }}
  update();
}})();
</script>
"""


def write_viewer_html(
    run_dir: str | os.PathLike,
    html_path: str | os.PathLike | None = None,
    seed: int | None = None,
    cycles: Iterable[str | int] | None = ("first", "last"),
    *,
    desired: str = "ghost",
    title: str | None = None,
) -> Path:
    """Write one self-contained HTML file (no external loads) that plays the run's saved rollout in a loop.

    Args:
        run_dir: the run folder written by ``fel run``.
        html_path: where to write; default ``run_dir/viewer.html``.
        seed: a saved seed; default the first saved.
        cycles: "first", "last" and/or saved cycle indices, played in this order; None: every saved cycle.
        desired: "ghost", "beside" or "none" (see DESIRED_MODES).
        title: the run's name in the caption; default the run folder's name.

    Returns the path written. Raises ViewerError (message says what to fix) for a bad folder or selection.
    """
    run = load_run(run_dir)
    selection = select_rollout(run, seed, cycles)
    html_path = Path(html_path) if html_path is not None else run.run_dir / "viewer.html"
    started = time.perf_counter()
    vis = offline_visualizer()
    playback = show_rollout(vis, run, selection, desired=desired)
    html = vis.static_html()
    caption = _caption_html(run, selection, playback, desired, title)
    html = html.replace("</body>", caption + "</body>", 1) if "</body>" in html else html + caption
    html_path.parent.mkdir(parents=True, exist_ok=True)
    partial = html_path.with_name(html_path.name + ".partial")
    partial.write_text(html, encoding="utf-8")
    partial.replace(html_path)
    _log.info(
        "wrote %s (%.1f MB, %d frames, %.2f s to build)",
        html_path, html_path.stat().st_size / 1e6, playback.n_frames, time.perf_counter() - started,
    )
    return html_path


# ----------------------------------------------------------------------------------------------------------------------
# Live meshcat server


_SERVER_CODE = r"""
import os, sys
parent = os.getppid()
from meshcat.servers.zmqserver import ZMQWebSocketBridge
import tornado.ioloop
port, host = int(sys.argv[1]), sys.argv[2]
try:
    bridge = ZMQWebSocketBridge(host=host, port=port if port > 0 else None)
except OSError as exc:
    print("fel_error=port_busy " + str(exc), flush=True)
    sys.exit(3)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
def watch_parent():  # end with the process that started us, even if it was killed
    if os.getppid() != parent:
        tornado.ioloop.IOLoop.current().stop()
tornado.ioloop.PeriodicCallback(watch_parent, 500).start()
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""


class _ServerWindow(ViewerWindow):
    """meshcat's ViewerWindow for a server we started: no printing, and a timeout instead of a hang."""

    def __init__(self, zmq_url: str, web_url: str, timeout_s: float):
        self.server_proc = None
        self.zmq_url = zmq_url
        self.web_url = web_url
        self._timeout_ms = int(timeout_s * 1000)
        self.connect_zmq()

    def connect_zmq(self) -> None:
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        self.zmq_socket.connect(self.zmq_url)

    def _answer(self, call):
        try:
            return call()
        except zmq.ZMQError as exc:  # zmq.Again on a timeout; the REQ socket is unusable afterwards
            self.zmq_socket.close(0)
            self.connect_zmq()
            raise ViewerError(f"the meshcat server at {self.zmq_url} did not answer: {exc}") from exc

    def send(self, command) -> None:
        self._answer(lambda: ViewerWindow.send(self, command))

    def get_scene(self) -> str:
        return self._answer(lambda: ViewerWindow.get_scene(self))

    def close(self) -> None:
        self.zmq_socket.close(0)


class MeshcatServer:
    """A meshcat server subprocess (web port for the browser, zmq port for this process). Use as a context manager.

    It ends with :meth:`close`, at interpreter exit, or by itself when the process that started it is gone.
    """

    def __init__(self, process: subprocess.Popen, zmq_url: str, web_url: str, output: queue.Queue):
        self.process = process
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.port = int(web_url.rsplit(":", 1)[1].split("/")[0])
        self._output = output
        self._windows: list[_ServerWindow] = []
        atexit.register(self.close)

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    def visualizer(self, timeout_s: float = 10.0) -> meshcat.Visualizer:
        window = _ServerWindow(self.zmq_url, self.web_url, timeout_s)
        self._windows.append(window)
        return meshcat.Visualizer(window=window)

    def close(self) -> None:
        for window in self._windows:
            window.close()
        self._windows.clear()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
            _log.debug("meshcat server %d stopped", self.process.pid)
        atexit.unregister(self.close)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _pump(stream, lines: queue.Queue) -> None:
    for raw in iter(stream.readline, b""):
        line = raw.decode("utf-8", "replace").rstrip()
        lines.put(line)
        _log.debug("meshcat server: %s", line)
    stream.close()
    lines.put(None)


def start_server(port: int | None = None, host: str = "127.0.0.1", timeout_s: float = 30.0) -> MeshcatServer:
    """Start a meshcat server on web port ``port`` (None: the first free from 7000) bound to ``host``.

    Raises PortBusyError when ``port`` is taken, ViewerError when the server does not come up.
    """
    if port is not None and not 0 < int(port) < 65536:
        raise ViewerError(f"port {port} is out of range: use 1-65535 (meshcat's default is 7000)")
    process = subprocess.Popen(
        [sys.executable, "-u", "-c", _SERVER_CODE, str(int(port or 0)), host],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # Ctrl-C reaches only us; we stop the server ourselves
    )
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_pump, args=(process.stdout, lines), daemon=True, name="meshcat-server-output").start()
    urls, seen = {}, []
    deadline = time.monotonic() + timeout_s
    while len(urls) < 2:
        try:
            line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            process.kill()
            process.wait()
            raise ViewerError(f"the meshcat server did not start within {timeout_s:.0f} s; it said: {' | '.join(seen[-5:])}") from None
        if line is None:
            process.wait()
            busy = [s for s in seen if s.startswith("fel_error=port_busy")]
            if busy:
                raise PortBusyError(int(port or 0), host, busy[0].split(" ", 1)[-1])
            raise ViewerError(f"the meshcat server exited with code {process.returncode}: {' | '.join(seen[-5:])}")
        seen.append(line)
        for key in ("zmq_url", "web_url"):
            if line.startswith(key + "="):
                urls[key] = line.split("=", 1)[1]
    server = MeshcatServer(process, urls["zmq_url"], urls["web_url"], lines)
    _log.info("meshcat server %d: %s (zmq %s)", process.pid, server.web_url, server.zmq_url)
    return server


def serve_run(
    run_dir: str | os.PathLike,
    seed: int | None = None,
    cycles: Iterable[str | int] | None = ("first", "last"),
    *,
    port: int | None = None,
    host: str = "127.0.0.1",
    desired: str = "ghost",
) -> tuple[MeshcatServer, Playback, RunRollouts, Selection]:
    """Start a meshcat server playing the run's saved rollout in a loop. The caller closes the server.

    The run folder and the selection are checked before the server starts.
    """
    run = load_run(run_dir)
    selection = select_rollout(run, seed, cycles)
    robot = RobotScene(run.urdf, run.package_dirs, run.root_joint)
    _check_joint_names(robot, run)
    server = start_server(port, host)
    try:
        playback = show_rollout(server.visualizer(timeout_s=60.0), run, selection, desired=desired, robot=robot)
    except BaseException:
        server.close()
        raise
    return server, playback, run, selection


# ----------------------------------------------------------------------------------------------------------------------
# Live view of a running simulation

_clock = time.perf_counter
_F64 = np.dtype([("tag", "u1"), ("value", ">f8")])  # a msgpack float 64: 0xcb, then 8 big-endian bytes


class _TransformPipe:
    """Sends meshcat set_transform commands without waiting for each answer (a DEALER socket to the server's REP).

    A blocking REQ round trip costs ~0.3 ms a command on this kind of machine, nearly all of it waiting for the
    server; here a frame's commands go out back to back and the answers are collected later. A command is packed as
    ``umsgpack.packb(SetTransform(matrix, path).lower())`` would pack it, in a few microseconds.
    """

    def __init__(self, zmq_url: str, stale_s: float = 10.0):
        self.zmq_url = zmq_url
        self._socket = zmq.Context.instance().socket(zmq.DEALER)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.connect(zmq_url)
        self._stale_s = stale_s
        self._prefixes: dict[str, tuple[bytes, bytes]] = {}
        self.pending = 0  # commands sent and not answered yet
        self._waiting_since = None

    def _prefix(self, path: str) -> tuple[bytes, bytes]:
        if path not in self._prefixes:
            head = (
                b"\x83" + umsgpack.packb("type") + umsgpack.packb("set_transform") + umsgpack.packb("path")
                + umsgpack.packb(path) + umsgpack.packb("matrix") + b"\xdc\x00\x10"
            )
            self._prefixes[path] = (path.encode("utf-8"), head)
        return self._prefixes[path]

    @staticmethod
    def pack(head: bytes, matrix: np.ndarray) -> bytes:
        floats = np.empty(16, dtype=_F64)
        floats["tag"] = 0xCB
        floats["value"] = np.asarray(matrix, dtype=float).T.reshape(16)  # column-major, as three.js reads it
        return head + floats.tobytes()

    def collect(self) -> int:
        """Take the answers that arrived; returns how many are still missing. Raises ViewerError on a stale server."""
        while self.pending:
            try:
                self._socket.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                break
            self.pending -= 1
            self._waiting_since = None
        if self.pending:
            now = _clock()
            if self._waiting_since is None:
                self._waiting_since = now
            elif now - self._waiting_since > self._stale_s:
                raise ViewerError(f"the meshcat server at {self.zmq_url} stopped answering ({self.pending} commands unanswered)")
        return self.pending

    def send(self, path: str, matrix: np.ndarray) -> None:
        path_bytes, head = self._prefix(path)
        try:
            self._socket.send_multipart([b"", b"set_transform", path_bytes, self.pack(head, matrix)], zmq.NOBLOCK)
        except zmq.ZMQError as exc:
            raise ViewerError(f"cannot send to the meshcat server at {self.zmq_url}: {exc}") from exc
        self.pending += 1

    def close(self) -> None:
        self._socket.close(0)


class LiveView:
    """Show a running simulation in a browser, dropping frames so it costs at most ``max_overhead`` of the run time.

    Call :meth:`show` every control step: while the last drawn frame is more recent than the throttle interval the
    call is one clock read and returns False. The interval is ``max(min_interval_s, cost / max_overhead)``, cost being
    the wall time the last drawn frame took here, so slow scenes (many meshes) draw less often. Frames are also
    dropped while the server has not yet answered for more than ``4`` frames (a slow browser or server).

    Args:
        urdf, package_dirs, root_joint: the robot, as in the config's ``robot`` section.
        min_interval_s: least wall time between drawn frames [s] (1/30 s: 30 frames per second at most).
        contact_frames: the walker's foot frames; when given, a floor is drawn, the view follows the base and
            ``show(..., stance_foot=i)`` marks ``contact_frames[i]``.
        desired: "ghost", "beside" or "none".
        port, host: the web port (None: first free from 7000) and bind address of the server started here.
        max_overhead: the largest fraction of wall time spent drawing (0.03).
        server: an already running :class:`MeshcatServer` to draw on (then it is not closed here).

    A server that dies or stops answering ends the live view with one warning in the log; the simulation goes on.
    """

    def __init__(
        self,
        urdf: str | os.PathLike,
        package_dirs: Iterable[str | os.PathLike] = (),
        root_joint=None,
        min_interval_s: float = 1.0 / 30,
        *,
        contact_frames: Sequence[str] = (),
        desired: str = "ghost",
        port: int | None = None,
        host: str = "127.0.0.1",
        max_overhead: float = 0.03,
        server: MeshcatServer | None = None,
    ):
        if min_interval_s < 0:
            raise ViewerError(f"min_interval_s must be >= 0, got {min_interval_s}")
        if not 0 < max_overhead <= 1:
            raise ViewerError(f"max_overhead must be in (0, 1], got {max_overhead}")
        if desired not in DESIRED_MODES:
            raise ViewerError(f"unknown desired mode {desired!r}: use one of {', '.join(DESIRED_MODES)}")
        self.min_interval_s = float(min_interval_s)
        self.max_overhead = float(max_overhead)
        self.desired = desired
        self._next_s = math.inf  # no drawing until the scene is up
        self._pipe = None
        self._robot = RobotScene(urdf, package_dirs, root_joint)
        self._contact_ids = [self._robot.frame_id(name) for name in contact_frames]
        self._owns_server = server is None
        self._server = server or start_server(port, host)
        try:
            vis = self._server.visualizer(timeout_s=10.0)
            vis[ROOT].delete()
            self._actual = [p for p in _draw_robot(vis, self._robot, "actual", ghost=False)]
            self._ghost = _draw_robot(vis, self._robot, "desired", ghost=True) if desired != "none" else []
            if self._contact_ids:
                vis[f"{ROOT}/stance_foot"].set_object(mg.Mesh(mg.Sphere(MARKER_RADIUS_M), _material(MARKER_RGBA)))
                _draw_floor(vis, (-10.0, 10.0))
            self._vis = vis
            self._pipe = _TransformPipe(self._server.zmq_url)
        except BaseException:
            self.close()
            raise
        self._max_pending = 4 * (len(self._actual) + len(self._ghost) + 2)
        self._next_s = 0.0
        self._shift = None  # [m] applied to ROOT so that the robot is in the camera's view
        self._floor_x = 0.0
        self._ghost_offset_x = None
        self.frames_drawn = 0
        self.draw_time_s = 0.0  # wall time spent in drawn frames [s]
        self.last_frame_cost_s = 0.0

    @property
    def url(self) -> str:
        return self._server.web_url

    def show(self, q, q_desired=None, stance_foot: int | None = None) -> bool:
        """Draw configuration q (nq,) and the desired q_desired (nq,) unless throttled; True when drawn."""
        if _clock() < self._next_s:
            return False
        return self._draw(q, q_desired, stance_foot)

    def _draw(self, q, q_desired, stance_foot) -> bool:
        now = _clock()
        robot, pipe = self._robot, self._pipe
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (robot.model.nq,):
            raise ValueError(f"Expected q with {robot.model.nq} elements, got {q.size}")
        if q_desired is not None:
            q_desired = np.asarray(q_desired, dtype=float).reshape(-1)
            if q_desired.shape != q.shape:
                raise ValueError(f"Expected q_desired with {q.size} elements, got {q_desired.size}")
        try:
            if pipe.collect() > self._max_pending:  # the server is behind: drop this frame
                self._next_s = now + self.min_interval_s
                return False
            visuals, feet, base = robot.placements(q, self._contact_ids)
            walker = bool(self._contact_ids)
            if self._shift is None:  # frame the robot as it is at the first drawn step
                lo, hi = robot.bounds(visuals)
                lo, hi = lo - 0.4, hi + 0.4  # room for the motion to come
                if walker:
                    lo[2] = min(lo[2], 0.0)
                self._shift = _frame_content(self._vis, lo, hi, walker) + [base[0], 0.0, 0.0]  # walkers: base-relative
            for path, placement in zip(self._actual, visuals):
                if path is not None:
                    pipe.send(path, placement)
            if self._ghost and q_desired is not None:
                ghost = robot.placements(q_desired)[0]
                if self.desired == "beside":
                    if self._ghost_offset_x is None:
                        lo, hi = robot.bounds(visuals)
                        self._ghost_offset_x = float(hi[0] - lo[0]) + 0.6
                    ghost[:, 0, 3] += self._ghost_offset_x
                for path, placement in zip(self._ghost, ghost):
                    if path is not None:
                        pipe.send(path, placement)
            if walker:
                marker = np.eye(4)
                if stance_foot is not None and 0 <= int(stance_foot) < len(self._contact_ids):
                    marker[:3, 3] = feet[int(stance_foot)]
                else:
                    marker[2, 3] = -100.0  # no stance foot: out of sight below the floor
                pipe.send(f"{ROOT}/stance_foot", marker)
                move = np.eye(4)
                move[:3, 3] = self._shift - [base[0], 0.0, 0.0]
                pipe.send(ROOT, move)  # the view follows the base along x
                if abs(base[0] - self._floor_x) > 5.0:  # keep the 20 m floor under the walker, on its grid
                    self._floor_x = round(base[0] / FLOOR_GRID_M) * FLOOR_GRID_M
                    move = np.eye(4)
                    move[0, 3] = self._floor_x
                    pipe.send(f"{ROOT}/floor", move)
        except ViewerError as exc:
            _log.warning("live view stopped: %s", exc)
            self._next_s = math.inf
            return False
        cost = _clock() - now
        self.frames_drawn += 1
        self.draw_time_s += cost
        self.last_frame_cost_s = cost
        self._next_s = now + max(self.min_interval_s, cost / self.max_overhead)
        return True

    def close(self) -> None:
        """Stop drawing; stop the server if this LiveView started it."""
        self._next_s = math.inf
        if self._pipe is not None:
            self._pipe.close()
            self._pipe = None
        if getattr(self, "_server", None) is not None and self._owns_server:
            self._server.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
