"""The ``walker:`` section of a config: a legged robot on the ground (the planar biped of paper Sec. III-B).

A walker config keeps the core sections (``robot``, ``primitive``, ``joints``, ``control``, ``learning``, ``run``) and
adds this one. Its ``joints`` section names the three *absolute angles* from the vertical instead of URDF joints:
``stance``, ``swing`` and ``torso`` (in this order), each with its feedback role and PD gains, and with the primitive of

- ``stance``: the leg that is in stance during the first half of every walk cycle (``first_stance``),
- ``swing``: the other leg,
- ``torso``: the torso.

A leg's primitive spans the whole walk cycle (its stance half, then its swing half), so it is smooth; the roles, and
with them the gains, pass from one leg to the other at every switch of the gait clock.

Keys (all required unless a default is given)::

    walker:
      base: {x: base_x, z: base_z, pitch: base_pitch}   # URDF joints of the unactuated planar base (pitch = torso)
      legs:                                             # each leg's hip joint and point-foot frame
        left: {hip: left_hip, foot: left_foot}
        right: {hip: right_hip, foot: right_foot}
      first_stance: left
      contact:
        solver: kkt            # kkt | proximal (fel.walker.contact.SOLVERS)
        impact: plastic        # plastic (rigid impulse at the landing foot) | relabel (the paper's coordinate swap)
        friction: 0.8          # optional: Coulomb mu; a step needing f_n <= 0 or |f_t| > mu f_n ends the walk
      actuators:               # name: its row of T, u_act = T u with u = u_ff + u_fb the torques on the absolute
        stance_ankle: [1, 1, 1]   # angles (stance, swing, torso); names from ACTUATORS
        stance_hip: [0, -1, -1]
        swing_hip: [0, 1, 0]
      fall: {min_hip_height: 0.8, max_torso_angle: pi/2}   # [m], [rad]
      stabilizer:              # optional; default pd: the joints' PD gains (Eq. 3)
        kind: lqr              # pd | lqr: periodic LQR on the two hips about the zero-dynamics orbit (fel.walker.lqr)
        q: [1e4, 1e4, 1e3, 10, 10, 10]   # LQR state weights on (th, th_dot) (stance, swing, torso)
        r: 0.01                # LQR input weight (R = r I on the two hip torques)
        identify_slope: {window_steps: 40, tolerance: 3.0e-4, max_change: 0.05}   # optional (or true): identify
                               # the ground's slope from the measured motion, re-plan orbit and LQR (fel.walker.replan)
        friction_limit: 0.7    # optional: u_fb scaled so the predicted |f_t| <= 0.7 f_n (fel.walker.cone)
      push: {time: 30.0, force: 100.0, duration: 0.1}   # optional: a horizontal push on the hip [s], [N], [s]
      ground: {slope: 0.0}     # optional: the ground's slope [rad], positive uphill (the plant's gravity turns)
      changes: [{time: 30.0, slope: 0.05}]   # optional: the slope changes under the walker at these times [s]
      torso_acceleration: zero_dynamics   # lqr only: the feedforward's torso acceleration from 1^T f = 0 (default:
                                          # primitive, the torso primitive's own)

The learning rule's update (``online`` or ``per_cycle``) is the core's ``learning.update``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fel.errors import ConfigError

log = logging.getLogger(__name__)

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
    hip: str  # URDF joint between the torso/hip body and the leg
    foot: str  # URDF frame at the leg's point foot


@dataclass(frozen=True)
class FallConfig:
    min_hip_height: float = 0.8  # [m] the hip below this height above the ground (z = 0) is a fall
    max_torso_angle: float = math.pi / 2  # [rad] the torso farther than this from the vertical is a fall


STABILIZERS = ("pd", "lqr")
TORSO_ACCELERATIONS = ("primitive", "zero_dynamics")  # the hip-only feedforward's torso acceleration


@dataclass(frozen=True)
class StabilizerConfig:
    kind: str = "pd"  # pd: the joints' PD gains; lqr: periodic LQR on the hips about the zero-dynamics orbit
    q: tuple[float, ...] = (1e4, 1e4, 1e3, 10.0, 10.0, 10.0)  # LQR state weights on (th, th_dot)
    r: float = 1e-2  # LQR input weight on each hip torque
    gradient: str = "quasi_static"  # the learning's model of the feedback: quasi_static (-B_theta T df/dtheta) or
    # closed_loop (through the LQR's linearized closed loop)
    identify_slope: SlopeIdentification | None = None  # None: the controller keeps the flat ground's plan
    friction_limit: float | None = None  # the controller's mu': u_fb scaled to keep |f_t| <= mu' f_n (fel.walker.cone)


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
    actuators: tuple[str, ...]
    mapping: tuple[tuple[float, float, float], ...]  # T, (n_actuators, 3): rows in the order of ``actuators``
    fall: FallConfig
    stabilizer: StabilizerConfig = StabilizerConfig()
    push: PushConfig | None = None
    friction: float | None = None  # Coulomb coefficient mu of the stance foot; None: not enforced (fel.walker.ground)
    torso_acceleration: str = "primitive"  # the feedforward's torso acceleration: the primitive's or zero_dynamics
    slope: float = 0.0  # [rad] the ground's slope at the start, positive uphill (walker.ground.slope)
    changes: tuple[GroundChange, ...] = ()  # the ground's slope changes during the run (walker.changes)


def parse_walker(reader, raw: Any, base_dir: Path) -> WalkerConfig:
    """Validate the ``walker`` mapping of a config file.

    Args:
        reader: the core config reader (:class:`fel.config.reader.Reader`): ConfigErrors with file and key path.
        raw: the YAML value of ``walker``.
        base_dir: the config file's folder (unused: the section holds no paths).
    """
    key = "walker"
    body = reader.mapping(raw, key, ("base", "legs", "first_stance", "contact", "actuators", "fall",
                                                  "stabilizer", "push", "torso_acceleration", "ground", "changes"))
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
            raise reader.error(lkey, "missing required key", f"add '{leg}: {{hip: {leg}_hip, foot: {leg}_foot}}'")
        leg_body = reader.mapping(legs_raw[leg], lkey, ("hip", "foot"))
        legs[leg] = LegConfig(hip=reader.string(leg_body, "hip", lkey), foot=reader.string(leg_body, "foot", lkey))

    first_stance = reader.choice(body, "first_stance", key, LEGS)

    contact = reader.mapping(body["contact"], f"{key}.contact", ("solver", "impact", "friction"))
    solver = reader.choice(contact, "solver", f"{key}.contact", SOLVERS)
    impact = reader.choice(contact, "impact", f"{key}.contact", IMPACTS)
    friction = reader.number(contact, "friction", f"{key}.contact", None, positive=True, allow_none=True)

    akey = f"{key}.actuators"
    actuators_raw = reader.mapping(body["actuators"], akey, tuple(ACTUATORS))
    if not actuators_raw:
        raise reader.error(akey, "no actuator declared", _FIXES["actuators"])
    rows = []
    for name, row in actuators_raw.items():
        if not isinstance(row, (list, tuple)) or len(row) != 3:
            raise reader.error(f"{akey}.{name}", f"expected the actuator's row of T, 3 numbers (weights of the "
                                                 f"stance, swing and torso torques), got {row!r}",
                               f"write e.g. '{name}: [0, 1, 0]'")
        rows.append(tuple(reader._to_float(x, f"{akey}.{name}") for x in row))
    if all(abs(x) < 1e-12 for row in rows for x in row):
        raise reader.error(akey, "every row of T is zero: no torque would reach the robot", _FIXES["actuators"])

    fall_raw = reader.mapping(body.get("fall"), f"{key}.fall", ("min_hip_height", "max_torso_angle"))
    fall = FallConfig(
        min_hip_height=reader.number(fall_raw, "min_hip_height", f"{key}.fall", 0.8, positive=True),
        max_torso_angle=reader.number(fall_raw, "max_torso_angle", f"{key}.fall", math.pi / 2, positive=True),
    )
    return WalkerConfig(base_x=names["x"], base_z=names["z"], base_pitch=names["pitch"], legs=legs,
                        first_stance=first_stance, solver=solver, impact=impact, friction=friction,
                        actuators=tuple(actuators_raw),
                        mapping=tuple(rows), fall=fall, stabilizer=_stabilizer(reader, body.get("stabilizer"), key),
                        push=_push(reader, body.get("push"), key),
                        torso_acceleration=reader.choice(body, "torso_acceleration", key, TORSO_ACCELERATIONS,
                                                         "primitive"),
                        slope=_slope(reader, reader.mapping(body.get("ground"), f"{key}.ground", ("slope",)),
                                     "slope", f"{key}.ground", 0.0),
                        changes=_changes(reader, body.get("changes"), key))


def _stabilizer(reader, raw: Any, key: str) -> StabilizerConfig:
    skey = f"{key}.stabilizer"
    body = reader.mapping(raw, skey, ("kind", "q", "r", "gradient", "identify_slope", "friction_limit"))
    kind = reader.choice(body, "kind", skey, STABILIZERS, "pd")
    default = StabilizerConfig()
    weights = body.get("q", list(default.q))
    if not isinstance(weights, (list, tuple)) or len(weights) != 6:
        raise reader.error(f"{skey}.q", f"expected 6 state weights (stance, swing, torso angles, then their rates), "
                                        f"got {weights!r}", "write e.g. 'q: [1e4, 1e4, 1e3, 10, 10, 10]'")
    q = tuple(reader._to_float(x, f"{skey}.q") for x in weights)
    if min(q) < 0:
        raise reader.error(f"{skey}.q", "the state weights must be >= 0", "write e.g. 'q: [1e4, 1e4, 1e3, 10, 10, 10]'")
    r = float(reader.number(body, "r", skey, default.r, positive=True))
    gradient = reader.choice(body, "gradient", skey, ("quasi_static", "closed_loop"), "quasi_static")
    if kind == "pd" and ("q" in body or "r" in body or "gradient" in body or "identify_slope" in body):
        raise reader.error(skey, "q, r, gradient and identify_slope are the LQR's; the pd stabilizer uses the joints' "
                                 "kp and kd", "set 'kind: lqr' or remove them")
    limit = reader.number(body, "friction_limit", skey, None, positive=True, allow_none=True)
    return StabilizerConfig(kind=kind, q=q, r=r, gradient=gradient,
                            identify_slope=_identify_slope(reader, body.get("identify_slope"), skey),
                            friction_limit=None if limit is None else float(limit))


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
    "legs": "add 'legs: {left: {hip: left_hip, foot: left_foot}, right: {hip: right_hip, foot: right_foot}}'",
    "first_stance": "add 'first_stance: left' (the leg in stance during the first half of each walk cycle)",
    "contact": "add 'contact: {solver: kkt, impact: plastic}'",
    "actuators": "declare the actuators and their rows of T, e.g. 'actuators: {stance_hip: [0, -1, -1], "
                 "swing_hip: [0, 1, 0]}'; kinds: " + ", ".join(ACTUATORS),
}


def warn_late_push(config: Any, cycles: int) -> None:
    """Warn (log) when ``walker.push`` starts at or after the end of a run of ``cycles`` cycles: it never happens."""
    walker = getattr(config, "walker", None)
    push = getattr(walker, "push", None)
    period = config.primitive.period
    if push is None or period is None or push.time < cycles * period:
        return
    log.warning("%s: walker.push at %g s never happens: the run ends at %g s (%d cycles of %g s); push earlier or "
                "run more cycles", config.source, push.time, cycles * period, cycles, period)


def check_late_changes(config: Any, cycles: int) -> None:
    """Refuse ``walker.changes`` at or after the end of a run of ``cycles`` cycles (``cycles * primitive.period``
    [s]): they would never happen (as ``plant.changes`` past the last cycle are refused)."""
    walker = getattr(config, "walker", None)
    period = config.primitive.period
    if walker is None or period is None:
        return
    end = cycles * period
    late = [change.time for change in walker.changes if change.time >= end]
    if late:
        raise ConfigError(config.source, "walker.changes", f"changes at {', '.join(f'{t:g}' for t in late)} s come "
                                                           f"at or after the end of the run ({end:g} s: {cycles} "
                                                           f"cycles of {period:g} s): they would never happen",
                          "move them before the end, or run more cycles (run.cycles, --cycles)")


def check_walker_joints(config: Any) -> None:
    """A walker config's ``joints`` (an ExperimentConfig's) are the absolute angles stance, swing, torso, with roles
    track, track, stabilize; only the torso learns. Raises ConfigError naming the key."""
    source, joints = config.source, config.joints
    names = tuple(j.name for j in joints)
    if names != ANGLES:
        raise ConfigError(source, "joints", f"a walker's joints are its absolute angles {list(ANGLES)} in this "
                                            f"order, got {list(names)}",
                          "name the entries stance, swing, torso (see fel/config/walker.py)")
    roles = tuple(j.role for j in joints)
    if roles != ("track", "track", "stabilize"):
        raise ConfigError(source, "joints", f"expected roles track, track, stabilize for stance, swing, torso, "
                                            f"got {', '.join(roles)}",
                          "the legs track their primitives; the torso is stabilized at a target angle")
    if joints[2].target.frame is not None:
        raise ConfigError(source, "joints.torso.target.frame", "the torso's angle is the walker's base pitch; "
                                                               "a frame target does not apply",
                          "give 'target: {angle: pi/6}' only")
    learning = [j.name for j in joints if j.learn]
    if learning != ["torso"]:
        raise ConfigError(source, "joints", f"only the torso primitive can learn on a walker, got learn: true on "
                                            f"{learning}", "set 'learn: true' on torso only")
