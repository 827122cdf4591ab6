"""The pinned walker (:mod:`fel.walker.pinned`) evaluated for B states at once, through one Pinocchio model of B copies.

Pinocchio's Python API has no batched kinematics, CRBA or frame quantities, and a 5-joint walker spends most of a call
in Python. :func:`replicate_model` puts B copies of the walker side by side in one :class:`pinocchio.Model` (B
independent kinematic trees under the universe, joints and frames renamed ``c{i}/...``), so that one call of
``framesForwardKinematics``, ``computeJointJacobians``, ``forwardKinematics``, ``rnea`` or ``crba`` evaluates all B.
Each copy's tree is its own: every algorithm above runs the same operations on a copy as on the walker alone, so the
results are bit-identical to :class:`~fel.walker.pinned.PinnedStance` (tests/test_pinned_batch.py checks it to 0.0),
and so are the matrix products here (NumPy's stacked ``matmul`` with a trailing axis).

Shapes: ``th``, ``th_dot``, ``th_ddot`` (B, n) absolute angles (stance links, swing links, torso) [rad, rad/s,
rad/s^2]; ``q``, ``v``, ``a`` (B, nv) the floating state [m, rad, m/s, rad/s, ...].
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from fel.walker.contact import LWA, PLANE
from fel.walker.pinned import PinnedStance

__all__ = ["MAX_COPIES", "PinnedBatch", "PinnedBatches", "chunks", "matvec", "replicate_model"]

# Copies per replicated model. Pinocchio's Data of B copies grows faster than B (measured: 1.8 MB at 5, 4.6 MB
# at 10, 23 MB at 17, 34 MB at 20, 250 MB at 40), so larger batches are taken in chunks of at most this many.
MAX_COPIES = 10
# the per-joint vectors a copy keeps (armature enters RNEA and CRBA; the rest are limits and friction)
JOINT_VECTORS = ("armature", "damping", "friction", "rotorInertia", "rotorGearRatio", "effortLimit",
                 "velocityLimit", "lowerPositionLimit", "upperPositionLimit")


def replicate_model(model: pin.Model, copies: int) -> pin.Model:
    """``copies`` copies of ``model`` in one Pinocchio model: copy i's joint j has velocity index ``i * nv + idx_v(j)``
    and its frames are named ``c{i}/{name}``. Gravity is ``model``'s when this is called (a later change of
    ``model.gravity`` is not followed), and so are the per-joint vectors of :data:`JOINT_VECTORS`."""
    if copies < 1:
        raise ValueError(f"copies must be at least 1, got {copies}")
    if model.nq != model.nv:
        raise ValueError(f"replicate_model needs nq == nv (got nq = {model.nq}, nv = {model.nv})")
    out = pin.Model()
    out.name = f"{model.name} x {copies}"
    out.gravity = model.gravity
    for c in range(copies):
        joints = {0: 0}
        for j in range(1, model.njoints):
            joints[j] = out.addJoint(joints[model.parents[j]], model.joints[j], model.jointPlacements[j],
                                     f"c{c}/{model.names[j]}")
            out.appendBodyToJoint(joints[j], model.inertias[j], pin.SE3.Identity())
        frames = {0: 0}
        for f in range(1, model.nframes):
            frame = model.frames[f]
            copy = pin.Frame(f"c{c}/{frame.name}", joints[frame.parentJoint], frames[frame.parentFrame],
                             frame.placement, frame.type, frame.inertia)
            frames[f] = out.addFrame(copy, False)  # the joint's inertia already holds the frame's
    for name in JOINT_VECTORS:
        setattr(out, name, np.tile(np.asarray(getattr(model, name)), copies))
    return out


@functools.lru_cache(maxsize=256)
def chunks(count: int) -> tuple[slice, ...]:
    """``range(count)`` in consecutive slices of at most :data:`MAX_COPIES`, as equal in size as can be."""
    parts = max(1, -(-count // MAX_COPIES))
    size, extra = divmod(count, parts)
    out, start = [], 0
    for i in range(parts):
        stop = start + size + (i < extra)
        out.append(slice(start, stop))
        start = stop
    return tuple(out)


def matvec(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``matrix[b] @ vector[b]`` for each b: (B, m, n) x (B, n) -> (B, m)."""
    return (matrix @ vector[:, :, None])[:, :, 0]


