"""A converged seed rests (``learning.step.rest_below``, fel.learning.gauss_newton): no linearization and no step
while the model it rested with predicts less than the floor to gain; it wakes when that changes (a payload)."""

import logging
from dataclasses import dataclass

import numpy as np
import pytest

from fel.config.core import StepConfig, load_config
from fel.errors import ConfigError
from fel.experiment import FixedBaseExperiment
from fel.learning.gauss_newton import GaussNewtonLearner
from fel.learning.learner import CycleOutcome, FeedbackErrorLearner


@dataclass
class Model:
    sensitivity: np.ndarray
    steady_error: np.ndarray


def linear_problem(n_seeds=2, n_steps=20, n_basis=4):
    """e(theta) = e0 + G theta exactly for one learning DoF; ``calls`` records which seeds each linearization got."""
    rng = np.random.default_rng(0)
    g = rng.standard_normal((n_seeds, n_steps, 2, 1, n_basis))
    e0 = rng.standard_normal((n_seeds, n_steps, 2))
    calls = []

    def outcome(theta, offset=0.0):
        error = e0 + offset + np.einsum("snrlb,slb->snr", g, theta[:, 1:2])

        def closed_loop(seeds=None):
            calls.append(None if seeds is None else list(seeds))
            pick = slice(None) if seeds is None else seeds
            return Model(g[pick], error[pick])

        return CycleOutcome(feedback=np.abs(error).sum(axis=2).mean(axis=1), error=error, jacobian=lambda: None,
                            closed_loop=closed_loop, dq_dtheta=rng.standard_normal((n_steps, n_basis)))

    return outcome, np.zeros((n_seeds, 2, n_basis)), calls


def learner(rest_below, n_seeds=2, cycles=12):
    step = StepConfig(rule="gauss_newton", damping=1e-8, max_change=None, rest_below=rest_below)
    return GaussNewtonLearner(FeedbackErrorLearner(step, np.array([1]), np.eye(2)), 0, n_seeds, cycles)


def run_cycles(rule, outcome, theta, cycles, offset_from=None, offset=0.0):
    active = np.ones(theta.shape[0], bool)
    for cycle in cycles:
        rule.start_cycle(cycle)
        shift = offset if offset_from is not None and cycle >= offset_from else 0.0
        rule.finish_cycle(theta, outcome(theta, shift), active)


def test_a_solved_seed_rests_and_is_not_linearized_again():
    """The exactly linear problem is solved by the first step; the next cycle's model predicts no gain, so the seed
    rests: from then on no linearization asks for it and its weights stay bit for bit."""
    outcome, theta, calls = linear_problem()
    rule = learner(1e-3)
    run_cycles(rule, outcome, theta, range(2))
    assert rule.resting.all()
    rested = theta.copy()
    calls.clear()
    run_cycles(rule, outcome, theta, range(2, 6))
    assert calls == [] and np.array_equal(theta, rested)
    assert rule.linearized[:, :2].all() and not rule.linearized[:, 2:6].any()
    assert np.all(rule.step_sizes[:, 1:6] == 0.0)
    assert rule.summary_per_seed() == {"linearized_cycles": [2, 2]}


def test_a_resting_seed_wakes_when_its_error_changes_and_learns_again():
    """From cycle 5 on, seed 1's error gains an offset (a payload): its rest model predicts a gain, so it wakes, is
    linearized alone (batch position 1), and the next step solves the new problem; seed 0 keeps resting, its weights
    untouched bit for bit."""
    outcome, theta, calls = linear_problem()
    rule = learner(1e-3)
    offset = np.zeros((2, 1, 1))
    offset[1] = 0.5
    run_cycles(rule, outcome, theta, range(5))
    calls.clear()
    resting_weights = theta[0].copy()
    run_cycles(rule, outcome, theta, range(5, 8), offset_from=5, offset=offset)
    assert calls[0] == [1]
    assert rule.resting[0] and np.array_equal(theta[0], resting_weights)
    rows = np.random.default_rng(0)
    g = rows.standard_normal((2, 20, 2, 1, 4))
    e0 = rows.standard_normal((2, 20, 2)) + offset
    best = np.linalg.lstsq(g[1].reshape(-1, 4), -e0[1].reshape(-1), rcond=None)[0]
    assert np.allclose(theta[1, 1], best, rtol=0, atol=1e-6)


