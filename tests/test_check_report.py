"""`fel check` reports every problem at once and prints its table even when it refuses; `--suggest-gains` prints a
YAML patch of kp, kd per role, sized from the sampled loop, that passes the check and keeps the loop stable for masses
x0.7 to x1.3 of the URDF's with a margin of 1.2 (x0.583 to x1.56)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from fel.check.gains import MARGIN, required_masses, suggest_gains
from fel.check.report import inspect
from fel.cli import main
from fel.config.core import load_config
from fel.runs.build import build_experiment

ROOT = Path(__file__).resolve().parent.parent
THREE_LINK = ROOT / "configs" / "three_link_arm.yaml"
UNSTABLE = ["joints.shoulder.kd=400", "joints.elbow.kd=100", "joints.wrist.kd=10"]  # each above 2 m_j / dt


def _sets(items):
    return [arg for item in items for arg in ("--set", item)]


def test_three_unstable_joints_are_refused_once_naming_all_three(capsys):
    assert main(["check", str(THREE_LINK), *_sets(UNSTABLE)]) == 2
    captured = capsys.readouterr()
    for joint, kd in (("shoulder", 400), ("elbow", 100), ("wrist", 10)):
        assert f"joints.{joint}.kd: kd = {kd} is too high for the joint's own sampled loop" in captured.err
    assert captured.err.count("lower kp and kd together") == 3
    assert "the sampled closed loop of the PD roles is unstable" in captured.err  # the coupled verdict too
    assert "REFUSED (4 problems" in captured.out and "UNSTABLE" in captured.out
    assert all(f"  {j} " in captured.out for j in ("shoulder", "elbow", "wrist"))  # the table's rows


def test_every_role_problem_is_reported(tmp_path, capsys):
    """Two joints without a role (the shoulder and the elbow) and the table of the one left."""
    data = yaml.safe_load(THREE_LINK.read_text())
    data["robot"]["urdf"] = str(ROOT / "robots" / "three_link_arm.urdf")
    del data["joints"]["shoulder"], data["joints"]["elbow"]
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["check", str(path)]) == 2
    captured = capsys.readouterr()
    assert "joints shoulder, elbow have no role" in captured.err and "  wrist " in captured.out


def _patch(text: str) -> list[str]:
    """The --set form of the printed patch, read from its YAML (the `joints:` block)."""
    body = text[text.index("# fel check --suggest-gains"):]
    patch = yaml.safe_load(body)
    return [f"joints.{name}.{k}={v}" for name, gains in patch["joints"].items() for k, v in gains.items()]


def test_suggested_gains_pass_the_check_and_hold_the_masses(capsys):
    assert main(["check", str(THREE_LINK), *_sets(UNSTABLE), "--suggest-gains"]) == 2
    out = capsys.readouterr().out
    patch = _patch(out)
    assert len(patch) == 6 and out.count("kp = m (w^2") == 3  # one line of reasoning per joint
    assert "stay stable at the 17 checked configurations for masses x0.391 to x2.62 of the URDF's" in out
    assert main(["check", str(THREE_LINK), *_sets(UNSTABLE + patch)]) == 0
    checked = capsys.readouterr()
    assert "WARNING" not in checked.err
    assert "mass margin: stable for masses x0.391 to x2.62 of the URDF's" in checked.out  # fel check states it
    # independently of the suggestion's own search: the check's gain margin (its bisection) reaches the lightest
    # masses asked, and the patched gains divided by the heaviest (a plant that much heavier) are still stable
    config = load_config(THREE_LINK, UNSTABLE + patch)
    experiment = build_experiment(config)
    assert experiment.gain_report.gain_margin >= MARGIN
    coupled = experiment.gain_report.coupled
    low, high = required_masses()
    assert coupled.stable(coupled.law.kp / low, coupled.law.kd / low)
    assert coupled.stable(coupled.law.kp / high, coupled.law.kd / high)


def test_light_joints_get_kp_and_kd_lowered_together():
    """The wrist (0.016 kg m^2) at kp = 20, kd = 10: the suggestion lowers both, in the ratio the bandwidth gives
    (kp / kd = (w^2 + gravity) / (2 zeta w))."""
    config = load_config(THREE_LINK, UNSTABLE)
    experiment = build_experiment(config, check=False)
    report = inspect(config, experiment.law, experiment.robot, experiment.primitive,
                     *experiment.initial_weights(config.run.seed))
    suggestion = suggest_gains(report.coupled, report.loops)
    wrist = experiment.law.names.index("wrist")
    assert suggestion.found and suggestion.kp[wrist] < 20 and suggestion.kd[wrist] < 10
    m, w, zeta = report.loops[wrist].inertia, suggestion.bandwidth, suggestion.damping
    assert suggestion.kd[wrist] == pytest.approx(2 * zeta * m * w, rel=5e-3, abs=0)  # rounded to 3 digits
    assert np.all(suggestion.kd < 2 * np.array([lp.inertia for lp in report.loops]) / report.coupled.dt / MARGIN)


@pytest.mark.slow
def test_the_suggested_patch_learns(capsys):
    """The acceptance: with the patch for the three unstable joints, 20 seeds learn, every one below 1 % of its first
    cycle's feedback within 20 cycles, none diverged, every plan within 0.02 rad of its target (measured: 8 cycles
    at worst, 0.0082 rad)."""
    from fel.runs.runner import run_seeds

    main(["check", str(THREE_LINK), *_sets(UNSTABLE), "--suggest-gains"])
    patch = _patch(capsys.readouterr().out)
    result = run_seeds(load_config(THREE_LINK, UNSTABLE + patch), list(range(20)), 20, 2)
    feedback = result.feedback_per_cycle
    below = feedback / feedback[:, :1] < 0.01
    assert not result.diverged.any() and below.any(axis=1).all() and below.argmax(axis=1).max() + 1 <= 20
    assert np.all(result.target_error <= 0.02), result.target_error.max()


@pytest.mark.slow
def test_the_light_end_link_arm_lands_on_its_targets():
    """configs/three_link_arm.yaml --set joints.elbow.kd=10 --set joints.wrist.kd=2 (frozen-unstable windows, the
    periodic test passes it): 20 of 20 seeds end with their plans within 0.02 rad of their targets."""
    from fel.runs.runner import run_seeds

    result = run_seeds(load_config(THREE_LINK, ["joints.elbow.kd=10", "joints.wrist.kd=2"]), list(range(20)), 40, 2)
    assert not result.diverged.any() and np.all(result.target_error <= 0.02), result.target_error.max()


def test_meshes_that_will_not_resolve_are_warned_about(tmp_path, capsys):
    """The UR5's URDF copied out of example-robot-data: its package:// meshes no longer resolve. fel check says so
    (before the run, not as a missing viewer.html after it); with the package's own name, nothing is said."""
    from fel.model.library import lookup

    data = yaml.safe_load((ROOT / "configs" / "ur5.yaml").read_text())
    (tmp_path / "ur5.urdf").write_text(lookup("ur5_robot").read_text())
    data["robot"]["urdf"] = "ur5.urdf"
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["check", str(path)]) == 0
    err = capsys.readouterr().err
    assert "the visual meshes of ur5.urdf do not load with robot.package_dirs []" in err and "package://" in err
    assert main(["check", str(ROOT / "configs" / "ur5.yaml")]) == 0
    assert "visual meshes" not in capsys.readouterr().err
