# A knee'd walker of the test suite's own (tests/support/kneed_walker.urdf), by URDF and YAML only: configs/rabbit.yaml
# with its robot, link names and gait path changed (tests/test_rabbit.py).
name: kneed_walker
robot:
  urdf: kneed_walker.urdf
  root_joint: null
primitive:
  period: 1.0
  n_basis: 35                 # 16 left 4.9-5.2 % of the first two cycles' feedback by cycle 20 (docs/biped.md)
  alpha_z: 25.0
  beta_z: 6.25
joints:
  stance_thigh:
    role: track
    kp: 400.0                 # unused by the lqr stabilizer (its gains come from walker.stabilizer.q and r)
    kd: 40.0
    init: {imitate: {csv: {path: ../../configs/rabbit_gait.csv, column: left_femur}}}
  stance_shank:
    role: track
    kp: 400.0
    kd: 40.0
    init: {imitate: {csv: {path: ../../configs/rabbit_gait.csv, column: left_tibia}}}
  swing_thigh:
    role: track
    kp: 400.0
    kd: 40.0
    init: {imitate: {csv: {path: ../../configs/rabbit_gait.csv, column: right_femur}}}
  swing_shank:
    role: track
    kp: 400.0
    kd: 40.0
    init: {imitate: {csv: {path: ../../configs/rabbit_gait.csv, column: right_tibia}}}
  torso:
    role: stabilize
    target: {angle: 0.0}      # unused by the lqr stabilizer: the torso's reference is the zero-dynamics orbit
    kp: 400.0
    kd: 40.0
    init:
      random: {std: 0.1, baseline: 0.12}   # [rad] a random forward trajectory about the orbit's mean lean
    learn: true
control:
  rate_hz: 200
  substeps: 1
  feedforward: midpoint
learning:
  error: all
  gradient: full
  update: online
  skip_cycles: 1
  step: {rule: gauss_newton, eta: 0.5, damping: 0.01}  # damping 0.1 left 6.0-7.3 % where 0.01 leaves 3-3.5 %
  target_weight: 0.1
run:
  cycles: 60
  seeds: 20
  seed: 0
walker:
  base: {x: base_x, z: base_z, pitch: base_pitch}
  legs:
    left: {joints: [left_hip, left_knee], foot: left_foot}
    right: {joints: [right_hip, right_knee], foot: right_foot}
  first_stance: left
  contact: {solver: kkt, impact: plastic, friction: 0.8, switch: touchdown}
  actuators: urdf
  fall: {min_hip_height: 0.5, max_torso_angle: 1.0}
  torso_acceleration: zero_dynamics
  stabilizer:
    kind: lqr
    q: [1.0e+4, 1.0e+4, 1.0e+4, 1.0e+4, 1.0e+5, 1.0e+3, 1.0e+3, 1.0e+3, 1.0e+3, 1.0e+3]
    r: 0.01
    gradient: closed_loop
    post_impact_blend: 0.1
