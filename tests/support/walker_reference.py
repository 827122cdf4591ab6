"""One state at a time, the pinned walker's torque and its cycle linearization as fel computed them before the
batched form (fel.walker.cycle_model.batched_derivatives): the reference the batched form is checked against, to 0.0."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from fel.walker.cycle_model import EPS, STANCE
from fel.walker.pinned import PinnedStance


def pinned_torque(pinned: PinnedStance, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray, stance: str
                  ) -> np.ndarray:
    """``f(th, th_dot, th_ddot)`` (3,) [N m] of the pinned walker (its foot at the origin: ``f`` does not depend on
    where the foot is)."""
    s = pinned.state(th, th_dot, th_ddot, stance, np.zeros(2))
    return s.phi.T @ pin.rnea(pinned.model, pinned.data, s.q, s.v, s.a)


def pinned_derivatives(pinned: PinnedStance, th: np.ndarray, th_dot: np.ndarray, u: np.ndarray, stance: str
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(da/dth, da/dth_dot, M^-1)`` (3, 3) each of the pinned walker under the torque ``u`` (3,) at ``(th,
    th_dot)`` (see the module docstring)."""
    model, data = pinned.model, pinned.data
    rest = pinned.state(th, th_dot, np.zeros(3), stance, np.zeros(2))
    bias = rest.phi.T @ pin.rnea(model, data, rest.q, rest.v, rest.a)
    mass = rest.phi.T @ pin.crba(model, data, rest.q) @ rest.phi
    mass = 0.5 * (mass + mass.T)
    minv = np.linalg.inv(mass)
    acceleration = minv @ (u - bias)
    moving = pinned.state(th, th_dot, acceleration, stance, np.zeros(2))
    pin.computeRNEADerivatives(model, data, moving.q, moving.v, moving.a)
    d_position = moving.phi.T @ data.dtau_dq @ moving.phi
    d_velocity = moving.phi.T @ data.dtau_dv @ moving.phi
    step = np.zeros(3)
    step[STANCE] = EPS
    d_position[:, STANCE] = (pinned_torque(pinned, th + step, th_dot, acceleration, stance)
                             - pinned_torque(pinned, th - step, th_dot, acceleration, stance)) / (2 * EPS)
    d_velocity[:, STANCE] = (pinned_torque(pinned, th, th_dot + step, acceleration, stance)
                             - pinned_torque(pinned, th, th_dot - step, acceleration, stance)) / (2 * EPS)
    return -minv @ d_position, -minv @ d_velocity, minv
