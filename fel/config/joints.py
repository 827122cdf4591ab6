"""The ``joints:`` section: every actuated joint's feedback role (``track`` or ``stabilize``), PD gains, target (a
stabilizing joint) and the initialization of its rhythmic primitive (``init``: imitate a demonstration, random or
constant weights)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from fel.config.reader import Reader

ROLES = ("track", "stabilize")


@dataclass(frozen=True)
class SineDemo:
    """A sinusoidal demonstration ``q(t) = offset + amplitude * sin(2 pi t / period + phase)`` [rad]."""

    offset: float = 0.0
    amplitude: float = 0.0
    phase: float = 0.0
    period: float | None = None  # [s]; None: the primitive's period
    noise_std: float = 0.0  # [rad] white noise added to the samples (seeded), to exercise the Fourier period estimate


@dataclass(frozen=True)
class CsvDemo:
    """A demonstration read from a CSV file with a header: a time column ``t`` [s] and one column per joint [rad]."""

    path: str
    column: str


@dataclass(frozen=True)
class PrimitiveInit:
    """How a joint's primitive weights ``theta`` start.

    kind ``imitate``: least squares on a demonstration (paper Eq. 2).
    kind ``random``: ``theta ~ N(0, (a_z b_z std)^2)``,
    i.e. a forward trajectory that wanders about ``std`` rad around ``baseline``. kind ``constant``: ``theta = 0``,
    ``q_d = baseline``.
    """

    kind: str
    demo: SineDemo | CsvDemo | None = None
    std: float = 0.0  # [rad] (random)
    baseline: float | None = None  # [rad] the primitive's g; None: the demonstration's mean (imitate) or 0


@dataclass(frozen=True)
class Target:
    """A stabilizing joint's target: a joint angle, or the world angle of a link frame about an axis (planar chains)."""

    angle: float  # [rad]
    frame: str | None = None  # None: the joint's own angle
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)  # world axis the frame angle turns about
    reference: tuple[float, float, float] = (1.0, 0.0, 0.0)  # frame-local vector whose direction defines the angle


@dataclass(frozen=True)
class JointConfig:
    """One actuated joint: its feedback role, PD gains and primitive."""

    name: str
    role: str
    kp: float  # [N m / rad]
    kd: float  # [N m s / rad]
    init: PrimitiveInit
    learn: bool = False
    target: Target | None = None  # stabilize only


def joint_dict(joint: JointConfig) -> dict[str, Any]:
    """One joint in the input schema of ``joints.<name>`` (what :func:`parse_joint` reads back)."""
    body: dict[str, Any] = {"role": joint.role, "kp": joint.kp, "kd": joint.kd}
    if joint.target is not None:
        target: dict[str, Any] = {"angle": joint.target.angle}
        if joint.target.frame is not None:
            target.update(frame=joint.target.frame, axis=list(joint.target.axis),
                          reference=list(joint.target.reference))
        body["target"] = target
    init = joint.init
    if init.kind == "imitate":
        demo = {"sine": asdict(init.demo)} if isinstance(init.demo, SineDemo) else {"csv": asdict(init.demo)}
        body["init"] = {"imitate": {**demo, "baseline": init.baseline}}
    elif init.kind == "random":
        body["init"] = {"random": {"std": init.std, "baseline": init.baseline}}
    else:
        body["init"] = {"constant": {"baseline": init.baseline}}
    body["learn"] = joint.learn
    return body


