"""The ``walker:`` section of a config: a legged robot on the ground (the planar biped of paper Sec. III-B).

A walker config keeps the core sections (``robot``, ``primitive``, ``joints``, ``control``, ``learning``, ``run``) and
adds this one. Its ``joints`` section names the *absolute angles* from the vertical instead of URDF joints
(:func:`fel.config.walker_checks.walker_angle_names`): the stance leg's links hip to foot, the swing leg's, the torso;
for one-joint legs ``stance``, ``swing``, ``torso``, each with its feedback role and PD gains, and with the primitive
of the leg in that role during the first half of every walk cycle (``first_stance``), or of the torso.

A leg's primitive spans the whole walk cycle (its stance half, then its swing half), so it is smooth; the roles, and
with them the gains, pass from one leg to the other at every switch of the gait clock.

Keys (all required unless a default is given)::

    walker:
      base: {x: base_x, z: base_z, pitch: base_pitch}   # URDF joints of the unactuated planar base (pitch = torso)
      legs:                      # each leg's chain hip to foot ({hip: left_hip, ...}: one joint) and foot frame
        left: {joints: [left_hip, left_knee], foot: left_foot}
        right: {joints: [right_hip, right_knee], foot: right_foot}
      links: [femur, tibia]      # optional: the links' names for the angles' (default: the URDF's bodies')
      first_stance: left
      contact:
        solver: kkt            # kkt | proximal (fel.walker.contact.SOLVERS)
        impact: plastic        # plastic (rigid impulse at the landing foot) | relabel (the paper's coordinate swap)
        friction: 0.8          # optional: Coulomb mu; a step needing f_n <= 0 or |f_t| > mu f_n ends the walk
      actuators: urdf          # URDF efforts > 0, or [left_hip, ..., stance_ankle]: T derived (fel.walker.actuation);
                               # or the explicit form name: its row of T, u_act = T u with u = u_ff + u_fb on the
                               # angles (stance, swing, torso): {stance_ankle: [1, 1, 1], stance_hip: [0, -1, -1],
                               # swing_hip: [0, 1, 0]} (names from ACTUATORS)
      fall: {min_hip_height: 0.8, max_torso_angle: pi/2}   # [m], [rad]; min_hip_height's default: 0.8 of the
                               # legs' straight height, the foot frame's depth below the hip at q = 0 (the URDF's;
                               # fel.walker.sizing), 0.8 m for the shipped 1 m legs
      stabilizer:              # optional; default pd: the joints' PD gains (Eq. 3)
        kind: lqr              # pd | lqr: periodic LQR on the two hips about the zero-dynamics orbit (fel.walker.lqr)
        q: [1e4, 1e4, 1e3, 10, 10, 10]   # LQR state weights on (th, th_dot) (stance, swing, torso)
        r: 0.01                # LQR input weight (R = r I on the two hip torques)
        identify_slope: {window_steps: 40, tolerance: 3.0e-4, max_change: 0.05}   # optional (or true): identify
                               # the ground's slope from the measured motion, re-plan orbit and LQR (fel.walker.replan)
        friction_limit: 0.7    # optional: u_fb scaled so the predicted |f_t| <= 0.7 f_n (fel.walker.cone)
        post_impact_blend: 0.1 # [s] switch: touchdown only (default 0.1): the orbit's legs start each step from
                               # the impact's state and blend onto the gait over this time (fel.walker.orbit)
      push: {time: 30.0, force: 100.0, duration: 0.1}   # optional: a horizontal push on the hip [s], [N], [s]
      ground: {slope: 0.0}     # optional: the ground's slope [rad], positive uphill (the plant's gravity turns)
      changes: [{time: 30.0, slope: 0.05}]   # optional: the slope changes under the walker at these times [s]
      torso_acceleration: zero_dynamics   # lqr only: the feedforward's torso acceleration from 1^T f = 0 (default:
                                          # primitive, the torso primitive's own)
      start_ramp: 8.0          # optional, pd only: over the first 8 s [s] the torso's feedforward moves from its
                               # target held still onto its primitive (fel.walker.feedforward.start_ramp; default 0)

The learning rule's update (``online`` or ``per_cycle``) is the core's ``learning.update``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ANGLES = ("stance", "swing", "torso")  # the absolute angles (and joints entries) of a walker, in this order
LEGS = ("left", "right")
# Actuator kinds. Each delivers torques on the absolute angles (stance, swing, torso) [N m per N m]:
#   stance_ankle  ground on the stance leg (a motor between a point foot and the ground)   (1, 0, 0)
#   stance_hip    hip motor, stance leg against the torso                                 (1, 0, -1)
#   swing_hip     hip motor, swing leg against the torso                                  (0, 1, -1)
ACTUATORS = {"stance_ankle": (1.0, 0.0, 0.0), "stance_hip": (1.0, 0.0, -1.0), "swing_hip": (0.0, 1.0, -1.0)}
IMPACTS = ("plastic", "relabel")
SOLVERS = ("kkt", "proximal")  # = fel.walker.contact.SOLVERS (not imported: parsing a config needs no Pinocchio)


@dataclass(frozen=True)
class LegConfig:
    joints: tuple[str, ...]  # URDF joints of the leg's chain, from the hip (torso to leg) to the foot's link
    foot: str  # URDF frame at the leg's point foot
    chain_key: str = "joints"  # the config's key of the chain: joints, or hip (the one-joint form), for errors

    @property
    def hip(self) -> str:
        """The leg's first joint (between the torso and the leg)."""
        return self.joints[0]


