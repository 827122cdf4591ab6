"""The plant's URDF with its perturbations written in: link masses scaled, a payload fixed to a link.

Both engines read the same text, so the world is the same robot whichever integrates it:

- ``mass_scale {LINK: s}``: the link's ``<mass>`` and ``<inertia>`` times ``s`` (its centre of mass stays);
- ``payload {frame, mass, com}``: a new link ``fel_payload`` of that mass, with no rotational inertia (a point mass),
  fixed to the link ``frame`` at ``com`` (Pinocchio and MuJoCo merge it into the body it is fixed to).

Every other element and number is left as the file has it. The text is edited with :mod:`xml.etree.ElementTree`, not
written back through ``yourdfpy`` (0.0.60), whose writer changes the robot:

- it keeps every ``<origin>`` as a 4x4 matrix and writes ``rpy`` back from it (``euler_from_matrix``): read and
  written back unchanged, 38 of the 71 URDFs of example-robot-data and ``robots/`` that it round-trips give Pinocchio
  joint and frame placements that differ from the original's in the last bits (up to 7.0e-16; the UR5 of
  ``configs/ur5.yaml`` among them), where the numbers must stay bit-identical; 3 more it fails to write (icub,
  icub_reduced, romeo_laas_small: a ``TypeError``) and 1 to read (ur3, a ``<robot>`` with no name);
- it drops ``<mimic>``, ``<calibration>``, ``<safety_controller>``, ``<transmission>``, ``<gazebo>`` and ``<mujoco>``
  elements, and MuJoCo (:mod:`fel.plant.mujoco_plant`) reads this same text; it rewrites every mesh filename through
  its filename handler (warning about each ``package://`` path it cannot resolve);
- importing it costs 0.5-0.65 s of CPU per process (:mod:`fel.model.urdf`).

The new numbers are written with ``repr`` (the shortest text that reads back as the same float): the scaled mass and
inertia are exactly ``float(text) * s``. ``tests/test_plant_description.py`` checks the Pinocchio inertias of the
written text bit for bit against the reference writer, and the written file with yourdfpy's reader.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

from fel.config.plant import Perturbation
from fel.errors import ConfigError, did_you_mean

PAYLOAD_LINK = "fel_payload"


def _links(root: ElementTree.Element) -> dict[str, ElementTree.Element]:
    return {link.get("name"): link for link in root.iter("link")}


def _scale_link(link: ElementTree.Element, factor: float) -> None:
    mass = link.find("inertial/mass")
    if mass is not None:
        mass.set("value", repr(float(mass.get("value", "0")) * factor))
    inertia = link.find("inertial/inertia")
    if inertia is not None:
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if inertia.get(key) is not None:
                inertia.set(key, repr(float(inertia.get(key)) * factor))


def perturbed_urdf(urdf: Path, perturbation: Perturbation, source: str | None, key: str = "plant") -> str:
    """The text of ``urdf`` with ``perturbation``'s mass scalings and payload written in; an unknown link name raises
    :class:`ConfigError` naming ``key`` and the valid links."""
    tree = ElementTree.parse(urdf)
    root = tree.getroot()
    links = _links(root)
    named = {name for name, _ in perturbation.mass_scale if name != "*"}
    for name in sorted(named - set(links)):
        raise ConfigError(source, f"{key}.mass_scale.{name}", f"link '{name}' is not in {urdf.name}"
                                                               f"{did_you_mean(name, list(links))}",
                          f"valid links: {', '.join(links)}")
    scale = dict(perturbation.mass_scale)
    for name, link in links.items():
        factor = scale.get(name, scale.get("*", 1.0))
        if factor != 1.0:
            _scale_link(link, factor)
    payload = perturbation.payload
    if payload is not None:
        if payload.frame not in links:
            raise ConfigError(source, f"{key}.payload.frame", f"link '{payload.frame}' is not in {urdf.name}"
                                                               f"{did_you_mean(payload.frame, list(links))}",
                              f"name the link the payload is fixed to; valid links: {', '.join(links)}")
        link = ElementTree.SubElement(root, "link", name=PAYLOAD_LINK)
        inertial = ElementTree.SubElement(link, "inertial")
        ElementTree.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
        ElementTree.SubElement(inertial, "mass", value=repr(float(payload.mass)))
        ElementTree.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
        joint = ElementTree.SubElement(root, "joint", name=f"{PAYLOAD_LINK}_joint", type="fixed")
        ElementTree.SubElement(joint, "parent", link=payload.frame)
        ElementTree.SubElement(joint, "child", link=PAYLOAD_LINK)
        ElementTree.SubElement(joint, "origin", xyz=" ".join(repr(float(x)) for x in payload.com), rpy="0 0 0")
    return ElementTree.tostring(root, encoding="unicode")
