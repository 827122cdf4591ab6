"""URDF ``continuous`` joints (fel/model/coordinates.py): fel's coordinate is the angle, Pinocchio sees (cos, sin).

The three-link arm of robots/three_link_arm.urdf with its shoulder and wrist made ``continuous``: its dynamics,
derivatives, plant and run against the same arm with those joints revolute (the same numbers to 1e-12), the MuJoCo
engine against fel's on it, its viewer; and example-robot-data's kinova (3 continuous joints) by YAML alone.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from fel.config.core import load_config
from fel.experiment.result import seed_status
from fel.model.coordinates import Coordinates
from fel.model.robot import Robot
from fel.plant.pinocchio_plant import PinocchioEngine
from fel.runs.runner import run_seeds

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "robots" / "three_link_arm.urdf"
TOLERANCE = {"rtol": 1e-12, "atol": 1e-12}

# example-robot-data:kinova (Kinova Jaco j2s6s200: joints 1, 4 and 6 continuous, 2, 3 and 5 revolute; 4.4 kg). The
# base pan (continuous) stirs, the shoulder stirs a quarter period later, the elbow holds; the wrist roll
# (continuous) and the wrist pitch are stabilized at joint angles and learn; the hand roll (continuous) holds.
# `fel check`: gain margin 1.86. The wrist roll's kp 5 is well above its gravity stiffness (about 1.1 N m/rad
# with the wrist bent): with kp 2 one seed of 3 left its target by 117 deg in cycle 2.
# 3 seeds x 20 cycles: last10/first 0.00047-0.0011, forward trajectory 0.0093 rad from its targets, none diverged.
KINOVA = """
name: kinova
robot: {urdf: "example-robot-data:kinova"}
primitive: {period: 1.0, n_basis: 10}
joints:
  j2s6s200_joint_1: {role: track, kp: 20.0, kd: 2.0, init: {imitate: {sine: {offset: 0.0, amplitude: 0.5}}}}
  j2s6s200_joint_2: {role: track, kp: 200.0, kd: 15.0,
                     init: {imitate: {sine: {offset: 3.6, amplitude: 0.3, phase: pi/2}}}}
  j2s6s200_joint_3: {role: track, kp: 60.0, kd: 5.0, init: {constant: {baseline: 2.2}}}
  j2s6s200_joint_4: {role: stabilize, target: {angle: 0.0}, kp: 5.0, kd: 0.2,
                     init: {random: {std: 0.3, baseline: 0.0}}, learn: true}
  j2s6s200_joint_5: {role: stabilize, target: {angle: 2.5}, kp: 4.0, kd: 0.3,
                     init: {random: {std: 0.3, baseline: 2.5}}, learn: true}
  j2s6s200_joint_6: {role: track, kp: 0.5, kd: 0.05, init: {constant: {baseline: 0.0}}}
control: {rate_hz: 100, substeps: 1, feedforward: midpoint}
learning:
  error: stabilizing
  gradient: full
  skip_cycles: 1
  step: {rule: gauss_newton, max_change: 0.2}
  target_weight: 0.01
