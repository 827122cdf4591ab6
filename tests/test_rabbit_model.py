"""robots/rabbit.urdf encodes RABBIT's published parameters (Westervelt, Grizzle, Koditschek 2003, Table I).

Independent of the URDF: each link's centre of mass and absolute angle in closed form from the planar chain (torso
0.24 m above the hip; femur 0.11 m below the hip; tibia 0.24 m below the knee; femur and tibia 0.4 m), and from them the
total mass, the centre of mass, the potential energy and the kinetic energy, against Pinocchio's on the URDF.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

URDF = Path(__file__).resolve().parents[1] / "robots" / "rabbit.urdf"
G = 9.81
# (mass [kg], inertia about the centre of mass [kg m^2]) of torso, femur, tibia
TORSO, FEMUR, TIBIA = (12.0, 1.33), (6.8, 0.47), (3.2, 0.20)


def _down(angle: float) -> np.ndarray:
    """Unit vector from a link's upper to its lower end, for an absolute angle from the vertical (x-z plane)."""
    return -np.array([np.sin(angle), np.cos(angle)])


def closed_form_links(q: np.ndarray) -> list[tuple[float, float, np.ndarray, float]]:
    """(mass, inertia, centre of mass (x, z), absolute angle) of every link, from q = (x, z, pitch, lh, lk, rh, rk)."""
    hip = np.array([q[0], q[1]])
    pitch = q[2]
    links = [(*TORSO, hip - 0.24 * _down(pitch), pitch)]
    for h, k in ((q[3], q[4]), (q[5], q[6])):
        femur, tibia = pitch + h, pitch + h + k
        knee = hip + 0.4 * _down(femur)
        links.append((*FEMUR, hip + 0.11 * _down(femur), femur))
        links.append((*TIBIA, knee + 0.24 * _down(tibia), tibia))
    return links


@pytest.fixture(scope="module")
def model():
    model = pin.buildModelFromUrdf(str(URDF))
    model.gravity.linear = np.array([0.0, 0.0, -G])
    return model


def _pin_com(model, data, q: np.ndarray) -> np.ndarray:
    return pin.centerOfMass(model, data, q)[[0, 2]]


def test_rabbit_has_its_published_masses_and_coordinates(model):
    assert (model.nq, model.nv) == (7, 7)
    assert list(model.names)[1:] == ["base_x", "base_z", "base_pitch", "left_hip", "left_knee", "right_hip",
                                     "right_knee"]
    assert pin.computeTotalMass(model) == pytest.approx(12.0 + 2 * 6.8 + 2 * 3.2, rel=0, abs=1e-12)


def test_centre_of_mass_and_energies_match_the_closed_form(model):
    """At 20 random states: centre of mass and potential energy to 1e-12 (absolute, m and J); kinetic energy to 1e-7
    relative (the closed form's velocities are central differences with step 1e-6: error ~1e-12 of the speeds)."""
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, 7)
        v = rng.uniform(-2.0, 2.0, 7)
        links = closed_form_links(q)
        mass = sum(m for m, _, _, _ in links)
        com = sum(m * c for m, _, c, _ in links) / mass
        np.testing.assert_allclose(_pin_com(model, data, q), com, rtol=0, atol=1e-12)
        potential = sum(m * G * c[1] for m, _, c, _ in links)
        assert pin.computePotentialEnergy(model, data, q) == pytest.approx(potential, rel=0, abs=1e-12)
        h = 1e-6
        ahead, behind = closed_form_links(q + h * v), closed_form_links(q - h * v)
        kinetic = 0.0
        for (m, inertia, _, _), (_, _, c1, a1), (_, _, c0, a0) in zip(links, ahead, behind):
            velocity, rate = (c1 - c0) / (2 * h), (a1 - a0) / (2 * h)
            kinetic += 0.5 * m * velocity @ velocity + 0.5 * inertia * rate**2
        assert pin.computeKineticEnergy(model, data, q, v) == pytest.approx(kinetic, rel=1e-7, abs=0)


def test_feet_are_at_the_tibias_ends(model):
    data = model.createData()
    q = np.array([0.3, 0.75, 0.1, 0.4, 0.6, -0.3, 0.2])
    pin.framesForwardKinematics(model, data, q)
    hip = q[:2]
    for side, (h, k) in (("left", q[3:5]), ("right", q[5:7])):
        foot = hip + 0.4 * _down(q[2] + h) + 0.4 * _down(q[2] + h + k)
        placement = data.oMf[model.getFrameId(f"{side}_foot")].translation
        np.testing.assert_allclose(placement[[0, 2]], foot, rtol=0, atol=1e-12)
