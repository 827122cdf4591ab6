"""Reading and checking URDF files: the one place fel resolves a ``robot.urdf``, checks the file's text and builds the
Pinocchio model from it.

- :func:`resolve_urdf`: a config's ``robot.urdf`` (a path, or ``example-robot-data:NAME``) as a file and the mesh
  package directories it needs;
- :func:`check_urdf`: what Pinocchio's parser would accept silently or explain badly, refused (or warned about) with
  the file, the link or joint, and the fix: malformed XML (with its line), a root that is not ``<robot>``, numbers
  that are not finite numbers, a non-physical inertial, joint limits with ``lower > upper``;
- :func:`build_model`: ``pin.buildModelFromUrdf`` with the parser's own reasons in its errors.

Units: masses [kg], inertias [kg m^2] about the link's centre of mass, joint limits [rad or m].

The file is read with :mod:`xml.etree.ElementTree`, not with ``yourdfpy`` (a dependency of fel's), for these cases,
measured with yourdfpy 0.0.60:

- **Speed.** ``import yourdfpy`` loads trimesh, networkx and scipy.optimize: +0.5-0.65 s of CPU in every process that
  loads a robot, on top of fel's own imports (``fel run`` checks the robot in the parent, then each spawned seed worker
  loads it again); ``fel run configs/arm.yaml`` took 1.8-2.5 s more CPU with it over three paired runs (6.8-7.5 s
  without, on a loaded machine), where the README quotes 1.8-2.0 s wall for the whole run on an idle one. ElementTree
  is in the standard library and already loaded.
- **Malformed XML.** ``yourdfpy.URDF.load`` logs the XML error and re-parses with lxml's ``recover=True``, which
  silently repairs the file; the error here must name the file and the line (``no element found: line 59``).
- **Numbers that are not numbers.** yourdfpy converts with ``float()``: its ``ValueError`` names neither the link nor
  the attribute, and its model holds the float, not the text the message quotes (``'1e999'`` is ``inf`` there).
- **Missing attributes.** yourdfpy reads a missing ``ixx``/``iyy``/``izz`` as 1.0; these checks read 0, as before.

Writing a URDF back (the plant's mass scalings and payload, :mod:`fel.plant.description`) stays on ElementTree too:
see that module.
"""

from __future__ import annotations

import logging
import os
import tempfile
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pinocchio as pin

from fel.errors import ConfigError
from fel.model.library import EXAMPLE_ROBOT_DATA, example_robot_data_root, lookup

log = logging.getLogger(__name__)


def resolve_urdf(spec: str, source: str | None = None, key: str = "robot.urdf") -> tuple[Path, tuple[str, ...]]:
    """Resolve a config's ``robot.urdf`` (or the ``key`` naming another URDF) into a file path and the mesh package
    directories it needs (``example-robot-data:NAME`` through :func:`fel.model.library.lookup`)."""
    if spec.startswith(EXAMPLE_ROBOT_DATA):
        return lookup(spec[len(EXAMPLE_ROBOT_DATA):], source, key), (str(example_robot_data_root()),)
    return Path(spec), ()


def check_urdf(path: Path) -> None:
    """Give malformed URDFs a real reason (Pinocchio's own error says only that the model is invalid), and refuse
    non-physical inertials and inverted joint limits, which Pinocchio would model silently. Errors name ``path``."""
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as exc:
        raise ConfigError(str(path), None, f"malformed URDF (XML error: {exc})", "fix the XML of the URDF") from None
    if root.tag != "robot":
        raise ConfigError(str(path), None, f"malformed URDF: the root element is <{root.tag}>, not <robot>",
                          "a URDF starts with <robot name=...>")
    for link in root.iter("link"):
        _check_inertial(link, path)
    for joint in root.iter("joint"):
        _check_joint(joint, path)


def _urdf_number(element, name: str, default: str, what: str, path: Path) -> float:
    text = element.get(name, default)
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ConfigError(str(path), None, f"malformed URDF: {what} {text!r}, not a number",
                          "write <mass value=\"...\"/> in kg, and numbers in every attribute") from None
    if not np.isfinite(value):
        raise ConfigError(str(path), None, f"{what} {text!r}, not a finite number", "give it a finite value")
    return value


