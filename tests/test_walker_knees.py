"""The zero-dynamics orbit and the periodic LQR of a walker with knees (RABBIT, 5 angles, 4 joint actuators, the
stance foot unactuated), on the hand-made leg gait of benchmarks/rabbit_gait.py: the orbit is periodic and needs no
stance-foot torque, and the LQR's step linearization predicts the plant's own control step."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fel.walker.actuation import derived_mapping
from fel.walker.lqr import Actuation, PeriodicLQR, _StepMap
from fel.walker.orbit import LegMotion, ankle_torque, zero_dynamics_orbit
from fel.walker.pinned import PinnedStance
from fel.walker.plant import WalkerPlant

ROOT = Path(__file__).resolve().parents[1]
FEET = {"left": "left_foot", "right": "right_foot"}
NAMES = ("stance_hip", "stance_knee", "swing_hip", "swing_knee")
STEPS = 200


def _gait():
    spec = importlib.util.spec_from_file_location("rabbit_gait", ROOT / "benchmarks" / "rabbit_gait.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def rabbit():
    model = pin.buildModelFromUrdf(str(ROOT / "robots" / "rabbit.urdf"))
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    pinned = PinnedStance(model, (0, 1, 2), {"left": (3, 4), "right": (5, 6)}, FEET)
    plant = WalkerPlant(model, pinned, FEET, "kkt", "plastic")
    gait = _gait()
    t = np.arange(STEPS) / STEPS * gait.PERIOD
    samples = np.column_stack(gait.leg(t) + gait.leg(t + gait.PERIOD / 2))
    orbit = zero_dynamics_orbit(pinned, plant, LegMotion(samples, gait.PERIOD), "left", STEPS, guess=(0.0, 1.8))
    return pinned, plant, orbit


def test_the_knee_orbit_is_periodic_and_needs_no_ankle_torque(rabbit):
    """Periodicity of the torso state after one cycle (two steps, the impact between) to 1e-9 (rtol 0); 1^T f along
    the orbit to 1e-9 N m (rtol 0; |f| ~ 1e2 N m); open-loop unstable (one Poincare eigenvalue > 1)."""
    pinned, _, orbit = rabbit
    np.testing.assert_allclose(orbit.residual, 0.0, rtol=0, atol=1e-9)
    assert orbit.max_ankle_torque < 1e-9
    for k in (0, 37, 120):
        assert abs(ankle_torque(pinned, orbit.th[k], orbit.th_dot[k], orbit.th_ddot[k], orbit.stance[k])) < 1e-9
    assert orbit.th.shape == (STEPS, 5)
    assert np.abs(np.linalg.eigvals(orbit.monodromy)).max() > 1.0


def test_the_knee_lqr_linearization_predicts_the_plant(rabbit):
    """A_k dx + B_k du against the plant's step (switch included at k = 99) for dx ~ 1e-4, du ~ 1e-2 N m: atol 1e-7
    (the second-order remainder ~ |dx|^2), rtol 1e-3; the gains make the linearized cycle stable."""
    pinned, plant, orbit = rabbit
    angles = pinned.actuator_angles(NAMES)
    actuation = Actuation(angles=angles, mapping=derived_mapping(angles, pinned.links),
                          directions={leg: pinned.actuator_directions(leg, NAMES) for leg in pinned.legs})
    assert np.array_equal(angles.sum(axis=0), np.zeros(4))  # joint torques are internal: 1^T B_theta = 0
    lqr = PeriodicLQR(pinned, plant, orbit, np.array([1e4] * 4 + [1e5] + [1e3] * 5), 1e-2, 1, actuation)
    assert lqr.spectral_radius < 0.5 < 100.0 < lqr.open_loop_radius
    step = _StepMap(pinned, plant, orbit, 1, actuation)
    rng = np.random.default_rng(1)
    for k in (10, 99, 150, 199):
        dx, du = rng.standard_normal(10) * 1e-4, rng.standard_normal(4) * 1e-2
        x, u = lqr.reference[k], lqr.cycle.nominal_input[k]
        got = step(k, x + dx, u + du) - step(k, x, u)
        np.testing.assert_allclose(lqr.cycle.transition[k] @ dx + lqr.cycle.input[k] @ du, got, rtol=1e-3, atol=1e-7)
    feedback = lqr.feedback(orbit.th[:3] + 0.01, orbit.th_dot[:3], None, None, "left", 0)
    np.testing.assert_allclose(feedback.sum(axis=1), 0.0, rtol=0, atol=1e-9)  # nothing at the stance foot
