"""The walker with its stance foot pinned, in absolute angles: the feedforward ``f`` (paper Eq. 7) and its Jacobian.

Coordinates. The floating model has ``q = (x, z, pitch, hip_left, hip_right)`` (any order, read by joint name;
``nq == nv``). The three absolute angles from the vertical, positive toward +x, are::

    th = (th_stance, th_swing, th_torso) = A q,    th_leg = pitch + hip_leg,   th_torso = pitch

with ``A`` (3, nv) constant for a given stance leg. With the stance foot pinned at ``p`` (x, z) [m], ``th`` fixes the
whole configuration, ``q = Q(th; p)``: the angles give the pitch and hips, and the base (x, z) is ``p`` minus the foot's
offset from the hip. Velocities and accelerations follow from the two constraints "stance foot at rest" and "angles
as given"::

    [J; A] v = [0; th_dot]          ->  v = Phi th_dot,             Phi = dQ/dth = [J; A]^-1 [0; I]   (nv, 3)
    [J; A] a = [-Jdot v; th_ddot]   ->  a = Phi th_ddot + a0,       a0  = [J; A]^-1 [-Jdot v; 0]

(``J`` (2, nv) the foot's (x, z) Jacobian, ``Jdot v`` its drift). The torques on the absolute angles that make the
pinned walker move along ``th(t)`` (the pinned walker's inverse dynamics, Grizzle et al.'s model) are

    f(th, th_dot, th_ddot) = Phi^T rnea(q, v, a)      [N m], (3,)

because a generalized force ``tau = A^T u + J^T lambda`` (torques ``u`` on the angles plus the ground force) gives
``Phi^T tau = u`` (``A Phi = I``, ``J Phi = 0``). ``f`` is the feedforward ``u_ff`` of the walker (Eq. 7) in the
space of the three feedbacks, so the feedback error learning of Eq. 10 pairs ``J_k = df/dtheta`` with the feedbacks.

Jacobian. For a non-stance angle ``j`` (swing leg or torso) the column ``Phi[:, j]`` is constant (the pitch and hip
rows of ``Q`` are linear in ``th``) and ``Phi``, ``a0`` depend on the stance angle and rate only, so::

    df/dth_ddot_j = Phi^T M Phi[:, j],   df/dth_j = Phi^T (drnea/dq) Phi[:, j],
    df/dth_dot_j  = Phi^T (drnea/dv) Phi[:, j]

(tests/test_walker.py checks them against finite differences). The stance column would carry extra terms (Phi moves
with the stance angle); the walker learns the torso only, so they are not implemented.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.errors import WalkerModelError
from fel.walker.contact import LWA, PLANE, frame_id

__all__ = ["PinnedInverseDynamics", "PinnedStance", "PinnedState"]


@dataclass(frozen=True)
class PinnedState:
    """The floating state of the pinned walker at given absolute angles: q, v, a (nv,), Phi (nv, 3), J (2, nv)."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    phi: np.ndarray
    foot_jacobian: np.ndarray


@dataclass(frozen=True)
class PinnedInverseDynamics:
    """``f`` (3,) [N m] and, for one non-stance angle j, the columns df/dth_ddot_j [kg m^2], df/dth_j [N m / rad],
    df/dth_dot_j [N m s / rad], each (3,) (the last two None unless requested)."""

    torque: np.ndarray
    d_acceleration: np.ndarray
    d_position: np.ndarray | None
    d_velocity: np.ndarray | None


