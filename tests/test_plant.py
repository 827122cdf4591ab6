"""The plant that is not the model (fel.plant, fel.config.plant): each perturbation against an independent
reference (closed forms of the two-link arm, the energy balance, the formula of the friction law, an instrumented
fake engine), the refusals of bad plant values through the CLI, and ``plant:`` absent bit-identical.

The arm (robots/two_link_arm.urdf): two uniform rods of m = 1 kg, l = 1 m, centre of mass at l / 2, I_yy =
0.08333333333 kg m^2 about it; both joints turn about -y, q1 from the horizontal, q2 relative, gravity 9.81 m/s^2
along -z. With a point mass m_p at the tip (l along the upper link's x axis) the closed forms are

    g1 = g [(m1 c1 + (m2 + m_p) l1) cos q1 + (m2 c2 + m_p l2) cos(q1 + q2)],   g2 = g (m2 c2 + m_p l2) cos(q1 + q2)
    M22 = I2 + m2 c2^2 + m_p l2^2,  M12 = M22 + (m2 c2 + m_p l2) l1 cos q2,
    M11 = I1 + m1 c1^2 + M22 + (m2 + m_p) l1^2 + 2 (m2 c2 + m_p l2) l1 cos q2.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import fel
from fel.check.sampled_loop import nominal_configuration
from fel.cli import main
from fel.config.core import load_config
from fel.config.plant import JointFriction, Payload, Perturbation, PlantChange, PlantConfig
from fel.control.feedback import build_feedback_law
from fel.errors import ConfigError
from fel.experiment import FixedBaseExperiment
from fel.model.robot import Robot
from fel.plant.description import perturbed_urdf
from fel.plant.engine import Engine
from fel.plant.pinocchio_plant import PinocchioEngine
from fel.plant.world import World, build_world, check_plant, engine_factory
from tests.test_input_errors import fails_cleanly

ROOT = Path(__file__).resolve().parent.parent
ARM_URDF = ROOT / "robots" / "two_link_arm.urdf"
ARM = ROOT / "configs" / "arm.yaml"
G = 9.81  # [m/s^2]
M1 = M2 = 1.0  # [kg]
L1 = L2 = 1.0  # [m]
C1 = C2 = 0.5  # [m]
I_YY = 0.08333333333  # [kg m^2] about the centre of mass, as in the URDF
CONFIGURATIONS = [np.array([0.3, -0.7]), np.array([1.2, 0.4]), np.array([-2.0, 2.5])]


def arm_model(perturbation: Perturbation) -> pin.Model:
    return pin.buildModelFromXML(perturbed_urdf(ARM_URDF, perturbation, None))


def closed_form(q: np.ndarray, tip_mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Gravity torque (2,) [N m] and mass matrix (2, 2) [kg m^2] of the arm with a point mass at the tip."""
    q1, q2 = q
    upper = M2 * C2 + tip_mass * L2
    g1 = G * ((M1 * C1 + (M2 + tip_mass) * L1) * np.cos(q1) + upper * np.cos(q1 + q2))
    g2 = G * upper * np.cos(q1 + q2)
    m22 = I_YY + M2 * C2**2 + tip_mass * L2**2
    m12 = m22 + upper * L1 * np.cos(q2)
    m11 = I_YY + M1 * C1**2 + m22 + (M2 + tip_mass) * L1**2 + 2 * upper * L1 * np.cos(q2)
    return np.array([g1, g2]), np.array([[m11, m12], [m12, m22]])


def arm_config(tmp_path: Path, plant: str, run: str = "") -> Path:
    """configs/arm.yaml with a plant section (YAML flow text) and, optionally, a run section."""
    text = ARM.read_text().replace("../robots/two_link_arm.urdf", ARM_URDF.as_posix())
    path = tmp_path / "arm.yaml"
    path.write_text(text + f"plant: {plant}\n" + (f"{run}\n" if run else ""))
    return path


# ---------------------------------------------------------------------------------------------------- payload


