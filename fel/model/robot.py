"""The robot: a Pinocchio model loaded from a URDF (read and checked by :mod:`fel.model.urdf`), and the rigid-body
dynamics the method needs.

Pinocchio stays at the edges: the model package (this module, :mod:`fel.model.urdf`, ``coordinates``,
``inertial``), fel's plant (:mod:`fel.plant.pinocchio_plant`), the walker's dynamics modules (chain, contact, pinned,
plant, cycle model, slope planner) and the viewer import it. Everything this module returns is numpy.

Symbols (shapes for a robot with ``nv`` velocity coordinates):
    q   configuration [rad or m], (nv,): fel's coordinates, one per velocity coordinate; a URDF ``continuous``
        joint's is its angle, which Pinocchio sees as ``(cos, sin)`` (:mod:`fel.model.coordinates` maps them at each
        call into Pinocchio, so ``Robot.nq == Robot.nv`` while ``Robot.model.nq`` counts the pairs)
    v   joint velocity [rad/s or m/s], (nv,)
    a   joint acceleration [rad/s^2 or m/s^2], (nv,)
    tau joint torque/force [N m or N], (nv,)
    M   joint-space inertia matrix ``df/da`` [kg m^2], (nv, nv)
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from fel.errors import ConfigError, did_you_mean
from fel.model.coordinates import Coordinates, is_continuous
from fel.model.urdf import build_model, check_urdf, resolve_urdf

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LinearAngle:
    """A link's world angle as an affine function of the configuration: ``angle(q) = offset + gradient @ q`` [rad]."""

    offset: float
    gradient: np.ndarray  # (nv,)


