# A light-distal-link arm of the test suite's own (tests/support/light_distal_arm.urdf: four 0.3 m links of 3.5, 2, 1
# and 0.5 kg): the shoulder, elbow and wrist track 1 s sines learned by imitation, the hand holds the last link
# vertical (world angle pi/2) with a stabilizing PD and learns its primitive (issue 30: gains with a margin for mass
# error, model learning on a plant heavier than the model).
name: light_distal_arm
robot:
  urdf: light_distal_arm.urdf
primitive:
  period: 1.0          # [s]
  n_basis: 10
joints:
  shoulder:
    role: track
    kp: 100.0          # [N m/rad]
    kd: 10.0           # [N m s/rad]
    init:
      imitate:
        sine: {offset: pi/2, amplitude: pi/6}
  elbow:
    role: track
    kp: 50.0
    kd: 5.0
    init:
      imitate:
        sine: {offset: 0.5, amplitude: 0.3, phase: pi/2}
  wrist:
    role: track
    kp: 20.0
    kd: 2.0
    init:
      imitate:
        sine: {offset: -0.3, amplitude: 0.3, phase: pi}
  hand:
    role: stabilize
    target:            # keep the last link vertical: its world angle from the horizontal (+x toward +z) is pi/2
      frame: link4
      axis: [0, -1, 0]
      angle: pi/2
    kp: 5.0
    kd: 0.5
    init:
      random: {std: 0.3, baseline: -0.2}   # [rad] the hand's joint angle (vertical at the nominal pose: -0.2)
    learn: true
control:
  rate_hz: 100
  substeps: 1
  feedforward: midpoint
learning:
  error: stabilizing
  gradient: full
  skip_cycles: 1
  step: {rule: gauss_newton, max_change: 0.2}
  target_weight: 0.01
run:
  cycles: 40
  seeds: 3
  seed: 0