@pytest.mark.parametrize("tip_mass", [0.0, 0.7, 2.5])
def test_a_payload_at_the_tip_matches_the_closed_form(tip_mass):
    """Total mass, gravity torque and mass matrix of the perturbed URDF's model against the closed form, to 1e-12."""
    payload = Payload(frame="upper_link", mass=tip_mass, com=(L2, 0.0, 0.0)) if tip_mass else None
    model = arm_model(Perturbation(payload=payload))
    data = model.createData()
    assert np.linalg.norm(model.gravity.linear) == pytest.approx(G, rel=0, abs=1e-15)
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(M1 + M2 + tip_mass, rel=0, abs=1e-12)
    for q in CONFIGURATIONS:
        gravity, mass = closed_form(q, tip_mass)
        np.testing.assert_allclose(pin.computeGeneralizedGravity(model, data, q), gravity, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pin.crba(model, data, q), mass, rtol=0, atol=1e-12)


def test_a_payloads_com_is_in_its_links_frame():
    """A payload m_p at com (0.3, 0, 0.2) in the lower link's frame sits at height 0.3 sin q1 + 0.2 cos q1, so it
    adds m_p g (0.3 cos q1 - 0.2 sin q1) to the shoulder's gravity torque and nothing to the elbow's (1e-12)."""
    mass = 1.5
    bare, loaded = arm_model(Perturbation()), arm_model(
        Perturbation(payload=Payload(frame="lower_link", mass=mass, com=(0.3, 0.0, 0.2))))
    for q in CONFIGURATIONS:
        added = (pin.computeGeneralizedGravity(loaded, loaded.createData(), q)
                 - pin.computeGeneralizedGravity(bare, bare.createData(), q))
        np.testing.assert_allclose(added, [mass * G * (0.3 * np.cos(q[0]) - 0.2 * np.sin(q[0])), 0.0],
                                   rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------------- mass_scale


def test_mass_scale_scales_masses_and_inertias_with_a_default_and_a_named_link():
    """``"*": 2`` doubles the lower link, ``upper_link: 3`` triples the upper one: mass and rotational inertia about
    the centre of mass scale, the centre of mass stays (1e-12)."""
    bare = arm_model(Perturbation())
    scaled = arm_model(Perturbation(mass_scale=(("*", 2.0), ("upper_link", 3.0))))
    for joint, factor in ((1, 2.0), (2, 3.0)):
        before, after = bare.inertias[joint], scaled.inertias[joint]
        assert after.mass == pytest.approx(factor * before.mass, rel=0, abs=1e-12)
        np.testing.assert_allclose(after.inertia, factor * before.inertia, rtol=0, atol=1e-12)
        np.testing.assert_allclose(after.lever, before.lever, rtol=0, atol=1e-12)


def test_an_unknown_link_in_mass_scale_names_the_key_with_a_suggestion():
    with pytest.raises(ConfigError) as caught:
        perturbed_urdf(ARM_URDF, Perturbation(mass_scale=(("uper_link", 1.1),)), "arm.yaml")
    assert caught.value.key == "plant.mass_scale.uper_link"
    assert "did you mean 'upper_link'" in str(caught.value)


# ---------------------------------------------------------------------------------------------------- friction


def energy(model: pin.Model, q: np.ndarray, v: np.ndarray) -> float:
    data = model.createData()
    return float(0.5 * v @ pin.crba(model, data, q) @ v + pin.computePotentialEnergy(model, data, q))


def test_viscous_friction_dissipates_energy_at_the_rate_v_b_v():
    """A passive arm with viscous friction B = diag(0.3, 0.1): dE/dt (central differences of the Pinocchio energy
    along the engine's motion, dt = 1 ms) equals -v^T B v to 1e-4 of its largest value over 0.5 s."""
    model = arm_model(Perturbation())
    viscous = np.array([0.3, 0.1])
    engine = PinocchioEngine(model, 1, viscous=viscous, coulomb=np.zeros(2))
    dt, steps = 1e-3, 500
    q, v = np.array([[0.4, 0.9]]), np.array([[1.0, -2.0]])
    states = [(q[0].copy(), v[0].copy())]
    for _ in range(steps):
        engine.step(q, v, np.zeros((1, 2)), dt, 1)
        states.append((q[0].copy(), v[0].copy()))
    e = np.array([energy(model, *s) for s in states])
    rate = (e[2:] - e[:-2]) / (2 * dt)
    expected = np.array([-s[1] @ np.diag(viscous) @ s[1] for s in states[1:-1]])
    assert np.abs(expected).max() > 0.5  # the test measures something
    np.testing.assert_allclose(rate, expected, rtol=0, atol=1e-4 * np.abs(expected).max())


def test_coulomb_friction_follows_the_tanh_law_at_one_step():
    """The engine's acceleration with Coulomb friction c = (0.5, 0.2), v_s = 0.05 is ABA of
    tau - c tanh(v / v_s), at velocities inside and beyond the smoothing (1e-12)."""
    model = arm_model(Perturbation())
    coulomb, smoothing = np.array([0.5, 0.2]), 0.05
    engine = PinocchioEngine(model, 2, viscous=np.zeros(2), coulomb=coulomb, smoothing=smoothing)
    q = np.array([[0.3, -0.7], [1.2, 0.4]])
    v = np.array([[0.02, -0.04], [0.3, -1.0]])
    tau = np.array([[1.0, -2.0], [0.5, 0.1]])
    acc = engine.accelerations(q, v, tau).copy()
    for s in range(2):
        friction = coulomb * np.tanh(v[s] / smoothing)
        np.testing.assert_allclose(acc[s], pin.aba(model, model.createData(), q[s], v[s], tau[s] - friction),
                                   rtol=0, atol=1e-12)


def friction_config(tmp_path: Path, friction: str, smoothing: float, rate: int = 100):
    path = arm_config(tmp_path, f"{{friction: {friction}, friction_smoothing: {smoothing}}}")
    return load_config(path, [f"control.rate_hz={rate}"])


def elbow_decay_rate(q: np.ndarray) -> float:
    """lambda_max(M^-1 D) [1/s per N m s/rad] for D = diag(0, 1) on the arm: the elbow's (M^-1)_22."""
    model = arm_model(Perturbation())
    return float(np.linalg.inv(pin.crba(model, model.createData(), q))[1, 1])


def test_too_stiff_friction_is_refused_and_the_suggested_smoothing_passes(tmp_path):
    """Coulomb c = 1 N m at v_s = 1e-4 rad/s (slope 1e4) is refused at 100 Hz; the smoothing the refusal suggests
    passes."""
    config = friction_config(tmp_path, '{"*": {coulomb: 1.0}}', 1e-4)
    robot = Robot(config.robot.urdf)
    with pytest.raises(ConfigError) as caught:
        check_plant(config, robot)
    assert caught.value.key == "plant.friction"
    smoothing = float(re.search(r"friction_smoothing to ([0-9.e+-]+) rad/s", caught.value.fix).group(1))
    assert "control.substeps" in caught.value.fix
    check_plant(replace(config, plant=replace(config.plant, friction_smoothing=smoothing)), robot)
    with pytest.raises(ConfigError):  # the suggestion is near the edge: a fifth of it is refused
        check_plant(replace(config, plant=replace(config.plant, friction_smoothing=0.2 * smoothing)), robot)


def test_the_friction_check_refuses_what_rk4_cannot_integrate(tmp_path):
    """Viscous friction on the elbow alone decays at b (M^-1)_22, not b / M_22 (the shoulder is free). At
    h b (M^-1)_22 = 1.1 * 2.785 the check refuses, and RK4 indeed blows up (|v| x 1e4 in 30 steps, no gravity); at 0.9
    times the
    smallest rate the check accepts and the passive arm's energy falls."""
    neutral = np.zeros(2)
    h = 0.01
    high = 1.1 * 2.785 / (h * elbow_decay_rate(neutral))
    assert h * high / (I_YY + M2 * C2**2) < 2.785  # the diagonal of M alone would have let it pass
    config = friction_config(tmp_path, f"{{elbow: {{viscous: {high}}}}}", 0.01)
    with pytest.raises(ConfigError, match="too fast for RK4"):
        check_plant(config, Robot(config.robot.urdf))
    weightless = arm_model(Perturbation())
    weightless.gravity = pin.Motion.Zero()  # the friction's decay alone
    q, v = neutral[None].copy(), np.array([[0.0, 1e-8]])
    PinocchioEngine(weightless, 1, viscous=np.array([0.0, high]), coulomb=np.zeros(2)).step(q, v, np.zeros((1, 2)),
                                                                                           0.3, 30)
    assert np.abs(v).max() > 1e-4  # grown 1e4 times in 30 steps (RK4's factor at h lambda = -3.06 is -1.5)
    model = arm_model(Perturbation())
    grid = [np.array([0.0, a]) for a in np.linspace(-np.pi, np.pi, 73)]
    low = 0.9 * 2.785 / (h * max(elbow_decay_rate(q) for q in grid))
    config = friction_config(tmp_path, f"{{elbow: {{viscous: {low}}}}}", 0.01)
    check_plant(config, Robot(config.robot.urdf))
    q, v = np.array([[0.3, 0.2]]), np.array([[0.5, 1.0]])
    start = energy(model, q[0], v[0])
    PinocchioEngine(model, 1, viscous=np.array([0.0, low]), coulomb=np.zeros(2)).step(q, v, np.zeros((1, 2)), 2.0, 200)
    assert np.all(np.isfinite(v)) and energy(model, q[0], v[0]) < start


# ---------------------------------------------------------------------------------------------------- latency


class FakeEngine(Engine):
    """Records the torque and the state it is asked to integrate; moves nothing."""

    def __init__(self, nv: int = 2, n_copies: int = 1, log: list | None = None):
        self.nv, self.n_copies = nv, n_copies
        self.torques: list[np.ndarray] = []
        self.states: list[np.ndarray] = []
        if log is not None:
            log.append(self)

    def step(self, q, v, tau, dt, substeps):
        self.torques.append(np.array(tau))
        self.states.append(np.hstack([q, v]))


@pytest.mark.parametrize("latency", [0, 1, 3])
def test_the_torque_applied_at_step_k_is_the_one_commanded_at_k_minus_l(latency):
    """Command k at step k over two cycles of 5 steps: the engine is given command max(k - L, 0) at step k (the first
    L steps hold the first command), across the cycle boundary too."""
    engine = FakeEngine()
    world = World(PlantConfig(latency_steps=latency), lambda _: engine, [0], 2, 0.01, 1)
    world.reset(np.zeros((1, 2)), np.zeros((1, 2)))
    for cycle in range(2):
        world.begin_cycle(cycle, 5)
        for k in range(5):
            step = 5 * cycle + k
            world.apply(np.full((1, 2), float(step)))
    applied = [float(t[0, 0]) for t in engine.torques]
    assert applied == [float(max(k - latency, 0)) for k in range(10)]


# ---------------------------------------------------------------------------------------------------- noise


def noisy_world(seeds, q_std=1e-3, v_std=1e-2, engine=None) -> World:
    world = World(PlantConfig(q_std=q_std, v_std=v_std), lambda _: engine or FakeEngine(n_copies=len(seeds)), seeds,
                  2, 0.01, 1)
    world.reset(np.zeros((len(seeds), 2)), np.zeros((len(seeds), 2)))
    return world


def measurements(world: World, cycles: int, steps: int) -> np.ndarray:
    """(cycles * (steps + 1), S, 2 nv) measured states, commanding zero."""
    out = []
    for cycle in range(cycles):
        world.begin_cycle(cycle, steps)
        for _ in range(steps):
            out.append(np.hstack(world.measure()))
            world.apply(np.zeros((len(world.seeds), 2)))
        out.append(np.hstack(world.measure()))
    return np.array(out)


def test_a_seeds_noise_is_reproducible_and_does_not_depend_on_its_batch():
    alone = measurements(noisy_world([3]), 2, 10)[:, 0]
    again = measurements(noisy_world([3]), 2, 10)[:, 0]
    batched = measurements(noisy_world([1, 3]), 2, 10)
    np.testing.assert_array_equal(alone, again)
    np.testing.assert_array_equal(alone, batched[:, 1])
    assert not np.array_equal(batched[:, 0], batched[:, 1])


def test_the_noise_has_the_configured_std_and_does_not_reach_the_true_state():
    """Over 5 cycles of 2000 steps (10,005 samples per coordinate) the measured std is within 5 % of q_std = 1e-3
    rad and v_std = 1e-2 rad/s; the engine is given the true (zero) state throughout."""
    engine = FakeEngine()
    noise = measurements(noisy_world([0], engine=engine), 5, 2000)[:, 0]
    np.testing.assert_allclose(noise[:, :2].std(axis=0), 1e-3, rtol=0.05, atol=0)
    np.testing.assert_allclose(noise[:, 2:].std(axis=0), 1e-2, rtol=0.05, atol=0)
    assert np.all(np.array(engine.states) == 0.0)


def test_a_noisy_run_gives_identical_numbers_twice(tmp_path):
    config = load_config(arm_config(tmp_path, "{noise: {q_std: 1e-3, v_std: 1e-2}}"))
    first, second = (fel.run(config, seeds=2, cycles=3) for _ in range(2))
    np.testing.assert_array_equal(first.feedback_per_cycle, second.feedback_per_cycle)
    quiet = fel.run(load_config(ARM), seeds=2, cycles=3)
    assert not np.array_equal(first.feedback_per_cycle, quiet.feedback_per_cycle)  # the noise is there


# ---------------------------------------------------------------------------------------------------- changes


def test_a_payload_picked_up_at_cycle_3_changes_the_engine_from_cycle_3_on(tmp_path):
    """The engine's gravity torque at q is the closed form without the tip mass in cycles 0-2 and with it from cycle 3
    on (1e-12); the engine is rebuilt once, at cycle 3."""
    path = arm_config(tmp_path, "{changes: [{cycle: 3, payload: {frame: upper_link, mass: 0.8, com: [1, 0, 0]}}]}")
    config = load_config(path)
    robot = Robot(config.robot.urdf)
    world = build_world(config, robot, [0])
    q = CONFIGURATIONS[0]
    engines = []
    for cycle in range(6):
        world.begin_cycle(cycle, 10)
        model = world.engine.model
        engines.append(world.engine)
        tip = 0.8 if cycle >= 3 else 0.0
        np.testing.assert_allclose(pin.computeGeneralizedGravity(model, model.createData(), q), closed_form(q, tip)[0],
                                   rtol=0, atol=1e-12)
    assert len({id(e) for e in engines}) == 2 and engines[2] is not engines[3]


def test_a_change_past_the_last_cycle_is_refused_also_when_the_run_is_shortened(tmp_path):
    path = arm_config(tmp_path, "{changes: [{cycle: 5, payload: {frame: upper_link, mass: 0.8}}]}")
    config = load_config(path)
    robot = Robot(config.robot.urdf)
    check_plant(config, robot, 6)
    with pytest.raises(ConfigError, match="would never happen") as caught:
        check_plant(config, robot, 5)
    assert caught.value.key == "plant.changes"
    with pytest.raises(ConfigError, match="would never happen"):
        fel.run(config, seeds=1, cycles=3)


# ---------------------------------------------------------------------------------------------------- plant.urdf


def test_a_plant_urdf_with_other_joints_is_refused(tmp_path):
    three = (ROOT / "robots" / "three_link_arm.urdf").as_posix()
    config = load_config(arm_config(tmp_path, f'{{urdf: "{three}"}}'))
    with pytest.raises(ConfigError, match="movable joints") as caught:
        check_plant(config, Robot(config.robot.urdf))
    assert caught.value.key == "plant.urdf"


def test_a_plant_urdf_from_example_robot_data_resolves(tmp_path):
    """The UR5 (configs/ur5.yaml) with ``plant.urdf: example-robot-data:ur10_robot``: the engine integrates the UR10
    (its gravity torque, 1e-12), not the model. ``example-robot-data:double_pendulum`` is found too, but its joints
    are not the arm's: refused for that, naming them; an unknown name is refused with the key plant.urdf and a
    suggestion."""
    from fel.model.library import example_robot_data_urdfs

    config = load_config(ROOT / "configs" / "ur5.yaml", ["plant.urdf='example-robot-data:ur10_robot'"])
    model = Robot(config.robot.urdf)
    engine = engine_factory(config, model, 1)(config.plant.initial)
    ur10 = pin.buildModelFromUrdf(str(example_robot_data_urdfs()["ur10_robot"]))
    q = np.linspace(-1.0, 1.0, model.nv)
    gravity = pin.computeGeneralizedGravity(engine.model, engine.model.createData(), q)
    np.testing.assert_allclose(gravity, pin.computeGeneralizedGravity(ur10, ur10.createData(), q), rtol=0, atol=1e-12)
    assert np.abs(gravity - model.inverse_dynamics(q, np.zeros(model.nv), np.zeros(model.nv))).max() > 1.0
    config = load_config(arm_config(tmp_path, "{urdf: 'example-robot-data:double_pendulum'}"))
    with pytest.raises(ConfigError, match="double_pendulum.urdf has the movable joints") as caught:
        check_plant(config, Robot(config.robot.urdf))
    assert caught.value.key == "plant.urdf"
    config = load_config(arm_config(tmp_path, "{urdf: 'example-robot-data:double_pendulm'}"))
    with pytest.raises(ConfigError, match="did you mean 'double_pendulum'") as caught:
        check_plant(config, Robot(config.robot.urdf))
    assert caught.value.key == "plant.urdf"


def test_a_plant_urdf_of_the_same_robot_is_integrated(tmp_path):
    """robots/two_link_arm_heavy.urdf as the plant of the arm: the engine integrates its masses, not the model's."""
    heavy = ROOT / "robots" / "two_link_arm_heavy.urdf"
    config = load_config(arm_config(tmp_path, f'{{urdf: "{heavy.as_posix()}"}}'))
    engine = engine_factory(config, Robot(config.robot.urdf), 1)(config.plant.initial)
    expected = pin.buildModelFromUrdf(str(heavy))
    q = CONFIGURATIONS[1]
    np.testing.assert_allclose(pin.computeGeneralizedGravity(engine.model, engine.model.createData(), q),
                               pin.computeGeneralizedGravity(expected, expected.createData(), q), rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------------- the CLI


@pytest.mark.parametrize("override, expected", [
    ("plant.engine=bullet", ["plant.engine", "pinocchio"]),
    ("plant.payload={frame: upper_link, mass: -1}", ["plant.payload.mass"]),
    ("plant.noise={q_std: -0.1}", ["plant.noise.q_std"]),
    ("plant.noise={q_sdt: 0.1}", ["plant.noise.q_sdt", "did you mean 'q_std'"]),
    ("plant.colour=1", ["plant.colour", "allowed keys"]),
    ("plant.mass_scale={uper_link: 1.1}", ["plant.mass_scale.uper_link", "did you mean 'upper_link'"]),
    ("plant.mass_scale={upper_link: -1}", ["plant.mass_scale.upper_link"]),
    ("plant.friction={elbw: {viscous: 1}}", ["plant.friction.elbw", "did you mean 'elbow'"]),
    ("plant.friction={elbow: {viscous: -1}}", ["plant.friction.elbow.viscous"]),
    ("plant.latency_steps=-1", ["plant.latency_steps"]),
    ("plant.payload={frame: uper_link, mass: 1}", ["plant.payload.frame", "did you mean 'upper_link'"]),
    ("plant.changes=[{cycle: 200, payload: {frame: upper_link, mass: 1}}]", ["plant.changes", "never happen"]),
    ("plant.changes=[{cycle: 2, payload: {frame: upper_link, mass: 1}}]", ["plant.changes", "never happen"]),
    ("plant.changes=[{payload: {frame: upper_link, mass: 1}}]", ["plant.changes[0]", "cycle"]),
    ("plant.changes=[{cycle: 1, mass_scale: {uper_link: 2}}]", ["plant.changes[0].mass_scale.uper_link"]),
])
def test_bad_plant_values_are_refused_by_the_cli(tmp_path, capsys, override, expected):
    """Exit 2 with the key and the fix, nothing written. The run is shortened to 2 cycles (``--cycles 2``): a change
    at cycle 2 fits run.cycles = 100 but not the shortened run."""
    err = fails_cleanly(capsys, tmp_path, ["run", str(ARM), "--set", override], *expected)
    assert "fix:" in err


def test_fel_check_refuses_a_change_past_run_cycles(tmp_path, capsys):
    code = main(["check", str(ARM), "--set", "plant.changes=[{cycle: 100, payload: {frame: upper_link, mass: 1}}]"])
    assert code == 2
    assert "plant.changes" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------- identity


@pytest.mark.parametrize("plant", ["{engine: pinocchio}",
                                   '{mass_scale: {"*": 1.0}, latency_steps: 0, noise: {q_std: 0, v_std: 0}}'])
def test_an_identity_plant_is_bit_identical_to_none(tmp_path, plant):
    """A short arm run (2 seeds x 3 cycles) with an identity plant section equals the run without one exactly; the
    second goes through the perturbed URDF text."""
    without = fel.run(load_config(ARM), seeds=2, cycles=3)
    with_plant = fel.run(load_config(arm_config(tmp_path, plant)), seeds=2, cycles=3)
    np.testing.assert_array_equal(without.feedback_per_cycle, with_plant.feedback_per_cycle)
    for cycle, saved in without.saved.items():
        np.testing.assert_array_equal(saved.q, with_plant.saved[cycle].q)
        np.testing.assert_array_equal(saved.u_fb, with_plant.saved[cycle].u_fb)


# ---------------------------------------------------------------------------------------------------- latency: check


def hold_at_nominal(config, kd_elbow: float, steps: int) -> float:
    """The arm held at its nominal configuration by the PD law alone, through the world with the config's latency:
    u = RNEA gravity at q* - K (x - x*), started 1e-3 rad off. Returns max |q - q*| over the last 100 steps [rad]."""
    config = replace(config, joints=tuple(replace(j, kd=kd_elbow) if j.name == "elbow" else j
                                          for j in config.joints))
    robot = Robot(config.robot.urdf)
    law = build_feedback_law(config, robot)
    theta_g = np.array([np.pi / 2, 0.0])
    q_star = nominal_configuration(law, theta_g, robot.nv)
    gain_q, gain_v = law.gains()
    u_ff = robot.inverse_dynamics(q_star, np.zeros(2), np.zeros(2))
    world = build_world(config, robot, [0])
    world.reset((q_star + np.array([1e-3, -1e-3]))[None], np.zeros((1, 2)))
    world.begin_cycle(0, steps)
    errors = []
    for _ in range(steps):
        q, v = world.measure()
        errors.append(float(np.abs(q[0] - q_star).max()))
        u_fb = -(q[0] - q_star) @ gain_q.T - v[0] @ gain_v.T
        world.apply((u_ff + law.actuation @ u_fb)[None])
        if not np.all(np.isfinite(world.q)) or errors[-1] > 1.0:
            return np.inf
    return max(errors[-100:])


@pytest.mark.parametrize("latency", [1, 2])
def test_the_gain_check_with_latency_agrees_with_simulation(latency):
    """With plant.latency_steps = L the check gives the elbow's stable kd range of the delayed loop; 0.8 times its
    upper end is accepted and the held arm settles (< 1e-4 rad after 20 s), 1.2 times it is refused and the held arm
    leaves (> 0.1 rad or non-finite). The refusal names the latency and suggests a kd and a rate that the check then
    accepts, and a rate with a gain margin of 1.5."""
    config = load_config(ARM, [f"plant.latency_steps={latency}"])
    with pytest.raises(ConfigError) as caught:
        FixedBaseExperiment(config)
    message = str(caught.value)
    assert f"latency of {latency} control step" in message and caught.value.key == "joints.elbow.kd"
    high = float(re.search(r"< kd < ([0-9.]+)", caught.value.problem).group(1))
    kd = float(re.search(r"\(e\.g\. ([0-9.]+)\)", caught.value.fix).group(1))
    rate = float(re.search(r"control\.rate_hz above ([0-9.]+)", caught.value.fix).group(1))
    assert kd < high < 10.0
    accepted = replace(config, joints=tuple(replace(j, kd=0.8 * high) if j.name == "elbow" else j
                                            for j in config.joints))
    report = FixedBaseExperiment(accepted).gain_report
    assert report.latency == latency and report.radius < 1.0
    FixedBaseExperiment(load_config(ARM, [f"plant.latency_steps={latency}", f"joints.elbow.kd={kd}"]))
    FixedBaseExperiment(load_config(ARM, [f"plant.latency_steps={latency}", f"control.rate_hz={np.ceil(rate)}"]))
    comfortable = float(re.search(r"\(([0-9.]+) or more for a gain margin of 1.5\)", caught.value.fix).group(1))
    margin = FixedBaseExperiment(load_config(ARM, [f"plant.latency_steps={latency}",
                                                   f"control.rate_hz={np.ceil(comfortable)}"])).gain_report.gain_margin
    assert margin >= 1.5
    assert hold_at_nominal(config, 0.8 * high, 2000) < 1e-4
    assert hold_at_nominal(config, 1.2 * high, 2000) > 0.1
    without = load_config(ARM)
    assert hold_at_nominal(without, 1.2 * high, 2000) < 1e-4  # the latency, not the gain alone, makes it unstable


def test_fel_check_says_which_latency_it_assumed(capsys):
    assert main(["check", str(ARM), "--set", "plant.latency_steps=1", "--set", "joints.elbow.kd=4"]) == 0
    out = capsys.readouterr().out
    assert "assumed a latency of 1 control step" in out


def test_a_walkers_world_integrates_the_plants_urdf_and_its_model_stays():
    """With the torso 10 % heavier and a 2 kg payload on it, the walker's world plant carries the extra mass and its
    stabilizer's plant (orbit, LQR) and pinned model do not."""
    from fel.runs.build import build_experiment

    biped = ROOT / "configs" / "biped.yaml"
    plain = build_experiment(load_config(biped))
    heavy = build_experiment(load_config(biped, ["plant.mass_scale={torso: 1.1}",
                                                 "plant.payload={frame: torso, mass: 2.0, com: [0, 0, 0.1]}"]))
    total = [sum(i.mass for i in e.plant.model.inertias) for e in (plain, heavy)]
    torso = 40.0  # [kg] the URDF's torso link (merged with the 10 kg hip into one body)
    assert total[1] - total[0] == pytest.approx(0.1 * torso + 2.0, rel=0, abs=1e-12)
    model_mass = sum(i.mass for i in heavy.robot.model.inertias)  # the model's plant (orbit, LQR) keeps the URDF's
    assert sum(i.mass for i in heavy.model_plant.model.inertias) == pytest.approx(model_mass, rel=0, abs=1e-12)
    assert heavy.pinned.model is heavy.robot.model
    assert plain.plant is plain.model_plant


def test_plant_change_dataclass_defaults_leave_the_plant_unchanged():
    """A change that names only friction keeps the payload and the mass scalings of the plant before it."""
    payload = Payload(frame="upper_link", mass=1.0)
    plant = PlantConfig(initial=Perturbation(payload=payload, mass_scale=(("*", 1.2),)),
                        changes=(PlantChange(cycle=2, friction=(("*", JointFriction(viscous=0.1)),)),))
    later = plant.perturbation_at(2)
    assert later.payload == payload and later.mass_scale == (("*", 1.2),) and later.friction
    assert plant.perturbation_at(1) == plant.initial
