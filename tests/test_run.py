"""End to end: a short `fel run`, determinism, and that learning reduces the stabilizing feedback."""

import json

import numpy as np
import pytest

from fel.cli import main
from fel.config.core import load_config
from fel.experiment import FixedBaseExperiment


def test_short_run_writes_a_complete_run_folder(root, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(root / "configs" / "arm.yaml"), "--seeds", "2", "--cycles", "4", "--out", str(out),
                 "--jobs", "1", "--no-progress"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "last10/first" in printed and "results in" in printed
    names = {p.name for p in out.iterdir()}
    assert {"config.yaml", "summary.json", "rollouts.npz", "fig3_forward_trajectory.png", "fig4_feedback.png"} <= names
    summary = json.loads((out / "summary.json").read_text())
    for key in ("feedback_per_cycle", "diverged", "seeds", "cycles", "period_s", "wall_s", "control_steps"):
        assert key in summary
    assert summary["seeds"] == [0, 1] and summary["cycles"] == 4 and summary["period_s"] == 1.0
    assert summary["control_steps"] == 2 * 4 * 100
    assert len(summary["feedback_per_cycle"]) == 2 and len(summary["feedback_per_cycle"][0]) == 4
    rollouts = np.load(out / "rollouts.npz")
    assert rollouts["q"].shape == (2, 2, 100, 2)  # seeds, saved cycles (first, last), steps, nq
    assert rollouts["cycles"].tolist() == [[0, 3], [0, 3]]
    assert np.allclose(rollouts["t"][0, 1, 0], 3.0, rtol=0, atol=1e-12)
    assert list(rollouts["joint_names"]) == ["shoulder", "elbow"]
    assert list(rollouts["primitive_names"]) == ["shoulder", "elbow"]
    assert np.array_equal(rollouts["q_d"], rollouts["q_desired"])  # the arm's primitives drive its joints
    # u_ff + u_fb is the torque that moved the plant: it must be finite and the saved feedback non-trivial
    assert np.isfinite(rollouts["u_ff"]).all() and np.abs(rollouts["u_fb"][:, 0, :, 1]).mean() > 0.5


def test_same_seed_same_summary(root, tmp_path):
    """Two runs of the same command give identical numbers; a seed's result does not depend on its batch."""
    summaries = []
    for name, seeds, jobs in (("a", "3", "1"), ("b", "3", "1"), ("c", "3", "2")):
        main(["run", str(root / "configs" / "arm.yaml"), "--seeds", seeds, "--cycles", "5", "--out",
              str(tmp_path / name), "--jobs", jobs, "--no-progress"])
        summaries.append(json.loads((tmp_path / name / "summary.json").read_text()))
    assert summaries[0]["feedback_per_cycle"] == summaries[1]["feedback_per_cycle"]
    assert np.allclose(summaries[0]["feedback_per_cycle"], summaries[2]["feedback_per_cycle"], rtol=1e-12, atol=0)


def test_learning_reduces_the_stabilizing_feedback(root):
    """60 cycles on the arm: the stabilizing feedback falls below 10 % of its first cycle for both seeds (a full run
    reaches < 1 %, see tests/test_reproduction.py), and the run does not diverge."""
    config = load_config(root / "configs" / "arm.yaml")
    result = FixedBaseExperiment(config).run([0, 1], 60)
    assert not result.diverged.any()
    first = result.feedback_per_cycle[:, 0]
    assert np.all(first > 1.0)
    assert np.all(result.feedback_per_cycle[:, -5:].mean(axis=1) < 0.1 * first)


def test_wrong_sign_of_the_update_makes_it_worse(root, monkeypatch):
    """The same run with the update's sign flipped must not reduce the feedback: the test above checks learning,
    not merely time passing."""
    from fel.learning.learner import FeedbackErrorLearner

    original = FeedbackErrorLearner.step_size
    monkeypatch.setattr(FeedbackErrorLearner, "step_size", lambda self, *args: -original(self, *args))
    result = FixedBaseExperiment(load_config(root / "configs" / "arm.yaml", ["learning.step.rule=normalized"])).run(
        [0], 15)
    feedback = result.feedback_per_cycle[0]
    assert result.diverged[0] or np.nanmean(feedback[-3:]) > feedback[0]


def test_bad_config_value_exits_2_and_writes_nothing(root, tmp_path, capsys):
    out = tmp_path / "never"
    code = main(["run", str(root / "configs" / "arm.yaml"), "--set", "joints.elbow.kp=-5", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "joints.elbow.kp" in err and "-5" in err
    assert not out.exists() and not any(tmp_path.iterdir())


@pytest.mark.parametrize("argv, fragment", [
    (["--set", "joints.elbow.rol=track"], "did you mean 'role'"),
    (["--set", "joints.elbow.target.frame=upper_lnk"], "upper_link"),
])
def test_unknown_names_get_suggestions(root, tmp_path, capsys, argv, fragment):
    code = main(["run", str(root / "configs" / "arm.yaml"), "--out", str(tmp_path / "x"), *argv])
    assert code == 2
    assert fragment in capsys.readouterr().err


def test_online_updates_learn_too(root):
    """learning.update: online (theta changes every control step, the primitive stepped one step at a time) also
    brings the stabilizing feedback below 10 % of its first cycle within 60 cycles."""
    config = load_config(root / "configs" / "arm.yaml", ["learning.update=online", "learning.step.rule=normalized"])
    result = FixedBaseExperiment(config).run([0], 60)
    assert not result.diverged.any()
    assert result.feedback_per_cycle[0, -5:].mean() < 0.1 * result.feedback_per_cycle[0, 0]


def test_period_is_estimated_from_a_csv_demonstration(root, tmp_path):
    """primitive.period: null -> the period comes from the demonstration by Fourier analysis (a 0.8 s rhythm sampled
    at 100 Hz with 0.01 rad noise), rounded to whole control steps; imitation then fits it."""
    rng = np.random.default_rng(0)
    t = np.arange(0, 4.0, 0.01)
    q = 1.5 + 0.4 * np.sin(2 * np.pi * t / 0.8) + 0.01 * rng.standard_normal(t.shape)
    csv = tmp_path / "demo.csv"
    np.savetxt(csv, np.column_stack([t, q]), delimiter=",", header="t,shoulder", comments="")
    config = load_config(root / "configs" / "arm.yaml", [
        "primitive.period=null", f"joints.shoulder.init={{imitate: {{csv: {{path: {csv}, column: shoulder}}}}}}"])
    experiment = FixedBaseExperiment(config)
    assert experiment.period == pytest.approx(0.8, rel=0, abs=1e-12)
    theta, g = experiment.initial_weights(0)
    state = experiment.primitive.settle(theta[None], g[None])
    cycle = experiment.primitive.cycle(theta[None], g[None], state)
    expected = 1.5 + 0.4 * np.sin(2 * np.pi * experiment.primitive.times / 0.8)
    assert np.abs(cycle.q[0, :, 0] - expected).max() < 0.005  # measured 0.0022: the noise is filtered, not imitated


def test_a_csv_demonstration_is_read_and_fitted_once_per_experiment(root, tmp_path, monkeypatch):
    """initial_weights fits a CSV demonstration once per experiment (it draws nothing from the seed's generator): every
    seed's weights equal those a fresh experiment gives that seed alone (0.0), and the file is read once."""
    import fel.primitive.demonstration as demonstration

    t = np.arange(0, 4.0, 0.01)
    csv = tmp_path / "demo.csv"
    np.savetxt(csv, np.column_stack([t, 1.5 + 0.4 * np.sin(2 * np.pi * t / 0.8)]), delimiter=",",
               header="t,shoulder", comments="")
    config = load_config(root / "configs" / "arm.yaml", [
        f"joints.shoulder.init={{imitate: {{csv: {{path: {csv}, column: shoulder}}}}}}"])
    reads = []
    original = demonstration.read_csv_columns
    monkeypatch.setattr(demonstration, "read_csv_columns", lambda *args: reads.append(args) or original(*args))
    experiment = FixedBaseExperiment(config)
    weights = [experiment.initial_weights(seed) for seed in range(3)]
    assert len(reads) == 1
    weights[0][0][0, 0] += 1.0  # the caller owns what it was given: the cached fit is not changed by it
    assert np.array_equal(experiment.initial_weights(0)[0], FixedBaseExperiment(config).initial_weights(0)[0])
    for seed in (1, 2):
        alone = FixedBaseExperiment(config).initial_weights(seed)
        assert np.array_equal(weights[seed][0], alone[0]) and np.array_equal(weights[seed][1], alone[1])


@pytest.mark.parametrize("name", ["arm", "arm_heavy", "ur5", "biped"])
def test_resolved_config_reads_back_to_the_same_experiment(root, tmp_path, name):
    """config.yaml of a run folder is a config: parsing the resolved dict gives the same resolved dict."""
    import yaml

    from fel.config.core import parse_config

    config = load_config(root / "configs" / f"{name}.yaml")
    resolved = config.to_dict()
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(resolved, sort_keys=False))
    again = load_config(path)
    assert again.to_dict() == resolved
    assert parse_config(resolved, "x", tmp_path).joints == config.joints
