"""The hip-only walker identifies the ground's slope and re-plans for it (fel/walker/replan.py), and keeps its
feedback inside the friction cone it assumes (fel/walker/cone.py).

Independent references: the plant's own slope (``WalkerPlant.set_slope``, whose contact forces tests/test_ground.py
checks against Newton's law), which the controller is never given; the contact solver's force at the scaled torque.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from fel.cli import main
from fel.config.core import load_config
from fel.runs.build import build_experiment
from fel.walker.cone import feedback_scale
from fel.walker.lqr import HIP_TORQUE_MAP

ROOT = Path(__file__).resolve().parent.parent
HIP_ONLY = ROOT / "configs" / "biped_hip_only.yaml"
IDENTIFY = "walker.stabilizer.identify_slope=true"
LIMIT = "walker.stabilizer.friction_limit=0.7"
NEITHER = ["walker.stabilizer.identify_slope=false", "walker.stabilizer.friction_limit=null"]  # the config has both


@pytest.fixture(scope="module")
def identifying():
    """The hip-only walker with identification that never re-plans (tolerance 1 rad): the estimate alone."""
    return build_experiment(load_config(HIP_ONLY, ["walker.stabilizer.identify_slope={tolerance: 1.0}"]))


@pytest.mark.parametrize("slope", [0.0, 0.03, -0.05])
def test_the_slope_is_identified_from_the_measured_motion(identifying, slope):
    """40 control steps from the orbit with its nominal hip torques, on a plant standing on ``slope``: the estimate
    from the torques and the measured angles is the plant's slope within 2e-5 + 0.05 s^2 rad. The 2e-5: the mean
    acceleration over a step (1.0e-5 measured on flat ground). The 0.05 s^2: the estimate is linear about the plan's
    slope (0 here) and leaves out gravity's (1 - cos s) part (measured -0.05010 for -0.05); a re-plan linearizes
    again about its own slope, and whole runs end within 1e-5."""
    experiment, planner = identifying, identifying.planner
    orbit, plant, pinned = experiment.orbit, experiment.plant, experiment.pinned
    planner.start(1)
    state = pinned.state(orbit.th[0], orbit.th_dot[0], np.zeros(3), "left", np.zeros(2))
    q, v = state.q.copy(), state.v.copy()
    try:
        plant.set_slope(slope)
        for k in range(planner.identification.window_steps):
            stance = orbit.stance[k]
            hips = experiment.lqr.cycle.nominal_input[k]
            tau = np.zeros(pinned.nv)
            tau[[pinned.hips[stance], pinned.hips[pinned.other(stance)]]] = hips
            angle_map = pinned.angle_map(stance)
            start = (angle_map @ q, angle_map @ v)
            plant.step(q, v, tau, stance, experiment.dt, 1)
            planner.observe(0, start, (angle_map @ q, angle_map @ v), HIP_TORQUE_MAP @ hips, stance, np.zeros(2),
                            (k + 1) * experiment.dt)
    finally:
        plant.set_slope(0.0)
    assert planner.estimate[0] == pytest.approx(slope, rel=0, abs=2e-5 + 0.05 * slope**2)
    assert planner.history == [[]]  # the tolerance of 1 rad: no re-plan


def test_observe_many_measures_as_observe_and_records_in_the_order_of_the_seeds(identifying, monkeypatch):
    """Seeds on two plans (of_seed = [A, B, A, A]): observe_many batches each plan's seeds, gives each seed the
    products observe gives it (0.0), and records them seed by seed in order (a re-plan builds from the calling seed's
    plan, so the order matters)."""
    import dataclasses

    experiment, planner = identifying, identifying.planner
    orbit, pinned = experiment.orbit, experiment.pinned
    rng = np.random.default_rng(17)
    n = 4
    start = (orbit.th[3] + rng.normal(0.0, 0.01, (n, 3)), orbit.th_dot[3] + rng.normal(0.0, 0.1, (n, 3)))
    end = (start[0] + 0.005 * start[1], start[1] + rng.normal(0.0, 0.05, (n, 3)))
    torque, foot = rng.normal(0.0, 30.0, (n, 3)), rng.normal(0.0, 0.2, (n, 2))
    other = dataclasses.replace(planner.initial)
    recorded: list[tuple[int, np.ndarray, np.ndarray]] = []
    monkeypatch.setattr(planner, "_record", lambda s, plan, c, r, time: recorded.append((s, c, r)))
    planner.start(n)
    planner.of_seed = [planner.initial, other, planner.initial, planner.initial]
    planner.observe_many(list(range(n)), start, end, torque, orbit.stance[3], foot, 0.1)
    assert [s for s, _, _ in recorded] == list(range(n))
    for s, c, r in recorded:
        want = planner._measure(planner.of_seed[s], (start[0][s], start[1][s]), (end[0][s], end[1][s]), torque[s],  # noqa: SLF001 - the planner's own measurement, compared with its batch
                                orbit.stance[3], foot[s])
        assert np.array_equal(c, want[0]) and np.array_equal(r, want[1])
    assert pinned is planner.initial.pinned


def test_without_a_change_the_walker_is_that_of_no_identification(identifying):
    """Identification on flat ground re-plans nothing, the friction limit of 0.7 scales nothing (the walker needs at
    most 0.124), and the feedback is bit-identical to the walker without either."""
    plain = build_experiment(load_config(HIP_ONLY, NEITHER)).run([0, 1], 2)
    watched = build_experiment(load_config(HIP_ONLY, [IDENTIFY, LIMIT])).run([0, 1], 2)
    np.testing.assert_array_equal(plain.feedback_per_cycle, watched.feedback_per_cycle)
    assert watched.extras.summary_per_seed["slope_replans"] == [[], []]
    assert watched.extras.summary_per_seed["feedback_scaled_steps"] == [0, 0]
    assert max(abs(x) for x in watched.extras.summary_per_seed["identified_slope_end_rad"]) < 1e-4


@pytest.mark.parametrize("mu", [0.7, 0.3])
def test_the_feedback_scale_puts_the_predicted_force_on_the_cone(identifying, mu):
    """From an orbit state, the nominal hip torques plus a large feedback: the scale ``a`` makes the contact solver's
    force at ``tau_ff + a (tau - tau_ff)`` lie on ``|f_t| = mu f_n`` (to 1e-9 relative: the force is affine in the
    torque), a slightly larger scale leaves the cone, and a torque already inside is not scaled."""
    experiment = identifying
    pinned, contact = experiment.pinned, experiment.model_plant.contacts["left"]
    state = pinned.state(experiment.orbit.th[10], experiment.orbit.th_dot[10], np.zeros(3), "left", np.zeros(2))
    tau_ff = np.zeros(pinned.nv)
    tau_ff[[pinned.hips["left"], pinned.hips["right"]]] = experiment.lqr.cycle.nominal_input[10]
    assert feedback_scale(contact, state.q, state.v, tau_ff, tau_ff, mu) == 1.0
    found = False
    for push in ([400.0, 0.0], [-400.0, 0.0], [0.0, 400.0], [0.0, -400.0]):
        tau = tau_ff.copy()
        tau[[pinned.hips["left"], pinned.hips["right"]]] += push
        scale = feedback_scale(contact, state.q, state.v, tau_ff, tau, mu)
        if scale == 1.0:
            f_t, f_n = contact.dynamics(state.q, state.v, tau).force
            assert abs(f_t) <= mu * f_n
            continue
        found = True
        f_t, f_n = contact.dynamics(state.q, state.v, tau_ff + scale * (tau - tau_ff)).force
        assert abs(f_t) == pytest.approx(mu * f_n, rel=1e-9, abs=0)
        f_t, f_n = contact.dynamics(state.q, state.v, tau_ff + (scale + 1e-3) * (tau - tau_ff)).force
        assert abs(f_t) > mu * f_n
    assert found  # at least one of the feedbacks leaves the cone, so the scaling was exercised


@pytest.mark.slow
@pytest.mark.parametrize("slope", [-0.03, 0.03])
def test_the_walker_replans_for_a_slope_change_and_its_feedback_comes_back(tmp_path, slope):
    """A change of slope at 10 s that the controller is not told: it re-plans once to the slope within the
    tolerance (3e-4 rad), no slip or lift-off, and 15 s later the feedback is below its level before the change."""
    out = tmp_path / "run"
    code = main(["run", str(HIP_ONLY), "--out", str(out), "--seeds", "1", "--cycles", "25", "--jobs", "1",
                 "--no-viewer-html", "--set", f"walker.changes=[{{time: 10, slope: {slope}}}]", "--set", IDENTIFY])
    summary = json.loads((out / "summary.json").read_text())
    feedback = np.array(summary["feedback_per_cycle"][0])
    assert summary["contact_failure"] == [None] and summary["fell"] == [False], summary["fall_reason"]
    (time, planned), = summary["slope_replans"][0]
    assert 10.0 < time < 10.5 and planned == pytest.approx(slope, rel=0, abs=3e-4)
    assert summary["identified_slope_end_rad"][0] == pytest.approx(slope, rel=0, abs=1e-4)
    assert feedback[-1] < feedback[9] and code in (0, 1)


@pytest.mark.slow
def test_uphill_by_005_is_walked_with_the_feedback_in_the_cone(tmp_path):
    """+0.05 rad at 10 s, the config as shipped: with identification alone every seed slips at the first switch after
    the re-plan (friction ratio 0.98, docs/biped.md); with the feedback held in a cone of 0.7 the walk goes on, and
    the ground needs at most 0.71 (the floor has 0.8; the cone is the controller's prediction, on the flat ground's
    model until the re-plan and on the identified slope after it: measured 0.69999)."""
    result = build_experiment(load_config(HIP_ONLY, ["walker.changes=[{time: 10, slope: 0.05}]"])).run([0], 14)
    summary = result.extras.summary_per_seed
    assert summary["contact_failure"] == [None] and not result.diverged.any(), result.divergence_reason
    assert summary["feedback_scaled_steps"][0] > 0 and summary["max_friction_ratio"][0] <= 0.71


@pytest.mark.slow
def test_a_push_is_not_taken_for_a_slope(tmp_path):
    """The 100 N x 0.1 s push on the hip is an external force the identification also sees: its quarters disagree,
    and no re-plan follows (the feedback is that of the walker without identification)."""
    push = "walker.push={time: 3.0, force: 100.0, duration: 0.1}"
    plain = build_experiment(load_config(HIP_ONLY, [push, *NEITHER])).run([0], 6)
    watched = build_experiment(load_config(HIP_ONLY, [push, IDENTIFY, LIMIT])).run([0], 6)
    assert watched.extras.summary_per_seed["slope_replans"] == [[]]
    np.testing.assert_array_equal(plain.feedback_per_cycle, watched.feedback_per_cycle)
