"""Learning the model's inertial parameters (fel/learning/model.py, ``learning.model``): the regressor against RNEA,
the log-Cholesky parametrization, the update on an exactly linear problem, a sign-flipped update that must not learn,
and the arm with a plant that is not its model."""

from __future__ import annotations

import numpy as np
import pytest

import fel
from fel.config.model import ModelLearningConfig
from fel.control.seed_models import SeedModels
from fel.errors import ConfigError
from fel.learning import model as model_learning
from fel.learning.model import ModelLearner, learned_bodies
from fel.model.inertial import is_physical, log_cholesky, parameters
from fel.model.robot import Robot

HEAVY_PLANT = ["plant.urdf=../robots/two_link_arm_plant_heavy.urdf"]


@pytest.mark.parametrize("urdf", ["robots/two_link_arm.urdf", "example-robot-data:ur5_robot"])
def test_the_regressor_times_the_parameters_is_rnea(root, urdf):
    """``Y(q, v, a) pi == rnea(q, v, a)`` to 1e-10 relative at random states."""
    robot = Robot(urdf if urdf.startswith("example") else root / urdf)
    rng = np.random.default_rng(0)
    q, v, a = rng.uniform(-2, 2, (3, 7, robot.nv))
    torque = robot.torque_regressors(q, v, a) @ robot.body_parameters().ravel()
    expected = np.array([robot.inverse_dynamics(q[k], v[k], a[k]) for k in range(7)])
    assert np.abs(torque - expected).max() <= 1e-10 * np.abs(expected).max()


def test_log_cholesky_round_trip_and_every_eta_is_physical():
    rng = np.random.default_rng(1)
    ur5 = Robot("example-robot-data:ur5_robot")
    for body in ur5.body_parameters():  # physical bodies -> eta -> the same bodies
        back, _ = parameters(log_cholesky(body))
        assert np.abs(back - body).max() <= 1e-12 * np.abs(body).max()
    for _ in range(50):  # any eta is a physical body, and comes back as itself
        eta = rng.normal(0.0, 1.0, 10)
        body, jacobian = parameters(eta)
        assert is_physical(body)
        assert np.abs(log_cholesky(body) - eta).max() < 1e-8
        step = 1e-6 * rng.normal(size=10)  # the Jacobian against finite differences
        numeric = (parameters(eta + step)[0] - parameters(eta - step)[0]) / 2.0
        assert np.abs(numeric - jacobian @ step).max() <= 1e-6 * np.abs(jacobian @ step).max()


def test_a_non_physical_body_is_refused_by_is_physical():
    """A negative principal moment is no rigid body."""
    bad = np.array([1.0, 0.5, 0.0, 0.0, -0.01, 0.0, 0.33, 0.0, 0.0, 0.33])
    assert not is_physical(bad)


def _synthetic_cycle(robot: Robot, truth: Robot, rng, n_steps: int = 200, dt: float = 0.01):
    """A cycle whose torques are exactly ``Y(midpoint, mean acceleration) pi_true``: the identification's own
    model with no error, so that the update must reproduce the true torques."""
    q = rng.uniform(-2, 2, (1, n_steps, robot.nv))
    v = rng.uniform(-2, 2, (1, n_steps, robot.nv))
    q_end, v_end = rng.uniform(-2, 2, (2, 1, robot.nv))
    q_next = np.concatenate([q[:, 1:], q_end[:, None]], axis=1)
    v_next = np.concatenate([v[:, 1:], v_end[:, None]], axis=1)
    torque = truth.torque_regressors(0.5 * (q + q_next), 0.5 * (v + v_next), (v_next - v) / dt) @ \
        truth.body_parameters().ravel()
    return q, v, q_end, v_end, torque