@dataclass(frozen=True)
class FallConfig:
    min_hip_height: float | None = None  # [m] the hip below this height above the stance foot is a fall; None: not
    # given, DEFAULT_FALL_FRACTION of the legs' straight height (resolved when the walker is built, fel.walker.sizing)
    max_torso_angle: float = math.pi / 2  # [rad] the torso farther than this from the ground's normal is a fall


DEFAULT_FALL_FRACTION = 0.8  # walker.fall.min_hip_height's default, of the legs' straight height [1]
STABILIZERS = ("pd", "lqr")
SWITCHES = ("clock", "touchdown")  # walker.contact.switch
TORSO_ACCELERATIONS = ("primitive", "zero_dynamics")  # the hip-only feedforward's torso acceleration


@dataclass(frozen=True)
class StabilizerConfig:
    kind: str = "pd"  # pd: the joints' PD gains; lqr: periodic LQR on the hips about the zero-dynamics orbit
    q: tuple[float, ...] = (1e4, 1e4, 1e3, 10.0, 10.0, 10.0)  # LQR state weights on (th, th_dot), 2 n of them
    r: float = 1e-2  # LQR input weight on each hip torque
    gradient: str = "quasi_static"  # the learning's model of the feedback: quasi_static (-B_theta T df/dtheta) or
    # closed_loop (through the LQR's linearized closed loop)
    identify_slope: SlopeIdentification | None = None  # None: the controller keeps the flat ground's plan
    friction_limit: float | None = None  # the controller's mu': u_fb scaled to keep |f_t| <= mu' f_n (fel.walker.cone)
    post_impact_blend: float | None = None  # [s] the orbit's post-impact correction (None: 0.1 with switch: touchdown)


@dataclass(frozen=True)
class SlopeIdentification:
    """``walker.stabilizer.identify_slope``: the controller identifies the ground's slope from its measured motion and
    re-plans its orbit and LQR for it (fel.walker.replan)."""

    window_steps: int = 40  # control steps of data per estimate (its four quarters must agree)
    tolerance: float = 3e-4  # [rad] an estimate this far from the plan's slope re-plans
    max_change: float = 0.05  # [rad] largest change of the plan's slope in one re-plan (continuation)


@dataclass(frozen=True)
class GroundChange:
    time: float  # [s] from the start of the run
    slope: float  # [rad] the ground's new slope from then on (positive uphill, toward +x)


@dataclass(frozen=True)
class PushConfig:
    time: float  # [s] from the start of the run
    force: float  # [N] horizontal, on the hip (+x forward)
    duration: float  # [s]


@dataclass(frozen=True)
class WalkerConfig:
    """The parsed ``walker`` section (see the module docstring)."""

    base_x: str
    base_z: str
    base_pitch: str
    legs: dict[str, LegConfig]
    first_stance: str
    solver: str
    impact: str
    actuators: tuple[str, ...]  # the old form's kinds (with ``mapping``), or URDF joints / stance_ankle, or ("urdf",)
    mapping: tuple[tuple[float, ...], ...] | None  # T (n_actuators, n) as written (old form); None: derived
    fall: FallConfig
    links: tuple[str, ...] | None = None  # names of the legs' links (hip to foot) for the coordinates' names
    stabilizer: StabilizerConfig = StabilizerConfig()
    push: PushConfig | None = None
    friction: float | None = None  # Coulomb coefficient mu of the stance foot; None: not enforced (fel.walker.ground)
    switch: str = "clock"  # the legs switch by the gait clock, or at the swing foot's touchdown (fel.walker.touchdown)
    torso_acceleration: str = "primitive"  # the feedforward's torso acceleration: the primitive's or zero_dynamics
    slope: float = 0.0  # [rad] the ground's slope at the start, positive uphill (walker.ground.slope)
    changes: tuple[GroundChange, ...] = ()  # the ground's slope changes during the run (walker.changes)
    start_ramp: float = 0.0  # [s] the torso's feedforward moves from its target onto the primitive (pd walkers)


