"""Checks of a parsed ``walker:`` section against the rest of its config, made when the walker is built: its
``joints`` are its absolute angles (:func:`walker_angle_names`, :func:`check_walker_joints`), and ground changes and
pushes fall inside the run (:func:`check_late_changes`, :func:`warn_late_push`). The section itself is parsed in
:mod:`fel.config.walker`."""

from __future__ import annotations

import logging
from typing import Any

from fel.config.walker import ANGLES
from fel.errors import ConfigError

log = logging.getLogger(__name__)


def warn_late_push(config: Any, cycles: int) -> None:
    """Warn (log) when ``walker.push`` starts at or after the end of a run of ``cycles`` cycles: it never happens."""
    walker = getattr(config, "walker", None)
    push = getattr(walker, "push", None)
    period = config.primitive.period
    if push is None or period is None or push.time < cycles * period:
        return
    log.warning("%s: walker.push at %g s never happens: the run ends at %g s (%d cycles of %g s); push earlier or "
                "run more cycles", config.source, push.time, cycles * period, cycles, period)


def check_late_changes(config: Any, cycles: int) -> None:
    """Refuse ``walker.changes`` at or after the end of a run of ``cycles`` cycles (``cycles * primitive.period``
    [s]): they would never happen (as ``plant.changes`` past the last cycle are refused)."""
    walker = getattr(config, "walker", None)
    period = config.primitive.period
    if walker is None or period is None:
        return
    end = cycles * period
    late = [change.time for change in walker.changes if change.time >= end]
    if late:
        raise ConfigError(config.source, "walker.changes", f"changes at {', '.join(f'{t:g}' for t in late)} s come "
                                                           f"at or after the end of the run ({end:g} s: {cycles} "
                                                           f"cycles of {period:g} s): they would never happen",
                          "move them before the end, or run more cycles (run.cycles, --cycles)")


def walker_angle_names(links: tuple[str, ...] | None, k: int) -> tuple[str, ...]:
    """The walker's coordinates (its ``joints`` entries), in order: the stance leg's links hip to foot, the swing
    leg's, the torso. One-joint legs without ``links``: ``stance``, ``swing``, ``torso`` (:data:`ANGLES`); else
    ``stance_<link>``, ``swing_<link>`` for each link name, and ``torso``."""
    if links is None and k == 1:
        return ANGLES
    assert links is not None and len(links) == k
    return tuple(f"{role}_{link}" for role in ("stance", "swing") for link in links) + ("torso",)


def check_walker_joints(config: Any, names: tuple[str, ...] = ANGLES) -> None:
    """A walker config's ``joints`` (an ExperimentConfig's) are its absolute angles ``names``
    (:func:`walker_angle_names`), in this order; each tracks its primitive or is stabilized at a target angle
    (``target: {angle: ...}``, no frame), the torso is stabilized and only the torso learns. Raises ConfigError
    naming the key."""
    source, joints = config.source, config.joints
    given = tuple(j.name for j in joints)
    if given != names:
        raise ConfigError(source, "joints", f"a walker's joints are its absolute angles {list(names)} in this "
                                            f"order, got {list(given)}",
                          f"name the entries {', '.join(names)} (see fel/config/walker.py)")
    for joint in joints:
        if joint.role not in ("track", "stabilize"):
            raise ConfigError(source, f"joints.{joint.name}.role", f"a walker's angle tracks its primitive or is "
                                                                   f"stabilized at a target, got {joint.role}",
                              "use 'role: track' or 'role: stabilize' with 'target: {angle: ...}'")
        if joint.role == "stabilize" and (joint.target is None or joint.target.frame is not None
                                          or joint.target.angle is None):
            raise ConfigError(source, f"joints.{joint.name}.target.frame", "a walker's angle is stabilized at its "
                                                                           "world angle; a frame target does not "
                                                                           "apply",
                              "give 'target: {angle: pi/6}' only")
    if joints[-1].role != "stabilize":
        raise ConfigError(source, "joints.torso.role", "the torso is stabilized at a target (its primitive is "
                                                       "the learned forward trajectory)",
                          "set 'role: stabilize' and 'target: {angle: ...}' on torso")
    learning = [j.name for j in joints if j.learn]
    if learning != ["torso"]:
        raise ConfigError(source, "joints", f"only the torso primitive can learn on a walker, got learn: true on "
                                            f"{learning}", "set 'learn: true' on torso only")
