"""The robots of the installed ``example-robot-data`` package, by name: ``robot.urdf: example-robot-data:NAME``.

The package ships data only (no Python module). Its URDFs lie under ``share/example-robot-data/robots/<folder>/``,
in two layouts: ``<folder>/urdf/*.urdf`` (panda, ur5, z1, ...) and ``<folder>/robots/*.urdf`` (kinova, solo,
solo12, bolt, the Talos models, tiago, icub, finger_edu, ...). Every URDF gets two names:

- its file stem (``kinova``, ``talos_left_arm``), when no other URDF has the same stem;
- ``<robot>/<stem>``, where ``<robot>`` is its folder without ``_description`` (``anymal_b_simple/anymal``), always.

A stem that two folders share (``anymal``) is ambiguous: the error names the qualified names to pick from.
Meshes resolve with ``package_dirs = [<prefix>/share]`` (:func:`example_robot_data_root`).

:func:`library_robots` reads the joints with :mod:`xml.etree.ElementTree`, not ``yourdfpy`` (0.0.60): 0.26 s for
the 69 URDFs against 0.9 s (and 0.5-0.65 s more to import it), and yourdfpy raises a bare ``KeyError`` on
``ur_description/urdf/ur3.urdf``, a ``<robot>`` with no name and no links, which the listing shows with no joints.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

from fel.errors import ConfigError, RobotModelError, did_you_mean

EXAMPLE_ROBOT_DATA = "example-robot-data:"
MOVABLE = ("revolute", "prismatic", "continuous")  # URDF joint types with one degree of freedom


def example_robot_data_root() -> Path:
    """The ``share`` folder of the installed ``example-robot-data`` package (it ships data only, no module)."""
    import cmeel  # installed with pin; knows where cmeel packages put their data

    prefix = Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix" / "share"
    if not (prefix / "example-robot-data" / "robots").is_dir():
        raise RobotModelError(f"example-robot-data is not installed (looked in {prefix}); "
                              "fix: pip install example-robot-data")
    return prefix


def qualified_name(path: Path) -> str:
    """``<folder without _description>/<stem>`` of an example-robot-data URDF (``anymal_b_simple/anymal``)."""
    folder = path.parent.parent.name
    return f"{folder.removesuffix('_description')}/{path.stem}"


def _all_urdfs() -> list[Path]:
    robots = example_robot_data_root() / "example-robot-data" / "robots"
    return sorted({*robots.glob("*/urdf/*.urdf"), *robots.glob("*/robots/*.urdf")})


def example_robot_data_urdfs() -> dict[str, Path]:
    """Every URDF example-robot-data installs, by every name it answers to (module docstring): the unique stems and
    all qualified names."""
    paths = _all_urdfs()
    stems: dict[str, list[Path]] = {}
    for path in paths:
        stems.setdefault(path.stem, []).append(path)
    names = {qualified_name(p): p for p in paths}
    names.update({stem: found[0] for stem, found in stems.items() if len(found) == 1})
    return dict(sorted(names.items()))


def ambiguous_names() -> dict[str, list[str]]:
    """The stems that several folders share, each with its qualified names to choose from."""
    stems: dict[str, list[str]] = {}
    for path in _all_urdfs():
        stems.setdefault(path.stem, []).append(qualified_name(path))
    return {stem: names for stem, names in stems.items() if len(names) > 1}


def lookup(name: str, source: str | None = None, key: str = "robot.urdf") -> Path:
    """The URDF of example-robot-data's robot ``name`` (a stem or a qualified name), or a :class:`ConfigError`
    that says which names exist, or which to pick for an ambiguous one."""
    urdfs = example_robot_data_urdfs()
    if name in urdfs:
        return urdfs[name]
    choices = ambiguous_names().get(name)
    if choices:
        raise ConfigError(source, key, f"example-robot-data has {len(choices)} robots named '{name}': "
                                       f"{', '.join(choices)}",
                          "pick one: " + " or ".join(f"'{EXAMPLE_ROBOT_DATA}{c}'" for c in choices))
    stems = sorted(n for n in urdfs if "/" not in n) + sorted(ambiguous_names())
    raise ConfigError(source, key, f"example-robot-data has no robot '{name}'{did_you_mean(name, urdfs)}",
                      f"choose one of: {', '.join(sorted(set(stems)))} (`fel robots` lists them with their joints)")


@dataclass(frozen=True)
class LibraryRobot:
    """One URDF of example-robot-data: the name to write after ``example-robot-data:``, the file, its joints."""

    name: str  # the stem if unique, else the qualified name
    path: Path
    joints: tuple[str, ...]  # movable joints (revolute, prismatic, continuous), in file order
    types: tuple[str, ...]  # their URDF types


def library_robots() -> list[LibraryRobot]:
    """Every URDF of example-robot-data with its movable joints, by name (read from the XML, nothing loaded)."""
    ambiguous = ambiguous_names()
    robots = []
    for path in _all_urdfs():
        name = qualified_name(path) if path.stem in ambiguous else path.stem
        try:
            root = ElementTree.parse(path).getroot()
        except ElementTree.ParseError:
            robots.append(LibraryRobot(name, path, (), ()))
            continue
        movable = [j for j in root.iter("joint") if j.get("type") in MOVABLE]
        robots.append(LibraryRobot(name, path, tuple(str(j.get("name")) for j in movable),
                                   tuple(str(j.get("type")) for j in movable)))
    return sorted(robots, key=lambda r: r.name)
