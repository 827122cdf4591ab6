"""The hip-only walker identifies the ground's slope and re-plans for it (fel/walker/replan.py).

Independent reference: the plant's own slope (``WalkerPlant.set_slope``, whose contact forces
tests/test_ground.py checks against Newton's law), which the controller is never given.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from fel.build import build_experiment
from fel.cli import main
from fel.config import load_config
from fel.errors import ConfigError
from fel.walker.lqr import HIP_ANGLES

ROOT = Path(__file__).resolve().parent.parent
HIP_ONLY = ROOT / "configs" / "biped_hip_only.yaml"
IDENTIFY = "walker.stabilizer.identify_slope=true"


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
            planner.observe(0, start, (angle_map @ q, angle_map @ v), HIP_ANGLES @ hips, stance, np.zeros(2),
                            (k + 1) * experiment.dt)
    finally:
        plant.set_slope(0.0)
    assert planner.estimate[0] == pytest.approx(slope, abs=2e-5 + 0.05 * slope**2)
    assert planner.history == [[]]  # the tolerance of 1 rad: no re-plan


def test_without_a_change_the_walker_is_that_of_no_identification(identifying):
    """Identification on flat ground re-plans nothing, and the feedback is bit-identical to the walker without it."""
    plain = build_experiment(load_config(HIP_ONLY)).run([0, 1], 2)
    watched = build_experiment(load_config(HIP_ONLY, [IDENTIFY])).run([0, 1], 2)
    np.testing.assert_array_equal(plain.feedback_per_cycle, watched.feedback_per_cycle)
    assert watched.extras.summary_per_seed["slope_replans"] == [[], []]
    assert max(abs(x) for x in watched.extras.summary_per_seed["identified_slope_end_rad"]) < 1e-4


@pytest.mark.parametrize("override, match", [
    ("walker.stabilizer={kind: pd, identify_slope: true}", "LQR's"),
    ("walker.stabilizer.identify_slope={window_steps: 6}", "multiple of 4"),
    ("walker.stabilizer.identify_slope={tolerance: 0}", "must be > 0"),
    ("walker.stabilizer.identify_slope={window: 40}", "window"),
])
def test_bad_identification_is_a_config_error(override, match):
    with pytest.raises(ConfigError, match=match):
        load_config(HIP_ONLY, [override])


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
    assert 10.0 < time < 10.5 and planned == pytest.approx(slope, abs=3e-4)
    assert summary["identified_slope_end_rad"][0] == pytest.approx(slope, abs=1e-4)
    assert feedback[-1] < feedback[9] and code in (0, 1)


@pytest.mark.slow
def test_a_push_is_not_taken_for_a_slope(tmp_path):
    """The 100 N x 0.1 s push on the hip is an external force the identification also sees: its quarters disagree,
    and no re-plan follows (the feedback is that of the walker without identification)."""
    push = "walker.push={time: 3.0, force: 100.0, duration: 0.1}"
    plain = build_experiment(load_config(HIP_ONLY, [push])).run([0], 6)
    watched = build_experiment(load_config(HIP_ONLY, [push, IDENTIFY])).run([0], 6)
    assert watched.extras.summary_per_seed["slope_replans"] == [[]]
    np.testing.assert_array_equal(plain.feedback_per_cycle, watched.feedback_per_cycle)
