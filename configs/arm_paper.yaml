# The paper's arm experiment (Sec. III-A, Figs. 3 and 4a) with the paper's learning rule as written: Eq. 10's gradient
# M(q_d) dqdd_d/dtheta, the feedforward at the sample, the feedback alone as the cost, a first-order step. Kept for
# reproduction beside configs/arm.yaml (the second-order rule); the numbers of both are in docs/method.md.
# Eq. 10 cannot see a constant offset of q_d (a uniform change of theta leaves qdd_d unchanged), so some seeds stall.
name: arm_paper
robot:
  urdf: ../robots/two_link_arm.urdf
primitive:
  period: 1.0          # [s]
  n_basis: 10
  alpha_z: 25.0
  beta_z: 6.25
joints:
  shoulder:
    role: track
    kp: 100.0          # [N m/rad]
    kd: 10.0           # [N m s/rad]
    init:
      imitate:
        sine: {offset: pi/2, amplitude: pi/6}
  elbow:
    role: stabilize
    target:            # keep the upper link vertical: its world angle from the horizontal (+x toward +z) is pi/2
      frame: upper_link
      axis: [0, -1, 0]
      angle: pi/2
    kp: 50.0
    kd: 10.0
    init:
      random: {std: 0.3, baseline: 0.0}   # [rad] an unbalanced start (Fig. 3a)
    learn: true
control:
  rate_hz: 100         # zero-order hold, as in the paper
  substeps: 1          # RK4 steps of the plant per control period
  feedforward: sample   # u_ff at the sample, as in the paper (zero-order hold lag left in)
learning:
  error: stabilizing   # fully actuated: only the stabilizing feedback is the error signal
  gradient: mass_matrix  # Eq. 10 as written: df/dtheta = M(q_d) dqdd_d/dtheta
  skip_cycles: 1       # no update in the first cycle (plant start-up transient)
  step: {rule: normalized, eta: 0.5}   # Eq. 10 with the normalized step alpha_h = eta / lambda_max
  target_weight: 0.0   # the paper's cost: the feedback alone
run:
  cycles: 500
  seeds: 20
  seed: 0
