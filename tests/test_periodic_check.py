"""The periodic stability test (fel.check.periodic): the sampled closed loop linearized over the whole initial cycle.
Checked against the frozen loop of fel.check.sampled_loop on a
motion at rest (RNEA derivatives there, ABA derivatives here),
against finite differences of the nonlinear plant (fel's RK4 engine) along a moving stretch, and against simulation:
what it passes runs, what it refuses diverges."""

from pathlib import Path

import numpy as np
import pytest

from fel.check.periodic import closed_loop_transitions, cycle_motion, periodic_loop
from fel.cli import main
from fel.config.core import load_config
from fel.experiment import FixedBaseExperiment
from fel.plant.pinocchio_plant import PinocchioEngine

ROOT = Path(__file__).resolve().parent.parent
ARM = ROOT / "configs" / "arm.yaml"
THREE_LINK = ROOT / "configs" / "three_link_arm.yaml"
LIGHT_END = ["joints.elbow.kd=10", "joints.wrist.kd=2"]  # frozen-unstable where the elbow straightens


def unchecked(path: Path, overrides: list[str]) -> FixedBaseExperiment:
    return FixedBaseExperiment(load_config(path, overrides), check=False)


def motion(experiment: FixedBaseExperiment):
    theta, g = experiment.initial_weights(experiment.config.run.seed)
    return cycle_motion(experiment.law, experiment.primitive, theta, g, experiment.robot.nv)


def test_at_rest_the_monodromy_is_the_frozen_loop_to_the_power_n():
    """The arm's shoulder held still (amplitude 0): every A_k is the frozen loop at the nominal configuration, so the
    monodromy's radius is the frozen radius to the N-th power (1e-6 relative)."""
    experiment = unchecked(ARM, ["joints.shoulder.init.imitate.sine.amplitude=0"])
    q, v, a = motion(experiment)
    assert np.abs(v).max() < 1e-9 and np.abs(a).max() < 1e-6
    periodic = periodic_loop(experiment.law, experiment.robot, q, v, a, experiment.dt)
    from fel.check.sampled_loop import sampled_loop

    frozen = sampled_loop(experiment.law, experiment.robot, q[:1], experiment.dt, ("rest",)).radii()[0]
    assert periodic.radius == pytest.approx(frozen ** periodic.steps, rel=1e-6, abs=0)
    assert periodic.per_step == pytest.approx(frozen, rel=1e-8, abs=0)


def test_the_transitions_match_finite_differences_of_the_plant():
    """Along 20 steps of the three-link arm's moving cycle, where its frozen loop is unstable: the product
    A_19 ... A_0, linearized along a simulated nominal run (RK4, the PD law about the cycle's motion), against
    central differences of the same nonlinear simulation started from perturbed states (5 % of the matrix's norm;
    measured 2.4 %: the model holds each step's Jacobian over the step, inside a window that grows 100-fold)."""
    experiment = unchecked(THREE_LINK, LIGHT_END)
    law, robot, dt = experiment.law, experiment.robot, experiment.dt
    q, v, a = motion(experiment)
    tau = robot.inverse_dynamics_batch(q[None], v[None], a[None])[0]
    steps, nv, start, eps = 20, robot.nv, 50, 1e-6
    gain_q, gain_v = law.gains()
    copies = 1 + 4 * nv
    engine = PinocchioEngine(robot.model, copies)
    x = np.tile(np.concatenate([q[start], v[start]]), (copies, 1))
    for i in range(2 * nv):
        x[1 + 2 * i, i] += eps
        x[2 + 2 * i, i] -= eps
    qs, vs = x[:, :nv].copy(), x[:, nv:].copy()
    nominal_q, nominal_v, nominal_tau = [], [], []
    for k in range(start, start + steps):
        torque = tau[k] + (-(qs - q[k]) @ gain_q.T - (vs - v[k]) @ gain_v.T) @ law.actuation.T
        nominal_q.append(qs[0].copy())
        nominal_v.append(vs[0].copy())
        nominal_tau.append(torque[0].copy())
        engine.step(qs, vs, torque, dt, 8)
    transitions = closed_loop_transitions(law, robot, np.array(nominal_q), np.array(nominal_v),
                                          np.array(nominal_tau), dt)
    product = np.eye(2 * nv)
    for k in range(steps):
        product = transitions[k] @ product
    end = np.hstack([qs, vs])
    differences = np.stack([(end[1 + 2 * i] - end[2 + 2 * i]) / (2 * eps) for i in range(2 * nv)], axis=1)
    assert np.abs(differences - product).max() < 0.05 * np.abs(product).max()


def test_the_light_end_link_runs_where_only_frozen_windows_are_unstable(capsys, caplog):
    """The three-link arm with the elbow's kd = 10 and the wrist's kd = 2: the frozen loop is unstable for 0.23 s of
    the cycle (radius up to 1.14), the periodic loop is stable: fel check passes with a warning and keeps the frozen
    numbers in its table; simulated, no seed diverges."""
    assert main(["check", str(THREE_LINK), *[a for s in LIGHT_END for a in ("--set", s)]]) == 0
    out = capsys.readouterr().out
    assert "all roles together, frozen: spectral radius 1.14" in out and "over the whole initial cycle" in out
    assert ": stable" in out
    assert any("the frozen sampled loop is unstable" in r.getMessage() for r in caplog.records)
    result = FixedBaseExperiment(load_config(THREE_LINK, LIGHT_END)).run(list(range(4)), 3)
    assert not result.diverged.any()


def test_a_periodically_unstable_loop_is_refused_and_diverges(capsys):
    """The wrist's kd = 3.5: the monodromy's radius is far above 1 (refused); simulated, its first cycle's feedback
    is more than 50 times the kd = 2 arm's (measured 99-261 against 0.5-0.8 N m), or it diverges."""
    sets = ["joints.elbow.kd=10", "joints.wrist.kd=3.5"]
    assert main(["check", str(THREE_LINK), *[a for s in sets for a in ("--set", s)]]) == 2
    assert "the periodic loop over the initial cycle is unstable" in capsys.readouterr().err
    calm = unchecked(THREE_LINK, LIGHT_END).run(list(range(4)), 1).feedback_per_cycle[:, 0]
    shaken = unchecked(THREE_LINK, sets).run(list(range(4)), 1)
    assert np.all(shaken.diverged | (shaken.feedback_per_cycle[:, 0] > 50 * calm))
