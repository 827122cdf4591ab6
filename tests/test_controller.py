"""Feedback law: coordinates (joint angle, a link's world angle), the PD laws of Eq. 3 and the start state."""

import numpy as np
import pytest

from fel.config.core import load_config
from fel.control.feedback import build_feedback_law, initial_plant_state
from fel.errors import ConfigError
from fel.model.robot import Robot


@pytest.fixture
def arm(root):
    config = load_config(root / "configs" / "arm.yaml")
    robot = Robot(config.robot.urdf)
    return config, robot, build_feedback_law(config, robot)


def test_upper_link_world_angle_is_q1_plus_q2(arm):
    """The elbow stabilizes the upper link's angle from the horizontal, which is q1 + q2 by the arm's geometry."""
    _, robot, law = arm
    assert np.allclose(law.selection, [[1, 0], [1, 1]], rtol=0, atol=1e-12)
    assert np.allclose(law.offset, 0.0, rtol=0, atol=1e-12)
    rng = np.random.default_rng(0)
    frame = robot.frame_id("upper_link")
    for q in rng.uniform(-1.5, 1.5, (10, 2)):
        tip_minus_elbow = _point(robot, "tip", q) - _point(robot, "upper_link", q)
        assert np.isclose(np.arctan2(tip_minus_elbow[2], tip_minus_elbow[0]), q.sum(), rtol=0, atol=1e-12)
        angle = robot.frame_angle(frame, q, np.array([0, -1.0, 0]), np.array([1.0, 0, 0]))
        assert np.isclose(angle, q.sum(), rtol=0, atol=1e-12)


def _point(robot, frame, q):
    import pinocchio as pin

    pin.framesForwardKinematics(robot.model, robot.data, q)
    return robot.data.oMf[robot.frame_id(frame)].translation.copy()


def test_feedback_is_tracking_pd_and_stabilizing_pd(arm):
    """u_fb,1 = Kp1 (q1_d - q1) + Kd1 (qd1_d - qd1);  u_fb,2 = Kp2 (pi/2 - (q1 + q2)) - Kd2 (qd1 + qd2)."""
    config, _, law = arm
    kp1, kd1 = config.joints[0].kp, config.joints[0].kd
    kp2, kd2 = config.joints[1].kp, config.joints[1].kd
    rng = np.random.default_rng(1)
    q, v, q_d, qd_d = rng.uniform(-1, 1, (4, 2))
    base = law.feedback_base(q_d[None, None], qd_d[None, None])[0, 0]
    gain_q, gain_v = law.gains()
    u_fb = base - gain_q @ q - gain_v @ v
    expected = [kp1 * (q_d[0] - q[0]) + kd1 * (qd_d[0] - v[0]), kp2 * (np.pi / 2 - q.sum()) - kd2 * v.sum()]
    assert np.allclose(u_fb, expected, rtol=0, atol=1e-12)
    assert np.array_equal(law.error_mask, [0.0, 1.0])  # fully actuated: only the stabilizing feedback is the error


def test_start_state_has_no_feedback(arm):
    _, _, law = arm
    q_d = np.array([[1.3, -0.2]])
    qd_d = np.array([[0.4, 2.0]])
    q, v = initial_plant_state(law, q_d, qd_d, 2)
    base = law.feedback_base(q_d[:, None], qd_d[:, None])[:, 0]
    gain_q, gain_v = law.gains()
    assert np.allclose(base - q @ gain_q.T - v @ gain_v.T, 0.0, rtol=0, atol=1e-12)


def test_world_angle_about_an_axis_the_chain_does_not_turn_about_is_rejected(root):
    robot = Robot(root / "robots" / "two_link_arm.urdf")
    with pytest.raises(ConfigError, match="not a linear function"):
        robot.linear_frame_angle("upper_link", [0, 0, 1], [1, 0, 0])