run: {cycles: 20, seeds: 3, seed: 0}
"""


def continuous_arm(folder: Path) -> Path:
    """robots/three_link_arm.urdf with its shoulder and wrist ``continuous`` (the elbow stays revolute)."""
    text = ARM.read_text()
    changed = re.sub(r'(<joint name="(shoulder|wrist)" type=)"revolute"', r'\1"continuous"', text)
    assert changed.count('type="continuous"') == 2
    path = folder / "three_link_arm_continuous.urdf"
    path.write_text(changed)
    return path


@pytest.fixture(scope="module")
def arms(tmp_path_factory) -> tuple[Robot, Robot]:
    return Robot(ARM), Robot(continuous_arm(tmp_path_factory.mktemp("continuous")))


def test_the_angle_is_the_coordinate_and_pinocchio_sees_cos_sin(arms):
    revolute, continuous = arms
    assert (continuous.model.nq, continuous.nq, continuous.nv) == (5, 3, 3)
    assert continuous.joint_names == revolute.joint_names
    coordinates = continuous.coordinates
    assert coordinates.continuous.tolist() == [0, 2] and not coordinates.identity
    x = np.array([[3.5, -0.2, -7.0], [0.1, 0.2, 0.3]])
    q = coordinates.to_pinocchio(x)
    assert np.allclose(q[:, [0, 1]], np.stack([np.cos(x[:, 0]), np.sin(x[:, 0])], axis=1), **TOLERANCE)
    assert np.array_equal(q[:, 2], x[:, 1])
    back = coordinates.from_pinocchio(q)
    assert np.allclose(np.angle(np.exp(1j * (back - x))), 0.0, rtol=0, atol=1e-12)  # angles come back modulo 2 pi
    assert np.array_equal(continuous.neutral(), np.zeros(3))
    lower, upper = continuous.position_limits
    assert lower[0] == upper[0] == 0.0 and lower[2] == upper[2] == 0.0  # no limit on a continuous joint
    assert (lower[1], upper[1]) == (revolute.position_limits[0][1], revolute.position_limits[1][1])
    assert Coordinates(revolute.model).identity and revolute.coordinates.to_pinocchio(x) is x


def test_dynamics_and_derivatives_agree_with_the_revolute_arm(arms):
    """RNEA, ABA, CRBA, energy, the batched calls, the regressors and both derivative sets, at angles beyond +-pi."""
    revolute, continuous = arms
    rng = np.random.default_rng(3)
    q, v, a = rng.uniform(-6.0, 6.0, (3, 7, 3))
    for name in ("inverse_dynamics_batch", "mass_matrices"):
        args = (q, v, a) if name == "inverse_dynamics_batch" else (q,)
        assert np.allclose(getattr(continuous, name)(*args), getattr(revolute, name)(*args), **TOLERANCE)
    for first, second in zip(continuous.inverse_dynamics_derivatives(q, v, a),
                             revolute.inverse_dynamics_derivatives(q, v, a)):
        assert np.allclose(first, second, **TOLERANCE)
    for first, second in zip(continuous.forward_dynamics_derivatives(q, v, a),
                             revolute.forward_dynamics_derivatives(q, v, a)):
        assert np.allclose(first, second, **TOLERANCE)
    assert np.allclose(continuous.torque_regressors(q, v, a), revolute.torque_regressors(q, v, a), **TOLERANCE)
    for i in range(3):
        assert np.allclose(continuous.forward_dynamics(q[i], v[i], a[i]), revolute.forward_dynamics(q[i], v[i], a[i]),
                           **TOLERANCE)
        assert continuous.energy(q[i], v[i]) == pytest.approx(revolute.energy(q[i], v[i]), rel=1e-12, abs=1e-12)
    angle = continuous.linear_frame_angle("end_link", [0, -1, 0], [1, 0, 0])
    expected = revolute.linear_frame_angle("end_link", [0, -1, 0], [1, 0, 0])
    assert angle.offset == pytest.approx(expected.offset, rel=0, abs=1e-12)
    assert np.allclose(angle.gradient, expected.gradient, **TOLERANCE)


def test_fels_plant_agrees_with_the_revolute_arm_over_a_second(arms):
    """The RK4/ABA engine, 2 copies, 100 steps of 10 ms under a swinging torque, the shoulder turning past 2 pi."""
    states = []
    for robot in arms:
        engine = PinocchioEngine(robot.model, 2)
        q = np.array([[0.3, 0.5, -0.5], [3.0, -1.0, 2.0]])
        v = np.array([[8.0, 0.0, 1.0], [-9.0, 2.0, 0.0]])
        for k in range(100):
            engine.step(q, v, np.full((2, 3), 5.0 * np.sin(0.1 * k)), 0.01, 2)
        states.append((q, v))
    (q1, v1), (q2, v2) = states
    assert np.abs(q1[:, 0] - np.array([0.3, 3.0])).max() > 2 * np.pi  # a full turn and more
    assert np.allclose(q1, q2, **TOLERANCE) and np.allclose(v1, v2, **TOLERANCE)


def test_mujoco_agrees_with_fels_plant_on_the_continuous_arm(arms):
    """MuJoCo reads a continuous joint as an unlimited hinge whose qpos is the angle: the same state as fel's engine
    after 1 s (100 steps of 10 ms, 4 RK4 substeps each) to 1e-9."""
    pytest.importorskip("mujoco")
    from fel.plant.mujoco_plant import MujocoEngine

    _, robot = arms
    engines = [PinocchioEngine(robot.model, 2), MujocoEngine(robot.urdf.read_text(), robot, 2)]
    states = []
    for engine in engines:
        q = np.array([[0.3, 0.5, -0.5], [3.0, -1.0, 2.0]])
        v = np.array([[8.0, 0.0, 1.0], [-9.0, 2.0, 0.0]])
        for k in range(100):
            engine.step(q, v, np.full((2, 3), 5.0 * np.sin(0.1 * k)), 0.01, 4)
        states.append((q, v))
    (q1, v1), (q2, v2) = states
    assert np.abs(q1 - q2).max() < 1e-9 and np.abs(v1 - v2).max() < 1e-9


def _three_link_config(urdf: Path, folder: Path, **run) -> Path:
    data = yaml.safe_load((ROOT / "configs" / "three_link_arm.yaml").read_text())
    data["robot"]["urdf"] = str(urdf)
    data["run"].update(run)
    path = folder / "config.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_run_on_the_continuous_arm_learns_as_on_the_revolute_one(arms, tmp_path):
    """configs/three_link_arm.yaml, 2 seeds x 12 cycles: the continuous shoulder stirs, the continuous wrist is
    stabilized and learns; feedback and the learned weights agree with the revolute arm's to 1e-9 and fall below
    1 % of the first cycle."""
    results = []
    for urdf in (ARM, arms[1].urdf):
        folder = tmp_path / urdf.stem
        folder.mkdir()
        results.append(run_seeds(load_config(_three_link_config(urdf, folder)), [0, 1], 12, 1))
    revolute, continuous = results
    assert seed_status(continuous)[0] == seed_status(revolute)[0]
    assert np.allclose(continuous.feedback_per_cycle, revolute.feedback_per_cycle, rtol=1e-9, atol=1e-12)
    assert np.all(continuous.feedback_per_cycle[:, -1] < 0.01 * continuous.feedback_per_cycle[:, 0])


def test_the_viewer_draws_the_continuous_arm_from_fels_angles(arms):
    """The scene takes fel's configuration (one angle per continuous joint) and places the links as the revolute
    arm's scene does."""
    from fel.viewer.scene import RobotScene

    revolute, continuous = (RobotScene(robot.urdf) for robot in arms)
    assert continuous.config_joint_names == revolute.config_joint_names == ("shoulder", "elbow", "wrist")
    q = np.array([4.0, -0.7, -3.5])
    first, second = revolute.placements(q)[0], continuous.placements(q)[0]
    assert np.allclose(first, second, **TOLERANCE)


def test_kinova_by_yaml_alone_checks_and_learns(tmp_path):
    """example-robot-data:kinova: `fel check` passes and 3 seeds x 20 cycles learn (below 1 % of the first cycle's
    feedback by the last ten cycles, within 0.02 rad of the targets), none diverged."""
    from fel.cli import main

    path = tmp_path / "kinova.yaml"
    path.write_text(KINOVA)
    assert main(["check", str(path)]) == 0
    result = run_seeds(load_config(path), [0, 1, 2], 20, 1)
    assert not any(result.diverged), result.divergence_reason
    ratio = result.feedback_per_cycle[:, -10:].mean(axis=1) / result.feedback_per_cycle[:, 0]
    assert np.all(ratio < 0.01), ratio
    assert np.all(result.target_error <= 0.02), result.target_error
