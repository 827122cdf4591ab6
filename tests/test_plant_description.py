"""The plant URDF that fel.plant.description writes (mass scalings, a payload) gives Pinocchio the same robot, bit for
bit, as the reference writer (tests/support/plant_description_reference.py, fel's writer at f542d43), and yourdfpy,
an independent reader, finds in the written file what was asked for and everything else as the original has it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from fel.config.plant import Payload, Perturbation
from fel.model.library import example_robot_data_urdfs
from fel.plant.description import PAYLOAD_LINK, perturbed_urdf
from tests.support.plant_description_reference import reference_perturbed_urdf

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "robots" / "two_link_arm.urdf"
CASES = {  # name: (URDF, perturbation)
    "arm_mass_scale": (ARM, Perturbation(mass_scale=(("upper_link", 1.3),))),
    "arm_payload": (ARM, Perturbation(payload=Payload("upper_link", 0.7, (1.0, 0, 0)))),
    "arm_every_link_and_payload": (ARM, Perturbation(mass_scale=(("*", 0.9), ("lower_link", 1.7)),
                                                     payload=Payload("tip", 0.25, (0.01, -0.02, 0.03)))),
    # rpy origins (which yourdfpy's writer would change in the last bits) and a <mimic> joint (which it would drop)
    "ur5_mass_scale_and_payload": (example_robot_data_urdfs()["ur5_robot"],
                                   Perturbation(mass_scale=(("*", 1.1),),
                                                payload=Payload("tool0", 1.5, (0, 0.02, 0.08)))),
    "panda_mass_scale_and_payload": (example_robot_data_urdfs()["panda"],
                                     Perturbation(mass_scale=(("panda_link7", 1.3), ("*", 0.95)),
                                                  payload=Payload("panda_hand", 0.5, (0.0, 0.0, 0.1)))),
}


def _model_arrays(text: str) -> list[np.ndarray]:
    """Every number of the Pinocchio model that the text sets: the bodies' inertias (mass, centre of mass, rotational
    inertia about it), the joints' placements and limits, the frames' placements and inertias."""
    model = pin.buildModelFromXML(text)
    arrays = []
    for inertia in [*model.inertias, *(frame.inertia for frame in model.frames)]:
        arrays += [np.array([inertia.mass]), np.array(inertia.lever), np.array(inertia.inertia)]
    arrays += [placement.homogeneous for placement in model.jointPlacements]
    arrays += [frame.placement.homogeneous for frame in model.frames]
    arrays += [np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit), np.array(model.effortLimit)]
    return arrays


@pytest.mark.parametrize("name", list(CASES))
def test_the_written_plant_urdf_gives_the_reference_model_bit_for_bit(name):
    urdf, perturbation = CASES[name]
    new = _model_arrays(perturbed_urdf(urdf, perturbation, None))
    old = _model_arrays(reference_perturbed_urdf(urdf, perturbation))
    assert len(new) == len(old)
    for a, b in zip(new, old):
        assert a.shape == b.shape and np.array_equal(a, b), (name, a, b)  # 0.0, not close
    model = pin.buildModelFromXML(perturbed_urdf(urdf, perturbation, None))
    original = pin.buildModelFromUrdf(str(urdf))
    masses = [inertia.mass for inertia in model.inertias]
    assert masses != [inertia.mass for inertia in original.inertias]  # the perturbation is in the model


@pytest.mark.parametrize("name", list(CASES))
def test_yourdfpy_reads_the_perturbation_in_the_written_file(name, tmp_path):
    urdf, perturbation = CASES[name]
    written = tmp_path / urdf.name
    written.write_text(perturbed_urdf(urdf, perturbation, None))
    load = dict(build_scene_graph=False, load_meshes=False)
    before, after = yourdfpy.URDF.load(str(urdf), **load), yourdfpy.URDF.load(str(written), **load)
    assert after.validate(), after.errors
    scale = dict(perturbation.mass_scale)
    for link in before.robot.links:
        inertial, scaled = link.inertial, after.link_map[link.name].inertial
        if inertial is None:
            assert scaled is None
            continue
        factor = scale.get(link.name, scale.get("*", 1.0))
        assert scaled.mass == inertial.mass * factor  # exactly: repr writes the float back
        assert np.array_equal(scaled.inertia, inertial.inertia * factor)
        assert np.array_equal(scaled.origin, inertial.origin)  # the centre of mass stays
    for joint in before.robot.joints:  # every joint as it was, <mimic> included
        kept = after.joint_map[joint.name]
        assert (kept.type, kept.parent, kept.child) == (joint.type, joint.parent, joint.child)
        assert np.array_equal(kept.origin, joint.origin) and kept.mimic == joint.mimic
    payload = perturbation.payload
    added = {link.name for link in after.robot.links} - {link.name for link in before.robot.links}
    assert added == (set() if payload is None else {PAYLOAD_LINK})
    if payload is not None:
        point = after.link_map[PAYLOAD_LINK].inertial
        assert point.mass == payload.mass and not point.inertia.any()  # a point mass
        joint = after.joint_map[f"{PAYLOAD_LINK}_joint"]
        assert (joint.type, joint.parent, joint.child) == ("fixed", payload.frame, PAYLOAD_LINK)
        assert np.array_equal(joint.origin[:3, 3], np.array(payload.com, dtype=float))
