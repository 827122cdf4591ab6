"""Checks of a fixed-base config against its robot's model, made before anything is simulated.

1. Coverage: every movable joint of a fixed-base robot has a role, and every joint is actuated (URDF effort limit
   > 0): fel feeds the inverse dynamics ``u_ff = f(q_d, qd_d, qdd_d)`` to all joints, so a passive joint cannot be
   represented.
2. Sampled-loop stability of each PD role at the control rate, from the mass matrix at the nominal configuration.

The stability estimate treats each role ``j`` as a unit double integrator: its feedback torque enters through the
actuation column ``B_j`` and moves its coordinate ``y_j = C_j q`` with the effective inertia
``m_j = 1 / (C M^-1 B)_jj`` [kg m^2] (the other joints free, which is what they are at the high frequencies where a
sampled loop fails). The torque ``u_k = -Kp y_k - Kd ydot_k`` is held over each control period ``dt``, so the exact
sampled system is ``x_{k+1} = (Phi - Gamma K) x_k`` with ``Phi = [[1, dt], [0, 1]]``, ``Gamma = [dt^2/2, dt] / m``,
``K = [Kp, Kd]``. Its eigenvalues lie inside the unit circle exactly when ``Kp dt / 2 < Kd < 2 m / dt``
(Jury's test on the characteristic polynomial). Gravity and velocity terms are left out: they matter at low
frequencies, where the continuous-time gains decide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.config import ExperimentConfig
from fel.errors import ConfigError
from fel.feedback import FeedbackLaw, initial_plant_state
from fel.robot import Robot


def check_roles(config: ExperimentConfig, robot: Robot) -> None:
    """Every joint of the fixed-base robot is actuated and has exactly one role, or a :class:`ConfigError`."""
    source = config.source
    effort = robot.effort_limit
    configured = {j.name for j in config.joints}
    for joint in config.joints:
        index = robot.joint_index(joint.name, f"joints.{joint.name}", source)
        if effort[index] <= 0:
            raise ConfigError(source, f"joints.{joint.name}",
                              f"joint '{joint.name}' is unactuated: its effort limit in {robot.urdf.name} is "
                              f"{effort[index]:g}, so no motor can deliver its feedback",
                              "give it an actuator (a positive <limit effort=...> in a copy of the URDF), or make it "
                              "type=\"fixed\" there")
    unactuated = [name for name in robot.joint_names
                  if name not in configured and effort[robot.joint_index(name)] <= 0]
    if unactuated:
        raise ConfigError(source, "robot.urdf",
                          f"joints {', '.join(unactuated)} of {robot.urdf.name} are unactuated (effort limit 0); "
                          "fel drives every joint of a fixed-base robot with the inverse dynamics",
                          "give them a positive <limit effort=...> in a copy of the URDF, or make them "
                          "type=\"fixed\" there")
    missing = [name for name in robot.joint_names if name not in configured]
    if missing:
        which = f"joint {missing[0]} has" if len(missing) == 1 else f"joints {', '.join(missing)} have"
        raise ConfigError(source, "joints", f"the actuated {which} no role (in {robot.urdf.name})",
                          "give each a role under 'joints:'; to hold one still, e.g. "
                          f"'{missing[0]}: {{role: track, kp: 10, kd: 1, init: {{constant: {{baseline: 0.0}}}}}}'")


@dataclass(frozen=True)
class LoopEstimate:
    """The sampled PD loop of one role at the nominal configuration."""

    name: str
    inertia: float  # m_j [kg m^2] ([kg] prismatic); < 0: the feedback pushes the wrong way; NaN: it cannot move y_j
    radius: float  # spectral radius of the sampled loop [1]; >= 1 is unstable


def sampled_pd_transition(kp: float, kd: float, inertia: float, dt: float) -> np.ndarray:
    """State transition (2, 2) of ``[y, ydot]`` over one control period: a double integrator with inertia ``m``
    [kg m^2] under the torque ``-kp y - kd ydot`` sampled and held for ``dt`` [s]."""
    phi = np.array([[1.0, dt], [0.0, 1.0]])
    gamma = np.array([[0.5 * dt**2], [dt]]) / inertia
    return phi - gamma @ np.array([[kp, kd]])


def spectral_radius(matrix: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def stable_kd_range(kp: float, inertia: float, dt: float) -> tuple[float, float]:
    """The open interval of ``kd`` [N m s/rad] for which the sampled loop is stable: ``(kp dt / 2, 2 m / dt)``."""
    return 0.5 * kp * dt, 2.0 * inertia / dt


def nominal_configuration(law: FeedbackLaw, baselines: np.ndarray, nv: int) -> np.ndarray:
    """``q`` (nv,) with tracking coordinates at their primitive's baseline ``g`` (n_roles,) [rad] and stabilized
    ones at their target."""
    q, _ = initial_plant_state(law, baselines[None], np.zeros((1, len(baselines))), nv)
    return q[0]


def estimate_loops(law: FeedbackLaw, mass: np.ndarray, dt: float) -> list[LoopEstimate]:
    """Each role's effective inertia ``1 / (C M^-1 B)_jj`` and the spectral radius of its sampled loop."""
    gain = np.diag(law.selection @ np.linalg.solve(mass, law.actuation))
    estimates = []
    scale = np.abs(gain).max()
    for j, name in enumerate(law.names):
        if abs(gain[j]) <= 1e-12 * scale:
            estimates.append(LoopEstimate(name=name, inertia=np.nan, radius=np.inf))
            continue
        inertia = 1.0 / gain[j]
        radius = spectral_radius(sampled_pd_transition(law.kp[j], law.kd[j], inertia, dt))
        estimates.append(LoopEstimate(name=name, inertia=float(inertia), radius=radius))
    return estimates


