"""Bad input is refused before anything is simulated or written: exit code 2, one `error:` message naming the file,
the key and the fix, no traceback, no output folder. Seeds that diverge anyway stop with their reason and cycle.

Each case derives a config (and, where needed, a URDF) from configs/arm.yaml in a temporary folder.
"""

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

import fel.experiment.fixed_base
from fel.check.sampled_loop import (
    estimate_loops,
    nominal_configuration,
    sampled_pd_transition,
    spectral_radius,
    stable_kd_range,
)
from fel.cli import main
from fel.config.core import load_config
from fel.experiment import FixedBaseExperiment

ROOT = Path(__file__).resolve().parent.parent
ARM = ROOT / "configs" / "arm.yaml"
ARM_URDF = ROOT / "robots" / "two_link_arm.urdf"
ELBOW_LIMIT = ('<limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>\n  </joint>\n'
               '  <joint name="tip_joint"')  # the elbow's limit: the last one before the fixed tip joint


def arm_config(tmp_path: Path, edit=None, urdf: str | None = None) -> Path:
    """configs/arm.yaml written to ``tmp_path``, changed by ``edit(data)``, optionally with its own URDF text."""
    data = yaml.safe_load(ARM.read_text())
    data["robot"]["urdf"] = str(ARM_URDF)
    if urdf is not None:
        (tmp_path / "robot.urdf").write_text(urdf)
        data["robot"]["urdf"] = "robot.urdf"
    if edit is not None:
        edit(data)
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def arm_urdf(old: str, new: str) -> str:
    text = ARM_URDF.read_text()
    assert old in text
    return text.replace(old, new, 1)


def refused(config: Path, tmp_path: Path, capsys, *overrides: str) -> str:
    """Run `fel run` and `fel check` on a bad config: both exit 2 and write nothing; the run with one clean message,
    which the check's messages (every problem it finds) include."""
    runs = tmp_path / "runs"
    sets = [arg for item in overrides for arg in ("--set", item)]
    code = main(["run", str(config), "--out", str(runs / "out"), "--seeds", "1", "--cycles", "3", "--jobs", "1",
                 "--no-progress", *sets])
    captured = capsys.readouterr()
    assert code == 2
    assert not runs.exists(), "a refused run must not create its output folder (or its parent)"
    assert captured.err.startswith("error: ") and "Traceback" not in captured.err
    assert captured.out == ""
    assert main(["check", str(config), *sets]) == 2
    check = capsys.readouterr().err
    assert captured.err in check and "Traceback" not in check
    return captured.err


def test_missing_config_file(tmp_path, capsys):
    message = refused(tmp_path / "nope.yaml", tmp_path, capsys)
    assert "nope.yaml" in message and "not found" in message


def test_yaml_syntax_error_gives_the_line(tmp_path, capsys):
    path = tmp_path / "config.yaml"
    path.write_text("name: arm\nrobot:\n  urdf: robot.urdf\n primitive: {period: 1.0\n")
    message = refused(path, tmp_path, capsys)
    assert "config.yaml" in message and "YAML syntax error" in message and re.search(r"line \d+", message)


def test_unknown_key_suggests_the_close_one(tmp_path, capsys):
    def edit(data):
        data["primitive"]["n_basi"] = data["primitive"].pop("n_basis")

    message = refused(arm_config(tmp_path, edit), tmp_path, capsys)
    assert "primitive.n_basi" in message and "did you mean 'n_basis'" in message


@pytest.mark.parametrize("override, key", [
    ("joints.elbow.kp=fast", "joints.elbow.kp"),
    ("run.cycles=2.5", "run.cycles"),
    ("joints.elbow.learn=maybe", "joints.elbow.learn"),
    ("control.feedforward=middle", "control.feedforward"),
])
def test_wrong_type(tmp_path, capsys, override, key):
    message = refused(ARM, tmp_path, capsys, override)
    assert "arm.yaml" in message and key in message and override.split("=")[1] in message


@pytest.mark.parametrize("override, key, says", [
    ("joints.elbow.kp=-50", "joints.elbow.kp", "must be > 0"),
    ("joints.shoulder.kd=-1", "joints.shoulder.kd", "must be >= 0"),
    ("primitive.period=0", "primitive.period", "must be > 0"),
    ("primitive.n_basis=1", "primitive.n_basis", "must be >= 2"),
    ("control.rate_hz=0", "control.rate_hz", "must be > 0"),
])
def test_impossible_value(tmp_path, capsys, override, key, says):
    message = refused(ARM, tmp_path, capsys, override)
    assert key in message and says in message


def test_joint_not_in_the_urdf_lists_the_valid_ones(tmp_path, capsys):
    def edit(data):
        data["joints"]["elbo"] = data["joints"].pop("elbow")

    message = refused(arm_config(tmp_path, edit), tmp_path, capsys)
    assert "joints.elbo" in message and "did you mean 'elbow'" in message and "valid joints: shoulder, elbow" in message


def test_actuated_joint_without_a_role(tmp_path, capsys):
    def edit(data):
        del data["joints"]["shoulder"]

    message = refused(arm_config(tmp_path, edit), tmp_path, capsys)
    assert "config.yaml: joints:" in message and "shoulder" in message and "no role" in message


