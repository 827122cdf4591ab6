"""The walker's cycle model (fel/walker/cycle_model.py): the pinned walker's linearization against finite differences
of its forward dynamics, the switch map against the impact's constraint, the cycle's ``G = de/dtheta`` against finite
differences of the closed loop itself, and the per-cycle second-order rule on configs/biped.yaml."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fel.config.core import load_config
from fel.errors import ConfigError
from fel.learning.gauss_newton import GaussNewtonLearner
from fel.walker.contact import LWA, PLANE
from fel.walker.cycle_model import batched_derivatives, switch_jacobian, switch_state
from fel.walker.experiment import WalkerExperiment
from fel.walker.pinned_batch import PinnedBatch
from tests.support.walker_reference import pinned_derivatives, pinned_torque

# the random start unramped, as the cycle model was checked on (configs/biped.yaml ramps it in, on mu = 0.8)
PER_CYCLE = ["learning.update=per_cycle", "walker.start_ramp=0", "learning.skip_cycles=1",
             "walker.contact.friction=2.0"]


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def biped():
    return WalkerExperiment(load_config(ROOT / "configs" / "biped.yaml", PER_CYCLE))


def forward(pinned, th, th_dot, u, stance):
    """``a = M^-1 (u - h)`` from ``f`` alone (its columns at unit accelerations): an independent route to a."""
    bias = pinned_torque(pinned, th, th_dot, np.zeros(3), stance)
    mass = np.stack([pinned_torque(pinned, th, th_dot, e, stance) - bias for e in np.eye(3)], axis=1)
    return np.linalg.solve(mass, u - bias)


@pytest.mark.parametrize("stance", ["left", "right"])
def test_the_pinned_linearization_matches_finite_differences(biped, stance):
    """da/dth, da/dth_dot and da/du against central differences (step 1e-5) of the forward dynamics: within 1e-7 of
    their largest entry (measured 3e-10)."""
    pinned = biped.pinned
    rng = np.random.default_rng(1)
    th, th_dot, u = rng.uniform(-0.3, 0.3, 3) + [0, 0, 0.5], rng.uniform(-1, 1, 3), rng.uniform(-50, 50, 3)
    analytic = [x[0] for x in batched_derivatives(PinnedBatch(pinned, 1), th[None], th_dot[None], u[None], stance)]
    h = 1e-5
    numeric = [np.stack([(forward(pinned, *(x + h * e if i == n else x for n, x in enumerate((th, th_dot, u))),
                                  stance)
                          - forward(pinned, *(x - h * e if i == n else x for n, x in enumerate((th, th_dot, u))),
                                    stance)) / (2 * h) for e in np.eye(3)], axis=1) for i in range(3)]
    for a, n in zip(analytic, numeric):
        assert np.abs(a - n).max() < 1e-7 * np.abs(n).max()


def test_the_switch_relabels_the_angles_and_stops_the_landing_foot(biped):
    """The plastic impact: the angles swap roles (stance <-> swing, torso kept), the landing foot is at rest after it
    (its velocity below 1e-12 m/s), and D's angle block is that permutation."""
    pinned, plant = biped.pinned, biped.model_plant
    x = np.array([0.12, -0.17, 0.52, 0.7, -1.1, 0.4])
    after = switch_state(pinned, plant, x, "left")
    assert np.allclose(after[:3], x[[1, 0, 2]], rtol=0, atol=1e-12)
    q = pinned.configuration(after[:3], "right", np.zeros(2))
    v = pinned.velocity_map(q, "right")[0] @ after[3:]  # the velocity whose angle rates are those after the switch
    landing = pinned.foot_ids["right"]
    velocity = pin.computeFrameJacobian(pinned.model, pinned.data, q, landing, LWA)[PLANE, :] @ v
    assert np.abs(velocity).max() < 1e-12
    jump = switch_jacobian(pinned, plant, x, "left")
    assert np.allclose(jump[:3, :3], np.eye(3)[[1, 0, 2]], rtol=0, atol=1e-9)
    assert np.allclose(jump[:3, 3:], 0, rtol=0, atol=1e-9)
    # the impact is linear in the velocity: its rate block maps the rates before it onto those after it
    assert np.allclose(jump[3:, 3:] @ x[3:], after[3:], rtol=0, atol=1e-8)


