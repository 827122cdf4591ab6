"""The walker with its stance foot pinned, in absolute angles: the feedforward ``f`` (paper Eq. 7) and its Jacobian.

Coordinates. The floating model has ``q = (x, z, pitch, leg joints...)`` (any order, read by joint name; ``nq ==
nv``), each leg a chain of k revolute joints from the hip to its foot frame (:mod:`fel.walker.chain`, which reads the
chains from the URDF). The n = 2 k + 1 absolute angles from the vertical, positive toward +x, are::

    th = (stance leg's links, swing leg's links, torso) = A q,   th_link = pitch + (joints from the hip to it)

with ``A`` (n, nv) constant for a given stance leg (the paper's biped: k = 1, ``th = (th_stance, th_swing,
th_torso)``, ``th_leg = pitch + hip_leg``; RABBIT: k = 2, femur and tibia). With the stance foot pinned at ``p`` (x, z)
[m], ``th`` fixes the whole configuration, ``q = Q(th; p)``: the angles give the pitch and leg joints (``A_r^-1 th``,
integer), and the base (x, z) is ``p`` minus the foot's offset from the hip. Velocities and accelerations follow from
the two constraints "stance foot at rest" and "angles as given"::

    [J; A] v = [0; th_dot]          ->  v = Phi th_dot,             Phi = dQ/dth = [J; A]^-1 [0; I]   (nv, n)
    [J; A] a = [-Jdot v; th_ddot]   ->  a = Phi th_ddot + a0,       a0  = [J; A]^-1 [-Jdot v; 0]

(``J`` (2, nv) the foot's (x, z) Jacobian, ``Jdot v`` its drift). The torques on the absolute angles that make the
pinned walker move along ``th(t)`` (the pinned walker's inverse dynamics, Grizzle et al.'s model) are

    f(th, th_dot, th_ddot) = Phi^T rnea(q, v, a)      [N m], (n,)

because a generalized force ``tau = A^T u + J^T lambda`` (torques ``u`` on the angles plus the ground force) gives
``Phi^T tau = u`` (``A Phi = I``, ``J Phi = 0``). ``f`` is the feedforward ``u_ff`` of the walker (Eq. 7) in the
space of the n feedbacks, so the feedback error learning of Eq. 10 pairs ``J_k = df/dtheta`` with the feedbacks.
A joint actuator's unit torque puts ``Phi^T e_joint`` = a row of ``A_r^-1`` on the angles (``B_theta``,
:meth:`PinnedStance.actuator_torque_map`).

Jacobian. For a non-stance angle ``j`` (a swing link or the torso) the column ``Phi[:, j]`` is constant (the rows
of ``Q`` other than the base's are linear in ``th``, and the foot's offset from the hip depends on the stance leg's
angles only) and ``Phi``, ``a0`` depend on the stance leg's angles and rates only, so::

    df/dth_ddot_j = Phi^T M Phi[:, j],   df/dth_j = Phi^T (drnea/dq) Phi[:, j],
    df/dth_dot_j  = Phi^T (drnea/dv) Phi[:, j]

(tests/test_walker.py and tests/test_walker_chain.py check them against finite differences). The stance leg's
columns would carry extra terms (Phi moves with the stance angles); the walker learns the torso only, so they are not
implemented.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.errors import WalkerModelError
from fel.walker.chain import leg_chains
from fel.walker.contact import LWA, PLANE, frame_id

__all__ = ["PinnedInverseDynamics", "PinnedStance", "PinnedState"]


@dataclass(frozen=True)
class PinnedState:
    """The floating state of the pinned walker at given absolute angles: q, v, a (nv,), Phi (nv, n), J (2, nv)."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    phi: np.ndarray
    foot_jacobian: np.ndarray


@dataclass(frozen=True)
class PinnedInverseDynamics:
    """``f`` (n,) [N m] and, for one non-stance angle j, the columns df/dth_ddot_j [kg m^2], df/dth_j [N m / rad],
    df/dth_dot_j [N m s / rad], each (n,) (the last two None unless requested)."""

    torque: np.ndarray
    d_acceleration: np.ndarray
    d_position: np.ndarray | None
    d_velocity: np.ndarray | None


