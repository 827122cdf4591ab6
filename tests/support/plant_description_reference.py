"""The plant's URDF with its perturbations written in, as fel wrote it at f542d43 (``fel.plant.description``'s
ElementTree writer, copied unchanged): the reference a writer of the plant URDF is checked against, bit for bit, in
tests/test_plant_description.py. Errors for unknown links are left out (the tests of fel.plant.description check them).
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

from fel.config.plant import Perturbation

PAYLOAD_LINK = "fel_payload"


def _scale_link(link: ElementTree.Element, factor: float) -> None:
    mass = link.find("inertial/mass")
    if mass is not None:
        mass.set("value", repr(float(mass.get("value", "0")) * factor))
    inertia = link.find("inertial/inertia")
    if inertia is not None:
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if inertia.get(key) is not None:
                inertia.set(key, repr(float(inertia.get(key)) * factor))


def reference_perturbed_urdf(urdf: Path, perturbation: Perturbation) -> str:
    """The text of ``urdf`` with ``perturbation``'s mass scalings and payload written in (every link named exists)."""
    root = ElementTree.parse(urdf).getroot()
    links = {link.get("name"): link for link in root.iter("link")}
    scale = dict(perturbation.mass_scale)
    for name, link in links.items():
        factor = scale.get(name, scale.get("*", 1.0))
        if factor != 1.0:
            _scale_link(link, factor)
    payload = perturbation.payload
    if payload is not None:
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