class Robot:
    """A rigid-body model with the dynamics calls fel uses (RNEA, CRBA, ABA, kinematics).

    Args:
        urdf: Path to the URDF file.
        package_dirs: Directories that ``package://`` mesh paths resolve against (visuals only).
        root_joint: ``None`` for a fixed base.
        source: The config file, for error messages.
    """

    def __init__(self, urdf: str | Path, package_dirs: tuple[str, ...] = (), root_joint: str | None = None,
                 source: str | None = None):
        self.urdf, extra_dirs = resolve_urdf(str(urdf), source)
        self.package_dirs = tuple(package_dirs) + extra_dirs
        if root_joint is not None:
            raise ConfigError(source, "robot.root_joint", f"root joint {root_joint!r} is not supported here",
                              "describe a floating base in the URDF as separate prismatic/revolute joints "
                              "(see docs/add-your-robot.md), and set root_joint: null")
        if not self.urdf.is_file():
            raise ConfigError(source, "robot.urdf", f"URDF file not found: {self.urdf}")
        check_urdf(self.urdf)
        self.model = build_model(self.urdf)
        self.data = self.model.createData()
        self._pool: pin.ModelPool | None = None  # for batched RNEA, made on first use
        bad = [self.model.names[i] for i in range(1, self.model.njoints)
               if self.model.joints[i].nq != self.model.joints[i].nv and not is_continuous(self.model.joints[i])]
        if bad:
            raise ConfigError(source, "robot.urdf", f"joints {bad} of {self.urdf.name} have more than one degree of "
                                                    "freedom (a URDF 'planar' or 'floating' joint)",
                              "describe them as separate prismatic and revolute joints (see docs/add-your-robot.md)")
        self.coordinates = Coordinates(self.model)
        self._pin = self.coordinates.to_pinocchio  # fel's q (..., nv) -> Pinocchio's (..., model.nq)
        self.nv = self.model.nv
        self.nq = self.nv  # fel's configuration coordinates (a continuous joint's angle is one)
        self._check_inertia()
        log.info("loaded %s: nq=%d, joints %s", self.urdf, self.nq, self.joint_names)

    def _check_inertia(self) -> None:
        """A joint that moves no mass (a massless leaf link, zero inertia about its axis) makes ``M`` singular and
        ABA return NaN: refuse it. Massless links fixed to massive ones (sensor frames, tool flanges) are fine."""
        if self.nv == 0:
            return
        mass = self.mass_matrix(self.neutral())
        scale = max(float(np.abs(np.diag(mass)).max()), 1e-300)
        if np.linalg.eigvalsh(mass).min() > 1e-10 * scale:
            return
        light = [self.joint_names[i] for i in range(self.nv) if mass[i, i] <= 1e-10 * scale]
        which = f"joints {', '.join(light)} move" if light else "some combination of joints moves"
        raise ConfigError(str(self.urdf), None, f"the mass matrix is singular: {which} no mass or inertia "
                                                "(massless links at the end of a movable joint)",
                          "give the links those joints carry a positive <mass> and <inertia>, or make the joints "
                          "type=\"fixed\"")

    # ---------------------------------------------------------------- names and indices

    @property
    def joint_names(self) -> list[str]:
        """Names of the 1-DoF joints, in configuration order."""
        return [self.model.names[i] for i in range(1, self.model.njoints)]

    @property
    def fixed_joint_names(self) -> list[str]:
        """Names of the URDF's fixed joints (Pinocchio keeps them as frames, not joints)."""
        return [f.name for f in self.model.frames[1:] if f.type == pin.FrameType.FIXED_JOINT]

    @property
    def frame_names(self) -> list[str]:
        return [frame.name for frame in self.model.frames]

    def joint_index(self, name: str, key: str | None = None, source: str | None = None) -> int:
        """Index of a 1-DoF joint in ``q`` and ``v``; an unknown name raises with the valid ones listed."""
        if name in self.fixed_joint_names:
            raise ConfigError(source, key, f"joint '{name}' is a fixed joint in {self.urdf.name}: it has no degree "
                                           "of freedom to control",
                              f"remove it from 'joints:'; the movable joints are: {', '.join(self.joint_names)}")
        if not self.model.existJointName(name) or name == "universe":
            raise ConfigError(source, key, f"joint '{name}' is not in {self.urdf.name}"
                                           f"{did_you_mean(name, self.joint_names)}",
                              f"valid joints: {', '.join(self.joint_names)}")
        joint_id = self.model.getJointId(name)
        if self.model.joints[joint_id].nv != 1:
            raise ConfigError(source, key, f"joint '{name}' has {self.model.joints[joint_id].nv} DoF; fel gives "
                                           "roles to 1-DoF joints only")
        return self.model.joints[joint_id].idx_v

    def frame_id(self, name: str, key: str | None = None, source: str | None = None) -> int:
        if not self.model.existFrame(name):
            raise ConfigError(source, key, f"frame '{name}' is not in {self.urdf.name}"
                                           f"{did_you_mean(name, self.frame_names)}",
                              f"valid frames (links): {', '.join(self.frame_names[1:])}")
        return self.model.getFrameId(name)

    @property
    def effort_limit(self) -> np.ndarray:
        """The URDF's ``<limit effort>`` per velocity coordinate [N m or N]; 0 marks an unactuated joint."""
        return np.array(self.model.effortLimit, dtype=float)

    def mesh_problem(self) -> str | None:
        """Why the URDF's visual meshes will not load with ``package_dirs`` (the viewer would fail after the run),
        or ``None`` when they load."""
        try:
            pin.buildGeomFromUrdf(self.model, str(self.urdf), pin.GeometryType.VISUAL,
                                  package_dirs=list(self.package_dirs))
        except (ValueError, RuntimeError) as exc:
            return (f"the visual meshes of {self.urdf.name} do not load with robot.package_dirs "
                    f"{list(self.package_dirs)}: {str(exc).strip().splitlines()[0] if str(exc).strip() else exc}; "
                    "the run will have no viewer.html (fix: add the folder that package:// and relative mesh paths "
                    "refer to to robot.package_dirs)")
        return None

    def is_prismatic(self, index: int) -> bool:
        """Whether velocity coordinate ``index`` belongs to a prismatic joint (a length [m], a force [N])."""
        for joint in self.model.joints[1:]:
            if joint.idx_v <= index < joint.idx_v + joint.nv:
                name = joint.shortname()
                return name.startswith("JointModelP") and "Planar" not in name
        return False

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The URDF's ``<limit lower upper>`` per configuration coordinate [rad or m] (``lower == upper``: none
        given; exporters write zeros; a continuous joint has none)."""
        return self.coordinates.limits(np.array(self.model.lowerPositionLimit, dtype=float),
                                       np.array(self.model.upperPositionLimit, dtype=float))

    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration in fel's coordinates (nv,) (zero angles and lengths)."""
        return np.array(self.coordinates.from_pinocchio(pin.neutral(self.model)), dtype=float)

    # ---------------------------------------------------------------- dynamics

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``f(q, v, a) = M(q) a + c(q, v) + g(q)`` by RNEA (paper Eq. 4 / 7) [N m]."""
        return pin.rnea(self.model, self.data, self._pin(q), v, a).copy()

    def inverse_dynamics_batch(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Batched RNEA over any number of samples: q, v, a of shape (..., nv) -> torques of the same shape [N m]
        (Pinocchio's ``rneaInParallel`` on one thread)."""
        shape = q.shape
        nv = self.nv
        if self._pool is None:
            self._pool = pin.ModelPool(self.model, 1)
        q2 = np.ascontiguousarray(self._pin(q.reshape(-1, nv)))
        v2 = np.ascontiguousarray(v.reshape(-1, nv))
        a2 = np.ascontiguousarray(a.reshape(-1, nv))
        out = np.zeros((nv, q2.shape[0]), order="F")
        pin.rneaInParallel(1, self._pool, q2.T, v2.T, a2.T, out)
        return out.T.reshape(shape)

    def torque_regressors(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The joint-torque regressor ``Y`` with ``f(q, v, a) = Y pi`` for a batch of samples (..., nv) ->
        (..., nv, 10 n_bodies), ``pi`` the bodies' dynamic parameters in joint order (:meth:`body_parameters`).
        ``Y`` depends on the kinematics only, not on the parameters."""
        nv = self.nv
        flat = [np.asarray(x, dtype=float).reshape(-1, nv) for x in (q, v, a)]
        flat[0] = self._pin(flat[0])
        n_params = 10 * (self.model.njoints - 1)
        out = np.empty((flat[0].shape[0], nv, n_params))
        model, data = self.model, self.data
        for i in range(flat[0].shape[0]):
            out[i] = pin.computeJointTorqueRegressor(model, data, flat[0][i], flat[1][i], flat[2][i])
        return out.reshape(np.shape(q) + (n_params,))

    def body_parameters(self) -> np.ndarray:
        """(n_bodies, 10) the dynamic parameters of the body each movable joint carries (links fixed to it merged), in
        joint order (:mod:`fel.model.inertial`)."""
        return np.array([self.model.inertias[i].toDynamicParameters() for i in range(1, self.model.njoints)])

    def set_body_parameters(self, parameters: np.ndarray) -> None:
        """Make the model's bodies those of ``parameters`` (n_bodies, 10) (every later dynamics call uses them)."""
        for i, p in enumerate(np.asarray(parameters, dtype=float), start=1):
            # a massless body (a walker's planar base links) stays one: from its parameters its lever would be 0 / 0
            self.model.inertias[i] = pin.Inertia.Zero() if not p.any() else pin.Inertia.FromDynamicParameters(p)
        self.release_pool()

    @property
    def body_links(self) -> list[str]:
        """For each movable joint, the link it carries (the first body frame attached to it), in joint order."""
        names = []
        for j in range(1, self.model.njoints):
            bodies = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j]
            names.append(bodies[0] if bodies else self.model.names[j])
        return names

    def release_pool(self) -> None:
        """Drop the batched-RNEA pool (:meth:`inverse_dynamics_batch` makes a new one on its next call): a pool copies
        the model when it is made, so it is stale once the model's parameters change, and a copy must not share it."""
        self._pool = None

    def copy(self) -> Robot:
        """A copy with a model of its own (its parameters can change without touching this one)."""
        twin = Robot.__new__(Robot)
        twin.__dict__.update(self.__dict__)
        twin.model = self.model.copy()
        twin.data = twin.model.createData()
        twin.release_pool()
        return twin

    def with_own_data(self) -> Robot:
        """A copy sharing this one's model, with a Pinocchio ``Data`` (and RNEA pool) of its own: for another thread,
        whose dynamics calls must not write into this one's ``Data``."""
        twin = copy.copy(self)
        twin.data = twin.model.createData()
        twin.release_pool()
        return twin

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q) = df/da`` by CRBA, full symmetric (nv, nv) [kg m^2]."""
        return pin.crba(self.model, self.data, self._pin(q)).copy()

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """``M(q)`` for a batch of configurations (..., nv) -> (..., nv, nv)."""
        flat = self._pin(q.reshape(-1, self.nv))
        out = np.empty((flat.shape[0], self.nv, self.nv))
        model, data = self.model, self.data
        for i, qi in enumerate(flat):
            out[i] = pin.crba(model, data, qi)
        return out.reshape(q.shape + (self.nv,))

    def inverse_dynamics_derivatives(self, q: np.ndarray, v: np.ndarray, a: np.ndarray
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(df/dq, df/dv, df/da = M)`` of RNEA for a batch of samples (..., nv), each (..., nv, nv)."""
        return self._batched_derivatives(pin.computeRNEADerivatives, q, v, a)  # data.dtau_dq, dtau_dv, M

    def forward_dynamics_derivatives(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
                                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(da/dq, da/dv, da/dtau = M^-1)`` of ABA for a batch of samples (..., nv), each (..., nv, nv)
        [1/s^2, 1/s, 1/(kg m^2)]."""
        return self._batched_derivatives(pin.computeABADerivatives, q, v, tau)  # data.ddq_dq, ddq_dv, Minv

    def _batched_derivatives(self, compute, q: np.ndarray, v: np.ndarray, third: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio's ``compute(model, data, q, v, third)`` for each sample of a batch (..., nv), returning the three
        matrices it returns (copies of three ``data`` fields), each (..., nv, nv); the last is symmetric and
        Pinocchio may fill only its upper triangle."""
        nv = self.nv
        fq, fv, ft = (np.asarray(x, dtype=float).reshape(-1, nv) for x in (q, v, third))
        fq = self._pin(fq)  # the derivatives are in the tangent space: d/d(angle) for a continuous joint
        out = np.empty((3, fq.shape[0], nv, nv))
        model, data = self.model, self.data
        first, second, last = out
        for i in range(fq.shape[0]):
            first[i], second[i], last[i] = compute(model, data, fq[i], fv[i], ft[i])
        upper = np.triu(np.ones((nv, nv), bool), 1)
        out[2] = np.where(upper.T, out[2].transpose(0, 2, 1), out[2])
        shape = np.shape(q) + (nv,)
        return out[0].reshape(shape), out[1].reshape(shape), out[2].reshape(shape)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations under torque ``tau`` by ABA [rad/s^2]."""
        return pin.aba(self.model, self.data, self._pin(q), v, tau)

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic plus potential energy [J] (for conservation checks)."""
        q = self._pin(q)
        return float(pin.computeKineticEnergy(self.model, self.data, q, v)
                     + pin.computePotentialEnergy(self.model, self.data, q))

    # ---------------------------------------------------------------- kinematics

    def frame_angle(self, frame: int, q: np.ndarray, axis: np.ndarray, reference: np.ndarray) -> float:
        """World angle [rad] of a frame about the world ``axis``: the direction of its local ``reference`` vector."""
        pin.framesForwardKinematics(self.model, self.data, self._pin(q))
        rotation = self.data.oMf[frame].rotation
        axis = axis / np.linalg.norm(axis)
        start = reference - axis * (axis @ reference)
        rotated = rotation @ reference
        rotated = rotated - axis * (axis @ rotated)
        return float(np.arctan2(axis @ np.cross(start, rotated), start @ rotated))

    def linear_frame_angle(self, frame_name: str, axis, reference, key: str | None = None,
                           source: str | None = None, rng: np.random.Generator | None = None) -> LinearAngle:
        """The world angle of a link as ``offset + gradient @ q``, checked to be exact (planar chains).

        The gradient is the frame's angular Jacobian about ``axis``. For a chain whose joints all turn about axes
        parallel to ``axis`` (and prismatic joints) the map is affine; otherwise a :class:`ConfigError` says so.
        """
        frame = self.frame_id(frame_name, key, source)
        axis = np.asarray(axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        reference = np.asarray(reference, dtype=float)
        q0 = self.neutral()
        pin.computeJointJacobians(self.model, self.data, self._pin(q0))
        pin.updateFramePlacements(self.model, self.data)
        jacobian = pin.getFrameJacobian(self.model, self.data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        jacobian = np.asarray(jacobian, dtype=float).reshape(6, self.nv)  # with nv = 1 Pinocchio returns a (6,) vector
        gradient = axis @ jacobian[3:, :]
        offset = self.frame_angle(frame, q0, axis, reference) - gradient @ q0
        rng = rng or np.random.default_rng(0)
        for _ in range(8):
            q = q0 + rng.uniform(-1.0, 1.0, self.nq)
            predicted = offset + gradient @ q
            actual = self.frame_angle(frame, q, axis, reference)
            if abs(np.angle(np.exp(1j * (predicted - actual)))) > 1e-8:
                raise ConfigError(source, key, f"the world angle of frame '{frame_name}' about axis "
                                               f"{axis.tolist()} is not a linear function of the joint angles "
                                               "(the chain is not planar about that axis)",
                                  "stabilize a joint angle instead ('target: {angle: ...}'), or give the axis "
                                  "that all joints up to this link turn about")
        return LinearAngle(offset=float(offset), gradient=np.asarray(gradient, dtype=float).copy())
