"""MuJoCo as an independent engine (fel/plant/mujoco_plant.py), checked against Pinocchio: the model MuJoCo builds
from the URDF (total mass, mass matrix), one engine step against fel's RK4/ABA engine (with friction, from states
outside the URDF's joint limits), and the shipped configs' feedback on both engines."""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import fel
import fel.plant
from fel.config.plant import Payload, Perturbation
from fel.errors import ConfigError
from fel.model.library import example_robot_data_urdfs
from fel.model.robot import Robot
from fel.plant import mujoco_plant
from fel.plant.description import perturbed_urdf
from fel.plant.mujoco_plant import MujocoEngine, build_model
from fel.plant.pinocchio_plant import PinocchioEngine
from fel.runs.build import build_experiment

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = {"arm": ROOT / "robots" / "two_link_arm.urdf", "ur5": example_robot_data_urdfs()["ur5_robot"],
          "panda": example_robot_data_urdfs()["panda"]}
PERTURBED = {"arm": Perturbation(mass_scale=(("upper_link", 1.3),), payload=Payload("upper_link", 0.7, (1.0, 0, 0))),
             "ur5": Perturbation(payload=Payload("tool0", 1.5, (0.0, 0.02, 0.08))),
             "panda": Perturbation(mass_scale=(("*", 1.1),), payload=Payload("panda_hand", 0.5, (0.0, 0.0, 0.1)))}


def _robot_and_text(name: str, perturbed: bool, tmp_path: Path) -> tuple[Robot, str]:
    path = ROBOTS[name]
    text = perturbed_urdf(path, PERTURBED[name], None) if perturbed else path.read_text()
    written = tmp_path / path.name
    written.write_text(text)
    return Robot(written), text


@pytest.mark.parametrize("perturbed", [False, True], ids=["urdf", "payload_and_mass_scale"])
@pytest.mark.parametrize("name", list(ROBOTS))
def test_mujocos_model_has_pinocchios_mass_and_mass_matrix(name, perturbed, tmp_path):
    """From the same URDF text: the moving mass (links fixed to a moving body, the payload point mass, merged into it)
    to 1e-12 relative, and M(q) at three configurations, reordered by joint name, to 1e-12 of its largest entry."""
    robot, text = _robot_and_text(name, perturbed, tmp_path)
    model, qpos, qvel = build_model(text, robot.joint_names)
    reference = pin.buildModelFromXML(text)
    moving = model.body_weldid != 0  # bodies not welded to the world
    pin_mass = sum(reference.inertias[i].mass for i in range(1, reference.njoints))
    assert model.body_mass[moving].sum() == pytest.approx(pin_mass, rel=1e-12, abs=0)
    if perturbed:  # the perturbation is in the text both read
        assert pin_mass > sum(Robot(ROBOTS[name]).model.inertias[i].mass for i in range(1, reference.njoints)) + 0.4
    data, rng = mujoco.MjData(model), np.random.default_rng(1)
    for _ in range(3):
        q = rng.uniform(-2.0, 2.0, robot.nv)
        data.qpos[qpos] = q
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        expected = pin.crba(reference, reference.createData(), q)
        assert np.abs(full[np.ix_(qvel, qvel)] - expected).max() <= 1e-12 * np.abs(expected).max()


def test_the_urdf_import_is_a_torque_driven_twin():
    """What MuJoCo's URDF import adds is undone: no limits, clamps, damping, equalities (the Panda's mimic) or geoms;
    RK4, Pinocchio's gravity, one unclamped gear-1 motor per joint in fel's order."""
    robot = Robot(ROBOTS["panda"])
    model, _, qvel = build_model(ROBOTS["panda"].read_text(), robot.joint_names)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.array_equal(model.opt.gravity, [0.0, 0.0, -9.81])
    assert not model.jnt_limited.any() and not model.jnt_actfrclimited.any()
    assert not model.dof_damping.any() and not model.dof_frictionloss.any() and not model.dof_armature.any()
    assert model.neq == 0 and model.ngeom == 0 and model.nmesh == 0
    assert model.nu == robot.nv and not model.actuator_ctrllimited.any() and not model.actuator_forcelimited.any()
    assert np.array_equal(model.actuator_trntype, np.full(robot.nv, mujoco.mjtTrn.mjTRN_JOINT))
    assert np.array_equal(model.actuator_gear[:, 0], np.ones(robot.nv))
    assert np.array_equal(model.jnt_dofadr[model.actuator_trnid[:, 0]], qvel)  # motor i drives fel's joint i