def _check_inertial(link, path: Path) -> None:
    """A link's mass and inertia must be physical: a finite mass >= 0, a finite symmetric inertia matrix with no
    negative principal moment; the triangle inequality of the principal moments is warned about (exporters often
    break it slightly)."""
    name = link.get("name")
    mass_element = link.find("inertial/mass")
    if mass_element is None:
        return
    mass = _urdf_number(mass_element, "value", "0", f"link '{name}' has the mass", path)
    if mass < 0:
        raise ConfigError(str(path), None, f"link '{name}' has a negative mass {mass_element.get('value')}",
                          "give every inertial a mass >= 0 [kg]")
    inertia_element = link.find("inertial/inertia")
    if inertia_element is None:
        return
    i = {k: _urdf_number(inertia_element, k, "0", f"link '{name}' has the inertia {k}", path)
         for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    matrix = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]])
    with np.errstate(over="ignore", invalid="ignore"):  # inertias near 1e308: no overflow warning on stderr
        moments = np.linalg.eigvalsh(matrix)
        scale = max(float(np.abs(moments).max()), 1e-300)
        principal = np.round(moments, 6).tolist()
    if moments.min() < -1e-9 * scale:
        raise ConfigError(str(path), None, f"link '{name}' has a non-physical inertia: a negative principal moment "
                                           f"{moments.min():.4g} kg m^2 (principal moments {principal})",
                          "give the link a positive definite <inertia> (ixx, iyy, izz > 0 and the matrix positive "
                          "definite)")
    if mass == 0 and moments.max() > 0:
        raise ConfigError(str(path), None, f"link '{name}' has inertia but no mass", "give it a mass > 0, or zero "
                                                                                     "inertia")
    low, mid, high = moments
    if mass > 0 and low + mid < high * (1 - 1e-6):
        log.warning("%s: link '%s' breaks the triangle inequality of its principal moments (%g + %g < %g kg m^2): "
                    "no rigid body has this inertia", path, name, low, mid, high)


def mimic_joints(path: Path) -> dict[str, str]:
    """The URDF's ``<mimic>`` joints, each to the joint it mimics. Pinocchio models them as independent joints (real
    robots such as the Panda's and Baxter's fingers have them); a config holds them with a role of their own, and
    :mod:`fel.check.roles` names the mimic when one has none."""
    root = ElementTree.parse(path).getroot()
    return {str(joint.get("name")): str(mimic.get("joint")) for joint in root.iter("joint")
            if (mimic := joint.find("mimic")) is not None}


def _check_joint(joint, path: Path) -> None:
    """Refuse what Pinocchio would silently model otherwise: limits with lower > upper."""
    name = joint.get("name")
    limit = joint.find("limit")
    if limit is not None and limit.get("lower") is not None and limit.get("upper") is not None:
        lower = _urdf_number(limit, "lower", "0", f"joint '{name}' has the limit lower", path)
        upper = _urdf_number(limit, "upper", "0", f"joint '{name}' has the limit upper", path)
        if lower > upper:
            raise ConfigError(str(path), None, f"joint '{name}' has limits lower={lower:g} > upper={upper:g}",
                              "swap them, or fix the limit")


def build_model(path: Path) -> pin.Model:
    """``pin.buildModelFromUrdf``, turning its bare "not a valid URDF model" into the parser's own reasons.

    Pinocchio's URDF parser (urdfdom) writes why a file is invalid to the C-level stderr only, so that stream is
    captured for the call and its ``Error:`` lines become the message.
    """
    with tempfile.TemporaryFile() as captured:
        saved = os.dup(2)
        os.dup2(captured.fileno(), 2)
        try:
            model, failure = pin.buildModelFromUrdf(str(path)), None
        except (ValueError, RuntimeError) as exc:
            model, failure = None, exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        output = captured.read().decode(errors="replace")
    reasons = [line.split("Error:", 1)[1].strip() for line in output.splitlines() if "Error:" in line]
    reasons = [r for r in reasons if r and "not initialized correctly" not in r] or reasons
    if failure is not None:
        reason = "; ".join(reasons) if reasons else str(failure)
        raise ConfigError(str(path), None, f"malformed URDF: {reason}",
                          "fix the URDF (every joint needs a known type, a parent and a child link that exist, "
                          "and revolute/prismatic joints a <limit>)") from None
    for reason in reasons:
        log.warning("URDF parser on %s: %s", path, reason)
    return model