def test_the_update_solves_an_exactly_linear_problem(root):
    """Torques exactly linear in the parameters of a heavier arm: one update predicts held-out torques of the true
    arm to 1e-4 relative, with every body physical."""
    robot = Robot(root / "robots" / "two_link_arm.urdf")
    truth = Robot(root / "robots" / "two_link_arm_plant_heavy.urdf")
    models = SeedModels(robot, 1)
    config = ModelLearningConfig(learn=True, forgetting=1.0, prior=1e-9, harmonics=None)
    learner = ModelLearner(config, models, np.arange(2), 0.01, 3)
    rng = np.random.default_rng(2)
    for cycle in range(2):
        learner.observe_cycle(cycle, *_synthetic_cycle(robot, truth, rng), active=np.ones(1, bool))
    q, v, a = rng.uniform(-2, 2, (3, 50, robot.nv))
    predicted = models.copies[0].torque_regressors(q, v, a) @ models.copies[0].body_parameters().ravel()
    expected = truth.torque_regressors(q, v, a) @ truth.body_parameters().ravel()
    assert np.abs(predicted - expected).max() <= 1e-4 * np.abs(expected).max()
    assert all(is_physical(b) for b in models.copies[0].body_parameters())


def _run_arm(overrides, seeds=2, cycles=12):
    config = fel.load_config("configs/arm.yaml", [f"run.cycles={cycles}"] + HEAVY_PLANT + overrides)
    result = fel.run(config, seeds=seeds)
    return result, result.feedback_per_cycle / result.feedback_per_cycle[:, :1]


def test_with_the_model_learned_the_arm_on_a_heavier_plant_reaches_one_percent(root, monkeypatch):
    """The heavier plant (robots/two_link_arm_plant_heavy.urdf): the plan alone floors above 1 % with its plan far
    from vertical; with the model learned, 1 % within 10 cycles and the plan within 0.02 rad of vertical."""
    monkeypatch.chdir(root)
    plan_only, ratio_plan = _run_arm([])
    assert (ratio_plan[:, -1] > 0.01).all() and (plan_only.target_error > 0.1).all()
    both, ratio = _run_arm(["learning.model.learn=true"])
    assert (ratio[:, :11].min(axis=1) < 0.01).all()
    assert (both.target_error < 0.02).all()
    mass = both.extras.rollouts_per_seed["model_mass"][:, -1]  # the upper link's mass (1.3 kg in the plant)
    assert np.abs(mass[:, 1] - 1.3).max() < 0.1 * 1.3


def test_a_sign_flipped_model_update_does_not_learn(root, monkeypatch):
    """The same run with the identification's torque sign flipped (its data then say the arm is its own negative)
    does not reach 1 %: the test above depends on the update's sign."""
    monkeypatch.chdir(root)
    original = ModelLearner.observe_cycle

    def flipped(self, cycle, q, v, q_end, v_end, torque, active):
        return original(self, cycle, q, v, q_end, v_end, -torque, active)

    monkeypatch.setattr(model_learning.ModelLearner, "observe_cycle", flipped)
    result, ratio = _run_arm(["learning.model.learn=true"])
    assert not ((ratio[:, :11].min(axis=1) < 0.01) & ~result.diverged).any()


def _captured_learners(monkeypatch) -> list[ModelLearner]:
    """Every ModelLearner built from here on (the run's own, to read what it learned)."""
    built: list[ModelLearner] = []
    original = ModelLearner.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        built.append(self)

    monkeypatch.setattr(ModelLearner, "__init__", init)
    return built


