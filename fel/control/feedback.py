"""The control law ``u = u_ff + u_fb`` (paper Sec. II-C, II-D) with per-joint feedback roles.

Symbols (per seed; the code carries a leading seed axis S):
    u_ff  feedforward torque, (nv,) [N m]: the robot's inverse dynamics ``f(q_d, qd_d, qdd_d)`` (Eq. 7) by RNEA
    u_fb  feedback torque, (n_roles,) [N m], one per controlled coordinate ``y_j = C_j q + c0_j``:
          tracking     ``Kp_j (q_d,j - y_j) + Kd_j (qd_d,j - ydot_j)``          (Eq. 3, y_j = q_j)
          stabilizing  ``Kp_j (y*_j - y_j) - Kd_j ydot_j``                      (target y*_j: a joint angle, or a
                                                                               link's world angle, e.g. vertical)
    e     the learning error, (nv,) [N m]: ``B (mask * u_fb)``, where ``mask`` keeps the stabilizing feedbacks (fully
          actuated robots) or all of them (underactuated robots), and ``B`` (nv, n_roles) takes each feedback to the
          actuator that delivers it.
The torque applied to the plant is ``u_ff + B u_fb``, held over each control period (zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.config.core import ExperimentConfig
from fel.model.robot import Robot


@dataclass(frozen=True)
class FeedbackLaw:
    """PD feedback on controlled coordinates ``y = C q + c0`` (one per configured joint).

    Attributes:
        names: joint names, one per role, in config order.
        roles: ``"track"`` or ``"stabilize"`` per role.
        kp, kd: (n_roles,) gains [N m/rad], [N m s/rad].
        selection: C, (n_roles, nv).
        offset: c0, (n_roles,) [rad].
        target: (n_roles,) stabilizing targets y* [rad]; NaN for tracking roles.
        actuation: B, (nv, n_roles).
        error_mask: (n_roles,) 1.0 where the feedback is part of the learning error.
        joints: (n_roles,) velocity index of each role's joint (its primitive drives that joint).
    """

    names: tuple[str, ...]
    roles: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    selection: np.ndarray
    offset: np.ndarray
    target: np.ndarray
    actuation: np.ndarray
    error_mask: np.ndarray
    joints: np.ndarray

    @property
    def tracking(self) -> np.ndarray:
        return np.array([r == "track" for r in self.roles])

    @property
    def stabilizing(self) -> np.ndarray:
        return ~self.tracking

    def feedback_base(self, q_d: np.ndarray, qd_d: np.ndarray) -> np.ndarray:
        """The part of ``u_fb`` known before the plant moves: ``Kp (r - c0) + Kd r_dot``, (S, N, n_roles).

        ``q_d``, ``qd_d``: (S, N, n_roles) the primitive's desired angle and velocity of each role's joint.
        Tracking roles take ``r = q_d``, ``r_dot = qd_d``; stabilizing roles the target and zero.
        """
        track = self.tracking
        reference = np.where(track, q_d, self.target)
        rate = np.where(track, qd_d, 0.0)
        return self.kp * (reference - self.offset) + self.kd * rate

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Kp C, Kd C)``, each (n_roles, nv): ``u_fb = base - (Kp C) q - (Kd C) v``."""
        return self.kp[:, None] * self.selection, self.kd[:, None] * self.selection

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        """``y = C q + c0`` for q of shape (..., nv)."""
        return q @ self.selection.T + self.offset

    def error_projection(self) -> np.ndarray:
        """Orthogonal projector (nv, nv) onto the torque directions the learning error lives in."""
        columns = self.actuation[:, self.error_mask > 0]
        return columns @ np.linalg.pinv(columns)


def build_feedback_law(config: ExperimentConfig, robot: Robot) -> FeedbackLaw:
    """The feedback law of a config: coordinates, gains, actuation and error mask of every configured joint."""
    source = config.source
    n_roles = len(config.joints)
    selection = np.zeros((n_roles, robot.nv))
    offset = np.zeros(n_roles)
    target = np.full(n_roles, np.nan)
    actuation = np.zeros((robot.nv, n_roles))
    joints = np.zeros(n_roles, dtype=int)
    for j, joint in enumerate(config.joints):
        index = robot.joint_index(joint.name, f"joints.{joint.name}", source)
        joints[j] = index
        actuation[index, j] = 1.0
        if joint.role == "stabilize" and joint.target.frame is not None:
            angle = robot.linear_frame_angle(joint.target.frame, joint.target.axis, joint.target.reference,
                                             f"joints.{joint.name}.target.frame", source)
            selection[j] = angle.gradient
            offset[j] = angle.offset
        else:
            selection[j, index] = 1.0
        if joint.role == "stabilize":
            target[j] = joint.target.angle
    stabilizing = np.array([j.role == "stabilize" for j in config.joints])
    error_mask = (stabilizing if config.learning.error == "stabilizing" else np.ones(n_roles, bool)).astype(float)
    return FeedbackLaw(names=tuple(j.name for j in config.joints), roles=tuple(j.role for j in config.joints),
                       kp=np.array([j.kp for j in config.joints]), kd=np.array([j.kd for j in config.joints]),
                       selection=selection, offset=offset, target=target, actuation=actuation,
                       error_mask=error_mask, joints=joints)


def initial_plant_state(law: FeedbackLaw, q_d: np.ndarray, qd_d: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """Plant state that starts on the control law: tracking coordinates at ``q_d``/``qd_d``, stabilized ones at
    their target at rest. ``q_d``, ``qd_d``: (S, n_roles) at step 0. Returns ``(q, v)``, each (S, nv)."""
    track = law.tracking
    y = np.where(track, q_d, law.target) - law.offset
    ydot = np.where(track, qd_d, 0.0)
    solve = np.linalg.pinv(law.selection)  # exact where C is square and invertible (fixed-base, all joints given)
    return y @ solve.T, ydot @ solve.T
