"""A walker's config checked against its robot's size and gait, when the walker is built (``fel check``, ``fel run``):
each foot frame on its leg, the fall height from the legs' length, and the leg gait above the fall height.

The legs' straight height. At ``q = 0`` a walker's legs hang straight down from the hip (the URDF convention of
docs/add-your-walker.md): the hip's height above a foot is then the sum of the leg's link lengths, the most a point
foot on the ground can hold it up. It is read from the URDF as the foot frame's depth below the base at ``q = 0``,
``L = -z_foot(q = 0)`` [m] (the base's x and z are coordinates: the hip's height above the stance foot is
``q_z - z_foot``, as :func:`fel.walker.ground.fall_reason` measures it); the walker's ``L`` is the shorter leg's.

``walker.fall.min_hip_height``: given, it must be below ``L`` (at or above it every seed would "fall" at once);
not given, it is :data:`~fel.config.walker.DEFAULT_FALL_FRACTION` ``= 0.8`` of ``L`` (0.8 m for the shipped 1 m
legs, which the old fixed default was sized for). Either way the leg gait must keep the hip above it
(:func:`check_gait_height`): the stance leg's angles of the leg primitives' first cycle (seed ``run.seed``'s; a
stabilized leg angle at its target) put the hip at ``Q(th)``'s height above the stance foot
(:meth:`fel.walker.pinned.PinnedStance.configuration`), and the lowest of these over the cycle must be above the fall
height (else every seed that tracks the gait would fall there).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pinocchio as pin

from fel.config.walker import DEFAULT_FALL_FRACTION, WalkerConfig
from fel.errors import ConfigError
from fel.walker.model_plans import REPLAN_CHANGE, ModelPlanner

__all__ = ["check_feet", "check_gait_height", "gait_hip_heights", "sized_walker", "straight_heights"]


def check_feet(source: Any, model: pin.Model, walker: WalkerConfig) -> None:
    """Refuse a ``walker.legs.<leg>.foot`` frame that does not move with the last joint of that leg's chain (the
    frames and joints exist: the caller checked them), naming the key and the joint it is on."""
    for leg, cfg in walker.legs.items():
        last = model.getJointId(cfg.joints[-1])
        carrier = model.frames[model.getFrameId(cfg.foot)].parentJoint
        if carrier == last:
            continue
        on_last = [f.name for f in model.frames if f.parentJoint == last and f.type == pin.FrameType.BODY]
        child = on_last[0] if on_last else "its child link"
        raise ConfigError(source, f"walker.legs.{leg}.foot",
                          f"frame '{cfg.foot}' moves with joint '{model.names[carrier]}', not with "
                          f"'{cfg.joints[-1]}', the last joint of leg {leg}'s chain {list(cfg.joints)}",
                          f"attach the foot below '{cfg.joints[-1]}' (a fixed joint from '{child}' to the foot's "
                          f"link, at the chain's end), or name a frame there ({', '.join(on_last) or 'none'}); list "
                          "the chain from the hip to the joint that carries the foot")


def straight_heights(model: pin.Model, walker: WalkerConfig) -> dict[str, float]:
    """[m] each leg's straight height: its foot frame's depth below the base at ``q = 0`` (module docstring)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    return {leg: float(-data.oMf[model.getFrameId(cfg.foot)].translation[2]) for leg, cfg in walker.legs.items()}


def sized_walker(source: Any, model: pin.Model, walker: WalkerConfig) -> WalkerConfig:
    """``walker`` with its feet checked (:func:`check_feet`) and ``fall.min_hip_height`` given a value: the config's,
    refused at or above the legs' straight height ``L``, or ``DEFAULT_FALL_FRACTION * L`` (module docstring).
    Raises ConfigError naming the key."""
    check_feet(source, model, walker)
    heights = straight_heights(model, walker)
    leg = min(heights, key=lambda name: heights[name])
    height = heights[leg]
    if height <= 0.0:
        raise ConfigError(source, f"walker.legs.{leg}.foot", f"frame '{walker.legs[leg].foot}' is {-height:.3g} m "
                          "above the base at q = 0: the legs must hang straight down from the hip at q = 0",
                          "put the foot frame at the chain's end below the hip (origin xyz='0 0 -length')")
    fall = walker.fall
    given = fall.min_hip_height
    if given is None:
        return dataclasses.replace(walker, fall=dataclasses.replace(fall, min_hip_height=DEFAULT_FALL_FRACTION
                                                                    * height))
    if given >= height:
        raise ConfigError(source, "walker.fall.min_hip_height",
                          f"{given:g} m is at or above the hip's height on straight legs, {height:.4g} m (leg {leg}'s "
                          f"foot frame '{walker.legs[leg].foot}' below the hip at q = 0): every seed would fall at "
                          "once", f"give a height below the hip's lowest while it walks, e.g. 'fall: {{min_hip_height: "
                                  f"{DEFAULT_FALL_FRACTION * height:.3g}}}' ({DEFAULT_FALL_FRACTION:g} of the "
                                  "straight legs, the default when the key is left out)")
    return walker


