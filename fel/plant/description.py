"""The plant's URDF with its perturbations written in: link masses scaled, a payload fixed to a link.

Both engines read the same text, so the world is the same robot whichever integrates it:

- ``mass_scale {LINK: s}``: the link's ``<mass>`` and ``<inertia>`` times ``s`` (its centre of mass stays);
- ``payload {frame, mass, com}``: a new link ``fel_payload`` of that mass, with no rotational inertia (a point mass),
  fixed to the link ``frame`` at ``com`` (Pinocchio and MuJoCo merge it into the body it is fixed to).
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
