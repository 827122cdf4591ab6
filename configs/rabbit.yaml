# RABBIT (Chevallereau et al. 2003; robots/rabbit.urdf: the parameters of Westervelt, Grizzle and Koditschek 2003,
# Table I): a torso, two femurs and two tibias, point feet, four actuators (hips and knees), the stance foot
# unactuated (one degree of underactuation), walking on a floor of friction 0.8.
#
# The legs imitate a hand-made knee gait (configs/rabbit_gait.csv, written by benchmarks/rabbit_gait.py: 0.32 m steps
# at 0.64 m/s, the swing foot clearing the ground, landing 2.9 ms before the gait clock's half cycle). The legs switch
# at the swing foot's touchdown, located inside the control step (walker.contact.switch: touchdown). fel computes the
# torso motion with which that gait needs no stance-foot torque (the zero-dynamics orbit, through each touchdown as
# the plant takes it, fel/walker/orbit.py), stabilizes the walker about it with a periodic LQR on the four joint
# torques, and learns the torso's primitive from random weights about the orbit's mean lean (0.12 rad) by feedback
# error learning, the LQR's feedback as the learning error (docs/biped.md, "Walkers with knees: RABBIT").
name: rabbit
robot:
  urdf: ../robots/rabbit.urdf
  root_joint: null
primitive:
  period: 1.0
  n_basis: 35                 # 16 left 4.9-5.2 % of the first two cycles' feedback by cycle 20 (docs/biped.md)
  alpha_z: 25.0
  beta_z: 6.25
joints:
  stance_femur:
    role: track
    kp: 400.0                 # unused by the lqr stabilizer (its gains come from walker.stabilizer.q and r)
    kd: 40.0
    init: {imitate: {csv: {path: rabbit_gait.csv, column: left_femur}}}
  stance_tibia:
    role: track
    kp: 400.0
    kd: 40.0
    init: {imitate: {csv: {path: rabbit_gait.csv, column: left_tibia}}}
  swing_femur:
    role: track
    kp: 400.0
    kd: 40.0
    init: {imitate: {csv: {path: rabbit_gait.csv, column: right_femur}}}
  swing_tibia:
    role: track
    kp: 400.0
    kd: 40.0
    init: {imitate: {csv: {path: rabbit_gait.csv, column: right_tibia}}}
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