def gait_hip_heights(experiment: Any) -> np.ndarray:
    """(N,) [m] the hip's height above the stance foot over the leg primitives' first cycle (seed ``run.seed``'s
    weights), the stance leg's tracked angles on their primitives and stabilized ones at their targets."""
    theta, g = experiment.initial_weights(experiment.config.run.seed)
    primitive, pinned = experiment.primitive, experiment.pinned
    with np.errstate(all="ignore"):
        cycle = primitive.cycle(theta[None], g[None], primitive.settle(theta[None], g[None])).q[0]
    heights = np.empty(len(cycle))
    for k, angles in enumerate(cycle):
        stance = experiment.stance_leg(k)
        th = np.where(experiment.tracking, angles[pinned.roles(stance)], experiment.targets)
        heights[k] = pinned.configuration(th, stance, np.zeros(2))[experiment.base_z]  # the foot at (0, 0)
    return heights


def check_gait_height(experiment: Any) -> None:
    """Refuse a leg gait that takes the hip below ``walker.fall.min_hip_height`` (module docstring), naming the key,
    where and how low, and a height that passes."""
    config, fall = experiment.config, experiment.walker.fall
    heights = gait_hip_heights(experiment)
    if not np.isfinite(heights).all():
        return  # a gait that is not finite: the run records its divergence
    k = int(np.argmin(heights))
    lowest = float(heights[k])
    if lowest >= fall.min_hip_height:
        return
    given = config.walker.fall.min_hip_height is not None
    origin = "" if given else (f" (its default, {DEFAULT_FALL_FRACTION:g} of the legs' straight height; a knee'd "
                               "walker's bent stance knee lowers the hip)")
    raise ConfigError(config.source, "walker.fall.min_hip_height",
                      f"the leg gait lowers the hip to {lowest:.3f} m above the stance foot at t = "
                      f"{k * experiment.dt:.3g} s of the walk cycle, below walker.fall.min_hip_height = "
                      f"{fall.min_hip_height:.3g} m{origin}: every seed that tracks the gait would fall there",
                      f"set it below {lowest:.3f} m, e.g. 'fall: {{min_hip_height: {0.8 * lowest:.2g}}}' (80 % of "
                      "the gait's lowest), or check the leg gait")


def check_summary(experiment: Any) -> list[str]:
    """What ``fel check`` prints of a built walker: its legs and fall heights, its actuators, its stabilizer."""
    walker, fall, pinned = experiment.walker, experiment.walker.fall, experiment.pinned
    heights = straight_heights(experiment.robot.model, walker)
    given = experiment.config.walker.fall.min_hip_height is not None
    chains = "; ".join(f"{leg} {', '.join(cfg.joints)} -> {cfg.foot}" for leg, cfg in walker.legs.items())
    lines = [f"legs: {pinned.links} joint(s) each ({chains}), {min(heights.values()):.4g} m from hip to foot "
             f"straight; angles {', '.join(experiment.angle_names)}",
             f"fall: hip below {fall.min_hip_height:.4g} m ({'given' if given else 'default'}; the leg gait's lowest "
             f"{float(np.min(gait_hip_heights(experiment))):.4g} m) or torso beyond {fall.max_torso_angle:.4g} rad",
             f"actuators: {', '.join(experiment.actuator_names)} "
             f"({'every angle driven' if experiment.exact_actuation else 'underactuated: B_theta T != I'})"]
    lqr = experiment.lqr
    if lqr is None:
        lines.append(f"stabilizer: pd (the joints' kp and kd); switch: {walker.switch}")
    else:
        orbit = lqr.orbit
        lead = f", touchdown {1e3 * orbit.lead:.3g} ms before the clock's switch" if orbit.lead else ""
        lines.append(f"stabilizer: lqr about the zero-dynamics orbit (torso {orbit.th[:, -1].min():.4f} .. "
                     f"{orbit.th[:, -1].max():.4f} rad{lead}), closed-loop monodromy radius "
                     f"{lqr.spectral_radius:.3g} (open loop {lqr.open_loop_radius:.3g}); switch: {walker.switch}")
    planner = experiment.planner
    if isinstance(planner, ModelPlanner):  # learning.model.learn
        links = experiment.robot.body_links
        lines.append(f"model: learns {', '.join(links[b] for b in planner.bodies)} from every step without a "
                     f"touchdown; a seed re-plans when its model's gravity torque on its orbit moves "
                     f"{100 * REPLAN_CHANGE:g} %")
    return lines
