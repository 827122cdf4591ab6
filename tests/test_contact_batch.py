"""WalkerPlant.step_many (the RK4 stages of all standing seeds together, fel/walker/contact_batch.py) against
WalkerPlant.step one seed at a time and against RK4 written here on PointContact.dynamics (the plant's step before
the batching): the same states and contact records to 0.0, and a seed whose dynamics fail gets step's
FloatingPointError while the others keep their records."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fel.config.core import load_config
from fel.walker.experiment import WalkerExperiment
from fel.walker.pinned_batch import MAX_COPIES

ROOT = Path(__file__).resolve().parents[1]
SEEDS = MAX_COPIES + 3  # two groups of the batched contact


@pytest.fixture(scope="module")
def biped():
    return WalkerExperiment(load_config(ROOT / "configs" / "biped.yaml"))


def _states(biped, stance):
    rng = np.random.default_rng(7)
    pinned = biped.pinned
    q, v = np.empty((SEEDS, pinned.nv)), np.empty((SEEDS, pinned.nv))
    for s in range(SEEDS):
        state = pinned.state(rng.uniform(-0.2, 0.2, 3), rng.normal(0.0, 0.5, 3), np.zeros(3), stance,
                             rng.normal(0.0, 0.3, 2))
        q[s], v[s] = state.q, state.v
    tau = np.zeros_like(q)
    tau[:, [pinned.hips["left"], pinned.hips["right"]]] = rng.normal(0.0, 40.0, (SEEDS, 2))
    return q, v, tau


@pytest.mark.parametrize("stance", ["left", "right"])
@pytest.mark.parametrize("substeps", [1, 3])
def test_step_many_equals_step_seed_by_seed(biped, stance, substeps):
    q, v, tau = _states(biped, stance)
    seeds = [s for s in range(SEEDS) if s != 1]  # seed 1 has fallen: it is left alone
    q_many, v_many = q.copy(), v.copy()
    step = biped.plant.step_many(q_many, v_many, tau, seeds, stance, 0.005, substeps)
    assert step.seeds == seeds and not step.failed
    for i, s in enumerate(seeds):
        q_one, v_one = q[s].copy(), v[s].copy()
        alone = biped.plant.step(q_one, v_one, tau[s], stance, 0.005, substeps)
        assert np.array_equal(q_many[s], q_one) and np.array_equal(v_many[s], v_one)
        assert np.array_equal(step.forces[i], alone.forces)
        assert (step.min_normal[i], step.max_friction[i]) == (alone.min_normal, alone.max_friction)
    assert np.array_equal(q_many[1], q[1]) and np.array_equal(v_many[1], v[1])


@pytest.mark.parametrize("substeps, torque", [(1, np.nan), (3, 1e300)])
def test_a_failing_seed_gets_the_error_and_the_others_their_records(biped, substeps, torque):
    """A NaN torque, or one of 1e300 N m whose accelerations overflow: the failed seed is left as step leaves it."""
    q, v, tau = _states(biped, "left")
    tau[2, biped.pinned.hips["left"]] = torque
    q_many, v_many = q.copy(), v.copy()
    step = biped.plant.step_many(q_many, v_many, tau, list(range(SEEDS)), "left", 0.005, substeps)
    assert list(step.failed) == [2] and "contact dynamics returned" in str(step.failed[2])
    assert step.seeds == [s for s in range(SEEDS) if s != 2]
    for i, s in enumerate(step.seeds):
        q_one, v_one = q[s].copy(), v[s].copy()
        alone = biped.plant.step(q_one, v_one, tau[s], "left", 0.005, substeps)
        assert np.array_equal(q_many[s], q_one) and np.array_equal(v_many[s], v_one)
        assert np.array_equal(step.forces[i], alone.forces)
    q_one, v_one = q[2].copy(), v[2].copy()
    with pytest.raises(FloatingPointError) as raised:
        biped.plant.step(q_one, v_one, tau[2], "left", 0.005, substeps)
    assert str(raised.value) == str(step.failed[2])
    assert np.array_equal(q_many[2], q_one, equal_nan=True) and np.array_equal(v_many[2], v_one, equal_nan=True)


def _reference_step(contact, q, v, tau, dt, substeps):
    """RK4 on PointContact.dynamics, as WalkerPlant.step integrated before the batching: (q, v, forces, min f_n,
    max friction ratio)."""
    h = dt / substeps
    q, v, forces, min_normal, max_friction = q.copy(), v.copy(), [], math.inf, 0.0
    for _ in range(substeps):
        s1 = contact.dynamics(q, v, tau)
        forces.append(s1.force)
        min_normal, max_friction = min(min_normal, s1.normal), max(max_friction, s1.friction_ratio)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * s1.a
        a2 = contact.dynamics(q2, v2, tau).a
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = contact.dynamics(q3, v3, tau).a
        q4, v4 = q + h * v3, v + h * a3
        a4 = contact.dynamics(q4, v4, tau).a
        q += (h / 6.0) * (v + 2.0 * (v2 + v3) + v4)
        v += (h / 6.0) * (s1.a + 2.0 * (a2 + a3) + a4)
    return q, v, np.array(forces), min_normal, max_friction


@pytest.mark.parametrize("stance", ["left", "right"])
def test_step_many_equals_rk4_on_point_contact_dynamics(biped, stance):
    q, v, tau = _states(biped, stance)
    q_many, v_many = q.copy(), v.copy()
    step = biped.plant.step_many(q_many, v_many, tau, list(range(SEEDS)), stance, 0.005, 2)
    for i, s in enumerate(step.seeds):
        q_ref, v_ref, forces, min_normal, max_friction = _reference_step(biped.plant.contacts[stance], q[s], v[s],
                                                                         tau[s], 0.005, 2)
        assert np.array_equal(q_many[s], q_ref) and np.array_equal(v_many[s], v_ref)
        assert np.array_equal(step.forces[i], forces)
        assert (step.min_normal[i], step.max_friction[i]) == (min_normal, max_friction)