def test_the_cycle_sensitivity_matches_finite_differences_of_the_closed_loop(biped, monkeypatch):
    """``G[:, :, j]`` of the cycle's model against central differences (1e-3 per weight) of the steady error of the
    closed loop run for 6 cycles without learning, the plant being the model, for weights 0 and 11: within 2e-3 of
    its largest entry (measured 3.7e-4 to 4.9e-4 for weights 0, 5, 11)."""
    cycles, nb = 6, biped.params.n_basis
    captured = []
    finish = GaussNewtonLearner.finish_cycle

    def capture(self, theta, outcome, active):
        if self.cycle == cycles - 1:
            model = outcome.closed_loop()
            captured.append((model.sensitivity[0].copy(), model.steady_error[0].copy()))
        return finish(self, theta, outcome, active)

    monkeypatch.setattr(GaussNewtonLearner, "finish_cycle", capture)
    original = biped.initial_weights

    def run(shift):
        monkeypatch.setattr(biped, "initial_weights", lambda seed: (original(seed)[0] + shift, original(seed)[1]))
        captured.clear()
        biped.run([0], cycles)
        return captured[0]

    learning_off = load_config(biped.config.source, PER_CYCLE + ["learning.skip_cycles=50"])
    monkeypatch.setattr(biped, "config", learning_off)
    sensitivity, _ = run(0.0)
    eps = 1e-3
    for j in (0, 11):
        shift = np.zeros((3, nb))
        shift[2, j] = eps
        (_, plus), (_, minus) = run(shift), run(-shift)
        numeric = (plus - minus) / (2 * eps)
        assert np.abs(numeric - sensitivity[:, :, j]).max() < 2e-3 * np.abs(sensitivity[:, :, j]).max()


def test_the_declared_ankle_biped_learns_per_cycle(biped, monkeypatch):
    """configs/biped.yaml with the per-cycle second-order rule, 3 seeds x 12 cycles: each below 1 % of its first two
    cycles' feedback by cycle 10 (measured 1.0e-3 to 2.8e-3 at the 8th), none falls or slips, and the torso's forward
    trajectory ends within 0.02 rad of pi/6. On the way, the cycle model of seeds (2, 0) alone is that of the whole
    batch at those positions, bit for bit (a resting seed's neighbours are linearized alone)."""
    finish, compared = GaussNewtonLearner.finish_cycle, []

    def compare(self, theta, outcome, active):
        if self.cycle == 3:
            whole, part = outcome.closed_loop(), outcome.closed_loop(np.array([2, 0]))
            for name in ("sensitivity", "steady_error", "transient_map"):
                assert np.array_equal(getattr(whole, name)[[2, 0]], getattr(part, name))
            compared.append(True)
        return finish(self, theta, outcome, active)

    monkeypatch.setattr(GaussNewtonLearner, "finish_cycle", compare)
    result = biped.run([0, 1, 2], 12)
    assert compared
    feedback = result.feedback_per_cycle
    ratio = feedback / feedback[:, :2].mean(axis=1, keepdims=True)
    assert not result.diverged.any()
    assert np.all(ratio[:, 9] < 0.01)
    assert np.all(result.target_error < 0.02)


def test_the_cycle_model_is_refused_where_it_does_not_hold(root):
    """The hip-only walker (LQR stabilizer, B_theta T != I) is not what the cycle model describes."""
    with pytest.raises(ConfigError, match="learning.update"):
        WalkerExperiment(load_config(root / "configs" / "biped_hip_only.yaml",
                                     ["learning.update=per_cycle", "walker.stabilizer.identify_slope=false"]))


@pytest.mark.parametrize("stance", ["left", "right"])
def test_batched_derivatives_equal_one_state_at_a_time(biped, stance):
    """batched_derivatives (the cycle's linearization of every seed's step k in single calls) equals
    pinned_derivatives state by state, to 0.0."""
    pinned = biped.pinned
    rng = np.random.default_rng(21)
    th, th_dot, u = rng.uniform(-0.3, 0.3, (4, 3)), rng.normal(0.0, 1.0, (4, 3)), rng.normal(0.0, 50.0, (4, 3))
    got = batched_derivatives(PinnedBatch(pinned, 4), th, th_dot, u, stance)
    for b in range(4):
        for value, want in zip(got, pinned_derivatives(pinned, th[b], th_dot[b], u[b], stance)):
            assert np.array_equal(value[b], want)
