"""WalkerPlant.step_many (the RK4 stages of all standing seeds together, fel/walker/contact_batch.py) against
WalkerPlant.step one seed at a time: the same states and contact records to 0.0, and a seed whose dynamics fail gets
step's FloatingPointError while the others keep their records."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fel.config import load_config
from fel.walker.experiment import WalkerExperiment

ROOT = Path(__file__).resolve().parents[1]
SEEDS = 5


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
    seeds = [0, 2, 3, 4]  # seed 1 has fallen: it is left alone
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


def test_a_failing_seed_gets_the_error_and_the_others_their_records(biped):
    q, v, tau = _states(biped, "left")
    tau[2, biped.pinned.hips["left"]] = np.nan
    q_many, v_many = q.copy(), v.copy()
    step = biped.plant.step_many(q_many, v_many, tau, list(range(SEEDS)), "left", 0.005, 1)
    assert list(step.failed) == [2] and "contact dynamics returned" in str(step.failed[2])
    assert step.seeds == [0, 1, 3, 4]
    for i, s in enumerate(step.seeds):
        q_one, v_one = q[s].copy(), v[s].copy()
        alone = biped.plant.step(q_one, v_one, tau[s], "left", 0.005, 1)
        assert np.array_equal(q_many[s], q_one) and np.array_equal(step.forces[i], alone.forces)
    assert np.array_equal(q_many[2], q[2])
