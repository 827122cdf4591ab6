# A robot nobody wrote for fel, by YAML only: the Universal Robots UR5 from example-robot-data (6 revolute joints,
# 17 kg of moving links). The shoulder lift and elbow stir (a 1 s sine each, a quarter period apart, learned by
# imitation, like the arm's lower link). The two wrist joints that carry the tool, wrist_1 and wrist_2, start from
# random forward trajectories and are held at fixed joint angles by stabilizing PDs. Feedback error learning adapts
# their primitives until the stabilizing feedback has (almost) nothing left to do: the learned feedforward cancels the
# torques that the stirring arm and gravity put on the wrist. The base pan and the tool roll hold still (they track a
# constant).
#
# Joint-angle targets, not a link's world angle: a world angle is a linear function of the joint angles only for a
# planar chain, and the pan joint turns the plane of the lift, elbow and wrist_1 joints (fel refuses such a target).
# 20 seeds: below 1 % of the first cycle's feedback by cycle 5 for every seed, wrists' forward trajectories within
# 0.0007 rad of their targets (docs/learning-speed.md).
name: ur5
robot:
  urdf: example-robot-data:ur5_robot
primitive:
  period: 1.0
  n_basis: 10
joints:
  shoulder_pan_joint:
    role: track
    kp: 200.0            # [N m/rad]  effective inertia ~1.6 kg m^2; sampled loop stable for kd < ~320 at 100 Hz
    kd: 40.0             # [N m s/rad]
    init: {constant: {baseline: 0.0}}
  shoulder_lift_joint:
    role: track
    kp: 400.0
    kd: 40.0
    init:
      imitate:
        sine: {offset: -1.2, amplitude: 0.3}
  elbow_joint:
    role: track
    kp: 200.0
    kd: 20.0
    init:
      imitate:
        sine: {offset: 1.2, amplitude: 0.4, phase: pi/2}
  wrist_1_joint:
    role: stabilize
    target: {angle: -1.57}  # [rad] joint angle
    kp: 50.0             # effective inertia ~0.17 kg m^2; stable for kd < ~34 at 100 Hz
    kd: 10.0
    init:
      random: {std: 0.3, baseline: -1.57}
    learn: true
  wrist_2_joint:
    role: stabilize
    target: {angle: pi/2}
    kp: 50.0
    kd: 10.0
    init:
      random: {std: 0.3, baseline: pi/2}
    learn: true
  wrist_3_joint:
    role: track
    kp: 2.0              # effective inertia ~0.017 kg m^2; stable for kd < ~3.4 at 100 Hz
    kd: 1.5
    init: {constant: {baseline: 0.0}}
control:
  rate_hz: 100
  substeps: 1
  feedforward: midpoint
learning:
  error: stabilizing
  gradient: full
  skip_cycles: 1
  step: {rule: gauss_newton, max_change: 0.2, rest_below: 0.001}   # Levenberg-Marquardt on the closed-loop model
                       # (docs/method.md); a converged seed rests: its cycles are no longer linearized
  target_weight: 0.01  # prior toward the physical forward trajectory (stabilized coordinates at their targets)
run:
  cycles: 100          # the second-order rule is at 1e-4 of the first cycle by cycle 12 (docs/learning-speed.md)
  seeds: 20
  seed: 0
