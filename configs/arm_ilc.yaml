# The ILC baseline on the paper's arm: configs/arm.yaml with the same robot, gains, primitives and seeds, but instead
# of feedback error learning of the elbow's primitive weights, model-inverse iterative learning control of a
# feedforward torque on the elbow, one value per control step of the cycle, added to the inverse-dynamics feedforward.
# The primitive weights stay as initialized. docs/method.md ("ILC, the baseline") compares the two.
name: arm_ilc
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
    learn: true        # ILC learns a torque in the directions of the stabilizing feedback
control:
  rate_hz: 100         # zero-order hold, as in the paper
  substeps: 1          # RK4 steps of the plant per control period
  feedforward: midpoint  # u_ff at the middle of each hold interval (removes the zero-order-hold lag)
learning:
  method: ilc
  error: stabilizing   # the learning signal: the stabilizing feedback
  skip_cycles: 1       # no update in the first cycle (plant start-up transient)
  ilc:
    model: lifted      # L: the Tikhonov-regularized inverse of the cycle's linearized closed loop
    gain: 1.0          # apply the whole correction each cycle
    regularization: 0.1  # [1] lambda in (G^T G + lambda I)^-1 G^T
    cutoff_hz: 20.0    # [Hz] Q: harmonics above 20 Hz are removed from the learned torque
run:
  cycles: 100
  seeds: 20
  seed: 0
