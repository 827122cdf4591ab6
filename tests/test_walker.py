"""The walker: the pinned-stance feedforward and its Jacobian, actuation, switching, and short runs
of configs/biped.yaml and configs/biped_hip_only.yaml.

Independent references: the closed-form three-link walker of tests/test_biped_model.py (derived there), Pinocchio's
constrained forward dynamics (fel.walker.contact, checked in tests/test_contact.py), and finite differences.
"""

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fel.cli import main
from fel.config.core import load_config
from fel.config.walker import ACTUATORS
from fel.errors import ConfigError
from fel.experiment import Extras
from fel.runs.build import build_experiment
from fel.walker.contact import PointContact, foot_velocity
from fel.walker.experiment import WalkerExperiment
from tests.support.closed_forms import closed_form_C_dq, closed_form_G, closed_form_M, floating_state

ROOT = Path(__file__).resolve().parent.parent
LEGS = ("left", "right")
BIPED = "configs/biped.yaml"
HIP_ONLY = "configs/biped_hip_only.yaml"


@pytest.fixture(scope="module")
def experiment(root):
    return build_experiment(load_config(root / BIPED))


@pytest.fixture(scope="module")
def root():  # module scope (conftest's is per test): the experiment fixture is built once
    return ROOT


@pytest.fixture(scope="module")
def pinned(experiment):
    return experiment.pinned


def random_angles(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-0.6, 0.6, 3), rng.uniform(-2.0, 2.0, 3), rng.uniform(-10.0, 10.0, 3), rng


# ---------------------------------------------------------------- pinned stance
@pytest.mark.parametrize("stance", LEGS)
def test_pinned_state_keeps_the_foot_and_gives_the_angles(pinned, stance):
    model = pinned.model
    data = model.createData()
    foot_id = pinned.foot_ids[stance]
    for th, thd, thdd, rng in random_angles(10, seed=1):
        foot = rng.uniform(-2.0, 2.0, 2)
        s = pinned.state(th, thd, thdd, stance, foot)
        A = pinned.angle_map(stance)
        np.testing.assert_allclose(A @ s.q, th, rtol=0, atol=1e-12)
        np.testing.assert_allclose(A @ s.v, thd, rtol=0, atol=1e-12)
        np.testing.assert_allclose(A @ s.a, thdd, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pinned.foot_position(s.q, stance), foot, rtol=0, atol=1e-12)
        np.testing.assert_allclose(foot_velocity(model, data, s.q, s.v, foot_id), 0.0, rtol=0, atol=1e-12)
        pin.forwardKinematics(model, data, s.q, s.v, s.a)
        acc = pin.getFrameClassicalAcceleration(model, data, foot_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(acc.linear[[0, 2]], 0.0, rtol=0, atol=1e-10)


@pytest.mark.parametrize("stance", LEGS)
def test_feedforward_is_the_closed_form_pinned_walker(pinned, stance):
    """f = M(th) th_ddot + C(th, th_dot) th_dot + G(th) of the three-link walker derived in test_biped_model.py."""
    for th, thd, thdd, _ in random_angles(20, seed=2):
        inv = pinned.inverse_dynamics(th, thd, thdd, stance, np.zeros(2), column=2)
        expected = closed_form_M(th) @ thdd + closed_form_C_dq(th, thd) + closed_form_G(th)
        np.testing.assert_allclose(inv.torque, expected, rtol=0, atol=1e-8)
        q, _, phi, _ = floating_state(th, thd, stance)
        s = pinned.state(th, thd, thdd, stance, np.zeros(2))
        np.testing.assert_allclose(s.q, q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.phi, phi, rtol=0, atol=1e-12)


@pytest.mark.parametrize("stance", LEGS)
def test_feedforward_makes_the_constrained_walker_follow(pinned, stance):
    """Torques f on the angles (generalized force A^T f) under Pinocchio's contact dynamics give th_ddot back."""
    contact = PointContact(pinned.model, pinned.model.frames[pinned.foot_ids[stance]].name, "kkt")
    A = pinned.angle_map(stance)
    for th, thd, thdd, _ in random_angles(20, seed=3):
        s = pinned.state(th, thd, thdd, stance, np.array([0.3, 0.0]))
        f = pinned.inverse_dynamics(th, thd, thdd, stance, np.array([0.3, 0.0]), column=2).torque
        a = contact.dynamics(s.q, s.v, A.T @ f).a
        np.testing.assert_allclose(A @ a, thdd, rtol=0, atol=1e-9)


@pytest.mark.parametrize("column", [1, 2])
@pytest.mark.parametrize("stance", LEGS)
def test_feedforward_derivatives_match_finite_differences(pinned, stance, column):
    h = 1e-6
    for th, thd, thdd, _ in random_angles(6, seed=4):
        inv = pinned.inverse_dynamics(th, thd, thdd, stance, np.zeros(2), column=column, full=True)
        basis = np.eye(3)[column]

        def f(dth=0.0, dthd=0.0, dthdd=0.0):
            return pinned.inverse_dynamics(th + dth * basis, thd + dthd * basis, thdd + dthdd * basis, stance,
                                           np.zeros(2), column=column).torque

        for analytic, key in ((inv.d_position, "dth"), (inv.d_velocity, "dthd"), (inv.d_acceleration, "dthdd")):
            numeric = (f(**{key: h}) - f(**{key: -h})) / (2 * h)
            np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-5 * max(1.0, np.abs(numeric).max()))


