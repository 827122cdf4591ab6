# configs/biped.yaml with only the two hip motors (the paper's actuation) and a point foot: no torque at the stance
# foot. The paper's motion (torso held at pi/6 while the legs follow the +-pi/18 sinusoid) cannot be produced so: the
# hips cannot change the angular momentum about the stance foot, and that motion needs a stance-foot torque of
# +592 .. -812 N m within every step (benchmarks/biped_feasibility.py). With the paper's PD (walker.stabilizer: pd) and
# the torso at pi/6 every seed falls at 1.4 s (docs/biped.md gives the command).
#
# What fel does instead (docs/biped.md, "The hip-only walker"): it computes the torso motion that makes the leg gait
# need no stance-foot torque (the zero-dynamics orbit: periodic, upright on average, +-0.125 rad, open-loop unstable),
# stabilizes the walker about it with a periodic LQR on the two hip torques, and learns the torso primitive from a
# random start by feedback error learning with the LQR's feedback as the learning error.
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
    target: {angle: 0.0}      # unused by the lqr stabilizer: the torso's reference is the zero-dynamics orbit
    kp: 10000.0               # unused by the lqr stabilizer (the PD gains of walker.stabilizer: pd)
    kd: 500.0
    init:
      random: {std: 0.1, baseline: 0.0}   # [rad] a random forward trajectory about the vertical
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
  step: {rule: gauss_newton, eta: 0.5, damping: 0.1}  # damped Newton (fel/learning/gauss_newton.py) on the closed-loop J_k below
  target_weight: 0.1          # a weak prior toward the torso's reference (the plan's orbit). After a change of slope the
                              # primitive has to follow an orbit whose mean moved by 0.25 rad, which the feedback alone
                              # moves slowly: slope -0.05 at 30 s comes back in up to 28 cycles with 0, 10 with 0.1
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
    friction: 0.8             # Coulomb coefficient of the point foot: a step that needs more (or a pulling normal force) ends the walk as
                              # slipped (or lifted off), fel/walker/ground.py
  # Hips only: the torso and the swing leg get their torques exactly, the stance leg gets what is left, -(u_swing +
  # u_torso), instead of u_stance (B_theta T = [[0, -1, -1], [0, 1, 0], [0, 0, 1]]). The LQR's feedback has
  # u_stance = -(u_swing + u_torso) and reaches the hips exactly; of the feedforward, the stance-foot part 1^T u_ff
  # (zero on the orbit) is lost.
  actuators:
    stance_hip: [0, -1, -1]
    swing_hip: [0, 1, 0]
  fall: {min_hip_height: 0.8, max_torso_angle: pi/2}
  # The stabilizer: a periodic LQR on the two hip torques about the zero-dynamics orbit of the leg gait (found by fel at
  # start-up, fel/walker/orbit.py; the walker starts on it), linearized per control step through the plant's step and
  # impact (fel/walker/lqr.py). Weights on the deviation of (stance, swing, torso) [rad] and their rates [rad/s], and
  # on each hip torque [N m]. Its feedback is B_theta du: no torque at the stance foot by construction.
  # gradient: closed_loop: the learning's J_k is -de_k/dtheta through the LQR's linearized closed loop (the quasi-static
  # -B_theta T df/dtheta learns slower and leaves negative normal forces until cycle 11; docs/biped.md).
  # The feedforward's torso acceleration from the zero dynamics (1^T f = 0 at the primitive's torso angle and rate), not
  # from the torso primitive: the hips can produce no other, and a smooth primitive cannot follow the orbit's 47 rad/s^2
  # jump at each switch. With the primitive's own acceleration the walker slips or lifts off in its first cycle on a
  # floor with mu = 0.8 (all 20 seeds) and needs mu 1.48 even with the primitive on the orbit (docs/biped.md).
  torso_acceleration: zero_dynamics
  # identify_slope: the controller is not told the ground (walker.ground, walker.changes): it identifies the slope from
  # its torques and the measured angles and re-plans the orbit and the LQR for it (fel/walker/replan.py).
  # friction_limit: the feedback is scaled so that the ground force the controller predicts stays within
  # |f_t| <= 0.7 f_n, a margin below the floor's 0.8 (fel/walker/cone.py). On flat ground without a push neither acts:
  # the walker's numbers are those without them, bit for bit (docs/biped.md, "Terrain").
  stabilizer:
    kind: lqr
    q: [1.0e+4, 1.0e+4, 1.0e+3, 10.0, 10.0, 10.0]
    r: 0.01
    gradient: closed_loop
    identify_slope: true
    friction_limit: 0.7
