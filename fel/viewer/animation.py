"""Animation of saved rollouts: one meshcat animation frame per saved sample, played at real time in a loop.

The selected cycles play one after the other. The actual motion ``q`` is drawn solid, the desired motion ``q_d`` as a
ghost on top of it or beside it. Walkers: each cycle is shifted along x so that its mean base position is at x = 0
(the base still moves within a cycle), and the stance foot carries a marker.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.viewer._meshcat import Animation, AnimationClip, AnimationTrack, meshcat
from fel.viewer.errors import ViewerError
from fel.viewer.run_folder import RunRollouts, Selection
from fel.viewer.scene import RobotScene, check_desired, draw_floor, draw_robots, draw_stance_marker, frame_content

_log = logging.getLogger(__name__)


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


@dataclass(frozen=True)
class _Frames:
    """World placements to animate, one row per frame (F frames, G visuals)."""

    actual: np.ndarray  # (F, G, 4, 4) visuals of the actual motion
    ghost: np.ndarray | None  # (F, G, 4, 4) visuals of the desired motion; None: not drawn
    marker: np.ndarray | None  # (F, 3) stance foot position [m]; walkers only
    marker_on: np.ndarray | None  # (F,) bool: a stance foot is known
    dts: np.ndarray  # positive, finite sample spacings [s]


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
    quaternions = [pin.Quaternion(r).coeffs() for r in rotations.reshape(-1, 3, 3)]
    return np.array(quaternions).reshape(rotations.shape[:-2] + (4,))


def check_joint_names(robot: RobotScene, run: RunRollouts) -> None:
    expected = robot.config_joint_names
    if tuple(run.joint_names) != expected:
        raise ViewerError(
            f"rollouts.npz joint_names {list(run.joint_names)} do not match the configuration of {robot.urdf.name} "
            f"(root_joint {run.root_joint!r}): {list(expected)}"
        )


def _placements(robot: RobotScene, q: np.ndarray, contact_ids) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Visual placements (N, G, 4, 4), base positions (N, 3) and contact frame positions (N, K, 3) for q (N, nq)."""
    poses, bases, feet = [], [], []
    for qi in q:
        visuals, frames, base = robot.placements(qi, contact_ids)
        poses.append(visuals)
        bases.append(base)
        feet.append(frames)
    n = len(q)
    return (np.array(poses).reshape(n, -1, 4, 4), np.array(bases).reshape(n, 3),
            np.array(feet).reshape(n, len(contact_ids), 3))


def _cycle_frames(
    robot: RobotScene, run: RunRollouts, seed_index: int, position: int, what: str, desired: str, contact_ids
) -> _Frames:
    """The frames of one saved cycle (``what`` names it in warnings)."""
    t = run.t[seed_index, position]
    q = _finite_rows(run.q[seed_index, position], what + " q")
    poses, bases, feet = _placements(robot, q, contact_ids)
    poses_d = None
    if desired != "none":
        qd = _finite_rows(run.q_desired[seed_index, position], what + " q_desired")
        poses_d = np.array([robot.placements(qi)[0] for qi in qd]).reshape(len(t), -1, 4, 4)
    marker = marker_on = None
    if run.is_walker:  # centre the cycle's mean base x on 0; the base still moves within the cycle
        shift = -float(np.mean(bases[:, 0]))
        poses[:, :, 0, 3] += shift
        if poses_d is not None:
            poses_d[:, :, 0, 3] += shift
        stance = run.stance_foot[seed_index, position]
        marker_on = (stance >= 0) & (stance < len(contact_ids))
        marker = np.zeros((len(t), 3))
        marker[marker_on] = feet[np.flatnonzero(marker_on), stance[marker_on]]
        marker[:, 0] += shift
    dt = np.diff(t)
    return _Frames(poses, poses_d, marker, marker_on, dt[np.isfinite(dt) & (dt > 0)])


def _join(cycles: list[_Frames], desired: str) -> _Frames:
    """The cycles one after the other; the ghost moved beside the robot for ``desired == "beside"``."""
    actual = np.concatenate([c.actual for c in cycles])
    ghost = None if cycles[0].ghost is None else np.concatenate([c.ghost for c in cycles])
    if desired == "beside":  # shift the ghost along +x, clear of the actual robot's reach
        reach = np.ptp(actual[:, :, 0, 3]) if actual.shape[1] else 1.0
        ghost = ghost.copy()
        ghost[:, :, 0, 3] += reach + 0.6
    walker = cycles[0].marker is not None
    return _Frames(
        actual=actual,
        ghost=ghost,
        marker=np.concatenate([c.marker for c in cycles]) if walker else None,
        marker_on=np.concatenate([c.marker_on for c in cycles]) if walker else None,
        dts=np.concatenate([c.dts for c in cycles]),
    )