def test_role_on_a_fixed_joint(tmp_path, capsys):
    def edit(data):
        data["joints"]["tip_joint"] = {"role": "stabilize", "target": {"angle": 0.0}, "kp": 1.0, "kd": 0.1,
                                       "init": {"constant": {"baseline": 0.0}}}

    message = refused(arm_config(tmp_path, edit), tmp_path, capsys)
    assert "joints.tip_joint" in message and "fixed joint" in message and "shoulder, elbow" in message


def test_role_on_an_unactuated_joint(tmp_path, capsys):
    urdf = arm_urdf(ELBOW_LIMIT, ELBOW_LIMIT.replace('effort="500"', 'effort="0"'))
    message = refused(arm_config(tmp_path, urdf=urdf), tmp_path, capsys)
    assert "joints.elbow" in message and "unactuated" in message and "effort" in message


@pytest.mark.parametrize("old, new, reason", [
    ('<parent link="base"/>', '<parent link="bse"/>', "parent link [bse] of joint [shoulder] not found"),
    ('<limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>', "",
     "Joint [shoulder] is of type REVOLUTE but it does not specify limits"),
    ('<joint name="shoulder" type="revolute">', '<joint name="shoulder" type="hinge">',
     "Joint [shoulder] has no known type [hinge]"),
    ('<mass value="1.0"/>', '<mass value="one"/>', "mass 'one', not a number"),
    ("</robot>", "", "XML error"),
])
def test_malformed_urdf_says_why(tmp_path, capsys, old, new, reason):
    message = refused(arm_config(tmp_path, urdf=arm_urdf(old, new)), tmp_path, capsys)
    assert "robot.urdf" in message and "malformed URDF" in message and reason in message


def test_massless_movable_link_is_refused(tmp_path, capsys):
    """Both links without mass or inertia: no joint moves anything, M is singular (ABA would return NaN)."""
    urdf = re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', ARM_URDF.read_text())
    urdf = re.sub(r'(i[xyz]{2})="[^"]*"', r'\1="0"', urdf)
    message = refused(arm_config(tmp_path, urdf=urdf), tmp_path, capsys)
    assert "mass matrix is singular" in message and "shoulder" in message


def test_unknown_example_robot_data_name_lists_close_ones(tmp_path, capsys):
    message = refused(ARM, tmp_path, capsys, "robot.urdf=example-robot-data:ur5_robo")
    assert "robot.urdf" in message and "ur5_robo" in message and "did you mean 'ur5_robot'" in message


def test_missing_urdf_file(tmp_path, capsys):
    message = refused(ARM, tmp_path, capsys, "robot.urdf=../robots/nothing.urdf")
    assert "robot.urdf" in message and "nothing.urdf" in message and "not found" in message


def test_unstable_gain_names_the_gain_and_a_bound(tmp_path, capsys):
    """The issue's prototype: at 100 Hz, Kd = 40 on the upper link diverged (Kd = 10 worked). The coupled bound at the
    nominal configuration is 19.95 (the single-joint estimate, 21.21, is quoted beside it); tests/test_coupled_check.py
    checks that bound against the simulation."""
    message = refused(ARM, tmp_path, capsys, "joints.elbow.kd=40")
    assert "joints.elbow.kd: kd = 40 is too high" in message and "lower joints.elbow.kd below 19.9" in message
    assert "0.25 < kd < 21.21" in message and "raise control.rate_hz above 19" in message


def test_proportional_gains_without_damping_are_refused(tmp_path, capsys):
    """No kd anywhere: under a zero-order hold nothing damps the loop (the elbow alone at kd = 0 borrows the
    shoulder's damping and passes: tests/test_coupled_check.py)."""
    message = refused(ARM, tmp_path, capsys, "joints.elbow.kd=0", "joints.shoulder.kd=0")
    assert "joints.elbow.kd: kd = 0 is too low" in message and "raise joints.elbow.kd above" in message


def test_feedback_of_the_wrong_sign_is_refused(tmp_path, capsys):
    message = refused(ARM, tmp_path, capsys, "joints.elbow.target.axis=[0,1,0]", "joints.elbow.target.angle=-pi/2")
    assert "joints.elbow.target" in message and "away from the target" in message


# ---------------------------------------------------------------------------------------------------------- estimates


def test_sampled_loop_stability_matches_the_closed_form():
    """Eigenvalues of the exact sampled double integrator against Jury's test: stable iff kp dt/2 < kd < 2 m/dt."""
    rng = np.random.default_rng(1)
    for _ in range(2000):
        kp, m, dt = 10 ** rng.uniform(-1, 3), 10 ** rng.uniform(-3, 1), 10 ** rng.uniform(-4, -1)
        low, high = stable_kd_range(kp, m, dt)
        kd = rng.uniform(0, 1.5 * high)
        if min(abs(kd - low), abs(kd - high)) < 1e-6 * high:
            continue
        stable = spectral_radius(sampled_pd_transition(kp, kd, m, dt)) < 1
        assert stable == (low < kd < high), (kp, kd, m, dt)