def parse_walker(reader, raw: Any, base_dir: Path) -> WalkerConfig:
    """Validate the ``walker`` mapping of a config file.

    Args:
        reader: the core config reader (:class:`fel.config.reader.Reader`): ConfigErrors with file and key path.
        raw: the YAML value of ``walker``.
        base_dir: the config file's folder (unused: the section holds no paths).
    """
    key = "walker"
    body = reader.mapping(raw, key, ("base", "legs", "links", "first_stance", "contact", "actuators", "fall",
                                     "stabilizer", "push", "torso_acceleration", "ground", "changes",
                                     "start_ramp"))
    for required in ("base", "legs", "first_stance", "contact", "actuators"):
        if required not in body:
            raise reader.error(f"{key}.{required}", "missing required key", _FIXES[required])

    base = reader.mapping(body["base"], f"{key}.base", ("x", "z", "pitch"))
    names = {axis: reader.string(base, axis, f"{key}.base") for axis in ("x", "z", "pitch")}

    legs_raw = reader.mapping(body["legs"], f"{key}.legs", LEGS)
    legs = {}
    for leg in LEGS:
        lkey = f"{key}.legs.{leg}"
        if leg not in legs_raw:
            raise reader.error(lkey, "missing required key",
                               f"add '{leg}: {{joints: [{leg}_hip, {leg}_knee], foot: {leg}_foot}}'")
        legs[leg] = _leg(reader, legs_raw[leg], lkey, leg)
    if len(legs["left"].joints) != len(legs["right"].joints):
        raise reader.error(f"{key}.legs", f"the legs have {len(legs['left'].joints)} and "
                                          f"{len(legs['right'].joints)} joints: the roles pass from leg to leg",
                           "give both legs the same chain (hip, knee, ...)")
    links = None
    if body.get("links") is not None:
        links_raw = body["links"]
        if (not isinstance(links_raw, list) or len(links_raw) != len(legs["left"].joints)
                or not all(isinstance(x, str) and x for x in links_raw) or len(set(links_raw)) != len(links_raw)):
            raise reader.error(f"{key}.links", f"expected {len(legs['left'].joints)} distinct link names (one per "
                                               f"leg joint, hip to foot), got {links_raw!r}",
                               "write e.g. 'links: [femur, tibia]'")
        links = tuple(links_raw)

    first_stance = reader.choice(body, "first_stance", key, LEGS)

    contact = reader.mapping(body["contact"], f"{key}.contact", ("solver", "impact", "friction", "switch"))
    solver = reader.choice(contact, "solver", f"{key}.contact", SOLVERS)
    impact = reader.choice(contact, "impact", f"{key}.contact", IMPACTS)
    switch = reader.choice(contact, "switch", f"{key}.contact", SWITCHES, "clock")
    if switch == "touchdown" and impact != "plastic":
        raise reader.error(f"{key}.contact.switch", "a touchdown lands with the plastic impact (the relabeling is "
                                                    "the clock switch's coordinate swap)", "set 'impact: plastic'")
    friction = reader.number(contact, "friction", f"{key}.contact", None, positive=True, allow_none=True)

    actuators, rows = _actuators(reader, body["actuators"], f"{key}.actuators")

    fall_raw = reader.mapping(body.get("fall"), f"{key}.fall", ("min_hip_height", "max_torso_angle"))
    fall = FallConfig(
        min_hip_height=reader.number(fall_raw, "min_hip_height", f"{key}.fall", None, positive=True,
                                     allow_none=True),
        max_torso_angle=reader.number(fall_raw, "max_torso_angle", f"{key}.fall", math.pi / 2, positive=True),
    )
    return WalkerConfig(base_x=names["x"], base_z=names["z"], base_pitch=names["pitch"], legs=legs,
                        first_stance=first_stance, solver=solver, impact=impact, friction=friction, switch=switch,
                        actuators=actuators, mapping=rows, links=links, fall=fall,
                        stabilizer=_stabilizer(reader, body.get("stabilizer"), key),
                        push=_push(reader, body.get("push"), key),
                        torso_acceleration=reader.choice(body, "torso_acceleration", key, TORSO_ACCELERATIONS,
                                                         "primitive"),
                        slope=_slope(reader, reader.mapping(body.get("ground"), f"{key}.ground", ("slope",)),
                                     "slope", f"{key}.ground", 0.0),
                        changes=_changes(reader, body.get("changes"), key),
                        start_ramp=reader.number(body, "start_ramp", key, 0.0, nonnegative=True))


