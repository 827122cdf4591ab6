<?xml version="1.0"?>
<!--
  planar_biped: the paper's three-link walker with a torso (Gopalan, Deisenroth, Peters, Sec. III-B), after the point-mass
  model of Grizzle, Abba, Plestan 2001 ("Asymptotically stable walking for biped robots", IEEE TAC).

  Plane and gravity: all motion in the world x-z plane, x forward, z up, gravity along -z (Pinocchio's default).

  Floating base (unactuated, effort 0): a chain of three separate joints at the root,
    base_x     prismatic along world x   [m]   hip position x
    base_z     prismatic along world z   [m]   hip position z
    base_pitch revolute about +y         [rad] torso angle from the vertical
  with massless dummy links (base_x_link, base_z_link) between them. The base body is the hip.
  Actuated: left_hip, right_hip, revolute about +y between the hip/torso and each leg [rad].
  nq = nv = 5, q = [base_x, base_z, base_pitch, left_hip, right_hip].

  Angle convention (one rule for every link): an absolute angle is the angle of the link's lower-to-upper-end vector
  from the vertical +z, positive toward +x (a right-handed rotation about +y).
    torso angle  theta_T = base_pitch              (positive: torso leans forward)
    leg angle    theta_L = base_pitch + left_hip   (positive: the hip is ahead (+x) of that foot)
                 theta_R = base_pitch + right_hip
  q = 0: hip at the origin, torso straight up, both legs straight down. A stance leg walking toward +x goes from
  negative to positive angle during a step.

  Mass distribution (Grizzle-style point masses, every link 1 m long, total 80 kg):
    hip     10 kg at the hip (the origin of `hip`)
    torso   40 kg at the torso's MIDDLE, 0.5 m above the hip along the torso (Grizzle's l = 0.5 m for r = 1 m)
    legs    15 kg each at mid-leg, 0.5 m below the hip along the leg
  Each point mass carries a tiny inertia of 1e-6 kg m^2 about every axis, only to keep each spatial inertia positive
  definite; its effect on the dynamics is below 1e-6 relative. The torso is a fixed child of the hip, so Pinocchio
  merges both into one body (50 kg). No massless leaf body exists: the feet and torso_top are fixed frames.
  Frames: left_foot, right_foot (point feet, 1 m from the hip along each leg), torso_top (1 m above the hip).
-->
<robot name="planar_biped">
  <link name="world"/>
  <link name="base_x_link"/>
  <link name="base_z_link"/>

  <link name="hip">
    <!-- 10 kg point mass at the hip -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
      <material name="hip_material"><color rgba="0.3 0.3 0.3 1"/></material>
    </visual>
  </link>

  <link name="torso">
    <!-- 40 kg point mass at the torso's middle, 0.5 m above the hip -->
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="40.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="torso_material"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="torso_mass_material"><color rgba="0.6 0.3 0.05 1"/></material>
    </visual>
  </link>
  <link name="torso_top"/>

  <link name="left_leg">
    <!-- 15 kg point mass at mid-leg, 0.5 m below the hip -->
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="left_leg_material"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="left_leg_material"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="left_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="foot_material"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>

  <link name="right_leg">
    <!-- 15 kg point mass at mid-leg, 0.5 m below the hip -->
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="right_leg_material"><color rgba="0.2 0.7 0.3 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="right_leg_material"><color rgba="0.2 0.7 0.3 1"/></material>
    </visual>
  </link>
  <link name="right_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="foot_material"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>

  <!-- floating base: x, z, pitch (unactuated: effort 0) -->
  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_x_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>
  <joint name="base_z" type="prismatic">
    <parent link="base_x_link"/>
    <child link="base_z_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="0" velocity="100"/>
  </joint>
  <joint name="base_pitch" type="revolute">
    <parent link="base_z_link"/>
    <child link="hip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="0" velocity="100"/>
  </joint>

  <joint name="torso_joint" type="fixed">
    <parent link="hip"/>
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="torso_top_joint" type="fixed">
    <parent link="torso"/>
    <child link="torso_top"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
  </joint>

  <!-- actuated hips: leg angle relative to the torso, about +y -->
  <joint name="left_hip" type="revolute">
    <parent link="hip"/>
    <child link="left_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="5000" velocity="100"/>
  </joint>
  <joint name="left_foot_joint" type="fixed">
    <parent link="left_leg"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -1.0" rpy="0 0 0"/>
  </joint>
  <joint name="right_hip" type="revolute">
    <parent link="hip"/>
    <child link="right_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="5000" velocity="100"/>
  </joint>
  <joint name="right_foot_joint" type="fixed">
    <parent link="right_leg"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -1.0" rpy="0 0 0"/>
  </joint>
</robot>