def test_effective_inertias_of_the_arm_match_the_closed_form():
    """Uniform 1 kg, 1 m rods at q = (pi/2, 0): M = [[8/3, 5/6], [5/6, 1/3]] kg m^2. The shoulder sees
    1 / (M^-1)_11 = 7/12; the elbow, which holds the world angle q1 + q2, 1 / ((M^-1)_12 + (M^-1)_22) = 7/66."""
    experiment = FixedBaseExperiment(load_config(ARM))
    _, baselines = experiment.initial_weights(0)
    q = nominal_configuration(experiment.law, baselines, 2)
    assert np.allclose(q, [np.pi / 2, 0.0], rtol=0, atol=1e-12)
    loops = estimate_loops(experiment.law, experiment.robot.mass_matrix(q), experiment.dt)
    assert [loop.name for loop in loops] == ["shoulder", "elbow"]
    assert loops[0].inertia == pytest.approx(7 / 12, rel=1e-9, abs=0)
    assert loops[1].inertia == pytest.approx(7 / 66, rel=1e-9, abs=0)


def test_the_gain_check_agrees_with_the_simulation(monkeypatch):
    """Simulated without the check, the arm's elbow loop is calm at kd = 15 (accepted) and shakes at kd = 25 (refused,
    bound 21.2): its stabilizing feedback is some 20 times larger from the first cycle on."""
    monkeypatch.setattr(fel.experiment.fixed_base, "check_gains_periodic",
                        lambda *args: (SimpleNamespace(loops=[]), None))
    feedback = {}
    for kd in (15, 25):
        result = FixedBaseExperiment(load_config(ARM, [f"joints.elbow.kd={kd}"])).run([0, 1], 2)
        feedback[kd] = result.feedback_per_cycle[:, 0]
    assert np.all(feedback[15] < 10.0)
    assert np.all(feedback[25] > 20 * feedback[15])


# ---------------------------------------------------------------------------------------------------------- runtime


def diverged_run(config: Path, tmp_path: Path, capsys) -> dict:
    out = tmp_path / "run"
    code = main(["run", str(config), "--out", str(out), "--seeds", "2", "--cycles", "3", "--jobs", "1",
                 "--no-progress"])
    assert code == 1
    assert "diverged" in capsys.readouterr().err
    return json.loads((out / "summary.json").read_text())


def test_torque_far_beyond_the_effort_limit_stops_the_seed(tmp_path, capsys):
    urdf = arm_urdf(ELBOW_LIMIT, ELBOW_LIMIT.replace('effort="500"', 'effort="0.2"'))
    summary = diverged_run(arm_config(tmp_path, urdf=urdf), tmp_path, capsys)
    assert summary["diverged"] == [True, True] and summary["diverged_cycle"] == [0, 0]
    for reason in summary["divergence_reason"]:
        assert "'elbow'" in reason and "effort limit 0.2" in reason


def test_joint_far_past_its_limit_stops_the_seed(tmp_path, capsys):
    urdf = arm_urdf(ELBOW_LIMIT, ELBOW_LIMIT.replace('lower="-6.2832" upper="6.2832"', 'lower="-0.05" upper="0.05"'))
    summary = diverged_run(arm_config(tmp_path, urdf=urdf), tmp_path, capsys)
    assert summary["diverged"] == [True, True] and summary["diverged_cycle"] == [0, 0]
    for reason in summary["divergence_reason"]:
        assert "'elbow'" in reason and "URDF limits [-0.05, 0.05]" in reason
    assert all(f is None for row in summary["feedback_per_cycle"] for f in row[1:])


def test_a_nan_stops_only_its_own_seed():
    experiment = FixedBaseExperiment(load_config(ARM))
    n = experiment.steps_per_cycle
    q_log = np.tile([np.pi / 2, 0.0], (3, n, 1))
    q_log[1, 7, 1] = np.nan
    torque = np.zeros((3, n, 2))
    bad = experiment.divergence.diverged(q_log, q_log[:, -1], np.zeros((3, 2)), torque)
    assert bad.tolist() == [False, True, False]
    assert "NaN" in experiment.divergence.reason(q_log[1], torque[1])


def test_check_prints_each_loops_stable_gain_range(capsys):
    """`fel check` reports the sampled loop of every role: the arm's elbow alone, 2 m / dt = 21.21 N m s/rad; with the
    shoulder's feedback and along the motion, 19.95 (kd margin 2.0 at kd = 10); and the loop of all roles."""
    from fel.cli import main as cli_main

    assert cli_main(["check", str(ROOT / "configs" / "arm.yaml")]) == 0
    out = capsys.readouterr().out
    elbow = next(line for line in out.splitlines() if line.strip().startswith("elbow"))
    assert "(0.25, 21.21)" in elbow and "(0, 19.95)" in elbow and elbow.split()[-1] == "1.99"
    together = next(line for line in out.splitlines() if line.startswith("all roles together"))
    assert "spectral radius 0.975" in together and "gain margin 1.88" in together and "LOW" not in together
