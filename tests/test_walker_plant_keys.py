"""The ``plant:`` keys of a walker's world (fel/walker/world.py; issue 28 item 2): the latency of the torque, the noise
on what the controller measures, joint friction in the plant only, and changes of the walker at a cycle, on fel's
ground (the pinned biped) and on MuJoCo's; bad values refused as the arms' are."""

from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import pytest

from fel.config.core import load_config
from fel.plant.world import NOISE_STREAM
from fel.walker.experiment import WalkerExperiment
from fel.walker.mujoco_ground import MujocoGround
from fel.walker.plant import WalkerPlant
from tests.test_input_errors import fails_cleanly

ROOT = Path(__file__).resolve().parents[1]
BIPED = ROOT / "configs" / "biped.yaml"
RABBIT = ROOT / "robots" / "rabbit.urdf"
JOINTS = ["base_x", "base_z", "base_pitch", "left_hip", "left_knee", "right_hip", "right_knee"]


def _biped(*overrides: str) -> WalkerExperiment:
    return WalkerExperiment(load_config(BIPED, ["run.save_cycles=[0, 1, 2]", *overrides]))


def _spy(monkeypatch) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Every call of the plant's step on fel's ground: the world's torque and the true state it starts from."""
    calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    original = WalkerPlant.step_many

    def step_many(self, q, v, tau, seeds, *args):
        if seeds:  # (a fallen seed is stepped no more)
            calls.append((tau[seeds].copy(), q[seeds].copy(), v[seeds].copy()))
        return original(self, q, v, tau, seeds, *args)

    monkeypatch.setattr(WalkerPlant, "step_many", step_many)
    return calls


def _commanded(result, cycle: int = 0) -> np.ndarray:
    """The joints' torque the controller commanded at each step of a saved cycle (S, N, nv) [N m]: the sum of the
    logged feedforward and feedback, equal to the commanded torque up to the round-off of that sum (4e-16 relative
    measured: hence rtol 1e-13 where it is compared, far below the 1e-3 relative change from one step to the next)."""
    saved = result.saved[cycle]
    return saved.u_ff + saved.u_fb


@pytest.mark.parametrize("latency", [0, 3])
def test_the_worlds_torque_is_the_controllers_delayed_by_l_steps(monkeypatch, latency):
    """On fel's ground the torque the plant integrates over step k is the one the controller commanded at k - L,
    exactly (the first command held before it has arrived)."""
    calls = _spy(monkeypatch)
    result = _biped(f"plant.latency_steps={latency}").run([0], 1)
    world = np.array([tau[0] for tau, _, _ in calls])
    commanded = _commanded(result)[0][:len(world)]
    assert len(world) > 20
    held = np.concatenate([np.repeat(commanded[:1], latency, axis=0), commanded[:len(world) - latency]])
    np.testing.assert_allclose(world, held, rtol=1e-13, atol=1e-9)
    if latency:
        assert np.abs(world[latency:] - commanded[latency:]).max() > 1e-3  # not the undelayed torque
        late = np.concatenate([np.repeat(commanded[:1], latency - 1, axis=0), commanded[:len(world) - latency + 1]])
        assert np.abs(world - late).max() > 1e-3  # nor the one delayed by L - 1


def test_on_mujoco_the_worlds_torque_is_delayed_too(monkeypatch):
    """The biped on MuJoCo's ground, L = 2: the torque given to MuJoCo at step k is the one commanded at k - 2 (over
    the steps before it falls, as it does: this latency is too much for its gains)."""
    calls: list[np.ndarray] = []
    original = MujocoGround.step

    def step(self, s, q, v, tau, dt):
        calls.append(np.array(tau, dtype=float))
        return original(self, s, q, v, tau, dt)

    monkeypatch.setattr(MujocoGround, "step", step)
    config = load_config(BIPED, ["plant.engine=mujoco", "plant.latency_steps=2", "run.save_cycles=[0]"])
    result = WalkerExperiment(config).run([0], 1)
    world = np.array(calls)
    commanded = _commanded(result)[0][:len(world)]
    assert len(world) > 20
    held = np.concatenate([commanded[:1], commanded[:1], commanded[:len(world) - 2]])
    np.testing.assert_allclose(world, held, rtol=1e-13, atol=1e-9)


