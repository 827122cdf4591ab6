# A planar three-link arm: the paper's inverted two-link arm (configs/arm.yaml) with a light third link on top
# (robots/three_link_arm.urdf: 1 kg, 1 m lower and middle links; 0.5 kg, 0.4 m end link). The shoulder and the elbow
# stir (1 s sines learned by imitation, a quarter period apart); the wrist starts from a random forward trajectory and
# holds the end link vertical (world angle pi/2) with a stabilizing PD. Feedback error learning adapts the wrist's
# primitive until that stabilizing feedback has little left to do.
#
# Gains. The end link is light. Alone, at the nominal configuration, its loop is stable at 100 Hz for kd < 3.2; checked
# with the other roles' feedback and along the motion (`fel check`), for kd < 1.8 with the elbow at the arm's kd = 10:
# where the elbow straightens (t = 0.5-0.7 s of the cycle) the wrist's effective inertia falls to 0.012 kg m^2 and
# the wrist and elbow loops share a mode. There wrist kd = 2 is refused (held in that configuration, the arm shakes
# apart with kd = 2 and not with kd = 1.8), and kd = 1 passes with a thin gain margin (1.33). With the elbow's kd at 6,
# as here, the wrist may go up to kd = 2.1 and kd = 1 leaves a gain margin of 1.71.
# 20 seeds x 100 cycles: the feedback falls below 1 % of the first cycle's within 6-13 cycles; last10/first median
# 0.0005, worst 0.0008, no seed diverged (7 s on 2 cores).
name: three_link_arm
robot:
  urdf: ../robots/three_link_arm.urdf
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
    kd: 6.0
    init:
      imitate:
        sine: {offset: 0.5, amplitude: 0.3, phase: pi/2}
  wrist:
    role: stabilize
    target:            # keep the end link vertical: its world angle from the horizontal (+x toward +z) is pi/2
      frame: end_link
      axis: [0, -1, 0]
      angle: pi/2
    kp: 20.0
    kd: 1.0
    init:
      random: {std: 0.3, baseline: -0.5}   # [rad] the wrist's joint angle (vertical at the nominal pose: -0.5)
    learn: true
control:
  rate_hz: 100
  substeps: 1
  feedforward: midpoint
learning:
  error: stabilizing
  gradient: full
  skip_cycles: 1
  step: {rule: gauss_newton, max_change: 0.2}   # Levenberg-Marquardt on the closed-loop model (docs/method.md)
  target_weight: 0.01  # prior toward the physical forward trajectory (stabilized coordinates at their targets)
run:
  cycles: 100
  seeds: 20
  seed: 0