def test_stance_column_is_refused(pinned):
    with pytest.raises(ValueError, match="stance column"):
        pinned.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3), "left", np.zeros(2), column=0)


# ---------------------------------------------------------------- actuation
@pytest.mark.parametrize("stance", LEGS)
def test_actuator_directions_deliver_the_declared_angle_torques(experiment, stance):
    """Phi^T B_q (what each actuator's generalized force does to the angles) is the ACTUATORS table, everywhere."""
    pinned = experiment.pinned
    forces = pinned.actuator_directions(stance, experiment.actuator_names)
    table = np.array([ACTUATORS[name] for name in experiment.actuator_names]).T
    for th, _, _, _ in random_angles(5, seed=5):
        phi, _ = pinned.velocity_map(pinned.configuration(th, stance, np.zeros(2)), stance)
        np.testing.assert_allclose(phi.T @ forces, table, rtol=0, atol=1e-12)


def test_biped_config_delivers_every_feedback_and_hip_only_cannot(root, experiment):
    assert experiment.exact_actuation
    np.testing.assert_allclose(experiment.delivered, np.eye(3), rtol=0, atol=1e-12)
    hip_only = build_experiment(load_config(root / HIP_ONLY))
    assert not hip_only.exact_actuation
    np.testing.assert_allclose(hip_only.delivered, [[0, -1, -1], [0, 1, 0], [0, 0, 1]], rtol=0, atol=1e-12)


# ---------------------------------------------------------------- switching
@pytest.mark.parametrize("impact", ["plastic", "relabel"])
def test_switch_leaves_the_landing_foot_at_rest(experiment, impact):
    from fel.walker.plant import WalkerPlant

    pinned = experiment.pinned
    plant = WalkerPlant(pinned.model, pinned, experiment.feet, "kkt", impact)
    data = pinned.model.createData()
    for th, thd, _, _ in random_angles(10, seed=6):
        s = pinned.state(th, thd, np.zeros(3), "left", np.zeros(2))
        q, v = s.q.copy(), s.v.copy()
        record = plant.switch(q, v, "right")
        np.testing.assert_allclose(foot_velocity(pinned.model, data, q, v, pinned.foot_ids["right"]), 0.0,
                                   rtol=0, atol=1e-10)
        if impact == "relabel":  # the paper's swap keeps the absolute angle rates
            np.testing.assert_allclose(pinned.angle_map("right") @ v, pinned.angle_map("right") @ s.v,
                                       rtol=0, atol=1e-12)
        expected_height = pinned.foot_position(q, "right")[1] - pinned.foot_position(q, "left")[1]
        assert record.landing_height == pytest.approx(expected_height, rel=0, abs=1e-12)


def test_switch_at_rest_changes_nothing(experiment):
    """The paper's gait reaches each switch at rest: plastic impact and relabeling are then both exact no-ops."""
    pinned = experiment.pinned
    for impact in ("plastic", "relabel"):
        from fel.walker.plant import WalkerPlant

        plant = WalkerPlant(pinned.model, pinned, experiment.feet, "kkt", impact)
        s = pinned.state(np.array([np.pi / 18, -np.pi / 18, np.pi / 6]), np.zeros(3), np.zeros(3), "left",
                         np.zeros(2))
        v = s.v.copy()
        record = plant.switch(s.q.copy(), v, "right")
        assert np.abs(v).max() < 1e-14 and record.hip_velocity_jump < 1e-14
        assert record.landing_height == pytest.approx(0.0, rel=0, abs=1e-12)  # symmetric straight legs: both feet down


