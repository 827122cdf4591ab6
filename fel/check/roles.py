"""Coverage of a fixed-base config: every movable joint of the robot has a role, and every joint is actuated (URDF
effort limit > 0). fel feeds the inverse dynamics ``u_ff = f(q_d, qd_d, qdd_d)`` to all joints, so a passive joint
cannot be represented."""

from __future__ import annotations

from fel.config.core import ExperimentConfig
from fel.errors import ConfigError
from fel.model.robot import Robot
from fel.model.urdf import mimic_joints


def check_roles(config: ExperimentConfig, robot: Robot) -> None:
    """Every joint of the fixed-base robot is actuated and has exactly one role, or a :class:`ConfigError` (the
    first of :func:`role_problems`)."""
    problems = role_problems(config, robot)
    if problems:
        raise problems[0]


def role_problems(config: ExperimentConfig, robot: Robot) -> list[ConfigError]:
    """Every joint given a role but unactuated, every unactuated joint without one, every actuated joint without a
    role: all of them, in that order (``fel check`` reports them at once)."""
    source = config.source
    effort = robot.effort_limit
    configured = {j.name for j in config.joints}
    problems = []
    for joint in config.joints:
        index = robot.joint_index(joint.name, f"joints.{joint.name}", source)
        if effort[index] <= 0:
            problems.append(ConfigError(source, f"joints.{joint.name}",
                                        f"joint '{joint.name}' is unactuated: its effort limit in {robot.urdf.name} "
                                        f"is {effort[index]:g}, so no motor can deliver its feedback",
                                        "give it an actuator (a positive <limit effort=...> in a copy of the URDF), "
                                        "or make it type=\"fixed\" there"))
    unactuated = [name for name in robot.joint_names
                  if name not in configured and effort[robot.joint_index(name)] <= 0]
    if unactuated:
        problems.append(ConfigError(source, "robot.urdf",
                                    f"joints {', '.join(unactuated)} of {robot.urdf.name} are unactuated (effort "
                                    "limit 0); fel drives every joint of a fixed-base robot with the inverse dynamics",
                                    "give them a positive <limit effort=...> in a copy of the URDF, or make them "
                                    "type=\"fixed\" there"))
    missing = [name for name in robot.joint_names if name not in configured and name not in unactuated]
    if missing:
        which = f"joint {missing[0]} has" if len(missing) == 1 else f"joints {', '.join(missing)} have"
        mimics = mimic_joints(robot.urdf)
        mimic = "; ".join(f"'{name}' mimics '{mimics[name]}' in the URDF, which fel ignores (every joint is "
                          "independent)" for name in missing if name in mimics)
        problems.append(ConfigError(source, "joints", f"the actuated {which} no role (in {robot.urdf.name})"
                                    + (f"; {mimic}" if mimic else ""),
                                    "give each a role under 'joints:'; to hold one still, e.g. "
                                    f"'{missing[0]}: {{role: track, kp: 10, kd: 1, init: {{constant: {{baseline: "
                                    "0.0}}}'"))
    return problems
