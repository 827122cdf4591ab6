"""The meshcat scene of a robot: its Pinocchio model and URDF visuals, and how they are drawn.

World frame: z up, gravity -z; the robots of ``fel`` move in the x-z plane, so the camera looks along +y. Everything
drawn here lives under :data:`ROOT`. The actual motion is drawn solid in the URDF colours, the desired motion as a
translucent green ghost; walkers get a floor at z = 0 with a 0.5 m grid and a red sphere on the stance foot.
"""

from __future__ import annotations

import functools
import logging
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from fel.model.coordinates import Coordinates
from fel.viewer._meshcat import meshcat, mg
from fel.viewer.errors import ViewerError
from fel.viewer.run_folder import robot_files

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
ROOT = "/meshcat/fel"  # every node the viewer draws lives under this path


def check_desired(desired: str) -> None:
    if desired not in DESIRED_MODES:
        raise ViewerError(f"unknown desired mode {desired!r}: use one of {', '.join(DESIRED_MODES)}")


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
    raise ViewerError(
        f"unknown robot.root_joint {root_joint!r}: use null (fixed base) or one of {', '.join(ROOT_JOINTS)}"
    )


class RobotScene:
    """A robot's Pinocchio model and visual geometry, and the world placement of each visual for a configuration.

    Args:
        urdf: path of the URDF, or ``example-robot-data:<name>`` (resolved by
            :func:`fel.model.urdf.resolve_urdf`, which
            then adds that package's ``share`` folder to the package dirs).
        package_dirs: folders that ``package://`` and relative mesh paths resolve against.
        root_joint: None (fixed base, or a base made of ordinary joints in the URDF), "freeflyer" or "planar".
    """

    def __init__(self, urdf: str | os.PathLike, package_dirs: Iterable[str | os.PathLike] = (), root_joint=None):
        self.urdf, dirs = robot_files(urdf, package_dirs)
        self.package_dirs = tuple(str(p) for p in dirs)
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
        self.coordinates = Coordinates(self.model)  # fel's q: a continuous joint's angle, not its (cos, sin)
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
        """The joint name of each entry of fel's configuration (one per continuous joint's angle, Pinocchio's
        entries otherwise), as ``rollouts.npz`` stores them."""
        return self.coordinates.names

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            valid = [f.name for f in self.model.frames]
            raise ViewerError(f"frame {name!r} is not in {self.urdf.name}; its frames: {', '.join(valid)}")
        return self.model.getFrameId(name)

    def _kinematics(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, self.coordinates.to_pinocchio(q))
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.visual_data)

    def placements(self, q: np.ndarray, frame_ids: Sequence[int] = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World placements for fel's configuration q (n,) (:mod:`fel.model.coordinates`: Pinocchio's, with each
        continuous joint's angle in place of its cos/sin).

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


LARGE_MESH_BYTES = 500_000  # a mesh file above this is sent as a compact indexed buffer, not as its text [bytes]
MAX_FACES = 20_000  # a larger mesh is decimated by vertex clustering for the viewer
CLUSTER_CELLS = 256  # the clustering grid: cells along the mesh's longest side


class _CompactMesh(mg.TriangularMeshGeometry):
    """A triangle mesh as float32 positions, normals (and colours) and uint32 indices (binary in the HTML, ~24-36
    bytes a vertex and 12 a face), instead of a mesh file's text (a COLLADA file takes ~80 bytes a face)."""

    def __init__(self, vertices, faces, normals, colors=None):
        super().__init__(vertices, faces, colors)
        self.normals = np.asarray(normals, dtype=np.float32)

    def lower(self, object_data):
        lowered = super().lower(object_data)
        lowered["data"]["attributes"]["normal"] = mg.pack_numpy_array(self.normals.T)
        return lowered


@functools.lru_cache(maxsize=64)
def _compact_mesh(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The mesh file at ``path`` as one indexed triangle mesh (vertices, faces, vertex normals, vertex colours
    in [0, 1] from the file's materials), computed once per process (the ghost reuses the solid's); None if
    trimesh cannot read it."""
    try:
        import trimesh

        loaded: Any = trimesh.load(path, force="mesh")
        colors: np.ndarray = np.asarray(loaded.visual.to_color().vertex_colors, dtype=np.float64)
        if colors.ndim == 1:  # one colour for the whole mesh
            colors = np.tile(colors, (len(loaded.vertices), 1))
        colors = colors[:, :3] / 255.0
        if colors.shape != np.shape(loaded.vertices):
            colors = np.full(np.shape(loaded.vertices), 0.7)
        mesh: Any = trimesh.Trimesh(loaded.vertices, loaded.faces, vertex_colors=colors, process=False)
        mesh.merge_vertices()
    except Exception as exc:  # noqa: BLE001 - any reader failure: fall back to sending the file
        _log.info("could not read %s with trimesh (%s): sending the file as it is", path, exc)
        return None
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    colors = np.asarray(mesh.visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0
    if len(faces) > MAX_FACES:
        vertices, faces, colors = _cluster(vertices, faces, colors)
        mesh = trimesh.Trimesh(vertices, faces, process=False)
    return (np.asarray(vertices, dtype=np.float32), np.asarray(faces, dtype=np.uint32),
            np.asarray(mesh.vertex_normals, dtype=np.float32), np.asarray(colors, dtype=np.float32))


def _cluster(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray | None = None,
             cells: int = CLUSTER_CELLS) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Vertex clustering (Rossignac and Borrel): the vertices in each cell of a grid with ``cells`` cells along the
    longest side become their mean; faces that collapse are dropped. Moves no surface point by more than a cell's
    diagonal (the longest side / 148 for 256 cells). ``colors`` (V, 3), if given, are averaged the same way."""
    low = vertices.min(axis=0)
    size = max(float((vertices.max(axis=0) - low).max()) / cells, 1e-12)
    keys = np.floor((vertices - low) / size).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    merged = np.zeros((int(inverse.max()) + 1, 3))
    np.add.at(merged, inverse, vertices)
    counts = np.bincount(inverse)[:, None]
    merged /= counts
    mixed = None
    if colors is not None:
        mixed = np.zeros_like(merged)
        np.add.at(mixed, inverse, colors)
        mixed /= counts
    mapped = inverse[faces]
    keep = (mapped[:, 0] != mapped[:, 1]) & (mapped[:, 1] != mapped[:, 2]) & (mapped[:, 0] != mapped[:, 2])
    return merged, mapped[keep], mixed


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
    elif suffix in (".stl", ".obj", ".dae") and os.path.getsize(mesh_path) > LARGE_MESH_BYTES and (
            compact := _compact_mesh(mesh_path)) is not None:
        vertices, faces, normals, colors = compact
        if keep_file_materials:  # the file's colours, per vertex
            geometry = _with_intrinsic(_CompactMesh(vertices, faces, normals, colors), scale)
            return mg.Mesh(geometry, mg.MeshPhongMaterial(vertexColors=True))
        geometry = _with_intrinsic(_CompactMesh(vertices, faces, normals), scale)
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


def draw_robot(vis: meshcat.Visualizer, robot: RobotScene, name: str, ghost: bool) -> list[str | None]:
    """Put the robot's visuals under ROOT/name; returns the node path of each visual (None where not drawn)."""
    paths: list[str | None] = []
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



def draw_robots(vis: meshcat.Visualizer, robot: RobotScene, ghost: bool) -> tuple[list[str | None], list[str | None]]:
    """Clear everything under ROOT, then draw the robot (ROOT/actual) and, with ``ghost``, its translucent ghost
    (ROOT/desired); returns the node paths of each (as :func:`draw_robot`; no ghost: [])."""
    vis[ROOT].delete()
    actual = draw_robot(vis, robot, "actual", ghost=False)
    desired = draw_robot(vis, robot, "desired", ghost=True) if ghost else []
    return actual, desired

def draw_floor(vis: meshcat.Visualizer, x_range: tuple[float, float], width_m: float = 2.0) -> None:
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


def frame_content(vis: meshcat.Visualizer, lo: np.ndarray, hi: np.ndarray, walker: bool) -> np.ndarray:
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


def draw_stance_marker(vis: meshcat.Visualizer) -> str:
    """The red sphere that marks a walker's stance foot; returns its node path."""
    path = f"{ROOT}/stance_foot"
    vis[path].set_object(mg.Mesh(mg.Sphere(MARKER_RADIUS_M), _material(MARKER_RGBA)))
    return path
