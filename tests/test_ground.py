"""The walker's ground: a unilateral Coulomb contact that ends the walk when it fails (fel/walker/ground.py).

Independent reference: the friction ratio the paper's consistent motion needs, 0.629 (torso held at pi/6 by the
declared ankle; benchmarks/biped_feasibility.py computes it by inverse dynamics, docs/biped.md section 1).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from fel.cli import main
from fel.config.core import load_config
from fel.errors import ConfigError
from fel.runs.build import build_experiment
from fel.walker.ground import LIFTED_OFF, SLIPPED, coulomb_check

ROOT = Path(__file__).resolve().parent.parent
BIPED = ROOT / "configs" / "biped.yaml"
CONSISTENT = "joints.torso.init={constant: {baseline: pi/6}}"  # the paper's motion, which the ankle can produce


def test_coulomb_check_names_the_first_substep_out_of_the_cone():
    assert coulomb_check(np.array([[100.0, 800.0], [500.0, 800.0]]), None) is None  # not enforced
    assert coulomb_check(np.array([[100.0, 800.0], [-640.0, 800.0]]), 0.8) is None  # on the cone's edge: holds
    slip = coulomb_check(np.array([[100.0, 800.0], [-641.0, 800.0], [0.0, -1.0]]), 0.8)
    assert slip.kind == SLIPPED and slip.substep == 1 and slip.ratio == pytest.approx(641.0 / 800.0, rel=0, abs=1e-15)
    lift = coulomb_check(np.array([[0.0, 0.0]]), 0.8)
    assert lift.kind == LIFTED_OFF and lift.ratio == np.inf and "lifted off" in lift.describe(0.8)
    assert coulomb_check(np.array([[0.0, np.nan]]), 0.8).kind == LIFTED_OFF


def _run(tmp_path, friction, cycles=2, extra=()):
    out = tmp_path / f"mu{friction}"
    code = main(["run", str(BIPED), "--seeds", "1", "--cycles", str(cycles), "--out", str(out), "--jobs", "1",
                 "--no-progress", "--no-viewer-html", "--set", CONSISTENT, "--set",
                 f"walker.contact.friction={friction}", *extra])
    return code, json.loads((out / "summary.json").read_text()), np.load(out / "rollouts.npz")


def test_the_consistent_motion_slips_below_the_friction_it_needs(tmp_path):
    """The paper's motion needs mu = 0.629: with 0.60 the foot slips (recorded like a fall, exit code 1), with 0.65
    it walks; the recorded failure force is outside the cone."""
    code, summary, _ = _run(tmp_path, 0.65)
    assert code == 0 and summary["contact_failure"] == [None] and summary["fell"] == [False]
    assert 0.62 < summary["max_friction_ratio"][0] < 0.65
    code, summary, rollouts = _run(tmp_path, 0.60)
    assert code == 1 and summary["contact_failure"] == ["slipped"] and summary["slipped"] == [True]
    assert summary["fell"] == [False] and summary["diverged"] == [True]
    f_t, f_n = summary["contact_failure_force_N"][0]
    assert f_n > 0 and abs(f_t) / f_n > 0.60
    assert summary["contact_failure_friction_ratio"][0] == pytest.approx(abs(f_t) / f_n, rel=1e-12, abs=0)
    assert "slipped at t =" in summary["fall_reason"][0] and summary["contact_failure_cycle"] == [0]
    t = summary["contact_failure_time_s"][0]
    assert 0.0 <= t < 1.0
    step = int(round(t / 0.005))  # the step in which it slipped: nothing is recorded after it
    normal = rollouts["contact_force"][0, 0, :, 1]
    assert np.isfinite(normal[:step + 1]).all() and np.isnan(normal[step + 1:]).all()


def test_no_friction_key_is_the_bilateral_pin_of_before(tmp_path):
    """walker.contact.friction absent (null) and a friction no step needs give the same walk, bit for bit."""
    free = build_experiment(load_config(BIPED, [CONSISTENT, "walker.contact.friction=null"])).run([0], 2)
    held = build_experiment(load_config(BIPED, [CONSISTENT, "walker.contact.friction=100.0"])).run([0], 2)
    np.testing.assert_array_equal(free.feedback_per_cycle, held.feedback_per_cycle)
    np.testing.assert_array_equal(free.theta_final, held.theta_final)
    assert free.extras.summary_per_seed["contact_failure"] == [None]
    assert free.extras.summary_shared["walker"]["friction"] is None


@pytest.mark.parametrize("value, match", [("-0.5", "must be > 0"), ("0", "must be > 0"), ("abc", "friction")])
def test_bad_friction_is_a_config_error(value, match):
    with pytest.raises(ConfigError, match=match):
        load_config(BIPED, [f"walker.contact.friction={value}"])


# ---------------------------------------------------------------- the hip-only feedforward on the zero dynamics
HIP_ONLY = ROOT / "configs" / "biped_hip_only.yaml"


@pytest.fixture(scope="module")
def hip_only():
    return build_experiment(load_config(HIP_ONLY))


@pytest.mark.parametrize("stance", ["left", "right"])
def test_zero_dynamics_feedforward_leaves_no_stance_foot_torque_and_its_jacobian_is_exact(hip_only, stance):
    """walker.torso_acceleration: zero_dynamics: u_ff has 1^T u_ff = 0 whatever the torso's angle and rate, and its
    derivatives with respect to them match central differences of u_ff itself."""
    from types import SimpleNamespace

    rng = np.random.default_rng(7)
    n = 4
    q, qd, qdd = (rng.uniform(-a, a, (n, 1, 3)) for a in (0.3, 2.0, 10.0))
    if hip_only.planner is not None:  # the config identifies the slope: every seed on the initial (flat) plan
        hip_only.planner.start(n)

    def feedforward(dq=0.0, dqd=0.0):
        rollout = SimpleNamespace(status=SimpleNamespace(active=np.ones(n, dtype=bool)), u_ff=np.zeros((n, 3)),
                                  d_ff=np.zeros((3, n, 3)), foot=np.zeros((n, 2)))
        shift = np.array([0.0, 0.0, 1.0])
        feed = SimpleNamespace(q=q + dq * shift, qd=qd + dqd * shift, qdd=qdd.copy(),
                               dq_dtheta=np.array([[1.0, 0.0]]), dqd_dtheta=np.array([[0.0, 1.0]]),
                               dqdd_dtheta=np.array([[0.0, 0.0]]))
        jac = hip_only._feedforward(rollout, feed, [0, 1, 2], stance)  # noqa: SLF001 - the feedforward's Jacobian alone
        return rollout.u_ff, jac

    u_ff, jac = feedforward()
    assert np.abs(u_ff.sum(axis=1)).max() < 1e-9 * np.abs(u_ff).max()
    h = 1e-6
    for column, key in ((0, "dq"), (1, "dqd")):
        numeric = (feedforward(**{key: h})[0] - feedforward(**{key: -h})[0]) / (2 * h)
        np.testing.assert_allclose(jac[:, :, column], numeric, rtol=1e-6, atol=1e-5 * np.abs(numeric).max())


def test_zero_dynamics_feedforward_needs_the_lqr_and_the_full_gradient():
    with pytest.raises(ConfigError, match="walker.torso_acceleration"):
        build_experiment(load_config(BIPED, ["walker.torso_acceleration=zero_dynamics"]))
    with pytest.raises(ConfigError, match="gradient: full"):
        build_experiment(load_config(HIP_ONLY, ["learning.gradient=mass_matrix"]))
    with pytest.raises(ConfigError, match="zero_dynamics"):
        load_config(HIP_ONLY, ["walker.torso_acceleration=zero_dynamic"])


def test_hip_only_walks_on_mu_08_from_its_first_step(tmp_path):
    """configs/biped_hip_only.yaml on its floor (mu = 0.8), random torso start: 2 seeds x 3 cycles, no failure, the
    normal force above 600 N and the friction ratio below 0.2 in every control step (measured 659 N, 0.12)."""
    out = tmp_path / "run"
    code = main(["run", str(HIP_ONLY), "--seeds", "2", "--cycles", "3", "--out", str(out), "--jobs", "1",
                 "--no-progress", "--no-viewer-html"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["contact_failure"] == [None, None] and summary["walker"]["friction"] == 0.8
    assert min(summary["min_normal_force_N"]) > 600.0 and max(summary["max_friction_ratio"]) < 0.2


# ---------------------------------------------------------------- terrain: the slope and its changes
@pytest.mark.parametrize("slope", [0.0, 0.05, -0.2])
def test_on_a_slope_the_contact_force_balances_the_turned_gravity(hip_only, slope):
    """Newton's law for the whole walker in the ground's frame: f = m (a_com - g (-sin s, -cos s)), with a_com from
    the accelerations the plant's contact dynamics gives (random states and torques); the controller's model keeps
    its vertical gravity."""
    import pinocchio as pin

    plant = hip_only.plant
    model, data = plant.model, plant.model.createData()
    mass = sum(inertia.mass for inertia in model.inertias)
    rng = np.random.default_rng(11)
    try:
        plant.set_slope(slope)
        gravity = 9.81 * np.array([-np.sin(slope), -np.cos(slope)])
        for _ in range(5):
            state = hip_only.pinned.state(rng.uniform(-0.4, 0.4, 3), rng.uniform(-2, 2, 3), np.zeros(3), "left",
                                          np.zeros(2))
            tau = np.zeros(model.nv)
            tau[[hip_only.pinned.hips["left"], hip_only.pinned.hips["right"]]] = rng.uniform(-200, 200, 2)
            solution = plant.contacts["left"].dynamics(state.q, state.v, tau)
            pin.centerOfMass(model, data, state.q, state.v, solution.a)
            np.testing.assert_allclose(solution.force, mass * (data.acom[0][[0, 2]] - gravity), rtol=0, atol=1e-7)
    finally:
        plant.set_slope(0.0)
    # the controller is not told
    assert np.allclose(hip_only.robot.model.gravity.linear, [0.0, 0.0, -9.81], rtol=0, atol=1e-12)


def test_the_slope_changes_at_the_configured_times():
    experiment = build_experiment(load_config(HIP_ONLY, ["walker.ground={slope: 0.02}",
                                                         "walker.changes=[{time: 0.5, slope: 0.05}, "
                                                         "{time: 1.25, slope: -0.05}]"]))
    seen = {}
    for cycle, k in ((0, 0), (0, 99), (0, 100), (1, 49), (1, 50), (2, 0)):
        experiment._ground(cycle, k)  # noqa: SLF001 - the ground's schedule alone, without a run
        seen[(cycle, k)] = experiment.plant.slope
    assert seen == {(0, 0): 0.02, (0, 99): 0.02, (0, 100): 0.05, (1, 49): 0.05, (1, 50): -0.05, (2, 0): -0.05}
    g = experiment.plant.model.gravity.linear
    assert g[0] == pytest.approx(9.81 * np.sin(0.05), rel=0, abs=1e-12)
    assert g[2] == pytest.approx(-9.81 * np.cos(0.05), rel=0, abs=1e-12)


@pytest.mark.parametrize("override, match", [
    ("walker.ground={slope: 0.7}", "beyond"),
    ("walker.changes=[{time: 2, slope: 0.01}, {time: 1, slope: 0.02}]", "times must increase"),
    ("walker.changes={time: 2, slope: 0.01}", "expected a list"),
    ("walker.changes=[{time: 2, slop: 0.01}]", "slope"),
    ("walker.stabilizer={kind: pd, identify_slope: true}", "LQR's"),  # the slope identification (fel.walker.replan)
    ("walker.stabilizer.friction_limit=-0.5", "must be > 0"),
    ("walker.stabilizer.identify_slope={window_steps: 6}", "multiple of 4"),
    ("walker.stabilizer.identify_slope={tolerance: 0}", "must be > 0"),
    ("walker.stabilizer.identify_slope={window: 40}", "window"),
])
def test_bad_terrain_is_a_config_error(override, match):
    with pytest.raises(ConfigError, match=match):
        load_config(HIP_ONLY, [override])


def test_batches_whose_seeds_stop_in_different_cycles_merge():
    """biped.yaml on mu = 0.8 with its former online rule and start (no start ramp, cycle 0 skipped): seeds 0, 1
    slip in cycle 0 and seed 2 in cycle 1 (measured), so the two batches of a 2-job run simulate different numbers of
    cycles; their saved cycles still merge (NaN where never simulated). (With the per-cycle rule seed 2 walks on:
    nothing changes before the first update.)"""
    from fel.runs.runner import run_seeds

    config = load_config(BIPED, ["walker.contact.friction=0.8", "learning.update=online", "learning.step.eta=0.25",
                                 "learning.step.rest_below=null", "walker.start_ramp=0",  # the start of before
                                 "learning.skip_cycles=1"])
    result = run_seeds(config, [0, 1, 2, 3], 3, jobs=2)
    summary = result.extras.summary_per_seed
    assert summary["contact_failure_cycle"][:3] == [0, 0, 1] and all(summary["slipped"])
    normal = result.extras.rollouts_per_seed["contact_force"][..., 1]
    assert normal.shape == (4, 2, 200) and np.isnan(normal[:, 1]).all()  # the last cycle: never simulated