def _leg(reader, raw: Any, lkey: str, leg: str) -> LegConfig:
    """One leg: ``{joints: [hip, knee, ...], foot: frame}``, or the one-joint form ``{hip: joint, foot: frame}``."""
    body = reader.mapping(raw, lkey, ("joints", "hip", "foot"))
    if ("joints" in body) == ("hip" in body):
        raise reader.error(lkey, "give the leg's chain as 'joints' (or the one-joint 'hip'), not both or neither",
                           f"write e.g. '{leg}: {{joints: [{leg}_hip, {leg}_knee], foot: {leg}_foot}}'")
    if "hip" in body:
        return LegConfig(joints=(reader.string(body, "hip", lkey),), foot=reader.string(body, "foot", lkey),
                         chain_key="hip")
    chain = body["joints"]
    if not isinstance(chain, list) or not chain or not all(isinstance(x, str) and x for x in chain):
        raise reader.error(f"{lkey}.joints", f"expected a list of URDF joint names, hip to foot, got {chain!r}",
                           f"write e.g. 'joints: [{leg}_hip, {leg}_knee]'")
    return LegConfig(joints=tuple(chain), foot=reader.string(body, "foot", lkey))


def _actuators(reader, raw: Any, akey: str) -> tuple[tuple[str, ...], tuple[tuple[float, ...], ...] | None]:
    """``walker.actuators``: ``urdf`` (the leg joints with ``<limit effort>`` > 0), a list of URDF leg joints (and
    ``stance_ankle``), or the explicit form ``{kind: row of T}`` with T's rows on (stance, swing, torso)."""
    if raw == "urdf":
        return ("urdf",), None
    if isinstance(raw, list):
        if not raw or not all(isinstance(x, str) and x for x in raw) or len(set(raw)) != len(raw):
            raise reader.error(akey, f"expected distinct URDF joint names of the legs (and 'stance_ankle'), got "
                                     f"{raw!r}", _FIXES["actuators"])
        return tuple(raw), None
    actuators_raw = reader.mapping(raw, akey, tuple(ACTUATORS))
    if not actuators_raw:
        raise reader.error(akey, "no actuator declared", _FIXES["actuators"])
    rows = []
    for name, row in actuators_raw.items():
        if not isinstance(row, (list, tuple)) or len(row) != 3:
            raise reader.error(f"{akey}.{name}", f"expected the actuator's row of T, 3 numbers (weights of the "
                                                 f"stance, swing and torso torques), got {row!r}",
                               f"write e.g. '{name}: [0, 1, 0]'")
        rows.append(tuple(reader.to_float(x, f"{akey}.{name}") for x in row))
    if all(abs(x) < 1e-12 for row in rows for x in row):
        raise reader.error(akey, "every row of T is zero: no torque would reach the robot", _FIXES["actuators"])
    return tuple(actuators_raw), tuple(rows)


def _stabilizer(reader, raw: Any, key: str) -> StabilizerConfig:
    skey = f"{key}.stabilizer"
    body = reader.mapping(raw, skey, ("kind", "q", "r", "gradient", "identify_slope", "friction_limit",
                                      "post_impact_blend"))
    kind = reader.choice(body, "kind", skey, STABILIZERS, "pd")
    default = StabilizerConfig()
    weights = body.get("q", list(default.q))
    if not isinstance(weights, (list, tuple)) or len(weights) < 6 or len(weights) % 4 != 2:
        raise reader.error(f"{skey}.q", f"expected 2 n state weights, n = 2 k + 1 the angles (stance, swing, torso "
                                        f"angles, then their rates: 6 for one-joint legs), got {weights!r}",
                           "write e.g. 'q: [1e4, 1e4, 1e3, 10, 10, 10]'")
    q = tuple(reader.to_float(x, f"{skey}.q") for x in weights)
    if min(q) < 0:
        raise reader.error(f"{skey}.q", "the state weights must be >= 0", "write e.g. 'q: [1e4, 1e4, 1e3, 10, 10, 10]'")
    r = float(reader.number(body, "r", skey, default.r, positive=True))
    gradient = reader.choice(body, "gradient", skey, ("quasi_static", "closed_loop"), "quasi_static")
    if kind == "pd" and any(k in body for k in ("q", "r", "gradient", "identify_slope", "post_impact_blend")):
        raise reader.error(skey, "q, r, gradient, identify_slope and post_impact_blend are the LQR's; the pd "
                                 "stabilizer uses the joints' kp and kd", "set 'kind: lqr' or remove them")
    limit = reader.number(body, "friction_limit", skey, None, positive=True, allow_none=True)
    blend = reader.number(body, "post_impact_blend", skey, None, positive=True, allow_none=True)
    return StabilizerConfig(kind=kind, q=q, r=r, gradient=gradient,
                            identify_slope=_identify_slope(reader, body.get("identify_slope"), skey),
                            friction_limit=None if limit is None else float(limit),
                            post_impact_blend=None if blend is None else float(blend))


