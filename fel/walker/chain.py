"""A planar walker's legs as chains of revolute joints, read from its URDF: the absolute angles and their constant map.

Coordinates. The floating model has ``q = (x, z, pitch, leg joints...)`` (any order, read by joint name; ``nq ==
nv``): the base (x, z) prismatic along the world x and z axes, ``pitch`` the torso's revolute joint, and each leg a
chain of ``k`` revolute joints from the hip to the foot frame (hip, knee, an ankle where the robot has one), every
joint about the world's +-y axis (the sagittal plane), with no rotation in its placement. An *absolute angle* is a
link's angle from the vertical, positive toward +x (a right-handed rotation about +y), as robots/planar_biped.urdf and
robots/rabbit.urdf define it. Down the chain each link turns with its parent::

    th_torso = s_p q_pitch,     th_leg,i = s_p q_pitch + sum_{m <= i} s_m q_leg,m     (i = 1..k)

with ``s = +1`` for a joint about +y and ``-1`` about -y (read from the URDF: ``JointModelRY`` or a revolute joint's
axis). So ``th = A q`` with ``A`` (n, nv), ``n = 2 k + 1``, constant for a given stance leg, the rows in the order

    (stance leg's links hip to foot, swing leg's links hip to foot, torso).

On the non-base coordinates ``r`` (pitch and the leg joints) ``A_r`` (n, n) is square, integer and unimodular (a
lower triangular chain per leg, after a permutation), so its inverse is integer too: ``q_pitch = s_p th_torso``,
``q_leg,1 = s_1 (th_leg,1 - th_torso)``, ``q_leg,m = s_m (th_leg,m - th_leg,m-1)``. Both are built here from the
chain, not inverted numerically (``A_r A_r^-1 = I`` is checked exactly).

Why absolute angles and not the relative joints: the paper's roles are in them (the torso held at its world angle,
the legs' gait as absolute angles), a stance leg's absolute angles fix the foot's offset from the hip alone, and any
link's world angle can be a stabilize target; the relative joints are one constant matrix away.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.errors import WalkerModelError

__all__ = ["LegChains", "leg_chains"]


@dataclass(frozen=True)
class LegChains:
    """The legs' chains of a planar walker (module docstring).

    ``legs``: leg names (two); ``chains[leg]``: velocity indices of its joints, hip to foot; ``signs[leg]``: their
    axes' signs (+-1); ``pitch_sign``; ``suffixes``: the joints' names with the leg's name taken off (``left_knee``
    -> ``knee``), the same for both legs, or ``joint1``, ``joint2``, ... when the names do not say.
    """

    legs: tuple[str, str]
    base_x: int
    base_z: int
    base_pitch: int
    pitch_sign: float
    chains: dict[str, tuple[int, ...]]
    signs: dict[str, tuple[float, ...]]
    suffixes: tuple[str, ...]
    nv: int

    @property
    def links(self) -> int:
        """k, the links (and joints) of each leg."""
        return len(self.chains[self.legs[0]])

    @property
    def n_angles(self) -> int:
        """n = 2 k + 1, the absolute angles."""
        return 2 * self.links + 1

    def other(self, leg: str) -> str:
        return self.legs[1] if leg == self.legs[0] else self.legs[0]

    def rest(self) -> np.ndarray:
        """The non-base velocity indices (pitch and leg joints), ascending."""
        return np.array([i for i in range(self.nv) if i not in (self.base_x, self.base_z)])

    def angle_map(self, stance: str) -> np.ndarray:
        """A (n, nv): th = A q, rows (stance links, swing links, torso)."""
        a = np.zeros((self.n_angles, self.nv))
        for block, leg in enumerate((stance, self.other(stance))):
            for i in range(self.links):
                row = block * self.links + i
                a[row, self.base_pitch] = self.pitch_sign
                for m in range(i + 1):
                    a[row, self.chains[leg][m]] = self.signs[leg][m]
        a[-1, self.base_pitch] = self.pitch_sign
        return a

    def rest_inverse(self, stance: str) -> np.ndarray:
        """A_r^-1 (n, n): the non-base coordinates (in :meth:`rest`'s order) from the angles, built from the chain."""
        rest = self.rest().tolist()
        inv = np.zeros((self.n_angles, self.n_angles))
        torso = self.n_angles - 1
        inv[rest.index(self.base_pitch), torso] = self.pitch_sign
        for block, leg in enumerate((stance, self.other(stance))):
            for m, (joint, sign) in enumerate(zip(self.chains[leg], self.signs[leg])):
                row, col = rest.index(joint), block * self.links + m
                inv[row, col] = sign
                inv[row, torso if m == 0 else col - 1] = -sign
        check = self.angle_map(stance)[:, self.rest()] @ inv
        if not np.array_equal(check, np.eye(self.n_angles)):
            raise WalkerModelError(f"the legs' chains do not invert (A_r A_r^-1 = {check.tolist()})")
        return inv


def _axis_sign(model: pin.Model, joint: int, name: str) -> float:
    """+1 / -1 for a revolute joint about +y / -y with an unrotated placement; raises otherwise."""
    jmodel = model.joints[joint]
    kind = jmodel.shortname()
    if not np.allclose(model.jointPlacements[joint].rotation, np.eye(3), rtol=0, atol=1e-12):
        raise WalkerModelError(f"joint '{name}' has a rotated <origin rpy>: a planar walker's chain needs joint "
                               "frames aligned with the world (rotate the links' geometry instead)")
    if kind == "JointModelRY":
        return 1.0
    if kind == "JointModelRevoluteUnaligned":
        axis = np.asarray(jmodel.axis, dtype=float)
        if np.allclose(np.abs(axis), (0.0, 1.0, 0.0), rtol=0, atol=1e-12):
            return float(np.sign(axis[1]))
    raise WalkerModelError(f"joint '{name}' ({kind}) is not a revolute joint about the y axis: a planar walker's "
                           "legs turn in the x-z plane (axis xyz='0 1 0' or '0 -1 0')")


def leg_chains(model: pin.Model, base: tuple[int, int, int], legs: dict[str, tuple[int, ...]],
               feet: dict[str, str]) -> LegChains:
    """The chains of ``legs`` (each leg's joint velocity indices, hip to foot) checked against the URDF's tree.

    Each leg's joints must be consecutive children from the pitch joint to the joint that carries its foot frame,
    every one revolute about +-y; the base (x, z) and the leg joints must be all of the model's coordinates.
    Raises :class:`~fel.errors.WalkerModelError` naming the joint or frame.
    """
    if model.nq != model.nv:
        raise WalkerModelError(f"a planar walker needs nq == nv (revolute, not continuous, joints), got nq = "
                               f"{model.nq}, nv = {model.nv}")
    joint_of = {model.joints[j].idx_v: j for j in range(1, model.njoints) if model.joints[j].nv == 1}
    pitch = joint_of[base[2]]
    pitch_sign = _axis_sign(model, pitch, model.names[pitch])
    chains, signs, names = {}, {}, {}
    for leg, chain in legs.items():
        joints = [joint_of[i] for i in chain]
        if not joints:
            raise WalkerModelError(f"leg '{leg}' has no joint")
        parent = pitch
        for j in joints:
            if model.parents[j] != parent:
                raise WalkerModelError(f"joint '{model.names[j]}' of leg '{leg}' is not a child of "
                                       f"'{model.names[parent]}': list the leg's joints from the hip to the foot")
            parent = j
        foot_id = model.getFrameId(feet[leg])
        if foot_id >= model.nframes or model.frames[foot_id].parentJoint != joints[-1]:
            carrier = model.names[model.frames[foot_id].parentJoint] if foot_id < model.nframes else "none"
            raise WalkerModelError(f"foot frame '{feet[leg]}' is not on leg '{leg}''s last joint "
                                   f"'{model.names[joints[-1]]}' (it moves with '{carrier}')")
        chains[leg] = tuple(chain)
        signs[leg] = tuple(_axis_sign(model, j, model.names[j]) for j in joints)
        names[leg] = tuple(model.names[j] for j in joints)
    order = tuple(legs)
    if len(order) != 2 or len(chains[order[0]]) != len(chains[order[1]]):
        raise WalkerModelError(f"a walker has two legs of the same number of joints, got "
                               f"{ {leg: len(c) for leg, c in chains.items()} }")
    used = [base[0], base[1], base[2]] + [i for c in chains.values() for i in c]
    if sorted(used) != list(range(model.nv)):
        raise WalkerModelError(f"the base and the legs' joints must name each of the {model.nv} coordinates once "
                               f"(got velocity indices {used})")
    return LegChains(legs=(order[0], order[1]), base_x=base[0], base_z=base[1], base_pitch=base[2],
                     pitch_sign=pitch_sign, chains=chains, signs=signs, suffixes=_suffixes(names, order),
                     nv=model.nv)


def _suffixes(names: dict[str, tuple[str, ...]], order: tuple[str, ...]) -> tuple[str, ...]:
    """The joints' names less the leg's name (``left_knee`` -> ``knee``), if both legs agree; else joint1, ..."""
    stripped = [tuple(n[len(leg):].strip("_") if n.startswith(leg) else "" for n in names[leg]) for leg in order]
    if stripped[0] == stripped[1] and all(stripped[0]) and len(set(stripped[0])) == len(stripped[0]):
        return stripped[0]
    return tuple(f"joint{m + 1}" for m in range(len(names[order[0]])))
