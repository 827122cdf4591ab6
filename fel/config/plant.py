"""The ``plant:`` section: the world the controller acts on, as opposed to the model it believes (``robot:``).

Absent, the plant is the model: fel's RK4/ABA engine integrates ``robot.urdf`` exactly (today's behaviour). Present,
it says how the world differs, and the controller is never told::

    plant:
      engine: pinocchio            # or mujoco (pip install '.[mujoco]')
      urdf: ../robots/other.urdf   # the plant's own description of the same robot (default: robot.urdf)
      mass_scale: {upper_link: 1.3, "*": 1.0}             # link mass and inertia times a factor [1]
      payload: {frame: tool0, mass: 1.5, com: [0, 0, 0.08]}  # a point mass fixed to a link [kg], [m] in its frame
      friction: {"*": {viscous: 0.1, coulomb: 0.2}}      # per joint [N m s/rad], [N m]
      friction_smoothing: 0.01     # Coulomb friction as coulomb * tanh(v / friction_smoothing) [rad/s]
      latency_steps: 1             # the torque computed from step k's measurement acts from step k + 1
      noise: {q_std: 1e-3, v_std: 1e-2}   # measurement noise [rad], [rad/s], from each seed's own generator
      changes: [{cycle: 40, payload: {frame: tool0, mass: 2.0, com: [0, 0, 0.05]}}]

This module only reads and checks the values; names of links and joints are checked against the URDF when the plant
is built (:func:`fel.plant.world.check_plant`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from fel.config.reader import Reader

ENGINES = ("pinocchio", "mujoco")
PLANT_KEYS = ("engine", "urdf", "mass_scale", "payload", "friction", "friction_smoothing", "latency_steps", "noise",
              "changes")
CHANGE_KEYS = ("cycle", "payload", "friction", "mass_scale")


@dataclass(frozen=True)
class Payload:
    """A point mass [kg] fixed to the URDF link ``frame``, at ``com`` [m] in that link's frame."""

    frame: str
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class JointFriction:
    """Friction torque ``-viscous v - coulomb tanh(v / v_s)`` on one joint [N m s/rad], [N m]."""

    viscous: float = 0.0
    coulomb: float = 0.0


@dataclass(frozen=True)
class Perturbation:
    """What the world's robot is, at some cycle: link mass scalings, a payload and joint friction. ``"*"`` as a link
    or joint name means every one not named otherwise."""

    mass_scale: tuple[tuple[str, float], ...] = ()
    payload: Payload | None = None
    friction: tuple[tuple[str, JointFriction], ...] = ()

    @property
    def is_identity(self) -> bool:
        return (not self.payload and not any(f.viscous or f.coulomb for _, f in self.friction)
                and all(s == 1.0 for _, s in self.mass_scale))


@dataclass(frozen=True)
class PlantChange:
    """From ``cycle`` on, the keys it names replace the plant's (``None`` in a field: unchanged)."""

    cycle: int
    mass_scale: tuple[tuple[str, float], ...] | None = None
    payload: Payload | None | str = "unchanged"  # "unchanged", None (removed) or the new payload
    friction: tuple[tuple[str, JointFriction], ...] | None = None


@dataclass(frozen=True)
class PlantConfig:
    """The ``plant:`` section, validated (see the module docstring)."""

    engine: str = "pinocchio"
    urdf: str | None = None  # None: robot.urdf; otherwise an absolute path or "example-robot-data:NAME"
    initial: Perturbation = field(default_factory=Perturbation)
    friction_smoothing: float = 0.01  # [rad/s]
    latency_steps: int = 0
    q_std: float = 0.0  # [rad]
    v_std: float = 0.0  # [rad/s]
    changes: tuple[PlantChange, ...] = ()

    @property
    def is_model(self) -> bool:
        """True when the plant is exactly the model integrated by fel's engine (no ``plant:`` section in effect)."""
        return (self.engine == "pinocchio" and self.urdf is None and self.initial.is_identity
                and self.latency_steps == 0 and self.q_std == 0 and self.v_std == 0 and not self.changes)

    def perturbation_at(self, cycle: int) -> Perturbation:
        """The world's robot during ``cycle`` (the initial one with every change up to it applied, in order)."""
        current = self.initial
        for change in self.changes:
            if change.cycle > cycle:
                break
            if change.mass_scale is not None:
                current = replace(current, mass_scale=change.mass_scale)
            if not isinstance(change.payload, str):  # "unchanged" leaves it
                current = replace(current, payload=change.payload)
            if change.friction is not None:
                current = replace(current, friction=change.friction)
        return current

    def to_dict(self) -> dict[str, Any]:
        """The section in the input schema (for the resolved config)."""
        data: dict[str, Any] = {"engine": self.engine, "urdf": self.urdf, **_perturbation_dict(self.initial),
                                "friction_smoothing": self.friction_smoothing, "latency_steps": self.latency_steps,
                                "noise": {"q_std": self.q_std, "v_std": self.v_std}}
        if data["urdf"] is None:
            del data["urdf"]
        changes = []
        for change in self.changes:
            item: dict[str, Any] = {"cycle": change.cycle}
            if change.mass_scale is not None:
                item["mass_scale"] = dict(change.mass_scale)
            if not isinstance(change.payload, str):
                item["payload"] = None if change.payload is None else _payload_dict(change.payload)
            if change.friction is not None:
                item["friction"] = _friction_dict(change.friction)
            changes.append(item)
        if changes:
            data["changes"] = changes
        return data


def _payload_dict(payload: Payload) -> dict[str, Any]:
    return {"frame": payload.frame, "mass": payload.mass, "com": list(payload.com)}