def _parse_init(reader: Reader, raw: Any, key: str, base_dir: Path) -> PrimitiveInit:
    kinds = ("imitate", "random", "constant")
    init = reader.mapping(raw, key, kinds)
    if len(init) != 1:
        raise reader.error(key, f"expected exactly one of {', '.join(kinds)}, got {list(init) or 'none'}",
                           "write e.g. 'init: {random: {std: 0.3}}'")
    (kind, body), = init.items()
    path = f"{key}.{kind}"
    if kind == "imitate":
        body = reader.mapping(body, path, ("sine", "csv", "baseline"))
        demos = [name for name in ("sine", "csv") if name in body]
        if len(demos) != 1:
            raise reader.error(path, "expected exactly one demonstration: 'sine' or 'csv'",
                               "write e.g. 'imitate: {sine: {offset: pi/2, amplitude: pi/6}}'")
        baseline = reader.number(body, "baseline", path, None, allow_none=True)
        if demos[0] == "sine":
            spath = f"{path}.sine"
            sine = reader.mapping(body["sine"], spath, ("offset", "amplitude", "phase", "period", "noise_std"))
            demo: SineDemo | CsvDemo = SineDemo(
                offset=reader.number(sine, "offset", spath, 0.0),
                amplitude=reader.number(sine, "amplitude", spath),
                phase=reader.number(sine, "phase", spath, 0.0),
                period=reader.number(sine, "period", spath, None, positive=True, allow_none=True),
                noise_std=reader.number(sine, "noise_std", spath, 0.0, nonnegative=True),
            )
        else:
            cpath = f"{path}.csv"
            csv = reader.mapping(body["csv"], cpath, ("path", "column"))
            file = Path(reader.string(csv, "path", cpath))
            file = file if file.is_absolute() else (base_dir / file)
            if not file.is_file():
                problem = "is a folder, not a file" if file.is_dir() else "not found"
                raise reader.error(f"{cpath}.path", f"demonstration file {problem}: {file}",
                                   "give a CSV file's path relative to the config file")
            demo = CsvDemo(path=str(file.resolve()), column=reader.string(csv, "column", cpath))
        return PrimitiveInit(kind="imitate", demo=demo, baseline=baseline)
    if kind == "random":
        body = reader.mapping(body, path, ("std", "baseline"))
        return PrimitiveInit(kind="random", std=reader.number(body, "std", path, positive=True),
                             baseline=reader.number(body, "baseline", path, 0.0))
    body = reader.mapping(body, path, ("baseline",))
    return PrimitiveInit(kind="constant", baseline=reader.number(body, "baseline", path, 0.0))


def parse_joint(reader: Reader, name: str, raw: Any, base_dir: Path) -> JointConfig:
    key = f"joints.{name}"
    body = reader.mapping(raw, key, ("role", "kp", "kd", "init", "learn", "target"))
    role = reader.choice(body, "role", key, ROLES)
    target = None
    if role == "stabilize":
        if "target" not in body:
            raise reader.error(f"{key}.target", "a stabilizing joint needs a target",
                               "add 'target: {angle: 0.0}' (joint angle) or "
                               "'target: {frame: <link>, axis: [0, 1, 0], angle: pi/2}' (world angle of a link)")
        tkey = f"{key}.target"
        tbody = reader.mapping(body["target"], tkey, ("angle", "frame", "axis", "reference"))
        target = Target(angle=reader.number(tbody, "angle", tkey),
                        frame=reader.string(tbody, "frame", tkey, None),
                        axis=reader.vector3(tbody, "axis", tkey, (0.0, 1.0, 0.0)),
                        reference=reader.vector3(tbody, "reference", tkey, (1.0, 0.0, 0.0)))
    elif "target" in body:
        raise reader.error(f"{key}.target", "only a stabilizing joint has a target; a tracking joint follows its "
                                            "primitive", "remove 'target' or set 'role: stabilize'")
    if "init" not in body:
        raise reader.error(f"{key}.init", "missing required key",
                           "add 'init: {imitate: {sine: {...}}}', 'init: {random: {std: 0.3}}' or "
                           "'init: {constant: {baseline: 0.0}}'")
    return JointConfig(
        name=name,
        role=role,
        kp=reader.number(body, "kp", key, positive=True),
        kd=reader.number(body, "kd", key, nonnegative=True),
        init=_parse_init(reader, body["init"], f"{key}.init", base_dir),
        learn=reader.boolean(body, "learn", key, False),
        target=target,
    )
