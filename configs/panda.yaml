# A 7-DoF arm by YAML only: the Franka Emika Panda from example-robot-data (7 revolute joints and 2 prismatic
# fingers, all of which need a role). The shoulder (panda_joint2) and the elbow (panda_joint4) stir the upright arm
# (a 1 s sine each, a quarter period apart, learned by imitation). The wrist pitch (panda_joint6) starts from a
# random forward trajectory and is held at a fixed joint angle by a stabilizing PD; feedback error learning adapts its
# primitive until the learned feedforward carries the hand against gravity and the stirring. The roll joints 1, 3, 5,
# 7 and the fingers hold still (they track a constant).
#
# Gains. The sampled loop runs at 1000 Hz. In the upright arm the roll joints 1, 3 and 5 turn about nearly the same
# vertical axis and share one light mode, whose damping is the sum of their kd: the check of all PD roles together
# (`fel check`, docs/configuration.md) puts the stable kd of joints 1 and 3 far below the single-joint estimates, which
# see each joint alone. kd = 5 on joints 1 and 3 leaves a gain margin of 1.76; kd = 20 on both passes with a warning
# (margin 1.10); kd = 25 on both is refused (joint 3's coupled bound is then 22.7) and, simulated without the check,
# diverges in cycle 0, although each is far below its single-joint bound (74.7 and 62.7).
# 4 seeds x 50 cycles: the feedback falls below 1 % of the first cycle's within 5 cycles, to 0.0000 N m in the last 10
# (50 s on 2 cores); `fel run configs/panda.yaml --seeds 2 --cycles 20` takes 15 s.
name: panda
robot:
  urdf: example-robot-data:panda
primitive:
  period: 1.0
  n_basis: 10
joints:
  panda_joint1:
    role: track
    kp: 20.0             # [N m/rad]  effective inertia ~0.037 kg m^2 (with the others free)
    kd: 5.0              # [N m s/rad]
    init: {constant: {baseline: 0.0}}
  panda_joint2:
    role: track
    kp: 400.0
    kd: 40.0
    init:
      imitate:
        sine: {offset: 0.0, amplitude: 0.3}
  panda_joint3:
    role: track
    kp: 20.0
    kd: 5.0
    init: {constant: {baseline: 0.0}}
  panda_joint4:
    role: track
    kp: 100.0
    kd: 20.0
    init:
      imitate:
        sine: {offset: -0.5, amplitude: 0.3, phase: pi/2}
  panda_joint5:
    role: track
    kp: 20.0
    kd: 20.0
    init: {constant: {baseline: 0.0}}
  panda_joint6:
    role: stabilize
    target: {angle: 1.0}   # [rad] joint angle (the chain is not planar, so no world-angle target)
    kp: 20.0
    kd: 10.0
    init:
      random: {std: 0.3, baseline: 1.0}
    learn: true
  panda_joint7:
    role: track
    kp: 2.5              # effective inertia ~0.0065 kg m^2
    kd: 2.0
    init: {constant: {baseline: 0.785}}
  panda_finger_joint1:
    role: track
    kp: 5.0              # [N/m], [N s/m]: prismatic, 0.015 kg
    kd: 3.0
    init: {constant: {baseline: 0.02}}
  panda_finger_joint2:
    role: track
    kp: 5.0
    kd: 3.0
    init: {constant: {baseline: 0.02}}
control:
  rate_hz: 1000
  substeps: 1
  feedforward: midpoint
learning:
  error: stabilizing
  gradient: full
  skip_cycles: 1
  step: {rule: gauss_newton, max_change: 0.2}   # Levenberg-Marquardt on the closed-loop model (docs/method.md)
  target_weight: 0.01  # prior toward the physical forward trajectory (stabilized coordinates at their targets)
run:
  cycles: 30
  seeds: 4
  seed: 0