# ---------------------------------------------------------------- runs
def test_short_biped_run_walks_and_writes_a_run_folder(root, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(root / BIPED), "--seeds", "2", "--cycles", "3", "--out", str(out), "--jobs", "1",
                 "--no-progress"])
    assert code == 0, capsys.readouterr().err
    names = {p.name for p in out.iterdir()}
    assert {"config.yaml", "summary.json", "rollouts.npz", "fig3_forward_trajectory.png", "fig4_feedback.png"} <= names
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fell"] == [False, False] and summary["fell_time_s"] == [None, None]
    assert summary["steps_walked"] == [6, 6]
    assert all(len(row) == 5 for row in summary["step_landing_height_m"])  # 5 switches in 3 cycles
    assert min(summary["min_normal_force_N"]) > 0
    assert summary["walker"]["exact_actuation"] is True
    assert all(0 < x < 1e-6 for x in summary["max_stance_foot_slip_m"])  # the pinned foot stays put
    rollouts = np.load(out / "rollouts.npz")
    assert rollouts["q"].shape == (2, 2, 200, 5)
    assert rollouts["stance_foot"].shape == (2, 2, 200)
    assert rollouts["stance_foot"][0, 0, 0] == 0 and rollouts["stance_foot"][0, 0, 150] == 1
    assert list(rollouts["contact_frames"]) == ["left_foot", "right_foot"]
    assert list(rollouts["primitive_names"]) == ["left_leg", "right_leg", "torso"]
    assert rollouts["q_d"].shape == (2, 2, 200, 3)
    assert rollouts["contact_force"].shape == (2, 2, 200, 2)
    # the desired configuration carries the desired absolute angles: torso = its primitive, legs on +-pi/18
    pitch = 2
    assert np.abs(rollouts["q_desired"][:, :, :, pitch] - rollouts["angles_desired"][..., 2]).max() < 1e-12
    assert np.abs(rollouts["angles_desired"][..., :2]).max() < np.pi / 18 * 1.02


def test_short_biped_acceptance(root):
    """The biped acceptance, short (the default run's; tests/test_walker.py's 20-seed one is slow): configs/biped.yaml
    as shipped, 3 seeds x 10 cycles on friction 0.8: none falls, slips or lifts off from the first control step (the
    friction ratio at most 0.8, the normal force positive), every seed within 5 % of its first two cycles' feedback by
    cycle 10 (measured 20 seeds: within 5 % by cycle 8), the torso's forward trajectory within 0.02 rad of pi/6."""
    from fel.runs.runner import run_seeds

    config = load_config(root / BIPED)
    assert config.walker.friction == 0.8
    result = run_seeds(config, [0, 1, 2], 10, jobs=1)
    summary = result.extras.summary_per_seed
    assert not any(result.diverged) and summary["contact_failure"] == [None] * 3
    assert max(summary["max_friction_ratio"]) <= 0.8 and min(summary["min_normal_force_N"]) > 0
    feedback = result.feedback_per_cycle
    assert np.all(feedback[:, 9] <= 0.05 * feedback[:, :2].mean(axis=1))
    assert np.all(result.target_error <= 0.02)


def test_hip_only_runs_to_the_end_and_records_falls(root, tmp_path):
    """The hips alone with the PD stabilizer and the paper's torso at pi/6: every seed falls (docs/biped.md)."""
    out = tmp_path / "hips"
    code = main(["run", str(root / HIP_ONLY), "--seeds", "2", "--cycles", "3", "--out", str(out), "--jobs", "1",
                 "--no-progress", "--set", "walker.stabilizer={kind: pd}", "--set", "joints.torso.target.angle=pi/6",
                 "--set", "joints.torso.init={random: {std: 0.1, baseline: pi/6}}",
                 "--set", "walker.torso_acceleration=primitive",
                 "--set", "walker.contact.friction=null"])  # on the bilateral pin (with mu = 0.8 it slips at 0.5 s)
    assert code == 1  # finished, with seeds that fell (recorded)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fell"] == [True, True]
    assert all(0.0 < t < 3.0 for t in summary["fell_time_s"])
    assert all("fell at t =" in r for r in summary["fall_reason"])
    assert summary["walker"]["exact_actuation"] is False


