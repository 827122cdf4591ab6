# The paper's heavier arm (end of Sec. III-A): lower link 15 kg ("legs"), upper link 40 kg ("torso"), both 1 m,
# period 1 s; otherwise as configs/arm.yaml, with gains scaled to the masses.
# The paper's first experiment (Sec. III-A, Figs. 3 and 4a): an inverted two-link arm. The lower link (shoulder)
# tracks a 1 s oscillation between pi/2 +- pi/6 learned by imitation; the upper link (elbow) starts from a random
# forward trajectory and is held vertical (world angle pi/2) by a stabilizing PD. Feedback error learning adapts the
# elbow's primitive until that stabilizing feedback has (almost) nothing left to do.
name: arm_heavy
robot:
  urdf: ../robots/two_link_arm_heavy.urdf
primitive:
  period: 1.0          # [s]
  n_basis: 10
  alpha_z: 25.0
  beta_z: 6.25
joints:
  shoulder:
    role: track
    kp: 1000.0         # [N m/rad]
    kd: 100.0          # [N m s/rad]
    init:
      imitate:
        sine: {offset: pi/2, amplitude: pi/6}
  elbow:
    role: stabilize
    target:            # keep the upper link vertical: its world angle from the horizontal (+x toward +z) is pi/2
      frame: upper_link
      axis: [0, -1, 0]
      angle: pi/2
    kp: 500.0
    kd: 100.0
    init:
      random: {std: 0.3, baseline: 0.0}   # [rad] an unbalanced start (Fig. 3a)
    learn: true
control:
  rate_hz: 100         # zero-order hold, as in the paper
  substeps: 1          # RK4 steps of the plant per control period
  feedforward: midpoint  # u_ff at the middle of each hold interval (removes the zero-order-hold lag)
learning:
  error: stabilizing   # fully actuated: only the stabilizing feedback is the error signal
  gradient: full       # df/dtheta with the df/dq and df/dv terms (Eq. 10 keeps only M dqdd/dtheta)
  skip_cycles: 1       # no update in the first cycle (plant start-up transient)
  step: {rule: gauss_newton, max_change: 0.2, rest_below: 0.001}   # Levenberg-Marquardt on the closed-loop model
                       # (docs/method.md); a converged seed rests: its cycles are no longer linearized
  target_weight: 0.01  # prior toward the physical forward trajectory (stabilized coordinates at their targets)
run:
  cycles: 100          # the second-order rule is at 1e-4 of the first cycle by cycle 12 (docs/learning-speed.md)
  seeds: 20
  seed: 0
