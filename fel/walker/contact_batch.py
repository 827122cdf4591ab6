"""The stance foot's contact dynamics (:meth:`fel.walker.contact.PointContact.accelerate`, solver ``kkt``) for B
walkers per call, with the same numbers.

The foot's Jacobian ``J`` (2, nv) and drift ``dJ/dt v`` (2,) come from one ``forwardKinematics`` and one
``computeJointJacobians`` on a Pinocchio model of B copies (:func:`fel.walker.pinned_batch.replicate_model`: each
copy's tree runs the operations of the walker alone, so they are bit-identical); each walker's constrained forward
dynamics is then Pinocchio's ``forwardDynamics(q, v, tau, J, drift)`` on the walker's own model, as in
``PointContact``. (One ``forwardDynamics`` on the B copies would also solve all of them, but its dense constraint
system ``J M^-1 J^T`` sums in another order: about 4e-15 relative per call, which the learning's later cycles
magnify to 4e-11 relative where the feedback has fallen 1e4-fold. One ``constraintDynamics`` on the B copies, each
hung from a massless y slide that makes the planar model's 3D point contact regular, solves them exactly too and costs
about two thirds per walker (``benchmarks/walker_floor.py``), but it also sums in another order: about 1e-15 relative
per call, which 20 seeds x 20 cycles of RABBIT magnify to 3.6e-8 in the weights (the hip-only walker's: 1.2e-9),
outside the walkers' rule of 1e-9; so it is not used.)

Shapes: ``q``, ``v``, ``tau`` (B, nv) [m, rad; m/s, rad/s; N, N m]; ``a`` (B, nv), ``force`` (B, 2) = (f_t, f_n) [N].
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from fel.walker.contact import LWA, PLANE, PointContact
from fel.walker.pinned_batch import replicate_model

__all__ = ["BatchedContact"]


class BatchedContact:
    """``PointContact.accelerate`` of ``copies`` walkers with the same foot pinned (solver ``kkt``)."""

    def __init__(self, contact: PointContact, copies: int):
        if contact.solver != "kkt":
            raise ValueError(f"BatchedContact needs the kkt solver, got {contact.solver!r}")
        self.contact = contact
        self.copies = int(copies)
        nv = contact.model.nv
        self.model = replicate_model(contact.model, self.copies)
        self.data = self.model.createData()
        self.feet = [self.model.getFrameId(f"c{c}/{contact.foot}") for c in range(self.copies)]
        self.blocks = [slice(c * nv, (c + 1) * nv) for c in range(self.copies)]
        self._zero = np.zeros(self.model.nv)

    def accelerate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a (B, nv), force (B, 2)); rows that are not finite are returned as they are (the caller checks)."""
        a, force = np.empty_like(q), np.empty((self.copies, 2))
        self.accelerate_into(q, v, tau, a, force)
        return a, force

    def accelerate_into(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, a: np.ndarray, force: np.ndarray
                        ) -> None:
        """:meth:`accelerate` into ``a`` (B, nv) and ``force`` (B, 2)."""
        model, data = self.model, self.data
        single, single_data = self.contact.model, self.contact.data
        pin.forwardKinematics(model, data, q.ravel(), v.ravel(), self._zero)
        pin.computeJointJacobians(model, data)  # uses the kinematics above
        for c, (foot, block) in enumerate(zip(self.feet, self.blocks)):
            jacobian = pin.getFrameJacobian(model, data, foot, LWA)[PLANE, block]
            drift = pin.getFrameClassicalAcceleration(model, data, foot, LWA).linear[PLANE].copy()
            a[c] = pin.forwardDynamics(single, single_data, q[c], v[c], tau[c], jacobian, drift, 0.0)
            force[c] = single_data.lambda_c
