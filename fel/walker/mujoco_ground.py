"""A walker on MuJoCo's ground (``plant.engine: mujoco`` with a ``walker`` section): a contact fel does not compute.

The world's walker is built by MuJoCo from its URDF (:func:`fel.plant.mujoco_plant.torque_driven_spec`: MuJoCo's own
URDF reader, rigid-body algorithms and integrator), with these changes to make it a walker on a floor:

- **The planar base.** The URDF's floating base is three joints through massless links (``base_x`` slide,
  ``base_z`` slide, ``base_pitch`` hinge). MuJoCo refuses moving bodies without mass, so each massless link that
  carries a joint gets :data:`DUMMY_MASS` [kg] and :data:`DUMMY_INERTIA` [kg m^2]: 2e-6 kg on a 32 kg RABBIT, a
  relative error of 6e-8 in the base's translational inertia (its rotation carries the torso's).
- **Feet.** A sphere of radius :data:`FOOT_RADIUS` [m] centred on each foot frame (the URDF's fixed foot link,
  fused into its shank), the only geoms: nothing else collides. The floor is a plane at ``z = -FOOT_RADIUS``, so the
  foot point is at the floor's level when its sphere touches; its normal is the world's z, and a slope
  (``walker.ground.slope``, its changes) turns gravity instead, as fel's own ground does.
- **Contact.** Friction ``walker.contact.friction`` (sliding; no torsional or rolling friction), ``condim`` 3, the
  elliptic cone (Coulomb's, not its pyramid), soft contact with the settings of :data:`SETTINGS`; the integrator is
  ``implicitfast`` at ``dt / substeps_mujoco`` (MuJoCo's recommended integrator with contacts; RK4 is not).

  =====================  ==============  ===================================================================
  setting                value           what it does to the contact (measured on RABBIT, docs/robustness.md)
  =====================  ==============  ===================================================================
  timestep               0.25 ms         20 per control step; solref's time constant must be >= 2 timesteps
  solref (timeconst, d)  (0.001, 4.0)    a stiff, overdamped constraint: the standing foot sinks 0.08 mm
                                         under RABBIT's weight and creeps 1.5 mm over 0.5 s; a landing foot
                                         does not bounce. RABBIT's feedback floor on this ground is 0.21-0.26
                                         N m against 0.29-0.31 with (0.002, 3.0), 0.37 with (0.002, 1.5) and
                                         0.59 with (0.002, 6.0); (0.002, 1.0) chatters (the hip-only walker's
                                         stance foot loses contact for single steps)
  solimp                 (0.9, 0.95,     MuJoCo's default impedance ((0.95, 0.99) chattered)
                          0.001)
  cone                   elliptic        ``|f_t| <= mu f_n`` exactly (the pyramid is a linearization)
  =====================  ==============  ===================================================================

- **Joint friction** (``plant.friction``, fel's law ``viscous v + coulomb tanh(v / v_s)`` on the legs' joints): the
  viscous part is MuJoCo's joint damping (``dof_damping``), which ``implicitfast`` integrates implicitly (the same
  law, stable at any step); the smoothed Coulomb part is not MuJoCo's ``frictionloss`` (a dry-friction constraint,
  another law than fel's ground has) but a torque added to ``qfrc_applied`` at every MuJoCo step from that step's
  velocity: explicit, so its slope ``coulomb / v_s`` must keep ``h lambda_max(M^-1 D) < 2`` at MuJoCo's timestep
  (checked when the world is built, :mod:`fel.walker.world`).

What the controller gets is what a robot measures: ``q, v`` (MuJoCo's ``qpos``, ``qvel`` in fel's joint order) and
the feet's switches: a foot touches when the normal force of its contacts exceeds :data:`SWITCH_THRESHOLD_N` (a foot
switch). Touchdown and lift-off come from those switches (:mod:`fel.walker.measured_motion`). For a straight-legged
walker whose swing foot grazes the floor for its whole step (the paper's biped, ``switch: clock``), the swing foot's
sphere does not collide until the clock's switch (:meth:`MujocoGround.set_swing`): as fel's own plant, that walker
has no knee to lift it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fel.errors import ConfigError
from fel.plant.engine import friction_torque
from fel.plant.mujoco_plant import require_mujoco, torque_driven_spec
from fel.walker.plant import Friction, gravity_on_slope

__all__ = ["FOOT_RADIUS", "SETTINGS", "SWITCH_THRESHOLD_N", "GroundStep", "MujocoGround"]

DUMMY_MASS = 1e-6  # [kg] on each massless link that carries a base joint
DUMMY_INERTIA = 1e-9  # [kg m^2]
FOOT_RADIUS = 0.001  # [m] a point foot, nearly (RABBIT: 1 cm left 1.4x, 2 mm 1.2x the feedback of 1 mm)
SWITCH_THRESHOLD_N = 5.0  # [N] a foot touches when its normal force is above this
SETTINGS: dict[str, Any] = {"timestep": 2.5e-4, "solref": (0.001, 4.0), "solimp": (0.9, 0.95, 0.001, 0.5, 2.0)}


@dataclass(frozen=True)
class GroundStep:
    """One control step of one walker on MuJoCo's ground: each foot's contact force ``(f_t, f_n)`` [N] at the end
    of each MuJoCo step, (steps, legs, 2) (the legs in the plant's order), and its switch (steps, legs) bool."""

    forces: np.ndarray
    touching: np.ndarray


class MujocoGround:
    """S walkers on MuJoCo's floor (see the module docstring), one ``MjData`` each.

    Args:
        urdf_text: the world's walker URDF (its perturbations written in).
        joint_names: fel's joint order (the robot's ``joint_names``).
        feet: leg -> foot frame name (a URDF link, fixed to its shank), in the legs' order.
        friction: the floor's friction coefficient; n_seeds: S; gravity: |g| [m/s^2].
        joint_friction: the joints' friction (viscous, coulomb (nv,) in fel's order, v_s) or None (module docstring).
    """

    def __init__(self, urdf_text: str, joint_names: list[str], feet: dict[str, str], friction: float, n_seeds: int,
                 gravity: float = 9.81, source: str | None = None, joint_friction: Friction | None = None):
        mj = require_mujoco(source)
        self._mj = mj
        self._args = (joint_names, feet, friction, n_seeds, gravity, source)
        spec = torque_driven_spec(urdf_text, source)
        self._coulomb: tuple[np.ndarray, float] | None = None
        if joint_friction is not None:
            viscous, coulomb, smoothing = joint_friction
            by_name = {joint.name: joint for joint in spec.joints}
            for name, damping in zip(joint_names, viscous):
                if name in by_name:  # the linear coefficient (MuJoCo's damping is a polynomial in the velocity)
                    coefficients = np.zeros_like(np.asarray(by_name[name].damping, dtype=float))
                    coefficients.flat[0] = damping
                    by_name[name].damping = coefficients
            if np.any(coulomb):
                self._coulomb = (np.asarray(coulomb, dtype=float), float(smoothing))
        spec.option.disableflags = int(mj.mjtDisableBit.mjDSBL_LIMIT | mj.mjtDisableBit.mjDSBL_EQUALITY
                                       | mj.mjtDisableBit.mjDSBL_FRICTIONLOSS | mj.mjtDisableBit.mjDSBL_AUTORESET)
        spec.option.integrator = mj.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.cone = mj.mjtCone.mjCONE_ELLIPTIC
        spec.option.timestep = SETTINGS["timestep"]
        jointed = {joint.parent.name for joint in spec.joints}
        for body in spec.bodies:
            if body.name in jointed and body.mass == 0.0:
                body.mass, body.inertia, body.explicitinertial = DUMMY_MASS, np.full(3, DUMMY_INERTIA), True
        self.legs = tuple(feet)
        self._geoms: list[str] = []
        links = {body.name for body in spec.bodies}
        for leg in self.legs:
            if feet[leg] not in links:
                raise ConfigError(source, f"walker.legs.{leg}.foot", f"MuJoCo's walker has no link {feet[leg]!r} "
                                  "to put the foot's sphere on", "make the foot frame a URDF link")
            geom = spec.body(feet[leg]).add_geom()
            geom.name = f"fel_foot_{leg}"
            geom.type = mj.mjtGeom.mjGEOM_SPHERE
            geom.size = np.array([FOOT_RADIUS, 0.0, 0.0])
            geom.pos = np.zeros(3)
            geom.friction = np.array([friction, 0.0, 0.0])
            geom.condim = 3
            geom.contype, geom.conaffinity = 1, 0  # the feet meet the floor, not each other
            geom.solref, geom.solimp = np.array(SETTINGS["solref"]), np.array(SETTINGS["solimp"])
            self._geoms.append(geom.name)
        floor = spec.worldbody.add_geom()
        floor.name, floor.type = "fel_floor", mj.mjtGeom.mjGEOM_PLANE
        floor.size, floor.pos = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -FOOT_RADIUS])
        floor.friction, floor.condim = np.array([friction, 0.0, 0.0]), 3
        floor.contype, floor.conaffinity = 0, 1
        floor.solref, floor.solimp = np.array(SETTINGS["solref"]), np.array(SETTINGS["solimp"])
        self.model = spec.compile()
        joints = [mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_JOINT, name) for name in joint_names]
        if min(joints) < 0:
            raise ConfigError(source, "plant.engine", f"MuJoCo's walker lacks joints of {joint_names}",
                              "give the walker only revolute and prismatic joints, or set plant.engine: pinocchio")
        self._qadr, self._vadr = self.model.jnt_qposadr[joints], self.model.jnt_dofadr[joints]
        self._foot_geoms = np.array([mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_GEOM, g) for g in self._geoms])
        self._floor = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_GEOM, "fel_floor")
        self._datas = [mj.MjData(self.model) for _ in range(n_seeds)]
        self._gravity = float(gravity)
        self.slope = 0.0
        self._force = np.zeros(6)

    def set_slope(self, slope: float) -> None:
        """Gravity turned as on ground rising by ``slope`` [rad] toward +x (the floor stays the x-y plane)."""
        self.slope = float(slope)
        self.model.opt.gravity[:] = gravity_on_slope(self._gravity, self.slope)

    def set_swing(self, leg: str | None) -> None:
        """``leg``'s foot collides with nothing (None: both feet collide): the grazing swing foot of a
        straight-legged walker (module docstring)."""
        for name, geom in zip(self.legs, self._foot_geoms):
            self.model.geom_contype[geom] = 0 if name == leg else 1

    def rebuilt(self, urdf_text: str, joint_friction: Friction | None) -> MujocoGround:
        """This ground with another walker (``plant.changes``: the same joints, other masses or friction), each
        seed's MuJoCo state (positions, velocities, time, the solver's warm start), slope and colliding feet carried
        over."""
        joint_names, feet, friction, n_seeds, gravity, source = self._args
        new = MujocoGround(urdf_text, joint_names, feet, friction, n_seeds, gravity, source, joint_friction)
        new.set_slope(self.slope)
        new.model.geom_contype[new._foot_geoms] = self.model.geom_contype[self._foot_geoms]
        for old_data, data in zip(self._datas, new._datas):
            data.qpos[:], data.qvel[:], data.time = old_data.qpos, old_data.qvel, old_data.time
            data.qacc_warmstart[:] = old_data.qacc_warmstart
            self._mj.mj_forward(new.model, data)
        return new

    def reset(self, s: int, q: np.ndarray, v: np.ndarray) -> None:
        """Seed ``s``'s walker at ``q, v`` (fel's order), its contacts found (``mj_forward``)."""
        data = self._datas[s]
        data.qpos[self._qadr], data.qvel[self._vadr] = q, v
        data.qfrc_applied[:] = 0.0
        self._mj.mj_forward(self.model, data)

    def step(self, s: int, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float) -> GroundStep:
        """Seed ``s``'s control step of ``dt`` [s] under the generalized force ``tau`` (nv,) held (fel's order;
        MuJoCo's ``qfrc_applied``): ``q``, ``v`` set in place to the measured state after it."""
        mj, model, data = self._mj, self.model, self._datas[s]
        data.qfrc_applied[self._vadr] = tau
        steps = max(1, round(dt / model.opt.timestep))
        forces = np.zeros((steps, len(self.legs), 2))
        for i in range(steps):
            if self._coulomb is not None:  # the smoothed Coulomb friction at this MuJoCo step's velocity
                coulomb, smoothing = self._coulomb
                data.qfrc_applied[self._vadr] = tau - friction_torque(data.qvel[self._vadr], 0.0, coulomb, smoothing)
            mj.mj_step(model, data)
            forces[i] = self._feet_forces(data)
        q[:], v[:] = data.qpos[self._qadr], data.qvel[self._vadr]
        return GroundStep(forces=forces, touching=forces[:, :, 1] > SWITCH_THRESHOLD_N)

    def _feet_forces(self, data) -> np.ndarray:
        """(legs, 2): each foot's contact force ``(f_t, f_n)`` [N] on the foot, summed over its contacts (the
        floor's frame: x along the floor, z its normal)."""
        out = np.zeros((len(self.legs), 2))
        for i in range(data.ncon):
            contact = data.contact[i]
            pair = (contact.geom1, contact.geom2)
            if self._floor not in pair:
                continue
            foot = np.flatnonzero(self._foot_geoms == (pair[1] if pair[0] == self._floor else pair[0]))
            if not len(foot):
                continue
            self._mj.mj_contactForce(self.model, data, i, self._force)
            frame = np.asarray(contact.frame).reshape(3, 3)  # rows: normal, tangent 1, tangent 2 (world)
            world = frame.T @ self._force[:3]  # the force on geom2 from geom1, in the world
            if pair[0] != self._floor:
                world = -world
            out[foot[0]] += (world[0], world[2])
        return out