def _friction_dict(friction: tuple[tuple[str, JointFriction], ...]) -> dict[str, Any]:
    return {name: {"viscous": f.viscous, "coulomb": f.coulomb} for name, f in friction}


def _perturbation_dict(p: Perturbation) -> dict[str, Any]:
    data: dict[str, Any] = {}
    if p.mass_scale:
        data["mass_scale"] = dict(p.mass_scale)
    if p.payload is not None:
        data["payload"] = _payload_dict(p.payload)
    if p.friction:
        data["friction"] = _friction_dict(p.friction)
    return data


def _names(reader: Reader, raw: Any, key: str, what: str) -> dict:
    if not isinstance(raw, dict) or not raw:
        raise reader.error(key, f"expected a mapping from {what} names (or \"*\") to values, got {raw!r}",
                           f"write e.g. '{key.split('.')[-1]}: {{\"*\": ...}}'")
    for name in raw:
        if not isinstance(name, str) or not name.isprintable() or not name:
            raise reader.error(key, f"{what} name {name!r} is not a printable string", f"write the URDF {what}'s name")
    return raw


def _parse_mass_scale(reader: Reader, raw: Any, key: str) -> tuple[tuple[str, float], ...]:
    body = _names(reader, raw, key, "link")
    return tuple((name, reader.number(body, name, key, positive=True)) for name in body)


def _parse_payload(reader: Reader, raw: Any, key: str) -> Payload:
    body = reader.mapping(raw, key, ("frame", "mass", "com"))
    return Payload(frame=reader.string(body, "frame", key), mass=reader.number(body, "mass", key, positive=True),
                   com=reader.vector3(body, "com", key, (0.0, 0.0, 0.0), nonzero=False))


def _parse_friction(reader: Reader, raw: Any, key: str) -> tuple[tuple[str, JointFriction], ...]:
    body = _names(reader, raw, key, "joint")
    out = []
    for name, value in body.items():
        path = f"{key}.{name}"
        entry = reader.mapping(value, path, ("viscous", "coulomb"))
        out.append((name, JointFriction(viscous=reader.number(entry, "viscous", path, 0.0, nonnegative=True),
                                        coulomb=reader.number(entry, "coulomb", path, 0.0, nonnegative=True))))
    return tuple(out)


def _parse_urdf(reader: Reader, raw: dict, base_dir: Path) -> str | None:
    urdf = reader.string(raw, "urdf", "plant", None, allow_none=True)
    if urdf is None or urdf.startswith("example-robot-data:"):
        return urdf
    path = Path(urdf) if Path(urdf).is_absolute() else base_dir / urdf
    if not path.is_file():
        problem = "is a folder, not a file" if path.is_dir() else "not found"
        raise reader.error("plant.urdf", f"the plant's URDF {problem}: {path}",
                           "give a path relative to the config file, or remove plant.urdf to integrate robot.urdf")
    return str(path.resolve())


def _parse_changes(reader: Reader, raw: Any) -> tuple[PlantChange, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise reader.error("plant.changes", f"expected a list of changes, got {raw!r}",
                           "write e.g. 'changes: [{cycle: 40, payload: {frame: tool0, mass: 2.0}}]'")
    changes = []
    for i, item in enumerate(raw):
        key = f"plant.changes[{i}]"
        body = reader.mapping(item, key, CHANGE_KEYS)
        if "cycle" not in body or len(body) < 2:
            raise reader.error(key, "a change needs a 'cycle' and at least one of payload, friction, mass_scale",
                               "write e.g. '{cycle: 40, payload: {frame: tool0, mass: 2.0}}'")
        payload: Payload | None | str = "unchanged"
        if "payload" in body:
            payload = None if body["payload"] is None else _parse_payload(reader, body["payload"], f"{key}.payload")
        changes.append(PlantChange(
            cycle=reader.integer(body, "cycle", key, minimum=1),
            mass_scale=_parse_mass_scale(reader, body["mass_scale"], f"{key}.mass_scale") if "mass_scale" in body
            else None,
            payload=payload,
            friction=_parse_friction(reader, body["friction"], f"{key}.friction") if "friction" in body else None))
    cycles = [c.cycle for c in changes]
    if cycles != sorted(cycles) or len(set(cycles)) != len(cycles):
        raise reader.error("plant.changes", f"the changes' cycles {cycles} are not strictly increasing",
                           "list the changes in the order they happen, one per cycle")
    return tuple(changes)


def parse_plant(reader: Reader, raw: Any, base_dir: Path) -> PlantConfig:
    """The validated ``plant:`` section (``raw`` None: the plant is the model)."""
    if raw is None:
        return PlantConfig()
    body = reader.mapping(raw, "plant", PLANT_KEYS)
    noise = reader.mapping(body.get("noise"), "plant.noise", ("q_std", "v_std"))
    initial = Perturbation(
        mass_scale=_parse_mass_scale(reader, body["mass_scale"], "plant.mass_scale") if "mass_scale" in body else (),
        payload=_parse_payload(reader, body["payload"], "plant.payload") if body.get("payload") is not None
        else None,
        friction=_parse_friction(reader, body["friction"], "plant.friction") if "friction" in body else ())
    return PlantConfig(
        engine=reader.choice(body, "engine", "plant", ENGINES, "pinocchio"),
        urdf=_parse_urdf(reader, body, base_dir),
        initial=initial,
        friction_smoothing=reader.number(body, "friction_smoothing", "plant", 0.01, positive=True),
        latency_steps=reader.integer(body, "latency_steps", "plant", 0, minimum=0, maximum=1000),
        q_std=reader.number(noise, "q_std", "plant.noise", 0.0, nonnegative=True),
        v_std=reader.number(noise, "v_std", "plant.noise", 0.0, nonnegative=True),
        changes=_parse_changes(reader, body.get("changes")))
