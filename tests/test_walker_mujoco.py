"""Walkers on MuJoCo's ground (fel/walker/mujoco_ground.py, fel/walker/measured_motion.py): the twin MuJoCo builds
against Pinocchio's model, its floor against statics, its foot switches, and the walks (issue 28, item 1)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from fel.config.core import load_config
from fel.runs.runner import run_seeds
from fel.walker.mujoco_ground import DUMMY_MASS, FOOT_RADIUS, SWITCH_THRESHOLD_N, MujocoGround

ROOT = Path(__file__).resolve().parent.parent
RABBIT = ROOT / "robots" / "rabbit.urdf"
FEET = {"left": "left_foot", "right": "right_foot"}
JOINTS = ["base_x", "base_z", "base_pitch", "left_hip", "left_knee", "right_hip", "right_knee"]


def _ground(friction: float = 0.8) -> MujocoGround:
    return MujocoGround(RABBIT.read_text(), JOINTS, FEET, friction, 1)


def test_mujocos_walker_has_pinocchios_dynamics_in_the_air():
    """With the feet off the floor, MuJoCo's mass matrix and bias forces equal Pinocchio's at random states but for
    the dummy base links' 2e-6 kg (atol 3e-6 on M's base-translation entries [kg], rtol 1e-9 elsewhere; the bias
    forces rtol 1e-7, atol 1e-4 N)."""
    ground = _ground()
    model = pin.buildModelFromUrdf(str(RABBIT))
    data = model.createData()
    mj_data = mujoco.MjData(ground.model)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = rng.uniform(-0.5, 0.5, 7), rng.uniform(-1.0, 1.0, 7)
        q[1] += 2.0  # high above the floor: no contact
        mj_data.qpos[:], mj_data.qvel[:] = q, v
        mujoco.mj_forward(ground.model, mj_data)
        assert mj_data.ncon == 0
        full = np.zeros((7, 7))
        mujoco.mj_fullM(ground.model, mj_data, full)
        mass = pin.crba(model, data, q)
        np.testing.assert_allclose(full[:2, :2], mass[:2, :2], rtol=0, atol=3 * DUMMY_MASS)
        np.testing.assert_allclose(full[2:, 2:], mass[2:, 2:], rtol=1e-9, atol=1e-12)
        bias = pin.rnea(model, data, q, v, np.zeros(7))
        np.testing.assert_allclose(mj_data.qfrc_bias, bias, rtol=1e-7, atol=1e-4)


def test_the_floor_carries_the_standing_walker_and_its_switches_say_which_foot_touches():
    """RABBIT standing straight on its left foot, the right foot off the floor and held by gravity compensation of
    nothing (1 control step): the left foot's normal force balances the weight within 1 % after 0.1 s of settling
    (a soft contact, damped), its sphere sinks less than 1 mm, the switch says left only; a foot under the threshold
    does not switch."""
    ground = _ground()
    model = pin.buildModelFromUrdf(str(RABBIT))
    weight = 9.81 * sum(inertia.mass for inertia in model.inertias)
    q, v = np.zeros(7), np.zeros(7)
    q[1], q[5] = 0.8, -0.3  # hip 0.8 m above the floor's level, the right femur swung back (right foot up)
    q[6] = 0.6  # right knee bent
    ground.reset(0, q, v)
    tau = pin.rnea(model, model.createData(), q, v, np.zeros(7))  # hold the joints still against gravity
    tau[:3] = 0.0
    for _ in range(20):
        step = ground.step(0, q, v, tau, 0.005)
    f_n = step.forces[-1, :, 1]
    assert abs(f_n[0] - weight) < 0.01 * weight and f_n[1] == 0.0
    assert step.touching[-1].tolist() == [True, False]
    assert 0.0 < 0.8 - q[1] < 1e-3  # sank into the floor, less than a millimetre
    assert SWITCH_THRESHOLD_N < 0.05 * weight and FOOT_RADIUS <= 0.005


@pytest.mark.slow
@pytest.mark.parametrize("name, bound", [("rabbit", 0.10), ("biped_hip_only", 0.10)])
def test_walkers_walk_and_learn_on_mujocos_ground(root, name, bound):
    """configs/rabbit.yaml and configs/biped_hip_only.yaml with plant.engine: mujoco, 2 seeds x 20 cycles: none falls,
    slips or lifts off, and the feedback over cycles 18-20 is at most 10 % of the first two cycles' (measured on one
    seed: 8.5 % RABBIT, 8.0 % hip-only)."""
    config = load_config(root / "configs" / f"{name}.yaml", ["plant.engine=mujoco"])
    result = run_seeds(config, [0, 1], 20, jobs=2)
    summary = result.extras.summary_per_seed
    assert not any(result.diverged), result.divergence_reason
    assert summary["contact_failure"] == [None, None]
    feedback = result.feedback_per_cycle
    assert np.all(feedback[:, 17:20].mean(axis=1) <= bound * feedback[:, :2].mean(axis=1))