class PinnedStance:
    """Absolute-angle kinematics and inverse dynamics of the walker with one foot pinned.

    Args:
        model: the floating planar walker (``nq == nv``).
        base: velocity indices of the base (x, z, pitch) joints.
        hips: velocity index of each leg's hip joint, by leg name.
        feet: foot frame name of each leg, by leg name.
    """

    def __init__(self, model: pin.Model, base: tuple[int, int, int], hips: dict[str, int], feet: dict[str, str]):
        self.model = model
        self.data = model.createData()
        self.nv = model.nv
        self.base_x, self.base_z, self.base_pitch = base
        self.hips = dict(hips)
        self.foot_ids = {leg: frame_id(model, name) for leg, name in feet.items()}
        self.legs = tuple(hips)
        self._angle_maps = {}
        for stance in self.legs:
            swing = self.other(stance)
            a = np.zeros((3, self.nv))
            a[:, self.base_pitch] = 1.0
            a[0, self.hips[stance]] = 1.0
            a[1, self.hips[swing]] = 1.0
            a.setflags(write=False)
            self._angle_maps[stance] = a
        # [J; A] has a block structure: the base (x, z) columns of J are the identity (prismatic joints along the
        # world x and z axes) and those of A are zero. So with r the other coordinates (pitch, hips),
        #   Phi[r] = A_r^-1 (constant),  Phi[x, z] = -J_r A_r^-1,  a0[r] = 0,  a0[x, z] = -Jdot v.
        self._base_xz = np.array([self.base_x, self.base_z])
        self._rest = np.array([i for i in range(self.nv) if i not in (self.base_x, self.base_z)])
        if self.nv != 5 or len(self._rest) != 3:
            raise WalkerModelError(f"PinnedStance needs a planar walker with nv = 5 (x, z, pitch, two hips), "
                             f"got nv = {self.nv}")
        self._rest_inverse, self._phi_rest = {}, {}
        for stance in self.legs:
            a_rest = self._angle_maps[stance][:, self._rest]
            self._rest_inverse[stance] = np.linalg.inv(a_rest)
            self._phi_rest[stance] = np.zeros((self.nv, 3))  # Phi's constant rows, A_r^-1
            self._phi_rest[stance][self._rest] = self._rest_inverse[stance]
        self._lower = np.tril_indices(self.nv, -1)
        q0 = np.zeros(self.nv)
        for leg in self.legs:
            jac = pin.computeFrameJacobian(model, self.data, q0, self.foot_ids[leg], LWA)[PLANE, :]
            if not np.allclose(jac[:, self._base_xz], np.eye(2), atol=1e-12):
                raise WalkerModelError("the base x and z joints must be prismatic along the world x and z axes "
                                 f"(foot Jacobian columns {jac[:, self._base_xz].tolist()})")

    def other(self, leg: str) -> str:
        return self.legs[1] if leg == self.legs[0] else self.legs[0]

    def angle_map(self, stance: str) -> np.ndarray:
        """A (3, nv): th = A q and th_dot = A v, angles (stance, swing, torso) [rad]."""
        return self._angle_maps[stance]

    # ---------------------------------------------------------------- kinematics

    def foot_position(self, q: np.ndarray, leg: str) -> np.ndarray:
        """World (x, z) of a leg's foot [m], (2,)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.foot_ids[leg]].translation[PLANE].copy()

    def configuration(self, th: np.ndarray, stance: str, foot: np.ndarray) -> np.ndarray:
        """q = Q(th; p): the configuration with angles ``th`` (3,) and the stance foot at ``foot`` (x, z) [m]."""
        swing = self.other(stance)
        q = np.zeros(self.nv)
        q[self.base_pitch] = th[2]
        q[self.hips[stance]] = th[0] - th[2]
        q[self.hips[swing]] = th[1] - th[2]
        offset = self.foot_position(q, stance)  # foot relative to the hip (base x, z = 0)
        q[self.base_x] = foot[0] - offset[0]
        q[self.base_z] = foot[1] - offset[1]
        return q

    def velocity_map(self, q: np.ndarray, stance: str) -> tuple[np.ndarray, np.ndarray]:
        """Phi (nv, 3) = dQ/dth at q, and the stance foot's Jacobian J (2, nv)."""
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.foot_ids[stance], LWA)[PLANE, :].copy()
        return self._phi(jac, stance), jac

    def _phi(self, jac: np.ndarray, stance: str) -> np.ndarray:
        phi = self._phi_rest[stance].copy()
        phi[self._base_xz] = -jac[:, self._rest] @ self._rest_inverse[stance]
        return phi

    def rest_velocity(self, q: np.ndarray, v: np.ndarray, stance: str) -> np.ndarray:
        """The velocity with the same angle rates ``A v`` and the ``stance`` foot at rest: ``Phi A v`` (nv,)."""
        phi, _ = self.velocity_map(q, stance)
        return phi @ (self._angle_maps[stance] @ v)

    def state(self, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray, stance: str,
              foot: np.ndarray) -> PinnedState:
        """The floating (q, v, a) that moves the angles as given with the stance foot pinned at ``foot``."""
        q = self.configuration(th, stance, foot)
        model, data, foot_id = self.model, self.data, self.foot_ids[stance]
        pin.computeJointJacobians(model, data, q)
        jac = pin.getFrameJacobian(model, data, foot_id, LWA)[PLANE, :]
        phi = self._phi(jac, stance)
        v = phi @ th_dot
        pin.forwardKinematics(model, data, q, v, np.zeros(self.nv))
        drift = pin.getFrameClassicalAcceleration(model, data, foot_id, LWA).linear[PLANE]
        a = phi @ th_ddot
        a[self._base_xz] -= drift
        return PinnedState(q=q, v=v, a=a, phi=phi, foot_jacobian=jac)

    # ---------------------------------------------------------------- dynamics

    def inverse_dynamics(self, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray, stance: str,
                         foot: np.ndarray, column: int, full: bool = False) -> PinnedInverseDynamics:
        """``f`` and its derivatives with respect to angle ``column`` (1 = swing or 2 = torso; see the module doc).

        Args:
            th, th_dot, th_ddot: (3,) angles (stance, swing, torso) [rad, rad/s, rad/s^2].
            stance: the stance leg; foot: its pinned (x, z) [m].
            column: the angle the learned primitive drives.
            full: also the position and velocity derivatives (RNEA derivatives), else the mass-matrix term only.
        """
        if column == 0:
            raise ValueError("the stance column of df/dtheta has terms not implemented here (Phi moves with the "
                             "stance angle); learn the torso or the swing leg")
        s = self.state(th, th_dot, th_ddot, stance, foot)
        phi_t = s.phi.T
        direction = s.phi[:, column]
        model, data = self.model, self.data
        if full:
            pin.computeRNEADerivatives(model, data, s.q, s.v, s.a)  # also fills data.tau = RNEA(q, v, a)
            torque = phi_t @ data.tau
            mass = np.array(data.M)  # Pinocchio fills the upper triangle only:
            lower = self._lower
            mass[lower] = mass.T[lower]
            return PinnedInverseDynamics(torque=torque, d_acceleration=phi_t @ (mass @ direction),
                                         d_position=phi_t @ (data.dtau_dq @ direction),
                                         d_velocity=phi_t @ (data.dtau_dv @ direction))
        torque = phi_t @ pin.rnea(model, data, s.q, s.v, s.a)
        mass = pin.crba(model, data, s.q)  # full symmetric from Python (see PINOCCHIO_NOTES)
        return PinnedInverseDynamics(torque=torque, d_acceleration=phi_t @ (mass @ direction), d_position=None,
                                     d_velocity=None)

    def desired_configuration(self, q: np.ndarray, v: np.ndarray, des: np.ndarray, des_d: np.ndarray, stance: str
                              ) -> tuple[np.ndarray, np.ndarray]:
        """Full (S, nv) desired configuration and velocity from the measured ``q``, ``v`` (S, nv) and the desired
        angles and rates ``des``, ``des_d`` (S, 3): base (x, z) as measured, pitch and hips from the desired absolute
        angles (so that ``A q_desired = th_d``)."""
        swing = self.other(stance)
        out = []
        for base, angles in ((q, des), (v, des_d)):
            full = base.copy()
            full[:, self.base_pitch] = angles[:, 2]
            full[:, self.hips[stance]] = angles[:, 0] - angles[:, 2]
            full[:, self.hips[swing]] = angles[:, 1] - angles[:, 2]
            out.append(full)
        return out[0], out[1]

    def actuator_directions(self, stance: str, names: tuple[str, ...]) -> np.ndarray:
        """B_q (nv, n_act): the generalized force of each named actuator's unit torque (``stance_ankle``,
        ``stance_hip``, ``swing_hip``) with ``stance`` in stance."""
        swing = self.other(stance)
        out = np.zeros((self.nv, len(names)))
        for i, name in enumerate(names):
            if name == "stance_ankle":  # the ground turns the stance leg: the stance row of A
                out[:, i] = self.angle_map(stance)[0]
            elif name == "stance_hip":
                out[self.hips[stance], i] = 1.0
            else:
                out[self.hips[swing], i] = 1.0
        return out