class PinnedBatch:
    """:class:`~fel.walker.pinned.PinnedStance`'s ``state`` and inverse dynamics for B states in single calls.

    Args:
        pinned: the walker's pinned model (its angle maps, ``Phi``'s constant rows and foot frames are reused).
        copies: B, the number of states each call takes.
    """

    def __init__(self, pinned: PinnedStance, copies: int):
        self.pinned = pinned
        self.copies = int(copies)
        self.nv = pinned.nv
        self.model = replicate_model(pinned.model, self.copies)
        self.data = self.model.createData()
        names = {leg: pinned.model.frames[fid].name for leg, fid in pinned.foot_ids.items()}
        self.foot_ids = {leg: [self.model.getFrameId(f"c{c}/{name}") for c in range(self.copies)]
                         for leg, name in names.items()}
        self._blocks = [slice(c * self.nv, (c + 1) * self.nv) for c in range(self.copies)]

    def _check(self, th: np.ndarray) -> None:
        if th.shape != (self.copies, self.pinned.n_angles):
            raise ValueError(f"expected angles of shape ({self.copies}, {self.pinned.n_angles}), got {th.shape}")

    def configuration(self, th: np.ndarray, stance: str, foot: np.ndarray) -> np.ndarray:
        """(B, nv): :meth:`PinnedStance.configuration` of each row of ``th`` with the stance foot at ``foot`` (2,) [m],
        or row b's at ``foot[b]`` (B, 2)."""
        self._check(th)
        p = self.pinned
        q = np.zeros((self.copies, self.nv))
        q[:, p.rest] = th @ p.rest_inverse[stance].T  # exact: integer A_r^-1 (fel.walker.chain)
        pin.framesForwardKinematics(self.model, self.data, q.ravel())
        offset = np.array([self.data.oMf[f].translation[PLANE] for f in self.foot_ids[stance]])
        q[:, p.base_x] = foot[..., 0] - offset[:, 0]  # one foot (2,) for all, or each row's (B, 2)
        q[:, p.base_z] = foot[..., 1] - offset[:, 1]
        return q

    def foot_heights(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Each leg's foot height z (B,) [m] at the configurations ``q`` (B, nv) (one ``framesForwardKinematics``; the
        numbers of :meth:`PinnedStance.foot_position`)."""
        if q.shape != (self.copies, self.nv):
            raise ValueError(f"expected configurations of shape ({self.copies}, {self.nv}), got {q.shape}")
        pin.framesForwardKinematics(self.model, self.data, q.ravel())
        placements = self.data.oMf
        return {leg: np.array([placements[f].translation[2] for f in ids]) for leg, ids in self.foot_ids.items()}

    def state(self, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray, stance: str, foot: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a, Phi): the floating states (B, nv) and velocity maps (B, nv, n) of :meth:`PinnedStance.state`."""
        q, v, phi, drift = self.kinematics(th, th_dot, stance, foot)
        return q, v, self.acceleration(phi, drift, th_ddot), phi

    def acceleration(self, phi: np.ndarray, drift: np.ndarray, th_ddot: np.ndarray) -> np.ndarray:
        """``a`` (B, nv) of the angles' accelerations ``th_ddot`` (B, n) with the stance foot at rest: ``Phi th_ddot``
        less the foot's drift (B, 2) on the base's (x, z) (from :meth:`kinematics`)."""
        a = matvec(phi, th_ddot)
        a[:, self.pinned.base_xz] -= drift
        return a

    def kinematics(self, th: np.ndarray, th_dot: np.ndarray, stance: str, foot: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, Phi, drift): :meth:`state` without the acceleration, and the stance foot's drift ``dJ/dt v``
        (B, 2) [m/s^2] that :meth:`acceleration` takes: :meth:`positions`, then :meth:`velocities`."""
        q, phi = self.positions(th, stance, foot)
        v, drift = self.velocities(q, phi, th_dot, stance)
        return q, v, phi, drift

    def positions(self, th: np.ndarray, stance: str, foot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, Phi): the configurations (B, nv) and velocity maps (B, nv, n) at the angles ``th`` (B, n), which
        :meth:`velocities` takes for any rates."""
        p, model, data = self.pinned, self.model, self.data
        q = self.configuration(th, stance, foot)
        pin.computeJointJacobians(model, data, q.ravel())
        rest = p.rest
        jac = np.array([pin.getFrameJacobian(model, data, f, LWA)[PLANE, block][:, rest]
                        for f, block in zip(self.foot_ids[stance], self._blocks)])
        phi = np.repeat(p.phi_rest[stance][None], self.copies, axis=0)
        phi[:, p.base_xz] = -jac @ p.rest_inverse[stance]
        return q, phi

    def velocities(self, q: np.ndarray, phi: np.ndarray, th_dot: np.ndarray, stance: str
                   ) -> tuple[np.ndarray, np.ndarray]:
        """(v, drift): the velocities (B, nv) ``Phi th_dot`` at :meth:`positions`' ``q`` and ``Phi``, and the stance
        foot's drift (B, 2) [m/s^2] there (one forwardKinematics: whatever the model's data held before)."""
        model, data = self.model, self.data
        v = matvec(phi, th_dot)
        pin.forwardKinematics(model, data, q.ravel(), v.ravel(), np.zeros(model.nv))
        drift = np.array([pin.getFrameClassicalAcceleration(model, data, f, LWA).linear[PLANE]
                          for f in self.foot_ids[stance]])
        return v, drift

    def torque_and_inertia(self, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray, stance: str,
                           foot: np.ndarray, column: int) -> tuple[np.ndarray, np.ndarray]:
        """``f`` (B, n) [N m] and ``df/dth_ddot_column`` (B, n) [kg m^2]: :meth:`PinnedStance.inverse_dynamics`
        without the position and velocity derivatives."""
        if column in self.pinned.stance_columns():
            raise ValueError("the stance columns of df/dtheta (the stance leg's links) are not implemented (see "
                             "fel.walker.pinned)")
        q, v, a, phi = self.state(th, th_dot, th_ddot, stance, foot)
        flat = q.ravel()
        phi_t = np.swapaxes(phi, 1, 2)
        tau = pin.rnea(self.model, self.data, flat, v.ravel(), a.ravel()).reshape(self.copies, self.nv)
        torque = matvec(phi_t, tau)
        mass = self.blocks_of(pin.crba(self.model, self.data, flat))  # full symmetric (Pinocchio's Python crba)
        d_acceleration = matvec(phi_t, matvec(mass, phi[:, :, column]))
        return torque, d_acceleration

    def inverse_dynamics(self, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray, stance: str,
                         foot: np.ndarray, column: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`PinnedStance.inverse_dynamics` with ``full=True`` for B states: ``f``, df/dth_ddot_column,
        df/dth_column and df/dth_dot_column, each (B, n) (units there)."""
        if column in self.pinned.stance_columns():
            raise ValueError("the stance columns of df/dtheta (the stance leg's links) are not implemented (see "
                             "fel.walker.pinned)")
        return self._inverse_dynamics(self.state(th, th_dot, th_ddot, stance, foot), column)

    def zero_dynamics_inverse_dynamics(self, th: np.ndarray, th_dot: np.ndarray, th_ddot: np.ndarray, stance: str,
                                       foot: np.ndarray, column: int
                                       ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """:meth:`inverse_dynamics` at the ``column`` (the torso's) acceleration that leaves no stance-foot torque
        (``1^T f = 0``, :func:`fel.walker.orbit.torso_acceleration`; ``th_ddot``'s own in that column is not read):
        (that acceleration (B,) [rad/s^2], inverse_dynamics' four (B, n)), from one evaluation of the kinematics
        (the torque with the column's acceleration at zero and ``df/dth_ddot_column`` there, then the whole)."""
        if column in self.pinned.stance_columns():
            raise ValueError("the stance columns of df/dtheta (the stance leg's links) are not implemented (see "
                             "fel.walker.pinned)")
        q, v, phi, drift = self.kinematics(th, th_dot, stance, foot)
        flat, phi_t = q.ravel(), np.swapaxes(phi, 1, 2)
        legs_only = th_ddot.copy()
        legs_only[:, column] = 0.0
        tau = pin.rnea(self.model, self.data, flat, v.ravel(), self.acceleration(phi, drift, legs_only).ravel())
        mass = self.blocks_of(pin.crba(self.model, self.data, flat))  # full symmetric (Pinocchio's Python crba)
        inertia = matvec(phi_t, matvec(mass, phi[:, :, column]))
        whole = legs_only
        whole[:, column] = -matvec(phi_t, tau.reshape(self.copies, self.nv)).sum(axis=1) / inertia.sum(axis=1)
        state = (q, v, self.acceleration(phi, drift, whole), phi)
        return whole[:, column].copy(), self._inverse_dynamics(state, column)

    def _inverse_dynamics(self, state: tuple[np.ndarray, ...], column: int
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`inverse_dynamics` at ``state`` = (q, v, a, Phi) of :meth:`state`."""
        q, v, a, phi = state
        model, data = self.model, self.data
        pin.computeRNEADerivatives(model, data, q.ravel(), v.ravel(), a.ravel())  # also fills data.tau
        phi_t = np.swapaxes(phi, 1, 2)
        direction = phi[:, :, column]
        torque = matvec(phi_t, data.tau.reshape(self.copies, self.nv))
        mass = self.blocks_of(data.M)
        lower = self.pinned.lower  # Pinocchio fills the upper triangle only
        mass[:, lower[0], lower[1]] = np.swapaxes(mass, 1, 2)[:, lower[0], lower[1]]
        return (torque, matvec(phi_t, matvec(mass, direction)),
                matvec(phi_t, matvec(self.blocks_of(data.dtau_dq), direction)),
                matvec(phi_t, matvec(self.blocks_of(data.dtau_dv), direction)))

    def blocks_of(self, matrix: np.ndarray) -> np.ndarray:
        """The copies' diagonal blocks (B, nv, nv) of a (B nv, B nv) matrix, as a new array."""
        n, b = self.nv, np.arange(self.copies)
        return np.asarray(matrix).reshape(self.copies, n, self.copies, n)[b, :, b, :]


class PinnedBatches:
    """A :class:`PinnedBatch` of the pinned model per number of copies (at most :data:`MAX_COPIES`: take larger sets
    in :func:`chunks`), made when first asked for."""

    def __init__(self, pinned: PinnedStance):
        self.pinned = pinned
        self._made: dict[int, PinnedBatch] = {}

    def __call__(self, copies: int) -> PinnedBatch:
        if not 1 <= copies <= MAX_COPIES:
            raise ValueError(f"a PinnedBatch of {copies} copies: take at most {MAX_COPIES} at once (chunks())")
        if copies not in self._made:
            self._made[copies] = PinnedBatch(self.pinned, copies)
        return self._made[copies]