class PinnedStance:
    """Absolute-angle kinematics and inverse dynamics of the walker with one foot pinned.

    Args:
        model: the floating planar walker (``nq == nv``).
        base: velocity indices of the base (x, z, pitch) joints.
        hips: each leg's joints, hip to foot, as velocity indices (one int: a one-joint leg), by leg name.
        feet: foot frame name of each leg, by leg name.
    """

    def __init__(self, model: pin.Model, base: tuple[int, int, int], hips: dict[str, int | tuple[int, ...]],
                 feet: dict[str, str]):
        self.model = model
        self.data = model.createData()
        self.nv = model.nv
        self.base_x, self.base_z, self.base_pitch = base
        legs = {leg: (chain,) if isinstance(chain, (int, np.integer)) else tuple(chain) for leg, chain in hips.items()}
        self.chains = leg_chains(model, base, legs, feet)  # the URDF's leg chains (fel.walker.chain)
        self.hips = {leg: chain[0] for leg, chain in legs.items()}  # each leg's first (hip) joint
        self.foot_ids = {leg: frame_id(model, name) for leg, name in feet.items()}
        self.legs = tuple(hips)
        self.links = self.chains.links  # k joints (links) per leg
        self.n_angles = self.chains.n_angles  # n = 2 k + 1
        self.torso = self.n_angles - 1  # the torso's index among the angles
        self._angle_maps = {}
        for stance in self.legs:
            a = self.chains.angle_map(stance)
            a.setflags(write=False)
            self._angle_maps[stance] = a
        # [J; A] has a block structure: the base (x, z) columns of J are the identity (prismatic joints along the
        # world x and z axes) and those of A are zero. So with r the other coordinates (pitch, leg joints),
        #   Phi[r] = A_r^-1 (constant, integer: fel.walker.chain),  Phi[x, z] = -J_r A_r^-1,  a0[r] = 0,
        #   a0[x, z] = -Jdot v.
        self._base_xz = np.array([self.base_x, self.base_z])
        self._rest = self.chains.rest()
        self._rest_inverse, self._phi_rest = {}, {}
        for stance in self.legs:
            self._rest_inverse[stance] = self.chains.rest_inverse(stance)
            self._phi_rest[stance] = np.zeros((self.nv, self.n_angles))  # Phi's constant rows, A_r^-1
            self._phi_rest[stance][self._rest] = self._rest_inverse[stance]
        self._lower = np.tril_indices(self.nv, -1)
        q0 = np.zeros(self.nv)
        for leg in self.legs:
            jac = pin.computeFrameJacobian(model, self.data, q0, self.foot_ids[leg], LWA)[PLANE, :]
            if not np.allclose(jac[:, self._base_xz], np.eye(2), atol=1e-12):
                raise WalkerModelError("the base x and z joints must be prismatic along the world x and z axes "
                                 f"(foot Jacobian columns {jac[:, self._base_xz].tolist()})")

    @property
    def base_xz(self) -> np.ndarray:
        """The velocity indices (2,) of the base's x and z joints (the rows of ``Phi`` that move with the stance
        angles: ``Phi[x, z] = -J_r A_r^-1``)."""
        return self._base_xz

    @property
    def rest(self) -> np.ndarray:
        """The velocity indices r of the other coordinates (pitch, leg joints), those the angles fix: ``q_r = A_r^-1
        th`` (:mod:`fel.walker.chain`)."""
        return self._rest

    @property
    def rest_inverse(self) -> dict[str, np.ndarray]:
        """``A_r^-1`` (len(r), n) by stance leg: integer entries, so ``q_r = A_r^-1 th`` is exact."""
        return self._rest_inverse

    @property
    def phi_rest(self) -> dict[str, np.ndarray]:
        """``Phi``'s constant part (nv, n) by stance leg: rows r are ``A_r^-1``, the base (x, z) rows zero."""
        return self._phi_rest

    @property
    def lower(self) -> tuple[np.ndarray, np.ndarray]:
        """The (row, column) indices of the strict lower triangle of an (nv, nv) matrix (to fill a mass matrix of
        which Pinocchio filled the upper triangle only)."""
        return self._lower

    def stance_columns(self) -> range:
        """The indices of the stance leg's links among the angles (0 .. k-1)."""
        return range(self.links)

    def roles(self, stance: str) -> list[int]:
        """The angles in roles from the angles in legs' order (first leg's links, other leg's, torso): the column
        of each role for ``stance`` in stance (the identity when ``stance`` is the first leg)."""
        k = self.links
        if stance == self.legs[0]:
            return list(range(self.n_angles))
        return list(range(k, 2 * k)) + list(range(k)) + [self.torso]

    def other(self, leg: str) -> str:
        return self.legs[1] if leg == self.legs[0] else self.legs[0]

    def angle_map(self, stance: str) -> np.ndarray:
        """A (n, nv): th = A q and th_dot = A v, angles (stance links, swing links, torso) [rad]."""
        return self._angle_maps[stance]

    # ---------------------------------------------------------------- kinematics

    def foot_position(self, q: np.ndarray, leg: str) -> np.ndarray:
        """World (x, z) of a leg's foot [m], (2,)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.foot_ids[leg]].translation[PLANE].copy()

    def configuration(self, th: np.ndarray, stance: str, foot: np.ndarray) -> np.ndarray:
        """q = Q(th; p): the configuration with angles ``th`` (n,) and the stance foot at ``foot`` (x, z) [m]."""
        q = np.zeros(self.nv)
        q[self._rest] = self._rest_inverse[stance] @ th  # exact: integer A_r^-1 (fel.walker.chain)
        offset = self.foot_position(q, stance)  # foot relative to the hip (base x, z = 0)
        q[self.base_x] = foot[0] - offset[0]
        q[self.base_z] = foot[1] - offset[1]
        return q

    def velocity_map(self, q: np.ndarray, stance: str) -> tuple[np.ndarray, np.ndarray]:
        """Phi (nv, n) = dQ/dth at q, and the stance foot's Jacobian J (2, nv)."""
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
        """``f`` and its derivatives with respect to angle ``column`` (a swing link or the torso; module doc).

        Args:
            th, th_dot, th_ddot: (n,) angles (stance links, swing links, torso) [rad, rad/s, rad/s^2].
            stance: the stance leg; foot: its pinned (x, z) [m].
            column: the angle the learned primitive drives.
            full: also the position and velocity derivatives (RNEA derivatives), else the mass-matrix term only.
        """
        if column in self.stance_columns():
            raise ValueError("the stance columns of df/dtheta (the stance leg's links) have terms not implemented "
                             "here (Phi moves with the stance angles); learn the torso or a swing link")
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
        mass = pin.crba(model, data, s.q)  # full symmetric: Pinocchio's Python crba fills the lower triangle too
        return PinnedInverseDynamics(torque=torque, d_acceleration=phi_t @ (mass @ direction), d_position=None,
                                     d_velocity=None)

    def desired_configuration(self, q: np.ndarray, v: np.ndarray, des: np.ndarray, des_d: np.ndarray, stance: str
                              ) -> tuple[np.ndarray, np.ndarray]:
        """Full (S, nv) desired configuration and velocity from the measured ``q``, ``v`` (S, nv) and the desired
        angles and rates ``des``, ``des_d`` (S, n): base (x, z) as measured, pitch and leg joints from the desired
        absolute angles (so that ``A q_desired = th_d``)."""
        inverse_t = self._rest_inverse[stance].T
        out = []
        for base, angles in ((q, des), (v, des_d)):
            full = base.copy()
            full[:, self._rest] = angles @ inverse_t
            out.append(full)
        return out[0], out[1]

    def actuator_kinds(self) -> tuple[str, ...]:
        """The actuators this walker can have, in roles: ``stance_ankle`` (the ground turning the stance leg's
        lowest link) and ``{stance,swing}_{joint}`` for each leg joint (``joint`` the URDF name less the leg's,
        :attr:`fel.walker.chain.LegChains.suffixes`), e.g. stance_hip, stance_knee, swing_hip, swing_knee."""
        return ("stance_ankle",) + tuple(f"{role}_{suffix}" for role in ("stance", "swing")
                                         for suffix in self.chains.suffixes)

    def actuator_directions(self, stance: str, names: tuple[str, ...]) -> np.ndarray:
        """B_q (nv, n_act): the generalized force of each named actuator's unit torque (:meth:`actuator_kinds`)
        with ``stance`` in stance."""
        out = np.zeros((self.nv, len(names)))
        suffixes = self.chains.suffixes
        for i, name in enumerate(names):
            if name == "stance_ankle":  # the ground turns the stance leg's lowest link: its row of A
                out[:, i] = self.angle_map(stance)[self.links - 1]
                continue
            role, _, suffix = name.partition("_")
            if suffix == "hip" and self.links == 1:  # the explicit (old) form's stance_hip / swing_hip
                suffix = suffixes[0]
            if role not in ("stance", "swing") or suffix not in suffixes:
                raise ValueError(f"unknown actuator '{name}': this walker's are {', '.join(self.actuator_kinds())}")
            leg = stance if role == "stance" else self.other(stance)
            out[self.chains.chains[leg][suffixes.index(suffix)], i] = 1.0
        return out

    def actuator_torque_map(self, names: tuple[str, ...]) -> np.ndarray:
        """B_theta (n, n_act): the torques on the angles (in roles) of each actuator's unit torque, ``Phi^T B_q``
        (the same for either stance leg; ``Phi``'s rows that B_q touches are the constant A_r^-1)."""
        stance = self.legs[0]
        return self._phi_rest[stance].T @ self.actuator_directions(stance, names)