@pytest.mark.parametrize("name", list(ROBOTS))
def test_a_step_matches_fels_engine_with_friction_and_beyond_the_limits(name, tmp_path):
    """50 control steps of 10 ms in 2 RK4 substeps of S = 3 copies, from states outside the URDF's joint ranges, under
    random torques, with viscous and Coulomb friction: MuJoCo's passive callback runs in every RK4 stage as fel's
    friction does, so the states agree to 1e-9 rad, 1e-8 rad/s; friction moves them by more than 1e-3."""
    robot, text = _robot_and_text(name, True, tmp_path)
    viscous, coulomb = np.full(robot.nv, 0.2), np.full(robot.nv, 0.3)
    rng = np.random.default_rng(2)
    q0 = rng.uniform(-4.0, 4.0, (3, robot.nv))
    v0 = rng.uniform(-1.0, 1.0, (3, robot.nv))
    tau = rng.uniform(-2.0, 2.0, (3, robot.nv))
    states = {}
    for key, engine in {"mujoco": MujocoEngine(text, robot, 3, viscous, coulomb, 0.05),
                        "pinocchio": PinocchioEngine(robot.model, 3, viscous, coulomb, 0.05),
                        "frictionless": MujocoEngine(text, robot, 3, None, None, 0.05)}.items():
        q, v = q0.copy(), v0.copy()
        for _ in range(50):
            engine.step(q, v, tau, 0.01, 2)
        states[key] = q, v
    (q_mj, v_mj), (q_pin, v_pin) = states["mujoco"], states["pinocchio"]
    assert np.abs(q_mj - q_pin).max() < 1e-9 and np.abs(v_mj - v_pin).max() < 1e-8
    assert np.abs(states["frictionless"][1] - v_pin).max() > 1e-3


def test_the_friction_callback_is_the_engines_own_and_is_restored():
    """The process-global passive callback: the previous one is back after a step and is not called for the engine's
    model; while the engine steps, another model's passive forces go to the previous callback, untouched."""
    robot = Robot(ROBOTS["arm"])
    text = ROBOTS["arm"].read_text()
    engine = MujocoEngine(text, robot, 1, np.full(2, 0.5), np.full(2, 0.5), 0.05)
    other, _, _ = build_model(text, robot.joint_names)
    calls = []

    def previous(model, data):
        calls.append(mujoco_plant.model_address(model))

    mujoco.set_mjcb_passive(previous)
    try:
        engine.step(np.zeros((1, 2)), np.ones((1, 2)), np.zeros((1, 2)), 0.01, 1)
        assert mujoco.get_mjcb_passive() is previous and not calls
        own, theirs = mujoco.MjData(engine.model), mujoco.MjData(other)
        own.qvel[:] = theirs.qvel[:] = 1.0
        with mujoco_plant._friction_callback(mujoco_plant.model_address(engine.model), engine._friction):  # noqa: SLF001 - the callback is the point
            mujoco.mj_forward(other, theirs)
            mujoco.mj_forward(engine.model, own)
        assert calls == [mujoco_plant.model_address(other)] and not theirs.qfrc_passive.any()
        np.testing.assert_allclose(own.qfrc_passive, -0.5 - 0.5 * np.tanh(1.0 / 0.05), rtol=1e-15, atol=0)
        assert mujoco.get_mjcb_passive() is previous
    finally:
        mujoco.set_mjcb_passive(None)


