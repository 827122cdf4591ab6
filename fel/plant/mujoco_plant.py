"""MuJoCo as an independent engine (``plant.engine: mujoco``): the world's robot built by MuJoCo from the URDF text.

MuJoCo has its own URDF reader, its own rigid-body algorithms (CRB and a sparse factorization of ``M``, not
Pinocchio's ABA) and its own RK4, so a result that agrees on both engines does not rest on one implementation. The
model is built with :class:`mujoco.MjSpec` from the plant's URDF text (mass scalings and payload already written in by
:func:`fel.plant.description.perturbed_urdf`) and made a torque-driven twin of fel's plant:

- **Integrator**: classical RK4 (``mjINT_RK4``) at the substep ``h = dt / substeps`` [s], the torque held over ``dt``.
- **Removed from the URDF import**: joint position limits (``limited``, ``range``), the ``<limit effort>`` force clamp
  (``actfrclimited``), ``<dynamics damping friction>`` (MuJoCo damping and frictionloss; fel's Pinocchio engine does not
  read them either), joint armature and stiffness, the ``<mimic>`` equality constraints (the Panda's fingers: fel models
  every joint as independent), every geom and mesh (no contacts for a fixed-base robot; ``package://`` meshes do not
  resolve anyway). Contacts, constraints and MuJoCo's reset on a diverging state are disabled.
- **Added**: one motor per joint (``trntype`` joint, gear 1, no control limits): ``ctrl = tau`` [N m] (S, nv).
- **Bodies**: ``fusestatic`` merges links fixed to a moving body (a tool flange, the payload point mass) into it, and
  ``inertiafromgeom`` is off: a link's mass and inertia are its URDF ``<inertial>``, as in Pinocchio.
- **Gravity**: ``(0, 0, -9.81)`` m/s^2, Pinocchio's.
- **Joint order**: MuJoCo's ``qpos``/``qvel`` addresses are mapped to fel's joint order by joint name; every joint must
  be a 1-DoF hinge or slide. A URDF ``continuous`` joint is an unlimited hinge whose ``qpos`` is its angle [rad], which
  is fel's coordinate for it (:mod:`fel.model.coordinates`): no conversion.

Joint friction, as fel's engine has it, evaluated at every RK4 stage::

    tau_friction(v) = viscous * v + coulomb * tanh(v / v_s)          [N m], per joint; v_s = plant.friction_smoothing

is added as ``qfrc_passive -= tau_friction(qvel)`` by a passive-force callback (``mujoco.set_mjcb_passive``), which
MuJoCo calls in every evaluation of the dynamics, so in each of the four RK4 stages. The callback is process-global:
an engine with friction installs its own only for the duration of its ``step``, acting on the engine's own model and
handing any other model to the callback installed before, which it puts back after. A lock makes these windows, and
the compiles of models (which fail while a Python callback is installed), one at a time across threads: engines with
friction in several threads of one process are correct but step one after another (fel runs seed batches in
processes). MuJoCo models compiled by other code in another thread during a friction step are not protected.

S copies are stepped one after another, one ``MjData`` per copy.
"""

from __future__ import annotations

import logging
import math
import os
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from fel.errors import ConfigError
from fel.model.robot import Robot
from fel.plant.engine import Engine, friction_coefficients

IMPORT_ERROR: BaseException | None = None  # why an installed MuJoCo failed to import (not: it is not installed)
# fel never renders with MuJoCo: without a GL backend its import does not load glfw, whose library probe starts a
# `python -c` child that printed a BrokenPipeError traceback when a run was stopped (SIGTERM) during the import
# (tests/test_signals.py); a MUJOCO_GL the user set is kept.
os.environ.setdefault("MUJOCO_GL", "disable")
try:
    import mujoco
except ModuleNotFoundError as missing:  # the optional extra: pip install '.[mujoco]'
    mujoco = None
    if missing.name != "mujoco":  # installed, but a module it needs is missing
        IMPORT_ERROR = missing
except Exception as broken:  # installed, but it fails to import (a missing shared library, a wrong build)
    mujoco = None
    IMPORT_ERROR = broken

log = logging.getLogger(__name__)

