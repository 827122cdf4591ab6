# configs/biped.yaml with only the two hip motors: the paper's actuation. It shows what happens when the paper's desired
# motion (torso at pi/6, legs on the +-pi/18 sinusoid) is asked of a walker that cannot produce it: the hips cannot
# change the angular momentum about the stance foot, and that motion needs a stance-foot torque of +592 .. -812 N m
# within every step (benchmarks/biped_feasibility.py). The run goes to the end and records every seed's fall
# (fell, fell_time_s, fall_reason in summary.json).
name: biped_hip_only
robot:
  urdf: ../robots/planar_biped.urdf
  root_joint: null
primitive:
  period: 1.0
  n_basis: 16
  alpha_z: 25.0
  beta_z: 6.25
joints:
  stance:
    role: track
    kp: 20000.0
    kd: 1500.0
    init:
      imitate:
        sine: {offset: 0.0, amplitude: pi/18, phase: -pi/2}
  swing:
    role: track
    kp: 3000.0
    kd: 100.0
    init:
      imitate:
        sine: {offset: 0.0, amplitude: pi/18, phase: pi/2}
  torso:
    role: stabilize
    target: {angle: pi/6}
    kp: 10000.0
    kd: 500.0
    init:
      random: {std: 0.1, baseline: pi/6}
    learn: true
control:
  rate_hz: 200
  substeps: 1
  feedforward: midpoint
learning:
  error: all
  gradient: full
  update: online              # Eq. 10 every control step; per_cycle makes force spikes (docs/biped.md, section 7)
  skip_cycles: 1
  step: {rule: normalized, eta: 0.25}
run:
  cycles: 60
  seeds: 20
  seed: 0
walker:
  base: {x: base_x, z: base_z, pitch: base_pitch}
  legs:
    left: {hip: left_hip, foot: left_foot}
    right: {hip: right_hip, foot: right_foot}
  first_stance: left
  contact:
    solver: kkt
    impact: plastic
  # Hips only: the torso and the swing leg get their torques exactly, the stance leg gets what is left, -(u_swing +
  # u_torso), instead of u_stance (B_theta T = [[0, -1, -1], [0, 1, 0], [0, 0, 1]]): the usual choice for an
  # underactuated walker (the stance leg is the unactuated degree of freedom).
  actuators:
    stance_hip: [0, -1, -1]
    swing_hip: [0, 1, 0]
  fall: {min_hip_height: 0.8, max_torso_angle: pi/2}
