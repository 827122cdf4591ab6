"""Point-foot contact of the planar biped: stance dynamics, plastic impact, foot and angle helpers.

Pinocchio is used at this edge only; everything returned is a numpy array or a small frozen dataclass.

Conventions (see robots/planar_biped.urdf):
- Motion in the world x-z plane, gravity along -z. A planar vector is the pair (x, z): x is the tangential
  (forward) component, z the normal (up) component.
- q, v, a have shape (nv,) = (5,) for the biped (nq == nv: every joint is prismatic or revolute).
- A contact force is the ground's force ON the foot, f = (f_t, f_n) [N], entering the dynamics as
  M a + h = tau + J^T f, where J (2, nv) maps v to the foot's (x, z) velocity.
- An absolute angle is a link's angle from the vertical, positive toward +x (right-handed about +y) [rad].
"""

from __future__ import annotations

import difflib
import logging
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.errors import WalkerModelError

__all__ = [
    "SOLVERS",
    "ContactSolution",
    "ImpactSolution",
    "PointContact",
    "foot_drift",
    "foot_jacobian",
    "foot_jacobian_and_drift",
    "foot_position",
    "foot_velocity",
    "frame_id",
]

logger = logging.getLogger(__name__)

PLANE = slice(0, 3, 2)  # rows (x, z) of a world-aligned 3D linear quantity
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

# "kkt": the 2-row constraint (x, z) from Pinocchio's frame Jacobian J and drift dJ/dt v, solved exactly by
#   pin.forwardDynamics(q, v, tau, J, drift, damping=0) (Cholesky of M, then the 2x2 Schur complement; J has full row
#   rank).
# "proximal": pin.constraintDynamics with a CONTACT_3D RigidConstraintModel. On a planar model its y row is empty, so
#   the problem is rank-deficient: the default ProximalSettings() returns NaN, the settings below converge in ~4
#   iterations to the "kkt" answer within ~1e-12.
# Impacts use pin.impulseDynamics with the 2-row Jacobian for both solvers: its constraint-model overload does not
#   iterate in pin 4.1.0 (iter 0) and is off by O(mu) (2.4e-6 in velocity at mu = 1e-8).
SOLVERS = ("kkt", "proximal")
PROXIMAL_ACCURACY = 1e-12  # absolute accuracy of the proximal iterations
PROXIMAL_MU = 1e-8  # proximal regularization
PROXIMAL_MAX_ITER = 50



def _check_vector(name: str, x, size: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (size,):
        raise ValueError(f"Expected {name} with shape ({size},), got shape {x.shape}")
    return x


def frame_id(model: pin.Model, name: str) -> int:
    """Index of the frame called `name`; raises WalkerModelError listing close matches (Pinocchio returns nframes)."""
    names = [f.name for f in model.frames]
    if name not in names:
        close = difflib.get_close_matches(name, names, n=3)
        hint = f" Did you mean {close}?" if close else ""
        raise WalkerModelError(f"Frame {name!r} not in model {model.name!r}.{hint} Valid frames: {names}")
    return model.getFrameId(name)


def foot_position(model: pin.Model, data: pin.Data, q: np.ndarray, foot_id: int) -> np.ndarray:
    """World (x, z) position [m] of frame `foot_id`, shape (2,). Updates `data` kinematics."""
    pin.framesForwardKinematics(model, data, _check_vector("q", q, model.nq))
    return data.oMf[foot_id].translation[PLANE].copy()


def foot_velocity(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, foot_id: int) -> np.ndarray:
    """World (x, z) velocity [m/s] of the point at frame `foot_id`, shape (2,)."""
    pin.forwardKinematics(model, data, _check_vector("q", q, model.nq), _check_vector("v", v, model.nv))
    return pin.getFrameVelocity(model, data, foot_id, LWA).linear[PLANE].copy()


def foot_jacobian(model: pin.Model, data: pin.Data, q: np.ndarray, foot_id: int) -> np.ndarray:
    """Jacobian (2, nv) mapping v to the world (x, z) velocity of the point at frame `foot_id`."""
    J = pin.computeFrameJacobian(model, data, _check_vector("q", q, model.nq), foot_id, LWA)
    return J[PLANE, :].copy()


def foot_drift(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, foot_id: int) -> np.ndarray:
    """Drift acceleration dJ/dt v [m/s^2], shape (2,): the foot point's world (x, z) acceleration when a = 0."""
    q = _check_vector("q", q, model.nq)
    v = _check_vector("v", v, model.nv)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    return pin.getFrameClassicalAcceleration(model, data, foot_id, LWA).linear[PLANE].copy()


def foot_jacobian_and_drift(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, foot_id: int
) -> tuple[np.ndarray, np.ndarray]:
    """foot_jacobian and foot_drift from one kinematics pass: J (2, nv) and dJ/dt v (2,) [m/s^2]."""
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data)  # uses the kinematics above, leaves data.v and data.a
    J = pin.getFrameJacobian(model, data, foot_id, LWA)[PLANE, :].copy()
    drift = pin.getFrameClassicalAcceleration(model, data, foot_id, LWA).linear[PLANE].copy()
    return J, drift