def _rigid_body(pi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """From a body's 10 parameters (Pinocchio's order, about the joint frame), written out here rather than taken
    from fel.model.inertial: its mass, the eigenvalues of its inertia about the centre of mass (ascending) and of its
    4x4 pseudo-inertia ``[[tr(I_O)/2 1 - I_O, m c], [m c^T, m]]``."""
    m, h = pi[0], pi[1:4]
    i_o = np.array([[pi[4], pi[5], pi[7]], [pi[5], pi[6], pi[8]], [pi[7], pi[8], pi[9]]])
    c = h / m
    i_c = i_o - m * (c @ c * np.eye(3) - np.outer(c, c))
    pseudo = np.block([[0.5 * np.trace(i_o) * np.eye(3) - i_o, h[:, None]], [h[None, :], np.array([[m]])]])
    return float(m), np.linalg.eigvalsh(i_c), np.linalg.eigvalsh(pseudo)


def _assert_physical(pi: np.ndarray) -> None:
    """Positive mass, a positive definite pseudo-inertia, principal moments about the centre of mass positive and
    meeting the triangle inequality (each at most the sum of the other two)."""
    mass, moments, pseudo = _rigid_body(pi)
    assert mass > 0 and pseudo.min() > 0 and moments.min() > 0, (mass, moments, pseudo)
    assert moments[2] <= moments[0] + moments[1], moments


def test_learned_friction_is_compensated_and_the_plan_stays_physical(root, monkeypatch):
    """A plant with joint friction (viscous 0.2 N m s/rad, Coulomb 0.2 N m on both joints, the model's URDF
    otherwise): the inertial model alone leaves the plan off vertical (0.039 rad measured); with
    learning.model.friction the friction is identified near the plant's coefficients, the inertial parameters stay the
    plant's, every learned body is a physical rigid body, and the plan is within 0.005 rad (0.0009 measured).

    Measured after 20 cycles: viscous 0.213, Coulomb 0.1655 on each joint (the two trade off against each other at
    the motion's speeds); every inertial parameter within 1.5e-4 of the plant's (inertia alone, with no friction
    term to take the friction: 5.4e-3). Asserted: friction within 0.07 of 0.2, parameters within 1e-3."""
    monkeypatch.chdir(root)
    friction = ["plant.friction={'*': {viscous: 0.2, coulomb: 0.2}}", "plant.friction_smoothing=0.1",
                "learning.model.friction_smoothing=0.1", "learning.model.learn=true", "run.cycles=20"]
    inertial = fel.run(fel.load_config("configs/arm.yaml", friction), seeds=1)
    assert inertial.target_error[0] > 0.02
    learners = _captured_learners(monkeypatch)
    config = fel.load_config("configs/arm.yaml", friction + ["learning.model.friction=true"])
    experiment = __import__("fel.runs.build", fromlist=["build_experiment"]).build_experiment(config)
    result = experiment.run([0], 20)
    assert result.target_error[0] < 0.005
    ratio = result.feedback_per_cycle[0] / result.feedback_per_cycle[0, 0]
    assert ratio.min() < 0.01
    (learner,) = learners
    viscous, coulomb, smoothing = learner.models.friction[0]
    assert smoothing == 0.1
    assert np.abs(viscous - 0.2).max() < 0.07 and np.abs(coulomb - 0.2).max() < 0.07, (viscous, coulomb)
    plant = Robot(root / "robots" / "two_link_arm.urdf").body_parameters()  # the plant's bodies: the URDF's
    learned = learner.models.copies[0].body_parameters()
    assert np.abs(learned - plant).max() < 1e-3, learned - plant
    for body in learned:
        _assert_physical(body)


def test_model_learning_off_is_bit_identical_and_never_builds_the_model_learner(root, monkeypatch):
    """With learning.model absent (configs/arm.yaml has none) or ``learn: false`` with every other model-learning
    setting changed, no model-learning machinery runs: ModelLearner and the per-seed models (SeedModels) are made to
    raise if built or used, and both runs go through on the shared model, to the same numbers bit for bit. (The same
    runs against each other alone would not tell a leak of model learning into the default path: both would take it.)
    """
    monkeypatch.chdir(root)

    def absent(*args, **kwargs):
        raise AssertionError("model learning's machinery was used in a run without model learning")

    monkeypatch.setattr(ModelLearner, "__init__", absent)
    monkeypatch.setattr(ModelLearner, "observe_cycle", absent)
    monkeypatch.setattr(SeedModels, "__init__", absent)
    default = fel.run(fel.load_config("configs/arm.yaml", ["run.cycles=8"]), seeds=2)
    assert "model" not in default.extras.summary_per_seed and "model_mass" not in default.extras.rollouts_per_seed
    settings = ["learning.model={learn: false, bodies: [upper_link], forgetting: 0.1, prior: 5.0, harmonics: null, "
                "friction: true, friction_smoothing: 1.0}"]
    off = fel.run(fel.load_config("configs/arm.yaml", ["run.cycles=8"] + settings), seeds=2)
    assert default.feedback_per_cycle[:, -1].max() < 0.1 * default.feedback_per_cycle[:, 0].min()  # it learned
    assert np.array_equal(default.feedback_per_cycle, off.feedback_per_cycle)
    assert np.array_equal(default.theta_final, off.theta_final)


def test_the_identified_bodies_are_in_the_summary(root, monkeypatch, tmp_path):
    """summary.json's ``model``: ``before`` is the model's URDF (mass, centre of mass, inertia about it, read from
    Pinocchio's model), ``after`` the learned body, which after 4 cycles on the heavier plant is near the plant's
    (robots/two_link_arm_plant_heavy.urdf): the upper link 1.287 kg for the plant's 1.3 kg, its first moment m c_x
    0.58497 kg m for 0.585, the lower link's m c_x + m_upper l 1.943 for 1.96 (the lower link's mass alone is not
    seen by a planar arm's torques: 1.12 for 1.2). ``mass_change`` is against the URDF, ``largest_mass_change_kg`` the
    largest; the rollouts' ``model_mass`` ends at the summary's masses."""
    monkeypatch.chdir(root)
    config = fel.load_config("configs/arm.yaml", ["run.cycles=4", "learning.model.learn=true"] + HEAVY_PLANT)
    result = fel.run(config, seeds=1)
    folder = fel.write_run_folder(result, config, tmp_path / "run")
    import json

    summary = json.loads((folder / "summary.json").read_text())
    model = Robot(root / "robots" / "two_link_arm.urdf").model
    plant = Robot(root / "robots" / "two_link_arm_plant_heavy.urdf").model
    bodies = summary["model"][0]
    assert list(bodies) == ["lower_link", "upper_link"]
    for joint, name in enumerate(bodies, start=1):
        truth = model.inertias[joint]
        before = bodies[name]["before"]
        assert before["mass"] == pytest.approx(truth.mass, rel=0, abs=1e-12)
        assert np.allclose(before["com"], truth.lever, rtol=0, atol=1e-12)
        assert np.allclose(before["inertia"], truth.inertia, rtol=0, atol=1e-12)
        change = bodies[name]["after"]["mass"] - truth.mass
        assert bodies[name]["mass_change"] == pytest.approx(change, rel=0, abs=1e-12)
    upper, lower = bodies["upper_link"]["after"], bodies["lower_link"]["after"]
    assert upper["mass"] == pytest.approx(plant.inertias[2].mass, rel=0.03, abs=0)
    first_moment = upper["mass"] * upper["com"][0]
    assert first_moment == pytest.approx(plant.inertias[2].mass * plant.inertias[2].lever[0], rel=2e-3, abs=0)
    length = 1.0  # the elbow 1 m along the lower link (both URDFs)
    seen = lower["mass"] * lower["com"][0] + upper["mass"] * length
    assert seen == pytest.approx(plant.inertias[1].mass * plant.inertias[1].lever[0] + plant.inertias[2].mass * length,
                                 rel=0.03, abs=0)
    largest = max(abs(b["after"]["mass"] - model.inertias[j].mass) for j, b in enumerate(bodies.values(), start=1))
    assert summary["largest_mass_change_kg"][0] == pytest.approx(largest, rel=0, abs=1e-12)
    assert summary["largest_mass_change_kg"][0] == pytest.approx(0.3, rel=0, abs=0.04)  # the plant's +0.3 kg upper link
    masses = np.load(folder / "rollouts.npz")["model_mass"]
    assert masses.shape == (1, 4, 2)
    assert np.allclose(masses[0, -1], [lower["mass"], upper["mass"]], rtol=0, atol=1e-12)


def test_unknown_bodies_and_the_pd_walker_are_refused(root):
    """(The LQR walkers learn their model: tests/test_walker_model_learning.py.)"""
    robot = Robot(root / "robots" / "two_link_arm.urdf")
    with pytest.raises(ConfigError, match="learning.model.bodies.*upper_lnk.*upper_link"):
        learned_bodies(ModelLearningConfig(learn=True, bodies=("upper_lnk",)), robot, "arm.yaml")
    from fel.runs.build import build_experiment

    walker = fel.load_config(root / "configs" / "biped.yaml", ["learning.model.learn=true"])
    with pytest.raises(ConfigError, match="learning.model.learn.*PD walker has neither"):
        build_experiment(walker)


@pytest.mark.slow
@pytest.mark.parametrize("urdf", ["two_link_arm_plant_heavy", "two_link_arm_plant_light"])
def test_acceptance_arm_on_a_mismatched_plant_20_seeds(root, monkeypatch, urdf):
    """Issue acceptance: masses +30/+20 % (and -30/-20 %), centres of mass moved: every seed at 1 % within 30
    cycles, forward trajectory within 0.02 rad."""
    monkeypatch.chdir(root)
    config = fel.load_config("configs/arm.yaml", ["run.cycles=30", f"plant.urdf=../robots/{urdf}.urdf",
                                                   "learning.model.learn=true"])
    result = fel.run(config, seeds=20)
    ratio = result.feedback_per_cycle / result.feedback_per_cycle[:, :1]
    assert (ratio.min(axis=1) < 0.01).all() and not result.diverged.any()
    assert (result.target_error < 0.02).all()


@pytest.mark.slow
def test_acceptance_ur5_with_a_payload_and_a_payload_picked_up(root, monkeypatch):
    """UR5, 1.5 kg 8 cm out on the flange and the forearm 15 % heavier: 1 % within 30 cycles, plans within 0.02 rad.
    Then 2 kg picked up at cycle 40: below 1 % of the first cycle again by cycle 60, plans within 0.02 rad."""
    monkeypatch.chdir(root)
    payload = ["plant.payload={frame: tool0, mass: 1.5, com: [0, 0, 0.08]}", "plant.mass_scale={forearm_link: 1.15}"]
    result = fel.run(fel.load_config("configs/ur5.yaml", ["run.cycles=30", "learning.model.learn=true"] + payload),
                     seeds=20)
    ratio = result.feedback_per_cycle / result.feedback_per_cycle[:, :1]
    assert (ratio.min(axis=1) < 0.01).all() and (result.target_error < 0.02).all()
    change = ["plant.changes=[{cycle: 40, payload: {frame: tool0, mass: 2.0, com: [0, 0, 0.08]}}]"]
    result = fel.run(fel.load_config("configs/ur5.yaml", ["run.cycles=61", "learning.model.learn=true"] + change),
                     seeds=20)
    ratio = result.feedback_per_cycle / result.feedback_per_cycle[:, :1]
    assert (ratio[:, 41:].min(axis=1) < 0.01).all() and (result.target_error < 0.02).all()


@pytest.mark.slow
def test_acceptance_noise_500_cycles(root, monkeypatch):
    """Noise q_std 1e-3 rad, v_std 1e-2 rad/s on the heavier plant, 500 cycles: no divergence, every body physical,
    the masses settle (spread over the last 100 cycles under 5 %)."""
    monkeypatch.chdir(root)
    config = fel.load_config("configs/arm.yaml", ["run.cycles=500", "learning.model.learn=true",
                                                   "plant.noise={q_std: 1e-3, v_std: 1e-2}"] + HEAVY_PLANT)
    result = fel.run(config, seeds=20)
    assert not result.diverged.any()
    mass = result.extras.rollouts_per_seed["model_mass"][:, -100:]
    assert ((mass.max(axis=1) - mass.min(axis=1)) / mass.mean(axis=1) < 0.05).all()
    for seed in result.extras.summary_per_seed["model"]:
        for body in seed.values():
            assert body["after"]["mass"] > 0 and np.linalg.eigvalsh(np.array(body["after"]["inertia"])).min() > 0