GRAVITY = (0.0, 0.0, -9.81)  # [m/s^2], Pinocchio's
MISSING = ("MuJoCo is not installed (the optional engine of plant.engine: mujoco)",
           "pip install '.[mujoco]' (or pip install mujoco), or set plant.engine: pinocchio")


def require_mujoco(source: str | None = None):
    """The ``mujoco`` module, or a :class:`ConfigError` naming ``plant.engine`` and the fix: to install it, or, if
    it is installed and fails to import, the import's own error."""
    if mujoco is None and IMPORT_ERROR is not None:
        first = str(IMPORT_ERROR).strip().splitlines()[0] if str(IMPORT_ERROR).strip() else ""
        raise ConfigError(source, "plant.engine", f"MuJoCo is installed but fails to import: "
                                                  f"{type(IMPORT_ERROR).__name__}: {first}",
                          "repair the installation (pip install --force-reinstall mujoco, and the system libraries it "
                          "names), or set plant.engine: pinocchio")
    if mujoco is None:
        raise ConfigError(source, "plant.engine", *MISSING)
    return mujoco


def torque_driven_spec(urdf_text: str, source: str | None = None):
    """An ``MjSpec`` of the URDF as a torque-driven twin of fel's plant (see the module docstring); not compiled."""
    mj = require_mujoco(source)
    spec = mj.MjSpec.from_string(urdf_text)
    spec.compiler.discardvisual = True
    spec.compiler.fusestatic = True
    spec.compiler.inertiafromgeom = mj.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    for geom in list(spec.geoms):
        spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    for equality in list(spec.equalities):
        spec.delete(equality)
    for joint in spec.joints:
        joint.limited = mj.mjtLimited.mjLIMITED_FALSE
        joint.actfrclimited = mj.mjtLimited.mjLIMITED_FALSE
        joint.damping = np.zeros_like(np.asarray(joint.damping))
        joint.frictionloss = 0.0
        joint.armature = 0.0
        joint.stiffness = np.zeros_like(np.asarray(joint.stiffness))
    spec.option.integrator = mj.mjtIntegrator.mjINT_RK4
    spec.option.gravity = GRAVITY
    bits = mj.mjtDisableBit
    spec.option.disableflags |= (bits.mjDSBL_CONTACT | bits.mjDSBL_CONSTRAINT | bits.mjDSBL_LIMIT
                                 | bits.mjDSBL_EQUALITY | bits.mjDSBL_FRICTIONLOSS | bits.mjDSBL_AUTORESET)
    return spec


def build_model(urdf_text: str, joint_names: list[str], source: str | None = None):
    """The compiled ``MjModel`` with one motor per joint of ``joint_names`` (fel's order), and the joints' ``qpos``
    and ``qvel`` addresses (nv,) in that order."""
    mj = require_mujoco(source)
    spec = torque_driven_spec(urdf_text, source)
    joints = {joint.name: joint for joint in spec.joints}
    missing = [name for name in joint_names if name not in joints]
    extra = sorted(set(joints) - set(joint_names))
    if missing or extra:
        raise ConfigError(source, "plant.engine", f"MuJoCo reads the movable joints {sorted(joints)} from the URDF, "
                                                  f"fel {joint_names} (missing {missing}, extra {extra})",
                          "give the robot only revolute, continuous and prismatic joints (no planar or floating "
                          "ones), or set plant.engine: pinocchio")
    one_dof = (mj.mjtJoint.mjJNT_HINGE, mj.mjtJoint.mjJNT_SLIDE)
    bad = [name for name in joint_names if joints[name].type not in one_dof]
    if bad:
        raise ConfigError(source, "plant.engine", f"joints {bad} are not 1-DoF hinge or slide joints in MuJoCo",
                          "use revolute or prismatic joints, or set plant.engine: pinocchio")
    for name in joint_names:
        motor = spec.add_actuator()
        motor.name = f"fel_motor_{name}"
        motor.trntype = mj.mjtTrn.mjTRN_JOINT
        motor.target = name
        motor.gear = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        motor.ctrllimited = mj.mjtLimited.mjLIMITED_FALSE
        motor.forcelimited = mj.mjtLimited.mjLIMITED_FALSE
        motor.actlimited = mj.mjtLimited.mjLIMITED_FALSE
    with _CALLBACK_LOCK:
        model = spec.compile()
    ids = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, name) for name in joint_names]
    return model, np.array(model.jnt_qposadr[ids]), np.array(model.jnt_dofadr[ids])