@dataclass(frozen=True)
class ContactSolution:
    """Forward dynamics with the foot pinned: a (nv,) generalized acceleration, force (2,) = (f_t, f_n) [N]."""

    a: np.ndarray
    force: np.ndarray

    @property
    def tangential(self) -> float:
        """Ground force along +x on the foot [N]."""
        return float(self.force[0])

    @property
    def normal(self) -> float:
        """Ground force along +z on the foot [N]; a real (unilateral) contact needs it positive."""
        return float(self.force[1])

    @property
    def friction_ratio(self) -> float:
        """|f_t| / f_n, the friction coefficient needed to avoid slipping; inf if f_n <= 0."""
        return abs(self.tangential) / self.normal if self.normal > 0 else float("inf")


@dataclass(frozen=True)
class ImpactSolution:
    """Plastic impact: v_plus (nv,) post-impact velocity, impulse (2,) = (p_t, p_n) [N s] of the ground on the foot."""

    v_plus: np.ndarray
    impulse: np.ndarray


class PointContact:
    """One foot as a bilateral point contact in the x-z plane (no slip, no lift-off; the caller checks f_n > 0).

    Owns a pin.Data, so results do not alias the caller's buffers.

    Args:
        model: the planar biped (or any model with nq == nv whose foot moves in the x-z plane).
        foot: name of the foot frame, e.g. "left_foot".
        solver: one of SOLVERS (see the comment there); "kkt" and "proximal" agree to ~1e-12 (tests/test_contact.py).
    """

    def __init__(self, model: pin.Model, foot: str, solver: str):
        if solver not in SOLVERS:
            close = difflib.get_close_matches(solver, SOLVERS, n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"Unknown contact solver {solver!r}.{hint} Valid solvers: {list(SOLVERS)}")
        if model.nq != model.nv:
            raise WalkerModelError(f"PointContact needs nq == nv, got nq={model.nq}, nv={model.nv}: build the "
                                   "floating base from prismatic and revolute joints (no 'continuous' or 'planar')")
        self.model = model
        self.data = model.createData()
        self.foot = foot
        self.foot_id = frame_id(model, foot)
        self.solver = solver
        self._zero = np.zeros(model.nv)
        if solver == "proximal":
            frame = model.frames[self.foot_id]
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, frame.parentJoint, frame.placement, LWA)
            self._constraint_models = pin.StdVec_RigidConstraintModel()
            self._constraint_models.append(cm)
            self._constraint_datas = pin.StdVec_RigidConstraintData()
            self._constraint_datas.append(cm.createData())
            pin.initConstraintDynamics(model, self.data, self._constraint_models, self._constraint_datas)
            self._prox = pin.ProximalSettings(PROXIMAL_ACCURACY, PROXIMAL_MU, PROXIMAL_MAX_ITER)

    def dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> ContactSolution:
        """Accelerations and contact force with this foot's acceleration held at zero.

        Args:
            q: (nv,) configuration [m, rad]; v: (nv,) velocity [m/s, rad/s]; tau: (nv,) generalized force [N, N m].
        """
        q = _check_vector("q", q, self.model.nq)
        v = _check_vector("v", v, self.model.nv)
        tau = _check_vector("tau", tau, self.model.nv)
        a, force = self.accelerate(q, v, tau)
        return ContactSolution(a=a, force=force)

    def accelerate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`dynamics`' (a (nv,), force (2,)) without its checks of the arguments' shapes (the plant's RK4
        stages call it with arrays it made): the same Pinocchio calls, so the same numbers."""
        model, data = self.model, self.data
        if self.solver == "kkt":
            pin.forwardKinematics(model, data, q, v, self._zero)
            pin.computeJointJacobians(model, data)  # uses the kinematics above, leaves data.v and data.a
            jacobian = pin.getFrameJacobian(model, data, self.foot_id, LWA)[PLANE, :]
            drift = pin.getFrameClassicalAcceleration(model, data, self.foot_id, LWA).linear[PLANE].copy()
            a = pin.forwardDynamics(model, data, q, v, tau, jacobian, drift, 0.0).copy()
        else:
            a = pin.constraintDynamics(
                model, data, q, v, tau, self._constraint_models, self._constraint_datas, self._prox
            ).copy()
            if self._prox.iter >= self._prox.max_iter:
                logger.warning("constraintDynamics did not converge in %d iterations at q=%s", self._prox.iter, q)
        if not math.isfinite(a.sum()):
            raise FloatingPointError(f"{self.solver} contact dynamics returned {a} at q={q}, v={v}, tau={tau}")
        # lambda_c: the ground's force on the foot, world-aligned (2 rows for "kkt", 3 for "proximal")
        f = data.lambda_c
        return a, (f if f.shape == (2,) else f[PLANE]).copy()

    def impact(self, q: np.ndarray, v: np.ndarray) -> ImpactSolution:
        """Plastic impact of this foot (restitution 0): the post-impact velocity leaves the foot at rest.

        Only this foot receives an impulse (the other foot is assumed to lift off):
        M (v_plus - v) = J^T p,  J v_plus = 0.

        Args:
            q: (nv,) configuration at impact; v: (nv,) pre-impact velocity.
        """
        q = _check_vector("q", q, self.model.nq)
        v = _check_vector("v", v, self.model.nv)
        J = foot_jacobian(self.model, self.data, q, self.foot_id)
        v_plus = pin.impulseDynamics(self.model, self.data, q, v, J, 0.0, 0.0).copy()
        return ImpactSolution(v_plus=v_plus, impulse=self.data.impulse_c.copy())
