"""A seed that does not learn is reported as such: each seed's ``status`` in summary.json, ``RunResult.status`` and the
run table is ``ok``, ``diverged``, ``drifting``, ``not learning`` or ``off target``
(fel.experiment.result.seed_status), and `fel run` exits with 1 for any seed not ``ok``. The statuses are checked on
constructed results, and end to end."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from fel.cli import main
from fel.experiment.result import JointRange, RunResult, SavedCycle, seed_status
from fel.runs.results import summarize

ROOT = Path(__file__).resolve().parent.parent
N = 8  # control steps per cycle of the constructed results
ELBOW = JointRange(dof=1, name="elbow", lower=-1.0, upper=1.0)


def result(feedback, diverged=None, q_d=None, target_error=None, learned=True) -> RunResult:
    """A constructed result: ``feedback`` (S, cycles) [N m]; ``q_d`` (S, N, 2) the forward trajectories of the saved
    last cycle (zeros by default)."""
    feedback = np.asarray(feedback, float)
    seeds, cycles = feedback.shape
    diverged = np.zeros(seeds, bool) if diverged is None else np.asarray(diverged)
    q_d = np.zeros((seeds, N, 2)) if q_d is None else np.asarray(q_d, float)
    zeros = np.zeros((seeds, N, 2))
    saved = {cycles - 1: SavedCycle(index=cycles - 1, t=np.arange(N) * 0.125, q=zeros, v=zeros, q_desired=zeros,
                                    v_desired=zeros, u_ff=zeros, u_fb=zeros, error=zeros, q_d=q_d)}
    return RunResult(seeds=list(range(seeds)), cycles=cycles, period=1.0, dt=0.125,
                     feedback_per_cycle=np.where(diverged[:, None], np.nan, feedback), diverged=diverged,
                     diverged_cycle=np.where(diverged, 0, -1),
                     divergence_reason=["NaN in the state at step 3" if d else "" for d in diverged],
                     target_error=np.zeros(seeds) if target_error is None else np.asarray(target_error, float),
                     theta_initial=np.zeros((seeds, 2, 4)),
                     theta_final=np.full((seeds, 2, 4), 0.1 if learned else 0.0),
                     step_sizes=np.zeros((seeds, cycles)), saved=saved,
                     primitive_names=("shoulder", "elbow"))


def test_a_learning_seed_is_ok():
    status, reason = seed_status(result([np.geomspace(1.0, 0.01, 30)]), (ELBOW,))
    assert status == ["ok"] and reason == [""]


def test_a_stopped_seed_is_diverged_with_its_reason():
    status, reason = seed_status(result(np.ones((2, 20)), diverged=[False, True]))
    assert status == ["ok", "diverged"] and reason[1] == "NaN in the state at step 3"


@pytest.mark.parametrize("last, expected", [(2.9, "ok"), (3.1, "not learning")])
def test_feedback_that_grew_threefold_is_not_learning(last, expected):
    """First cycle 1 N m; the last 10 cycles average ``last`` N m: more than 3 times the first is "not learning"."""
    feedback = np.concatenate([[1.0], np.full(9, 0.5), np.full(10, last)])
    status, reason = seed_status(result([feedback]))
    assert status == [expected]
    if expected == "not learning":
        assert "grew 3.1 times" in reason[0] and "3.1 N m over the last 10 cycles against 1 N m" in reason[0]


def test_a_short_run_compares_all_its_cycles():
    """Fewer than 10 cycles: the mean over all of them (here (1 + 4 + 7) / 3 = 4 > 3)."""
    assert seed_status(result([[1.0, 4.0, 7.0]]))[0] == ["not learning"]


def test_a_forward_trajectory_out_of_its_joints_range_is_drifting():
    """The learning elbow's q_d reaches 1.2 rad at step 5 of the saved cycle, outside [-1, 1]; the shoulder's, which
    does not learn (no range given), may go anywhere."""
    q_d = np.zeros((2, N, 2))
    q_d[0, 5, 1] = 1.2
    q_d[:, :, 0] = 7.0
    status, reason = seed_status(result(np.ones((2, 12)), q_d=q_d), (ELBOW,))
    assert status == ["drifting", "ok"]
    assert reason[0] == ("the forward trajectory of 'elbow' reached 1.2 at step 5 of cycle 11, outside its URDF range "
                         "[-1, 1]")


def test_a_joint_without_limits_never_drifts():
    """URDF exporters write lower == upper (0, 0) for no limits."""
    q_d = np.full((1, N, 2), 50.0)
    unlimited = JointRange(dof=1, name="elbow", lower=0.0, upper=0.0)
    assert seed_status(result(np.ones((1, 12)), q_d=q_d), (unlimited,))[0] == ["ok"]


def test_statuses_take_the_first_that_applies():
    """diverged, then drifting, then not learning."""
    q_d = np.zeros((3, N, 2))
    q_d[:2, 0, 1] = 5.0
    feedback = np.tile(np.concatenate([[1.0], np.full(11, 9.0)]), (3, 1))
    status, _ = seed_status(result(feedback, diverged=[True, False, False], q_d=q_d), (ELBOW,))
    assert status == ["diverged", "drifting", "not learning"]


def test_a_plan_off_its_target_is_not_ok():
    """Learned (feedback 1 -> 0.01), but the last forward trajectory ends 2.71 rad from its target (a turn away):
    "off target", with the distance; 0.1 rad exactly is still ok, NaN (nothing stabilized) too."""
    feedback = np.tile(np.geomspace(1.0, 0.01, 30), (3, 1))
    status, reason = seed_status(result(feedback, target_error=[2.71, 0.1, np.nan]))
    assert status == ["off target", "ok", "ok"]
    assert "ends 2.71 rad from its target" in reason[0] and "more than 0.1 rad" in reason[0]
    summary = summarize(result(feedback, target_error=[2.71, 0.1, np.nan]), 1.0)
    assert summary["status"] == status and summary["target_error_rad"][0] == pytest.approx(2.71)
    short = np.tile(np.geomspace(1.0, 0.5, 9), (1, 1))  # 9 cycles: the plan is still on its way, not judged
    assert seed_status(result(short, target_error=[2.71]))[0] == ["ok"]
    assert seed_status(result(feedback[:1], target_error=[2.71], learned=False))[0] == ["ok"]  # ILC: no plan learned


def test_run_result_reduction_is_the_summarys():
    feedback = np.array([[2.0] + [1.0] * 14 + [0.5] * 10, [1.0] * 25])
    run = result(feedback, diverged=[False, True])
    assert run.reduction[0] == pytest.approx(0.25) and np.isnan(run.reduction[1])
    assert summarize(run, 1.0)["reduction"] == [pytest.approx(0.25), None]


def test_run_result_status_is_the_summarys_and_uses_its_own_joint_ranges():
    q_d = np.zeros((2, N, 2))
    q_d[1, 0, 1] = -3.0
    run = result(np.ones((2, 12)), q_d=q_d)
    assert run.status == ["ok", "ok"]  # no ranges known: nothing can drift
    run.joint_ranges = (ELBOW,)
    assert run.status == ["ok", "drifting"] and "outside its URDF range" in run.status_reason[1]
    summary = summarize(run, 1.0)
    assert summary["status"] == run.status and summary["status_reason"] == run.status_reason
    joined = RunResult.concatenate([run, run])
    assert joined.status == ["ok", "drifting"] * 2


def test_summary_json_has_the_status_of_every_seed():
    q_d = np.zeros((2, N, 2))
    q_d[1, 0, 1] = -3.0
    summary = summarize(result(np.ones((2, 12)), q_d=q_d), 1.0, (ELBOW,))
    assert summary["status"] == ["ok", "drifting"] and summary["status_reason"][0] == ""
    assert json.loads(json.dumps(summary))["status"] == ["ok", "drifting"]


def test_a_drifting_run_exits_with_1_and_says_so(tmp_path, capsys):
    """The arm with the elbow's URDF range narrowed to [-1, 1] and its random forward trajectory around 1.2 rad: the
    real elbow (held vertical, within +-0.53 rad) stays in range, the forward trajectory does not. Every seed is
    "drifting": the table, summary.json, stderr and the exit code say so."""
    urdf = (ROOT / "robots" / "two_link_arm.urdf").read_text()
    elbow = '<limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>\n  </joint>\n  <joint name="tip_joint"'
    assert elbow in urdf
    (tmp_path / "robot.urdf").write_text(urdf.replace(elbow, elbow.replace('lower="-6.2832" upper="6.2832"',
                                                                           'lower="-1" upper="1"')))
    data = yaml.safe_load((ROOT / "configs" / "arm.yaml").read_text())
    data["robot"]["urdf"] = "robot.urdf"
    data["joints"]["elbow"]["init"] = {"random": {"std": 0.3, "baseline": 1.2}}
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "run"
    code = main(["run", str(config), "--out", str(out), "--seeds", "2", "--cycles", "3", "--jobs", "1", "--no-progress",
                 "--no-viewer-html"])
    captured = capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert code == 1
    assert summary["status"] == ["drifting", "drifting"] and summary["diverged"] == [False, False]
    assert all("forward trajectory of 'elbow'" in r and "URDF range [-1, 1]" in r for r in summary["status_reason"])
    assert "error: seeds [0, 1] are drifting (see status_reason in" in captured.err
    rows = [line for line in captured.out.splitlines() if line.strip().startswith(("0 ", "1 "))]
    assert len(rows) == 2 and all(row.endswith("drifting") for row in rows)
    assert "seed 0 drifting: the forward trajectory of 'elbow'" in captured.out
    import fel

    assert fel.run(str(config), seeds=2, cycles=3).status == summary["status"]  # the API says what the run folder says