def _identify_slope(reader, raw: Any, skey: str) -> SlopeIdentification | None:
    key = f"{skey}.identify_slope"
    if raw is None or raw is False:
        return None
    if raw is True:
        return SlopeIdentification()
    body = reader.mapping(raw, key, ("window_steps", "tolerance", "max_change"))
    default = SlopeIdentification()
    window = reader.number(body, "window_steps", key, default.window_steps, positive=True)
    if float(window) != int(window) or int(window) < 8 or int(window) % 4:
        raise reader.error(f"{key}.window_steps", f"expected a multiple of 4 control steps, at least 8, got {window!r}",
                           "write e.g. 'window_steps: 40' (0.2 s at 200 Hz)")
    return SlopeIdentification(window_steps=int(window),
                               tolerance=float(reader.number(body, "tolerance", key, default.tolerance, positive=True)),
                               max_change=float(reader.number(body, "max_change", key, default.max_change,
                                                              positive=True)))


def _slope(reader, body: dict, name: str, key: str, default: Any = ...) -> float:
    slope = float(reader.number(body, name, key, default))
    if abs(slope) >= 0.5:
        raise reader.error(f"{key}.{name}", f"a slope of {slope} rad is beyond what a point-footed walker stands on",
                           "give |slope| < 0.5 rad, e.g. 0.05")
    return slope


def _changes(reader, raw: Any, key: str) -> tuple[GroundChange, ...]:
    ckey = f"{key}.changes"
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise reader.error(ckey, f"expected a list of {{time, slope}}, got {raw!r}",
                           "write e.g. 'changes: [{time: 30, slope: 0.05}]'")
    changes: list[GroundChange] = []
    for i, item in enumerate(raw):
        body = reader.mapping(item, ckey, ("time", "slope"))
        time = float(reader.number(body, "time", f"{ckey}[{i}]", positive=True))
        if changes and time <= changes[-1].time:
            raise reader.error(f"{ckey}[{i}].time", f"times must increase, got {time} after {changes[-1].time}",
                               "list the changes in time order")
        changes.append(GroundChange(time=time, slope=_slope(reader, body, "slope", f"{ckey}[{i}]")))
    return tuple(changes)


def _push(reader, raw: Any, key: str) -> PushConfig | None:
    pkey = f"{key}.push"
    body = reader.mapping(raw, pkey, ("time", "force", "duration"))
    if not body:
        return None
    return PushConfig(time=float(reader.number(body, "time", pkey, positive=True)),
                      force=float(reader.number(body, "force", pkey)),
                      duration=float(reader.number(body, "duration", pkey, positive=True)))


_FIXES = {
    "base": "add 'base: {x: base_x, z: base_z, pitch: base_pitch}' (the URDF's planar base joints)",
    "legs": "add 'legs: {left: {joints: [left_hip, left_knee], foot: left_foot}, right: {joints: [right_hip, "
            "right_knee], foot: right_foot}}'",
    "first_stance": "add 'first_stance: left' (the leg in stance during the first half of each walk cycle)",
    "contact": "add 'contact: {solver: kkt, impact: plastic}'",
    "actuators": "write 'actuators: urdf' (the leg joints whose URDF <limit effort> is > 0), or list them, e.g. "
                 "'actuators: [left_hip, right_hip, left_knee, right_knee]' (add 'stance_ankle' for a torque at the "
                 "stance foot), or the explicit form with rows of T, e.g. 'actuators: {stance_hip: [0, -1, -1], "
                 "swing_hip: [0, 1, 0]}' (kinds: " + ", ".join(ACTUATORS) + ")",
}