def test_engines_with_different_friction_step_in_threads_as_alone():
    """Two engines (different friction), built and stepped at once from two threads, give exactly what each gives
    alone (the process-global callback is never the other engine's, and compiles wait for the friction steps)."""
    robot = Robot(ROBOTS["arm"])
    text = ROBOTS["arm"].read_text()

    def run(friction: float) -> np.ndarray:
        engine = MujocoEngine(text, robot, 4, np.full(2, friction), np.full(2, friction), 0.05)
        q, v = np.full((4, 2), 0.3), np.full((4, 2), 1.0)
        for _ in range(200):
            engine.step(q, v, np.zeros((4, 2)), 0.01, 2)
        return v

    alone = [run(0.1), run(0.4)]
    with ThreadPoolExecutor(2) as pool:
        together = list(pool.map(run, [0.1, 0.4]))
    assert np.array_equal(together[0], alone[0]) and np.array_equal(together[1], alone[1])
    assert np.abs(alone[0] - alone[1]).max() > 0.1
    assert mujoco.get_mjcb_passive() is None


def _feedback(path: Path, cycles: int, overrides: list[str]) -> np.ndarray:
    config = fel.load_config(path, [f"run.cycles={cycles}", *overrides])
    return fel.run(config, seeds=2).feedback_per_cycle


@pytest.mark.parametrize(("config", "cycles"), [("arm", 4), ("ur5", 4), ("panda", 2)])
def test_the_shipped_configs_learn_the_same_on_either_engine(config, cycles):
    """The issue's acceptance: feedback_per_cycle on MuJoCo equals the default engine's to 1e-6 relative (2 seeds)."""
    path = ROOT / "configs" / f"{config}.yaml"
    default = _feedback(path, cycles, [])
    other = _feedback(path, cycles, ["plant.engine=mujoco"])
    assert np.all(np.isfinite(default)) and np.all(default > 0)
    np.testing.assert_allclose(other, default, rtol=1e-6, atol=0)


def test_a_perturbed_plant_learns_the_same_on_either_engine():
    """The arm with a payload, a mass scaling and joint friction: both engines agree to 1e-6 relative, and the
    perturbations change the feedback by more than 1 % (so they are in effect)."""
    path = ROOT / "configs" / "arm.yaml"
    perturbed = ["plant.payload={frame: upper_link, mass: 0.5, com: [1.0, 0, 0]}", "plant.mass_scale={lower_link: 1.2}",
                 "plant.friction={'*': {viscous: 0.2, coulomb: 0.3}}", "plant.friction_smoothing=0.05"]
    plain = _feedback(path, 3, [])
    pinocchio = _feedback(path, 3, perturbed)
    other = _feedback(path, 3, [*perturbed, "plant.engine=mujoco"])
    np.testing.assert_allclose(other, pinocchio, rtol=1e-6, atol=0)
    assert np.abs(pinocchio / plain - 1).max() > 0.01


def test_a_missing_mujoco_is_a_config_error_naming_the_fix(monkeypatch):
    """Without the optional package, plant.engine: mujoco fails where the engine is built, naming the key and the
    install command."""
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    monkeypatch.delitem(sys.modules, "fel.plant.mujoco_plant")
    monkeypatch.setattr(fel.plant, "mujoco_plant", sys.modules.get("fel.plant.mujoco_plant"), raising=False)
    config = fel.load_config(ROOT / "configs" / "arm.yaml", ["plant.engine=mujoco", "run.cycles=2"])
    with pytest.raises(ConfigError, match=r"(?s)plant\.engine.*MuJoCo is not installed.*pip install '\.\[mujoco\]'"):
        fel.run(config, seeds=1)


def test_a_walker_builds_on_the_mujoco_engine():
    """A walker with plant.engine: mujoco is built on MuJoCo's ground (tests/test_walker_mujoco.py tests the walks)."""
    config = fel.load_config(ROOT / "configs" / "biped.yaml", ["plant.engine=mujoco"])
    experiment = build_experiment(config)
    experiment.run(seeds=[0], cycles=1)
    assert experiment.ground is not None and experiment.ground.model.ngeom == 3  # two feet and the floor