def check_gains(config: ExperimentConfig, law: FeedbackLaw, mass: np.ndarray) -> list[LoopEstimate]:
    """Reject PD gains whose sampled loop is unstable at ``control.rate_hz``; return the estimates otherwise.

    Args:
        config: The experiment (gains, control rate, source file for messages).
        law: Its feedback law.
        mass: M at the nominal configuration (nv, nv) [kg m^2].
    """
    rate = config.control.rate_hz
    dt = 1.0 / rate
    estimates = estimate_loops(law, mass, dt)
    for j, loop in enumerate(estimates):
        if loop.radius < 1.0:
            continue
        key = f"joints.{loop.name}"
        kp, kd = float(law.kp[j]), float(law.kd[j])
        if not np.isfinite(loop.inertia):
            raise ConfigError(config.source, f"{key}.target",
                              f"the feedback of '{loop.name}' cannot move its coordinate: the controlled angle does "
                              "not depend on this joint", "stabilize a frame (link) that this joint moves")
        if loop.inertia < 0:
            raise ConfigError(config.source, f"{key}.target",
                              f"the feedback of '{loop.name}' pushes its coordinate away from the target: turning "
                              "the joint positive makes the controlled angle smaller (about the given axis)",
                              "reverse target.axis and negate target.angle (the world angle measured about the "
                              "opposite axis)")
        low, high = stable_kd_range(kp, loop.inertia, dt)
        where = (f"the sampled PD loop of '{loop.name}' is unstable at control.rate_hz = {rate:g} "
                 f"(spectral radius {loop.radius:.3g} >= 1; effective inertia {loop.inertia:.4g} kg m^2 at the "
                 f"nominal configuration; stable for {low:.3g} < kd < {high:.4g}, i.e. kp*dt/2 < kd < 2*m/dt)")
        if kd >= high:
            raise ConfigError(config.source, f"{key}.kd", f"kd = {kd:g} is too high: {where}",
                              f"lower {key}.kd below {high:.3g} (e.g. {0.5 * high:.3g}), or raise control.rate_hz "
                              f"above {kd / (2.0 * loop.inertia):.4g}")
        raise_kd = f"raise {key}.kd above {low:.3g} (and below {high:.3g})"
        raise ConfigError(config.source, f"{key}.kp", f"kp = {kp:g} is too high for kd = {kd:g}: {where}",
                          f"lower {key}.kp below {2.0 * kd / dt:.4g}, or {raise_kd}" if kd > 0 else
                          f"{raise_kd}: under a zero-order hold a PD loop needs damping")
    return estimates
