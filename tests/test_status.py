"""A seed is reported as what it is: each seed's ``status`` in summary.json, ``RunResult.status`` and the run table is
one of ``fel.experiment.result.STATUSES``: ``ok`` (converged: last10/first at most 0.01 and the plan within 0.02 rad of
its target), ``still learning``, ``stalled``, ``off target``, ``not learning``, ``drifting``, ``diverged``, ``fell``,
``slipped``, ``lifted off`` (fel.experiment.result.seed_status); `fel run` exits with 1 for any seed that is neither
``ok`` nor ``still learning``. The statuses are checked on constructed results, and end to end."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from fel.cli import main
from fel.experiment.result import STATUSES, Extras, JointRange, RunResult, SavedCycle, seed_status, status_label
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


CONVERGING = np.geomspace(1.0, 1e-3, 30)  # the last 10 cycles' mean is 0.23 % of the first cycle's


def test_a_converged_seed_is_ok():
    status, reason = seed_status(result([CONVERGING]), (ELBOW,))
    assert status == ["ok"] and reason == [""]


def test_ok_means_at_most_one_percent_of_the_first_cycle():
    """The last 10 cycles at 1 % of the first cycle's feedback is ok; at 1.2 % it is not (still learning: too few
    cycles to tell a stall)."""
    at = [np.concatenate([[1.0], np.full(9, 0.5), np.full(10, last)]) for last in (0.01, 0.012)]
    status, reason = seed_status(result(at[:1] + at[1:]))
    assert status == ["ok", "still learning"]
    assert "feedback is 1.2 % of the first cycle's (ok needs at most 1 %)" in reason[1]


def test_a_seed_whose_feedback_still_falls_is_still_learning_and_one_that_does_not_is_stalled():
    """40 cycles: falling 10 % per cycle, at last10/first 2.7 %, it reaches 1 % in about 10 more cycles, within as many
    again as the run has (still learning); 5 % per cycle from 0.4 needs about 70 (stalled); alternating around 0.42
    it does not fall at all (stalled, with its percentage in the table)."""
    falling = 0.9 ** np.arange(40.0)
    slow = np.concatenate([[1.0], 0.4 * 0.95 ** (np.arange(39) - 29)])
    flat = np.concatenate([[1.0], np.tile([0.4, 0.44], 19), [0.4]])
    run = result([falling, slow, flat])
    assert run.status == ["still learning", "stalled", "stalled"]
    assert "fell 65.1 % from the 10 before: at that rate about 10 more cycles reach it" in run.status_reason[0]
    assert "fell 40.1 % from the 10 before: at that rate it needs more than the 40 cycles" in run.status_reason[1]
    assert "it did not fall over the last 10 cycles" in run.status_reason[2]
    summary = summarize(run, 1.0)
    assert summary["status"] == run.status
    assert status_label("stalled", summary["reduction"][2], None) == "stalled at 42 % of its first cycle"
    short = result([np.concatenate([[1.0], np.full(18, 0.42)])])  # 19 cycles: a stall is not judged yet
    assert short.status == ["still learning"] and "judged from 20" in short.status_reason[0]


def test_a_stopped_seed_is_diverged_with_its_reason():
    status, reason = seed_status(result(np.tile(CONVERGING[:20], (2, 1)), diverged=[False, True]))
    assert status == ["still learning", "diverged"] and reason[1] == "NaN in the state at step 3"


def test_a_walkers_stopped_seeds_are_fell_slipped_or_lifted_off():
    """The walker records how a seed stopped (summary entries ``fell``, ``contact_failure``): the status says it,
    the table adds the cycle."""
    run = result(np.ones((4, 12)), diverged=[True, True, True, True])
    run.extras = Extras(summary_per_seed={"fell": [True, False, False, False],
                                          "contact_failure": [None, "slipped", "lifted off", None]})
    assert run.status == ["fell", "slipped", "lifted off", "diverged"]
    assert status_label("fell", None, 0) == "fell in cycle 0"
    assert set(run.status) < set(STATUSES)


@pytest.mark.parametrize("last, expected", [(2.9, "stalled"), (3.1, "not learning")])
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
    status, reason = seed_status(result(np.tile(CONVERGING[:12], (2, 1)), q_d=q_d), (ELBOW,))
    assert status == ["drifting", "still learning"]
    assert reason[0] == ("the forward trajectory of 'elbow' reached 1.2 at step 5 of cycle 11, outside its URDF range "
                         "[-1, 1]")


def test_a_joint_without_limits_never_drifts():
    """URDF exporters write lower == upper (0, 0) for no limits."""
    q_d = np.full((1, N, 2), 50.0)
    unlimited = JointRange(dof=1, name="elbow", lower=0.0, upper=0.0)
    assert seed_status(result([CONVERGING], q_d=q_d), (unlimited,))[0] == ["ok"]


def test_statuses_take_the_first_that_applies():
    """diverged, then drifting, then not learning."""
    q_d = np.zeros((3, N, 2))
    q_d[:2, 0, 1] = 5.0
    feedback = np.tile(np.concatenate([[1.0], np.full(11, 9.0)]), (3, 1))
    status, _ = seed_status(result(feedback, diverged=[True, False, False], q_d=q_d), (ELBOW,))
    assert status == ["diverged", "drifting", "not learning"]


def test_a_plan_off_its_target_is_not_ok():
    """Converged feedback, but the last forward trajectory ends 2.71 rad from its target (a turn away): "off target",
    with the distance; 0.05 rad too (more than 0.02 rad once the feedback has converged); 0.02 rad exactly is ok, NaN
    (nothing stabilized) too."""
    feedback = np.tile(CONVERGING, (4, 1))
    status, reason = seed_status(result(feedback, target_error=[2.71, 0.05, 0.02, np.nan]))
    assert status == ["off target", "off target", "ok", "ok"]
    assert "ends 2.71 rad from its target" in reason[0] and "more than 0.1 rad" in reason[0]
    assert "more than 0.02 rad counts as off target, once the feedback has converged" in reason[1]
    summary = summarize(result(feedback, target_error=[2.71, 0.05, 0.02, np.nan]), 1.0)
    assert summary["status"] == status and summary["target_error_rad"][0] == pytest.approx(2.71, rel=0, abs=1e-12)
    short = np.tile(np.geomspace(1.0, 0.001, 9), (1, 1))  # 9 cycles: the plan is still on its way, not judged
    assert seed_status(result(short, target_error=[2.71]))[0] == ["still learning"]
    assert seed_status(result(feedback[:1], target_error=[2.71], learned=False))[0] == ["ok"]  # ILC: no plan learned
    growing = np.tile(np.geomspace(1.0, 0.5, 30), (1, 1))  # 0.1 rad is off target at any feedback
    assert seed_status(result(growing, target_error=[0.11]))[0] == ["off target"]


def test_run_result_reduction_is_the_summarys():
    feedback = np.array([[2.0] + [1.0] * 14 + [0.5] * 10, [1.0] * 25])
    run = result(feedback, diverged=[False, True])
    assert run.reduction[0] == pytest.approx(0.25, rel=1e-12, abs=0) and np.isnan(run.reduction[1])
    assert summarize(run, 1.0)["reduction"] == [pytest.approx(0.25, rel=1e-12, abs=0), None]


def test_run_result_status_is_the_summarys_and_uses_its_own_joint_ranges():
    q_d = np.zeros((2, N, 2))
    q_d[1, 0, 1] = -3.0
    run = result(np.tile(CONVERGING, (2, 1)), q_d=q_d)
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
    summary = summarize(result(np.tile(CONVERGING, (2, 1)), q_d=q_d), 1.0, (ELBOW,))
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


def test_a_short_run_still_learning_exits_0_with_a_note(tmp_path, capsys):
    """3 cycles of the arm: the mean over all of them includes the first, so no seed can be ok (converged) yet; every
    seed is "still learning", which exits 0 with a note (more cycles are all it needs)."""
    out = tmp_path / "run"
    code = main(["run", str(ROOT / "configs" / "arm.yaml"), "--out", str(out), "--seeds", "2", "--cycles", "3",
                 "--jobs", "1", "--no-progress", "--no-viewer-html"])
    captured = capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["status"] == ["still learning"] * 2
    assert all("too few cycles to tell whether it stalls" in r for r in summary["status_reason"])
    assert "note: seeds [0, 1] are still learning (see status_reason in" in captured.err
    assert "error:" not in captured.err
    rows = [line for line in captured.out.splitlines() if line.strip().startswith(("0 ", "1 "))]
    assert len(rows) == 2 and all(row.endswith("still learning") for row in rows)


def test_a_start_ramp_measures_against_the_largest_of_its_cycles_in_status_summary_and_table():
    """A walker with walker.start_ramp brings the start's error in over its first cycles: the status, summary.json's
    reduction and RunResult.reduction all measure the last 10 cycles against the largest of those cycles (here 0.1 N m
    against 35 N m: converged), not against the small first cycle (0.1 against 1.6 would be 6 %)."""
    ramp = np.concatenate([[1.6, 15.0, 35.0, 25.0, 14.0, 5.0, 1.0, 0.2], np.full(22, 0.1)])
    ramped = result([ramp])
    ramped.extras.summary_shared["walker"] = {"start_ramp_cycles": 8}
    assert ramped.reference_cycles == 8
    summary = summarize(ramped, 0.0, (ELBOW,))
    assert summary["status"] == ["ok"]
    assert summary["reduction"][0] == pytest.approx(0.1 / 35.0, rel=1e-12, abs=0)
    assert ramped.reduction[0] == pytest.approx(0.1 / 35.0, rel=1e-12, abs=0)
    plain = result([ramp])  # the same feedback without a ramp: against the first cycle, 6 %, not ok
    assert plain.reference_cycles == 1 and seed_status(plain, (ELBOW,))[0] != ["ok"]
    assert summarize(plain, 0.0, (ELBOW,))["reduction"][0] == pytest.approx(0.1 / 1.6, rel=1e-12, abs=0)