# MuJoCo's passive callback is process-global, and while a Python callback is installed MuJoCo cannot compile a model
# (it calls the callback with a model that Python does not own, and fails): one engine's friction window, or one
# compile, at a time.
_CALLBACK_LOCK = threading.RLock()


def model_address(model) -> int:
    """The address of an ``MjModel``'s C struct: the one way to recognize a model in MuJoCo's passive callback, which
    is handed a fresh Python wrapper of it (the bindings expose the pointer only as the private ``_address``)."""
    return model._address  # noqa: SLF001 - MuJoCo's bindings have no public name for it


@contextmanager
def _friction_callback(address: int, friction: Callable) -> Iterator[None]:
    """Install, for the block, a passive callback that applies ``friction(data)`` to the model at ``address`` and
    hands any other model to the callback installed before; then put that one back."""
    with _CALLBACK_LOCK:
        previous = mujoco.get_mjcb_passive()

        def passive(model, data) -> None:
            if model_address(model) == address:
                friction(data)
            elif previous is not None:
                previous(model, data)

        mujoco.set_mjcb_passive(passive)
        try:
            yield
        finally:
            mujoco.set_mjcb_passive(previous)


def _as_slice(addresses: np.ndarray) -> slice | np.ndarray:
    """``addresses`` as a slice when they are consecutive (as they are in a URDF's tree), else as they are."""
    first = int(addresses[0]) if len(addresses) else 0
    if np.array_equal(addresses, np.arange(first, first + len(addresses))):
        return slice(first, first + len(addresses))
    return addresses


class MujocoEngine(Engine):
    """S copies of the world's robot integrated by MuJoCo's RK4 (see the module docstring).

    Args:
        urdf_text: the plant's URDF (its perturbations written in).
        robot: the plant's robot as fel reads it (its joint names and order).
        n_copies: S.
        viscous, coulomb: (nv,) friction coefficients [N m s/rad], [N m], or None for none.
        smoothing: v_s [rad/s] of the Coulomb term.
    """

    def __init__(self, urdf_text: str, robot: Robot, n_copies: int, viscous: np.ndarray | None = None,
                 coulomb: np.ndarray | None = None, smoothing: float = 0.01):
        self.model, self._qadr, self._vadr = build_model(urdf_text, robot.joint_names)
        self.n_copies = int(n_copies)
        self.nv = robot.nv
        self._datas = [mujoco.MjData(self.model) for _ in range(self.n_copies)]
        self._viscous, self._coulomb = friction_coefficients(viscous, coulomb, self.nv) or (None, None)
        self._smoothing = float(smoothing)
        self._inverse_smoothing = 1.0 / self._smoothing
        self._coefficients = [] if self._viscous is None else list(zip(self._viscous.tolist(), self._coulomb.tolist()))
        self._qpos, self._dofs = _as_slice(self._qadr), _as_slice(self._vadr)  # a slice reads and writes faster
        self._address = model_address(self.model)

    def _friction(self, data) -> None:
        """``qfrc_passive -= tau_friction(qvel)`` [N m] (the passive callback, on this engine's model)."""
        # in Python floats: on a few joints this is about twice as fast as numpy's calls on tiny arrays
        inverse = self._inverse_smoothing
        data.qfrc_passive[self._dofs] -= [viscous * v + coulomb * math.tanh(v * inverse) for (viscous, coulomb), v
                                          in zip(self._coefficients, data.qvel[self._dofs].tolist())]

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float, substeps: int) -> None:
        self.model.opt.timestep = dt / substeps
        if self._viscous is None:
            self._step(q, v, tau, substeps)
            return
        with _friction_callback(self._address, self._friction):
            self._step(q, v, tau, substeps)

    def _step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, substeps: int) -> None:
        for s, data in enumerate(self._datas):
            data.qpos[self._qpos] = q[s]
            data.qvel[self._dofs] = v[s]
            data.ctrl[:] = tau[s]
            for _ in range(substeps):
                mujoco.mj_step(self.model, data)
            q[s] = data.qpos[self._qpos]
            v[s] = data.qvel[self._dofs]
