# The paper's second experiment (Sec. III-B, Figs. 4b and 6), made dynamically consistent: a planar biped with a torso
# walks a fixed leg gait (absolute leg angles on a +-pi/18 sinusoid, 1 s walk cycle = two steps) while its torso is
# held at pi/6 from the vertical by a stabilizing PD. The torso's forward trajectory starts random and is learned by
# feedback error learning on the sum of squares of all three feedbacks (Eq. 5 with Eq. 10).
#
# What differs from the paper, and why (numbers in docs/biped.md):
# - A STANCE-ANKLE ACTUATOR is declared below. With the two hip motors alone the paper's motion is not dynamically
#   consistent: holding the torso at pi/6 while the legs follow the sinusoid needs a torque between the stance foot
#   and the ground of +592 .. -812 N m within every step (benchmarks/biped_feasibility.py). With it, the feedbacks on
#   all three absolute angles reach the robot exactly (B_theta T = I). configs/biped_hip_only.yaml shows the hips alone.
# - The stance foot is a point contact (Pinocchio constrained dynamics); legs switch by the gait clock every 0.5 s with
#   a plastic impact at the landing foot (the paper's relabeling is then exact: the gait is at rest at each switch).
# - A FLOOR OF FRICTION 0.8 AND A START RAMP. The walker starts at rest with its torso on the target; the torso's
#   feedforward starts as that of the target held still and moves onto the random primitive over the first 8 s
#   (walker.start_ramp) while the learning runs from the first cycle, so the random torques never shake the walker
#   (friction ratio at most 0.75; without the ramp up to 1.67 at t = 0 and above 0.8 for 4 cycles).
name: biped
robot:
  urdf: ../robots/planar_biped.urdf
  root_joint: null            # the planar floating base is three ordinary joints in the URDF (base_x, base_z, base_pitch)
primitive:
  period: 1.0                 # [s] one walk cycle (two steps)
  n_basis: 16
  alpha_z: 25.0
  beta_z: 6.25
joints:                       # the three absolute angles from the vertical (positive toward +x), see fel/config/walker.py
  stance:                     # gains: the stance leg's; primitive: the leg in stance during the first half cycle (left)
    role: track
    kp: 20000.0               # [N m/rad]
    kd: 1500.0                # [N m s/rad]
    init:
      imitate:
        sine: {offset: 0.0, amplitude: pi/18, phase: -pi/2}   # -pi/18 cos(2 pi t): stance -pi/18 -> +pi/18, then swing
  swing:                      # gains: the swing leg's; primitive: the other leg (right), half a cycle later
    role: track
    kp: 3000.0
    kd: 100.0
    init:
      imitate:
        sine: {offset: 0.0, amplitude: pi/18, phase: pi/2}    # +pi/18 cos(2 pi t)
  torso:
    role: stabilize
    target: {angle: pi/6}     # [rad] from the vertical, desired rate 0
    kp: 10000.0
    kd: 500.0
    init:
      random: {std: 0.1, baseline: 0.0}   # [rad] random weights about 0, as the paper's Fig. 6a: an unknown
                                          # trajectory some 0.5 rad from the target (docs/biped.md, section 6)
    learn: true
control:
  rate_hz: 200                # as in the paper
  substeps: 1                 # RK4 steps of the plant per control period
  feedforward: midpoint       # u_ff at the middle of each 5 ms hold (at the sample, the hold's lag alone leaves ~9 N m)
learning:
  error: all                  # underactuated robot (paper Sec. II-D): the sum of squares of all three feedbacks
  gradient: full              # df/dtheta with its position and velocity terms (Eq. 10 keeps only M dqdd/dtheta)
  update: per_cycle           # Levenberg-Marquardt per cycle on the linearized hybrid cycle (fel/walker/cycle_model.py);
                              # 'online' with 'eta: 0.25' is the damped Newton step on the quasi-static model
  skip_cycles: 0              # learn from the first cycle on: the start ramp below keeps it gentle
  step: {rule: gauss_newton, damping: 0.1, rest_below: 0.001}  # a converged seed rests (fel/learning/gauss_newton.py)
  target_weight: 1.0          # prior toward the target: w = 1.0 Kp = 1e4 N m/rad on the torso's forward trajectory
run:
  cycles: 60                  # 60 s = 120 steps
  seeds: 20
  seed: 0
walker:
  base: {x: base_x, z: base_z, pitch: base_pitch}
  legs:
    left: {hip: left_hip, foot: left_foot}
    right: {hip: right_hip, foot: right_foot}
  first_stance: left
  contact:
    solver: kkt               # 2-row point contact through pin.forwardDynamics (fel/walker/contact.py)
    impact: plastic           # plastic impulse at the landing foot (or: relabel, the paper's coordinate swap)
    friction: 0.8             # Coulomb coefficient of the point foot: a step that needs more, or a pulling normal force,
                              # ends the walk as slipped or lifted off (fel/walker/ground.py). The paper's motion itself
                              # needs 0.63; the start ramp below keeps the learning walker under 0.8 from its first step
  start_ramp: 8.0             # [s] the torso's feedforward moves from its target held still (where the torso starts,
                              # at rest) onto the random primitive over the first 8 cycles, while it learns. Without it
                              # the random primitive's torques hit the resting walker at t = 0 (friction ratio up to
                              # 1.67) and keep it above 0.8 for 4 cycles: 19 of 20 seeds slip (docs/biped.md)
  # Actuators and T: u_act = T (u_ff + u_fb), u the torques on the absolute angles (stance, swing, torso) [N m].
  # Each actuator puts (stance, swing, torso) torques: stance_ankle (1, 0, 0), stance_hip (1, 0, -1),
  # swing_hip (0, 1, -1); so B_theta T = I: every feedback and the whole feedforward reach the robot.
  actuators:
    stance_ankle: [1, 1, 1]   # the ground's torque on the stance leg carries the sum (angular momentum about the foot)
    stance_hip: [0, -1, -1]   # the stance hip carries the reaction of the swing leg and the torso
    swing_hip: [0, 1, 0]      # the swing hip drives the swing leg
  fall: {min_hip_height: 0.8, max_torso_angle: pi/2}