def test_the_controller_measures_the_plants_state_plus_the_seeds_own_noise(monkeypatch):
    """With q_std 1e-3 rad, v_std 1e-2 rad/s, what the controller logs as measured (``q``, ``v`` of the saved cycle)
    is the plant's true state at the step's start plus exactly the noise of the seed's own stream
    (SeedSequence([seed, NOISE_STREAM]), one row per step), so the plant's state carries none of it; the noise's std
    over the cycle's 200 steps x 5 coordinates (1000 samples: the std's relative sampling error is 2.2 %) is within
    10 % of the stated one."""
    calls = _spy(monkeypatch)
    result = _biped("plant.noise={q_std: 1e-3, v_std: 1e-2}").run([7], 1)
    saved = result.saved[0]
    steps, nv = saved.q.shape[1:]
    true_q = np.array([q[0] for _, q, _ in calls])
    true_v = np.array([v[0] for _, _, v in calls])
    n = len(true_q)
    assert n == steps  # the walker stood the whole cycle
    rng = np.random.default_rng(np.random.SeedSequence([7, NOISE_STREAM]))
    noise = rng.standard_normal((steps + 1, 2 * nv)) * np.repeat([1e-3, 1e-2], nv)
    np.testing.assert_allclose(saved.q[0] - true_q, noise[:n, :nv], rtol=0, atol=1e-12)
    np.testing.assert_allclose(saved.v[0] - true_v, noise[:n, nv:], rtol=0, atol=1e-12)
    np.testing.assert_allclose([(saved.q[0] - true_q).std(), (saved.v[0] - true_v).std()], [1e-3, 1e-2],
                               rtol=0.1, atol=0)


def _energy(model: pin.Model, data, q: np.ndarray, v: np.ndarray) -> float:
    """Kinetic plus potential energy [J] of the walker at ``q, v``."""
    return float(pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q))


def test_joint_friction_dissipates_the_plants_energy_at_the_rate_v_f_of_v():
    """A passive 0.1 s of the pinned biped (no torque, the stance foot pinned: the contact does no work) with viscous
    0.05 N m s/rad and Coulomb 0.02 N m (v_s 0.1 rad/s) on its hips: the energy lost equals the friction's work
    ``int v . f(v) dt`` (trapezoid over 1 ms samples, RK4 at 0.25 ms) within 1e-4 relative; without friction the
    energy stays within 1e-9 relative of its start; the model's plant (the controller's) has none."""
    friction = "plant.friction={\"*\": {viscous: 0.05, coulomb: 0.02}}"
    experiment = _biped(friction, "plant.friction_smoothing=0.1", "control.substeps=4")
    plant, pinned = experiment.plant, experiment.pinned
    assert plant.friction is not None and experiment.model_plant.friction is None
    viscous, coulomb, smoothing = plant.friction
    np.testing.assert_allclose(viscous, [0, 0, 0, 0.05, 0.05], rtol=0, atol=0)  # "*": the hips, not the base
    state = pinned.state(np.array([0.15, -0.15, 0.05]), np.array([-1.0, 1.5, 0.8]), np.zeros(3), "left",
                         np.zeros(2))
    data = plant.model.createData()
    for plant_under_test, expect_loss in ((plant, True), (experiment.model_plant, False)):
        q, v = state.q.copy(), state.v.copy()
        start, work, rate = _energy(plant_under_test.model, data, q, v), 0.0, None
        for _ in range(100):
            power = float(v @ (viscous * v + coulomb * np.tanh(v / smoothing)))
            plant_under_test.step(q, v, np.zeros_like(q), "left", 1e-3, 4)
            after = float(v @ (viscous * v + coulomb * np.tanh(v / smoothing)))
            work += 0.5e-3 * (power + after)
            rate = after
        change = _energy(plant_under_test.model, data, q, v) - start
        if expect_loss:
            assert rate > 0 and work > 1e-3
            np.testing.assert_allclose(-change, work, rtol=1e-4, atol=0)
        else:
            np.testing.assert_allclose(change, 0.0, rtol=0, atol=1e-9 * abs(start))


def test_on_mujoco_joint_friction_is_damping_plus_the_coulomb_torque():
    """RABBIT in the air (no contact) for one control step of 1 ms from the same state, with friction (viscous 0.5
    N m s/rad, Coulomb 0.2 N m, v_s 0.5 rad/s on the legs' joints) and without: the difference of the velocities is
    ``-dt M^-1 f(v)`` to first order in dt (rtol 5 %: v changes by ~1 % over the step); the base's dofs get no
    friction."""
    joint = np.array([0, 0, 0, 1, 1, 1, 1], dtype=float)
    friction = (0.5 * joint, 0.2 * joint, 0.5)
    grounds = [MujocoGround(RABBIT.read_text(), JOINTS, {"left": "left_foot", "right": "right_foot"}, 0.8, 1,
                            joint_friction=f) for f in (friction, None)]
    q0 = np.array([0.0, 2.0, 0.1, 0.3, -0.4, -0.2, 0.5])
    v0 = np.array([0.3, 0.0, 0.5, -1.0, 2.0, 1.5, -0.8])
    ends = []
    for ground in grounds:
        q, v = q0.copy(), v0.copy()
        ground.reset(0, q, v)
        ground.step(0, q, v, np.zeros(7), 1e-3)
        ends.append(v)
    model = pin.buildModelFromUrdf(str(RABBIT))
    mass = pin.crba(model, model.createData(), q0)
    expected = -1e-3 * np.linalg.solve(mass, friction[0] * v0 + friction[1] * np.tanh(v0 / friction[2]))
    np.testing.assert_allclose(ends[0] - ends[1], expected, rtol=0.05, atol=1e-6)


