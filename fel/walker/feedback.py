"""The walker's feedback ``u_fb`` on its absolute angles (stance links, swing links, torso), behind one interface.

``u_fb`` (S, n) [N m] is computed from the measured angles ``th`` and rates ``th_dot`` (S, n) [rad, rad/s] and the
primitives' desired ones, at control step ``k`` of the cycle with ``stance`` in stance. The learning error is this
feedback (masked), as in the paper, whatever the stabilizer: feedback error learning learns the feedforward so that
the stabilizer has nothing left to do. A model-based stabilizer (e.g. a periodic LQR about a torso orbit for a
hip-only walker) is one more subclass of :class:`WalkerFeedback`.
"""

from __future__ import annotations

import abc

import numpy as np


class WalkerFeedback(abc.ABC):
    """A stabilizer of the walker's absolute angles."""

    @abc.abstractmethod
    def feedback(self, th: np.ndarray, th_dot: np.ndarray, desired: np.ndarray, desired_dot: np.ndarray, stance: str,
                 k: int) -> np.ndarray:
        """``u_fb`` (S, n) [N m] (see the module docstring)."""


class PDFeedback(WalkerFeedback):
    """Eq. 3 with the config's roles: a tracking angle follows its primitive, a stabilized one (the torso, or any
    link) is held at its target with desired rate 0. ``kp`` (n,) [N m/rad], ``kd`` (n,) [N m s/rad], ``tracking``
    (n,) bool, ``target`` (n,) [rad] (used where not tracking) or one angle for all."""

    def __init__(self, kp: np.ndarray, kd: np.ndarray, tracking: np.ndarray, target: float | np.ndarray):
        self.kp, self.kd, self.tracking, self.target = kp, kd, tracking, target

    def feedback(self, th, th_dot, desired, desired_dot, stance, k) -> np.ndarray:
        reference = np.where(self.tracking, desired, self.target)
        rate = np.where(self.tracking, desired_dot, 0.0)
        return self.kp * (reference - th) + self.kd * (rate - th_dot)
