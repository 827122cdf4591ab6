"""When a fixed-base run has left the meaningful region, and why: the checks made at the end of every cycle.

A seed diverges when its cycle has a NaN state, a stabilized coordinate farther than ``run.max_angle_error`` [rad]
from its target, a joint far past its URDF limit, or a torque far beyond its URDF effort limit. It is recorded in
the result (``diverged``, ``diverged_cycle``, ``divergence_reason``), never raised.
"""

from __future__ import annotations

import math

import numpy as np

from fel.control.feedback import FeedbackLaw
from fel.model.robot import Robot

LIMIT_OVERSHOOT = 0.25  # a joint this fraction of its URDF range past a limit counts as diverged [1]
EFFORT_OVERSHOOT = 10.0  # a torque this many times the URDF effort limit counts as diverged [1]


class DivergenceCheck:
    """The end-of-cycle checks of one robot and feedback law."""

    def __init__(self, robot: Robot, law: FeedbackLaw, max_angle_error: float, plant_differs: bool = False):
        self.robot = robot
        self.plant_differs = plant_differs  # a plant: section makes the world differ from the model (another cause)
        self.law = law
        self.max_angle_error = max_angle_error
        self.stabilizing = law.stabilizing

    def diverged(self, q_log: np.ndarray, q: np.ndarray, v: np.ndarray, torque: np.ndarray | None = None
                 ) -> np.ndarray:
        """Seeds (S,) whose cycle (``q_log`` (S, N, nq), end state ``q``, ``v`` (S, nv), applied ``torque``
        (S, N, nv)) left the meaningful region."""
        stabilizing = self.stabilizing
        finite = np.isfinite(q_log).all(axis=(1, 2)) & np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)
        bad = ~finite
        with np.errstate(invalid="ignore"):
            if stabilizing.any():
                y = self.law.coordinates(q_log)[:, :, stabilizing]
                far = np.abs(y - self.law.target[stabilizing]) > self.max_angle_error
                bad |= far.any(axis=(1, 2))
            bad |= (self.limit_excess(q_log) > 0).any(axis=(1, 2))
            if torque is not None:
                bad |= (self.effort_excess(torque) > 0).any(axis=(1, 2))
        return bad

    def limit_excess(self, q: np.ndarray) -> np.ndarray:
        """How far (..., nq) each joint is past its URDF limit beyond the allowed overshoot [rad or m]; joints
        without a range (``lower == upper``) count as never past."""
        lower, upper = self.robot.position_limits
        span = upper - lower
        has_range = np.isfinite(span) & (span > 0)
        margin = LIMIT_OVERSHOOT * np.where(has_range, span, 0.0)
        excess = np.maximum(lower - margin - q, q - upper - margin)
        return np.where(has_range, excess, -np.inf)

    def effort_excess(self, torque: np.ndarray) -> np.ndarray:
        """``|tau| - EFFORT_OVERSHOOT * effort`` (..., nv) [N m]; unactuated (effort 0) joints never count."""
        effort = self.robot.effort_limit
        with np.errstate(over="ignore"):  # an effort near 1e308 overflows to inf: never exceeded, no warning
            return np.where(effort > 0, np.abs(torque) - EFFORT_OVERSHOOT * effort, -np.inf)

    def reason(self, q_log: np.ndarray, torque: np.ndarray | None = None) -> str:
        """Why one seed's cycle (q_log (N, nq), torque (N, nv)) was judged diverged."""
        if not np.isfinite(q_log).all():
            cause = "lower the gains or raise control.rate_hz"
            if self.plant_differs:
                cause += ", or bring the plant: section's world nearer the model (its payload, masses, friction)"
            return f"the state became NaN/inf (the sampled loop is unstable: {cause})"
        names = self.robot.joint_names
        stabilizing = self.stabilizing
        if stabilizing.any():
            y = self.law.coordinates(q_log)[:, stabilizing]
            deviation = np.abs(y - self.law.target[stabilizing])
            k, j = np.unravel_index(int(np.argmax(deviation)), deviation.shape)
            if deviation[k, j] > self.max_angle_error:
                name = np.array(self.law.names)[stabilizing][j]
                return (f"stabilized coordinate of '{name}' was {math.degrees(deviation[k, j]):.1f} deg from its "
                        f"target at step {k} (limit run.max_angle_error = {self.max_angle_error} rad)")
        excess = self.limit_excess(q_log)
        if (excess > 0).any():
            k, i = np.unravel_index(int(np.argmax(excess)), excess.shape)
            lower, upper = self.robot.position_limits
            return (f"joint '{names[i]}' reached {q_log[k, i]:.3g} at step {k}, far past its URDF limits "
                    f"[{lower[i]:.3g}, {upper[i]:.3g}] (allowed overshoot {LIMIT_OVERSHOOT:g} of the range)")
        if torque is not None:
            effort = self.robot.effort_limit
            excess = self.effort_excess(torque)
            if (excess > 0).any():
                k, i = np.unravel_index(int(np.argmax(excess)), excess.shape)
                return (f"joint '{names[i]}' needed a torque of {torque[k, i]:.4g} at step {k}, "
                        f"{abs(torque[k, i]) / effort[i]:.3g} times its URDF effort limit {effort[i]:.4g} "
                        f"(allowed {EFFORT_OVERSHOOT:g} times): lower the gains or slow the motion")
        return "diverged (no single cause found)"