def test_a_change_at_cycle_2_alters_the_plant_from_cycle_2_on_and_not_before():
    """A 3 kg payload on the torso from cycle 2: cycles 0 and 1 are bit-identical to the run without it, cycle 2
    is not, and the plant integrated from cycle 2 is 3 kg heavier."""
    change = "plant.changes=[{cycle: 2, payload: {frame: torso, mass: 3.0, com: [0, 0, 0.2]}}]"
    plain, changed = _biped(), _biped(change)
    runs = [e.run([0], 3) for e in (plain, changed)]
    for cycle in (0, 1):
        np.testing.assert_allclose(runs[1].saved[cycle].q, runs[0].saved[cycle].q, rtol=0, atol=0)
    assert np.nanmax(np.abs(runs[1].saved[2].q - runs[0].saved[2].q)) > 1e-6
    masses = [sum(i.mass for i in p.model.inertias) for p in (changed.world.plant_at(1), changed.plant)]
    np.testing.assert_allclose(masses[1] - masses[0], 3.0, rtol=1e-12, atol=0)


def test_on_mujoco_a_change_rebuilds_the_walker_from_its_cycle():
    """The biped on MuJoCo with its torso 20 % heavier from cycle 1: cycle 0 bit-identical to the run without, cycle
    1 not; MuJoCo's model from cycle 1 carries the torso's extra 20 %."""
    base = ["plant.engine=mujoco", "run.save_cycles=[0, 1]"]
    plain = WalkerExperiment(load_config(BIPED, base))
    changed = WalkerExperiment(load_config(BIPED, [*base, "plant.changes=[{cycle: 1, mass_scale: {torso: 1.2}}]"]))
    runs = [e.run([0], 2) for e in (plain, changed)]
    assert not runs[0].diverged.any()
    np.testing.assert_allclose(runs[1].saved[0].q, runs[0].saved[0].q, rtol=0, atol=0)
    assert np.nanmax(np.abs(runs[1].saved[1].q - runs[0].saved[1].q)) > 1e-6
    torso = sum(float(link.find("inertial/mass").get("value")) for link in
                ElementTree.parse(plain.robot.urdf).getroot().iter("link") if link.get("name") == "torso")
    assert torso > 0
    np.testing.assert_allclose(changed.ground.model.body_mass.sum() - plain.ground.model.body_mass.sum(),
                               0.2 * torso, rtol=1e-9, atol=0)


@pytest.mark.parametrize(("override", "expected"), [
    ('plant.friction={left_hp: {viscous: 0.1}}', ["plant.friction.left_hp", "did you mean 'left_hip'"]),
    ('plant.friction={"*": {viscous: 0.1, coulomb: 5.0}}', ["plant.friction", "too fast for RK4",
                                                            "raise control.substeps"]),
    ("plant.latency_steps=-1", ["plant.latency_steps"]),
    ("plant.noise={q_std: -1e-3}", ["plant.noise.q_std"]),
    ("plant.changes=[{cycle: 5, payload: {frame: torso, mass: 1}}]", ["plant.changes", "would never happen"]),
    ("plant.changes=[{cycle: 1, payload: {frame: torsoo, mass: 1}}]", ["plant.changes[0].payload"]),
])
def test_bad_walker_plant_values_are_refused_by_the_cli(tmp_path, capsys, override, expected):
    fails_cleanly(capsys, tmp_path, ["run", str(BIPED), "--set", override], *expected)


def test_on_mujoco_too_stiff_coulomb_friction_is_refused_with_the_smoothing_that_passes(tmp_path, capsys):
    err = fails_cleanly(capsys, tmp_path, ["run", str(BIPED), "--set", "plant.engine=mujoco", "--set",
                                           'plant.friction={"*": {coulomb: 50.0}}', "--set",
                                           "plant.friction_smoothing=0.001"],
                        "plant.friction", "MuJoCo's explicit step", "raise plant.friction_smoothing to")
    smoothing = float(err.split("raise plant.friction_smoothing to ")[1].split()[0])
    WalkerExperiment(load_config(BIPED, ["plant.engine=mujoco", 'plant.friction={"*": {coulomb: 50.0}}',
                                         f"plant.friction_smoothing={smoothing}"]))
