"""fel's configuration coordinates of a Pinocchio model, and the map to Pinocchio's own at the Pinocchio edge.

Pinocchio stores a URDF ``continuous`` joint (an unbounded revolute, ``JointModelRUB*``) as the point
``(cos theta, sin theta)`` on the unit circle: nq = 2 configuration and nv = 1 velocity coordinates. fel works in the
angle ``theta`` [rad] instead, one coordinate per velocity coordinate, so that primitives, targets, feedback, gradients
and integration (``theta += h v``) are the same as for a revolute joint; only the calls into Pinocchio (and the viewer's
kinematics) see ``(cos theta, sin theta)``. Other joints keep Pinocchio's coordinates unchanged (a revolute or prismatic
joint's ``q`` is its angle or length; a viewer's free-flyer root keeps its 7).

Maps (shapes with ``n`` fel coordinates and Pinocchio's ``nq``; any leading batch axes):
    to_pinocchio    x (..., n)  -> q (..., nq): ``q[c] = cos x[i]``, ``q[c + 1] = sin x[i]`` for a continuous joint
    from_pinocchio  q (..., nq) -> x (..., n):  ``x[i] = atan2(q[c + 1], q[c])`` in (-pi, pi]

A model without continuous joints maps by identity: the very array comes back (no copy, the same numbers).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def is_continuous(joint) -> bool:
    """Whether a Pinocchio joint model is a 1-DoF rotation stored as ``(cos, sin)`` (a URDF ``continuous`` joint)."""
    return joint.nq == 2 and joint.nv == 1


class Coordinates:
    """fel's coordinates of ``model`` (see the module docstring).

    Attributes:
        size: n, the number of fel coordinates (== nv for a fixed-base robot of 1-DoF joints).
        nq: Pinocchio's configuration size.
        continuous: the fel indices (k,) of the continuous joints' angles.
        names: the joint name of each fel coordinate (n,).
    """

    def __init__(self, model: pin.Model):
        self.nq = int(model.nq)
        plain_fel: list[int] = []
        plain_pin: list[int] = []
        angle_fel: list[int] = []
        angle_pin: list[int] = []
        names: list[str] = []
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if is_continuous(joint):
                angle_fel.append(len(names))
                angle_pin.append(joint.idx_q)
                names.append(model.names[j])
                continue
            for k in range(joint.nq):
                plain_fel.append(len(names))
                plain_pin.append(joint.idx_q + k)
                names.append(model.names[j])
        self.size = len(names)
        self.names = tuple(names)
        self.continuous = np.array(angle_fel, dtype=int)
        self.identity = not angle_fel
        self._plain_fel, self._plain_pin = np.array(plain_fel, dtype=int), np.array(plain_pin, dtype=int)
        self._angle_pin = np.array(angle_pin, dtype=int)

    def to_pinocchio(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration (..., nq) of fel's ``x`` (..., n) (``x`` itself without continuous joints)."""
        if self.identity:
            return x
        x = np.asarray(x, dtype=float)
        q = np.empty(x.shape[:-1] + (self.nq,))
        q[..., self._plain_pin] = x[..., self._plain_fel]
        angle = x[..., self.continuous]
        q[..., self._angle_pin] = np.cos(angle)
        q[..., self._angle_pin + 1] = np.sin(angle)
        return q

    def from_pinocchio(self, q: np.ndarray) -> np.ndarray:
        """fel's coordinates (..., n) of Pinocchio's configuration ``q`` (..., nq); angles in (-pi, pi]."""
        if self.identity:
            return q
        q = np.asarray(q, dtype=float)
        x = np.empty(q.shape[:-1] + (self.size,))
        x[..., self._plain_fel] = q[..., self._plain_pin]
        x[..., self.continuous] = np.arctan2(q[..., self._angle_pin + 1], q[..., self._angle_pin])
        return x

    def limits(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio's position limits (nq,) as fel's (n,): a continuous joint has none (``lower == upper == 0``)."""
        if self.identity:
            return lower, upper
        low, high = np.zeros(self.size), np.zeros(self.size)
        low[self._plain_fel], high[self._plain_fel] = lower[self._plain_pin], upper[self._plain_pin]
        return low, high
