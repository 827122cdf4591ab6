"""Suggested gains that hold a plant heavier or lighter than its URDF (issue 30, item 2), on a light-distal-link arm of
the suite's own (tests/support/light_distal_arm.urdf: four 0.3 m links of 3.5, 2, 1 and 0.5 kg; the hand holds the
last link vertical and learns).

The gains ``fel check --suggest-gains`` printed before (kp = 90.6, 17.8, 6.41, 2.77; kd = 5.9, 0.919, 0.307, 0.162:
w = 19.2 rad/s, zeta = 0.7, accepted for a gain margin of 2 upward) held masses only x0.418 to x1.08: a plant 30 %
heavier is the loop of those gains divided by 1.3 on the model, a gravity mode unstable at every configuration
(spectral radius 1.013), and every seed diverged, with the model learning or without. The suggestion now keeps the
loop stable for masses x0.583 to x1.56 (x0.7 to x1.3 with a margin of 1.2); on a plant 30 % heavier with
``learning.model.learn`` its 3 seeds converge (measured: last10/first 0.0002-0.0005, plans 0.0062 rad off).
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from fel.check.gains import MASS_RANGE, required_masses
from fel.check.periodic import cycle_motion, cycle_plant
from fel.check.report import inspect
from fel.check.sampled_loop import operating_configurations, sampled_loop
from fel.cli import main
from fel.config.core import load_config
from fel.experiment.result import seed_status
from fel.runs.build import build_experiment
from fel.runs.runner import run_seeds

ARM = Path(__file__).resolve().parent / "support" / "light_distal_arm.yaml"
NAMES = ("shoulder", "elbow", "wrist", "hand")
BEFORE = dict(zip(NAMES, zip((90.6, 17.8, 6.41, 2.77), (5.9, 0.919, 0.307, 0.162))))  # the old suggestion
HEAVIER = 'plant.mass_scale={"*": 1.3}'


def _sets(gains: dict) -> list[str]:
    return [f"joints.{name}.{key}={value}" for name, (kp, kd) in gains.items()
            for key, value in (("kp", kp), ("kd", kd))]


def _suggested(capsys) -> tuple[dict, str]:
    main(["check", str(ARM), "--suggest-gains"])
    out = capsys.readouterr().out
    patch = yaml.safe_load(out[out.index("# fel check --suggest-gains"):])["joints"]
    return {name: (gains["kp"], gains["kd"]) for name, gains in patch.items()}, out


def _loops(overrides: list[str]):
    """The coupled frozen loop and the plant along the initial cycle, as fel check builds them."""
    config = load_config(ARM, overrides)
    experiment = build_experiment(config, check=False)
    weights = experiment.initial_weights(config.run.seed)
    law, robot = experiment.law, experiment.robot
    report = inspect(config, law, robot, experiment.primitive, *weights)
    plant = cycle_plant(law, robot, *cycle_motion(law, experiment.primitive, *weights, robot.nv), report.coupled.dt)
    return report.coupled, plant


def test_a_heavier_plant_is_the_loop_of_smaller_gains():
    """The check's premise, on this arm: every body's parameters times 1.3 (mass, first moment, inertia) give the
    frozen loop of the gains divided by 1.3 on the URDF's, to rounding."""
    experiment = build_experiment(load_config(ARM, _sets(BEFORE)), check=False)
    law, robot = experiment.law, experiment.robot
    labels, q = operating_configurations(law, experiment.primitive, *experiment.initial_weights(0), robot.nv)
    heavy = robot.copy()
    heavy.set_body_parameters(1.3 * heavy.body_parameters())
    model, plant = sampled_loop(law, robot, q, 0.01, labels), sampled_loop(law, heavy, q, 0.01, labels)
    np.testing.assert_allclose(plant.radii(), model.radii(law.kp / 1.3, law.kd / 1.3), rtol=1e-9, atol=0)


def test_the_suggested_gains_hold_the_masses_and_fel_check_says_so(capsys):
    gains, out = _suggested(capsys)
    assert "stay stable at the 17 checked configurations for masses x0.575 to x1.83 of the URDF's" in out
    assert "1.22 beyond x0.7 to x1.3, 1.2 asked" in out and "zeta = 0.7" in out
    coupled, plant = _loops(_sets(gains))
    kp, kd = coupled.law.kp, coupled.law.kd
    for scale in (*MASS_RANGE, *required_masses()):  # x0.7 and x1.3, and the margin's ends
        assert coupled.stable(kp / scale, kd / scale), scale
        assert plant.loop(kp / scale, kd / scale).stable, scale
    low, high = coupled.mass_range()
    assert low <= required_masses()[0] and high >= required_masses()[1]
    assert main(["check", str(ARM), *[a for s in _sets(gains) for a in ("--set", s)]]) == 0
    assert "mass margin: stable for masses x0.575 to x1.83 of the URDF's" in capsys.readouterr().out


def test_the_check_flags_gains_a_heavier_plant_makes_unstable(capsys):
    """The old suggestion: stable on the URDF's masses, unstable x1.3 by the same check (fel check prints LOW), and
    in simulation on a plant 30 % heavier (learning the plan only) seeds 1 and 2 diverge within 6 cycles."""
    coupled, _ = _loops(_sets(BEFORE))
    kp, kd = coupled.law.kp, coupled.law.kd
    assert coupled.stable(kp, kd) and not coupled.stable(kp / 1.3, kd / 1.3)
    low, high = coupled.mass_range()
    assert 1.0 < high < 1.3 and high == pytest.approx(1.08, rel=0, abs=0.01)
    assert main(["check", str(ARM), *[a for s in _sets(BEFORE) for a in ("--set", s)]]) == 0
    assert "LOW: it does not hold x0.7 to x1.3" in capsys.readouterr().out
    result = run_seeds(load_config(ARM, _sets(BEFORE) + [HEAVIER]), [1, 2], 6, 1)
    assert result.diverged.all()


def test_a_heavier_plant_learns_its_model_with_the_suggested_gains(capsys):
    """The acceptance: the suggested gains, a plant 30 % heavier, ``learning.model.learn``: 3 seeds x 40 cycles,
    every one "ok" (converged), last10/first at most 0.01 and the plan within 0.02 rad of its target (measured:
    0.0002-0.0005, 0.0062 rad; 2 s)."""
    gains, _ = _suggested(capsys)
    result = run_seeds(load_config(ARM, _sets(gains) + [HEAVIER, "learning.model.learn=true"]), [0, 1, 2], 40, 1)
    feedback = result.feedback_per_cycle
    assert seed_status(result)[0] == ["ok"] * 3
    assert np.all(feedback[:, -10:].mean(axis=1) / feedback[:, 0] <= 0.01)
    assert np.all(result.target_error <= 0.02), result.target_error