def test_a_resting_seed_judges_its_error_without_the_start_up_transient():
    """The measured error of a cycle holds the start-up transient ``-T (x_N - x_0)``, which its steady error has taken
    out. A resting seed's rest model carries ``T``: a cycle whose measured error is the solved problem's plus a large
    transient keeps it resting (the cycle is not linearized); the same cycle judged on its raw error (the correction
    dropped) would wake it."""
    rng = np.random.default_rng(3)
    n_steps, n_basis = 20, 4
    g = rng.standard_normal((1, n_steps, 2, 1, n_basis))
    e0 = rng.standard_normal((1, n_steps, 2))
    transient_map = rng.standard_normal((1, n_steps, 2, 4))

    @dataclass
    class TransientModel(Model):
        transient_map: np.ndarray

    def outcome(theta, drift):
        steady = e0 + np.einsum("snrlb,slb->snr", g, theta[:, 1:2])
        measured = steady - np.einsum("snji,si->snj", transient_map, drift)
        return CycleOutcome(feedback=np.abs(measured).sum(axis=2).mean(axis=1), error=measured, jacobian=lambda: None,
                            closed_loop=lambda seeds=None: TransientModel(g, steady, transient_map),
                            dq_dtheta=np.ones((n_steps, n_basis)), state_drift=drift)

    def rests_after(drift):
        """Whether the seed, resting after cycle 1, stays at rest through cycle 2 (that cycle not linearized)."""
        rule, theta = learner(1e-3, n_seeds=1), np.zeros((1, 2, n_basis))
        for cycle, d in enumerate([np.zeros((1, 4)), np.zeros((1, 4)), drift]):
            rule.start_cycle(cycle)
            rule.finish_cycle(theta, outcome(theta, d), np.ones(1, bool))
        assert rule.resting[0] and rule.linearized[0, :2].all()  # a woken seed has nothing to gain and rests again
        return not rule.linearized[0, 2]

    drift = np.full((1, 4), 0.7)
    assert rests_after(np.zeros((1, 4)))
    assert rests_after(drift)  # the transient is taken out: nothing to gain
    plain = GaussNewtonLearner._rest_error  # noqa: SLF001 - replaces the rest rule's error on purpose
    try:
        GaussNewtonLearner._rest_error = lambda self, o, r: np.where(r[:, None], o.error.reshape(len(r), -1), 0.0)  # noqa: SLF001 - replaces the rest rule's error on purpose
        assert not rests_after(drift)  # judged on the raw error, the seed would wake
    finally:
        GaussNewtonLearner._rest_error = plain  # noqa: SLF001 - replaces the rest rule's error on purpose


def test_without_the_key_every_cycle_is_linearized():
    outcome, theta, calls = linear_problem()
    rule = learner(None)
    run_cycles(rule, outcome, theta, range(6))
    assert calls == [None] * 6 and rule.summary_per_seed() == {}


def test_the_arm_rests_at_its_floor_and_wakes_for_a_payload(root):
    """configs/arm.yaml, 3 seeds x 50 cycles, a 0.3 kg payload on the upper link from cycle 30 that the controller is
    not told about. With ``rest_below: 0.001`` the seeds rest after converging (at most 20 of the first 30 cycles
    linearized), wake at the payload, and end no more than 0.1 % above the feedback of the run that never rests;
    before the first rest the runs are bit-identical."""
    payload = "plant.changes=[{cycle: 30, payload: {frame: upper_link, mass: 0.3, com: [0.5, 0, 0]}}]"
    runs = {}
    for rest in ("null", "0.001"):
        config = load_config(root / "configs" / "arm.yaml", [payload, f"learning.step.rest_below={rest}"])
        runs[rest] = FixedBaseExperiment(config).run([0, 1, 2], 50)
    never, rests = runs["null"].feedback_per_cycle, runs["0.001"].feedback_per_cycle
    linearized = np.array(runs["0.001"].extras.summary_per_seed["linearized_cycles"])
    assert "linearized_cycles" not in runs["null"].extras.summary_per_seed
    steps = runs["0.001"].step_sizes
    first_rest = int(np.argmax(steps[:, 1:] == 0.0, axis=1).min()) + 1
    assert 5 < first_rest < 20
    assert np.array_equal(never[:, :first_rest + 1], rests[:, :first_rest + 1])
    assert np.all(steps[:, 20:30] == 0.0)  # resting before the payload
    assert np.all(steps[:, 31] > 0.0)  # awake the cycle after it
    assert np.all(linearized < 50 - 10)
    assert np.all(rests[:, -1] < never[:, -1] * (1 + 1e-3))  # measured: 0.14 % below it
    assert np.all(rests[:, 31] > 100 * rests[:, 29])  # the payload was felt


@pytest.mark.parametrize("value", ["1.0", "0", "-0.1"])
def test_rest_needs_a_fraction_below_one(root, value):
    with pytest.raises(ConfigError, match="learning.step.rest_below"):
        load_config(root / "configs" / "arm.yaml", [f"learning.step.rest_below={value}"])


@pytest.mark.parametrize("override, warned", [("learning.update=online", True), ("learning.step.rule=normalized", True),
                                              ("learning.step.rest_below=null", False)])
def test_rest_with_another_rule_is_warned_about(root, caplog, override, warned):
    """configs/arm.yaml rests; switching its rule from the command line keeps the key, which then does nothing."""
    with caplog.at_level(logging.WARNING, logger="fel"):
        load_config(root / "configs" / "arm.yaml", [override])
    messages = [r.getMessage() for r in caplog.records if "rest_below does nothing" in r.getMessage()]
    assert bool(messages) == warned