def test_hip_only_lqr_walks_on_its_orbit(root, tmp_path):
    """configs/biped_hip_only.yaml (the LQR about the zero-dynamics orbit): no fall, no stance-foot torque, the orbit
    in the run folder."""
    out = tmp_path / "lqr"
    code = main(["run", str(root / HIP_ONLY), "--seeds", "2", "--cycles", "3", "--out", str(out), "--jobs", "1",
                 "--no-progress", "--no-viewer-html"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fell"] == [False, False]
    orbit = summary["walker"]["orbit"]
    assert summary["walker"]["stabilizer"] == "lqr" and orbit["lqr_closed_loop_monodromy_radius"] < 1.0
    assert orbit["max_stance_foot_torque_Nm"] < 1e-8 and len(orbit["torso_reference"]) == 200
    rollouts = np.load(out / "rollouts.npz")
    assert rollouts["orbit_angles"].shape == (200, 3) and rollouts["lqr_gains"].shape == (200, 2, 6)
    feedback = rollouts["feedback_angles"]
    assert np.abs(np.nansum(feedback, axis=-1)).max() < 1e-8  # the LQR puts nothing on the stance foot
    assert summary["walker"]["actuators"] == ["stance_hip", "swing_hip"]


def test_lqr_stabilizer_needs_the_hips_only(root):
    config = load_config(root / BIPED, overrides=["walker.stabilizer={kind: lqr}", "learning.update=online",
                                                     "learning.skip_cycles=1", "walker.start_ramp=0"])
    with pytest.raises(ConfigError, match=r"walker.actuators: the lqr stabilizer .* \(no stance_ankle\)"):
        build_experiment(config)


def test_push_adds_a_horizontal_force_on_the_hip(experiment):
    from dataclasses import replace

    from fel.config.walker import PushConfig
    from fel.walker.ground import with_push

    walker = replace(experiment.walker, push=PushConfig(time=0.5, force=100.0, duration=0.1))
    tau, dt, base_x = np.zeros((2, experiment.robot.nv)), experiment.dt, experiment.pinned.base_x
    assert np.all(with_push(walker, tau, 99 * dt, base_x) == 0.0)
    assert np.all(with_push(walker, tau, 120 * dt, base_x) == 0.0)
    out = with_push(walker, tau, 100 * dt, base_x)
    assert np.all(out[:, base_x] == 100.0) and np.abs(out).sum() == 200.0


def test_same_seed_same_walk_whatever_the_batch(root):
    config = load_config(root / BIPED)
    alone = WalkerExperiment(config).run([1], 2)
    batch = WalkerExperiment(config).run([0, 1], 2)
    np.testing.assert_array_equal(alone.feedback_per_cycle[0], batch.feedback_per_cycle[1])
    np.testing.assert_array_equal(alone.theta_final[0], batch.theta_final[1])


def test_per_cycle_update_changes_theta_once_per_cycle(root):
    config = load_config(root / BIPED, ["learning.update=per_cycle", "learning.step.rule=normalized",
                                          "walker.contact.friction=null", "learning.skip_cycles=1"])
    experiment = WalkerExperiment(config)
    result = experiment.run([0], 3)
    assert result.step_sizes[0, 0] == 0 and result.step_sizes[0, 1] > 0
    assert not result.diverged.any()
    changed = np.abs(result.theta_final - result.theta_initial).max(axis=2)[0]
    assert changed[2] > 0 and changed[0] == 0 and changed[1] == 0  # only the torso learns


def _sine_feed(t: float, n_basis: int = 4):
    """A one-step primitive state at time t [s]: column j is sin(w_j t) with its rates, the weights' sensitivities
    cos(b t) (n_basis) with theirs (a smooth stand-in for the torso primitive's)."""
    from fel.primitive.rhythmic import Trajectory

    w, b = np.array([1.0, 2.0, 3.0]), np.arange(1.0, n_basis + 1.0)
    col = lambda f: f[None, None, :]  # noqa: E731
    return Trajectory(q=col(np.sin(w * t)), qd=col(w * np.cos(w * t)), qdd=col(-w**2 * np.sin(w * t)),
                      dq_dtheta=np.cos(b * t)[None], dqd_dtheta=(-b * np.sin(b * t))[None],
                      dqdd_dtheta=(-b**2 * np.cos(b * t))[None], end=None)


def test_start_ramp_moves_the_torso_feedforward_from_its_target_onto_the_primitive():
    """walker.start_ramp: at t = 0 the torso column is its target held still (angle, rate, acceleration and their
    sensitivities), from the ramp's end on the primitive itself; in between its rate and acceleration are the time
    derivatives of its angle (central differences), the legs' columns untouched."""
    from fel.walker.feedforward import start_ramp

    target, duration, torso = 0.5, 2.0, 2
    start = start_ramp(_sine_feed(0.0), torso, target, 0.0, duration)
    assert start.q[0, 0, torso] == target and start.qd[0, 0, torso] == 0.0 and start.qdd[0, 0, torso] == 0.0
    assert not start.dq_dtheta.any() and not start.dqd_dtheta.any() and not start.dqdd_dtheta.any()
    late = _sine_feed(duration)
    assert start_ramp(late, torso, target, duration, duration) is late
    t, h = 0.7, 1e-4
    at = {dt: start_ramp(_sine_feed(t + dt), torso, target, t + dt, duration) for dt in (-h, 0.0, h)}
    mid = at[0.0]
    np.testing.assert_allclose(mid.qd[0, 0, torso], (at[h].q - at[-h].q)[0, 0, torso] / (2 * h), rtol=1e-6, atol=0)
    np.testing.assert_allclose(mid.qdd[0, 0, torso], (at[h].qd - at[-h].qd)[0, 0, torso] / (2 * h), rtol=1e-6, atol=0)
    np.testing.assert_allclose(mid.dqd_dtheta, (at[h].dq_dtheta - at[-h].dq_dtheta) / (2 * h), rtol=1e-6, atol=0)
    np.testing.assert_allclose(mid.dqdd_dtheta, (at[h].dqd_dtheta - at[-h].dqd_dtheta) / (2 * h), rtol=1e-6, atol=0)
    np.testing.assert_array_equal(mid.q[..., :torso], _sine_feed(t).q[..., :torso])
    assert 0.0 < (mid.q[0, 0, torso] - target) / (np.sin(3.0 * t) - target) < 1.0


def test_start_ramp_is_refused_for_the_lqr_walker(root):
    with pytest.raises(ConfigError, match="walker.start_ramp"):
        build_experiment(load_config(root / HIP_ONLY, ["walker.start_ramp=2.0"]))


# ---------------------------------------------------------------- config errors
@pytest.mark.parametrize("override, match", [
    ("walker.actuators={stance_ankel: [1, 1, 1]}", "did you mean 'stance_ankle'"),
    ("walker.contact.impact=elastic", "choose one of: plastic, relabel"),
    ("walker.legs.left.foot=left_fot", "left_foot"),
    ("walker.base.pitch=base_pich", "base_pitch"),
])
def test_walker_config_errors_name_the_key_and_the_fix(root, override, match):
    with pytest.raises(ConfigError, match=match):
        build_experiment(load_config(root / BIPED, [override]))


def test_only_the_torso_may_learn(root):
    with pytest.raises(ConfigError, match="only the torso"):
        build_experiment(load_config(root / BIPED, ["joints.swing.learn=true"]))


def test_joints_must_be_the_three_angles(root, tmp_path):
    import yaml

    data = yaml.safe_load((root / BIPED).read_text())
    data["joints"]["trunk"] = data["joints"].pop("torso")
    data["robot"]["urdf"] = str(root / "robots" / "planar_biped.urdf")
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="stance, swing, torso"):
        build_experiment(load_config(path))


def test_merge_keeps_shared_arrays_once_and_joins_per_seed_ones():
    names = np.array(["left_foot", "right_foot"])
    parts = [Extras(summary_per_seed={"fell": [False, True]}, summary_shared={"walker": {"impact": "plastic"}},
                    rollouts_per_seed={"normal": np.zeros((2, 3))}, rollouts_shared={"contact_frames": names}),
             Extras(summary_per_seed={"fell": [True]}, summary_shared={"walker": {"impact": "plastic"}},
                    rollouts_per_seed={"normal": np.ones((1, 3))}, rollouts_shared={"contact_frames": names})]
    merged = Extras.concatenate(parts)
    assert merged.rollouts_shared["contact_frames"].tolist() == ["left_foot", "right_foot"]
    assert merged.rollouts_per_seed["normal"].shape == (3, 3) and merged.rollouts_per_seed["normal"][2, 0] == 1.0
    assert merged.summary_per_seed["fell"] == [False, True, True]
    assert merged.summary_shared == {"walker": {"impact": "plastic"}}


@pytest.mark.slow
def test_biped_acceptance_20_seeds(root):
    """The biped acceptances, configs/biped.yaml as shipped (torso primitive random about 0, as the paper's Fig. 6a,
    its feedforward ramped in over the first 8 s; the per-cycle second-order rule through the linearized hybrid cycle)
    with 20 seeds x 60 s on a floor of friction 0.8: none falls, slips or lifts off, from the first control step (the
    friction ratio at most 0.8 and the normal force positive in every step), every seed is within 5 % of its first two
    cycles' feedback by cycle 20, the torso's forward trajectory ends within 0.02 rad of pi/6, and the last 10 cycles'
    summed feedback is at most 40 % of the first 2 cycles' (measured: ratio <= 0.751, normal force >= 697.7 N, every
    seed within 5 % by cycle 8, worst 2.9 % at cycle 20, 5.4e-6 rad; docs/biped.md, Result)."""
    from fel.runs.runner import run_seeds

    config = load_config(root / BIPED)
    assert config.joints[2].init.baseline == 0.0 and config.learning.update == "per_cycle"
    assert config.walker.friction == 0.8 and config.walker.start_ramp > 0
    result = run_seeds(config, list(range(20)), 60, jobs=2)
    summary = result.extras.summary_per_seed
    assert not any(summary["fell"]) and min(summary["steps_walked"]) >= 120
    assert summary["contact_failure"] == [None] * 20
    assert max(summary["max_friction_ratio"]) <= 0.8 and min(summary["min_normal_force_N"]) > 0
    feedback = result.feedback_per_cycle
    assert np.all(feedback[:, 19] <= 0.05 * feedback[:, :2].mean(axis=1))
    assert np.all(result.target_error <= 0.02), result.target_error.max()
    assert max(summary["last10_over_first2"]) <= 0.4


def test_each_control_step_reports_the_stance_foot_to_a_live_viewer(root):
    """on_step(q, q_desired, stance_foot): the walker names the foot in contact (an index into contact_frames), the
    first-stance leg in the first half of each cycle and the other leg in the second (the live viewer's marker)."""
    experiment = build_experiment(load_config(root / BIPED))
    seen = []
    experiment.run([0], 1, on_step=lambda q, q_desired, stance_foot: seen.append(int(stance_foot[0])))
    half = experiment.steps_per_cycle // 2
    first = experiment.legs.index(experiment.walker.first_stance)
    assert seen == [first] * half + [1 - first] * half
    assert experiment.contact_frames[first] == f"{experiment.walker.first_stance}_foot"


@pytest.mark.slow
def test_hip_only_acceptance_20_seeds(root):
    """configs/biped_hip_only.yaml as shipped (two hips, point foot on a floor with mu = 0.8, the LQR about the
    zero-dynamics orbit, the feedforward's torso acceleration from the zero dynamics), 20 seeds x 60 s: none falls,
    slips or lifts off; the normal force stays above 600 N and the friction ratio below 0.2 in every control step of
    every cycle, the first three included; last 10 / first 2 cycles' feedback <= 5 % for every seed; the torso
    primitive ends within 0.01 rad of the orbit (measured: 635.1 N, 0.124, worst 2.2 %, 0.0059 rad; docs/biped.md)."""
    from fel.runs.runner import run_seeds

    config = load_config(root / HIP_ONLY)
    assert config.walker.friction == 0.8
    result = run_seeds(config, list(range(20)), 60, jobs=2)
    summary = result.extras.summary_per_seed
    assert not any(summary["fell"]) and min(summary["steps_walked"]) >= 120
    assert summary["contact_failure"] == [None] * 20
    assert min(summary["min_normal_force_N"]) > 600.0 and max(summary["max_friction_ratio"]) < 0.2
    assert max(summary["last10_over_first2"]) <= 0.05
    assert np.all(result.target_error <= 0.01), result.target_error.max()


@pytest.mark.slow
def test_hip_only_with_the_primitives_torso_acceleration_slips_at_mu_08(root):
    """The truth of the hip-only walker before its feedforward took the zero dynamics' torso acceleration
    (walker.torso_acceleration: primitive): on mu = 0.8 every one of 20 seeds slips or lifts off in its first cycle
    (measured: 13 slipped, 7 lifted off; 13 at t = 0, the others at the first switch). Without the friction limit,
    which the config has since and which scales the feedback of such steps."""
    from fel.runs.runner import run_seeds

    config = load_config(root / HIP_ONLY, ["walker.torso_acceleration=primitive",
                                           "walker.stabilizer.friction_limit=null"])
    summary = run_seeds(config, list(range(20)), 60, jobs=2).extras.summary_per_seed
    assert all(kind in ("slipped", "lifted off") for kind in summary["contact_failure"])
    assert not any(summary["fell"]) and all(c == 0 for c in summary["contact_failure_cycle"])