def _draw_scene(vis: meshcat.Visualizer, robot: RobotScene, frames: _Frames) -> tuple[list, str | None]:
    """Draw the robots (and a walker's marker and floor), frame the view, pose the first frame.

    Returns the animation tracks [(node path, (F, 4, 4) placements)] and the marker's path (None: no marker).
    """
    walker = frames.marker is not None
    actual_paths, ghost_paths = draw_robots(vis, robot, ghost=frames.ghost is not None)
    tracks = [(p, frames.actual[:, g]) for g, p in enumerate(actual_paths) if p is not None]
    tracks += [(p, frames.ghost[:, g]) for g, p in enumerate(ghost_paths) if p is not None]

    points = list(robot.bounds(frames.actual))
    if frames.ghost is not None:
        points += list(robot.bounds(frames.ghost))
    marker_path = None
    if walker:
        marker_path = draw_stance_marker(vis)
        homogeneous = np.tile(np.eye(4), (len(frames.marker), 1, 1))
        homogeneous[:, :3, 3] = frames.marker
        tracks.append((marker_path, homogeneous))
        points.append(frames.marker)
    stacked = np.vstack(points)
    lo, hi = stacked.min(axis=0) - 0.1, stacked.max(axis=0) + 0.1
    if walker:
        draw_floor(vis, (float(lo[0]), float(hi[0])))
        lo[2] = min(lo[2], 0.0)
    frame_content(vis, lo, hi, walker)

    for path, poses in tracks:  # the first frame, for a browser that is not playing the animation
        vis[path].set_transform(poses[0])
    return tracks, marker_path


def _set_animation(
    vis: meshcat.Visualizer, tracks: list, n_frames: int, fps: float, marker_path: str | None, marker_on, loop: bool
) -> None:
    animation = Animation(default_framerate=fps)
    frames = list(range(n_frames))
    for path, poses in tracks:
        clip = AnimationClip(fps=fps)
        clip.tracks["position"] = AnimationTrack("position", "vector3", frames, poses[:, :3, 3].tolist())
        clip.tracks["quaternion"] = AnimationTrack(
            "quaternion", "quaternion", frames, _quaternions_xyzw(poses[:, :3, :3]).tolist()
        )
        animation.clips[vis[path].path] = clip
    if marker_path is not None and not marker_on.all():
        visible = [bool(v) for v in marker_on]
        animation.clips[vis[marker_path].path].tracks["visible"] = AnimationTrack("visible", "bool", frames, visible)
    vis.set_animation(animation, play=True, repetitions=math.inf if loop else 1)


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
    check_desired(desired)
    robot = robot or RobotScene(run.urdf, run.package_dirs, run.root_joint)
    check_joint_names(robot, run)
    contact_ids = [robot.frame_id(name) for name in run.contact_frames] if run.is_walker else []
    labels = selection.labels(run)
    seed = selection.seed_index
    cycles = [
        _cycle_frames(robot, run, seed, position, f"seed {selection.seed} {label}", desired, contact_ids)
        for position, label in zip(selection.cycle_positions, labels)
    ]
    frames = _join(cycles, desired)
    fps = 1.0 / (float(np.median(frames.dts)) if frames.dts.size else 1.0 / 30)
    starts = np.concatenate([[0], np.cumsum([len(c.actual) for c in cycles])]) / fps
    segments = tuple((label, float(starts[k]), float(starts[k + 1])) for k, label in enumerate(labels))
    n_frames = frames.actual.shape[0]

    tracks, marker_path = _draw_scene(vis, robot, frames)
    _set_animation(vis, tracks, n_frames, fps, marker_path, frames.marker_on, loop)
    _log.info(
        "animation of %s seed %d: %d frames at %.1f fps over %d visuals (%s)",
        run.run_dir, selection.seed, n_frames, fps, len(tracks), "; ".join(label for label, _, _ in segments),
    )
    return Playback(n_frames=n_frames, fps=fps, segments=segments, nodes=tuple(p for p, _ in tracks))
