<?xml version="1.0"?>
<!--
  rabbit: the five-link planar biped RABBIT (torso, two femurs, two tibias, point feet; hips and knees actuated).

  Parameters: Westervelt, Grizzle, Koditschek, "Hybrid zero dynamics of planar biped walkers", IEEE Transactions on
  Automatic Control 48(1), 2003, Table I (the RABBIT testbed of Chevallereau et al., "RABBIT: a testbed for advanced
  control theory", IEEE Control Systems Magazine 23(5), 2003):
    link    mass [kg]  length [m]  centre of mass [m]            inertia about the centre of mass [kg m^2]
    torso   12         0.625       0.24 above the hip            1.33
    femur   6.8        0.4         0.11 below the hip            0.47
    tibia   3.2        0.4         0.24 below the knee           0.20
  (Some trajectory-optimization examples use a 20 kg torso with other inertias; this file keeps Table I.) The papers
  give the planar (pitch) inertias only: they are iyy here. ixx is set equal to iyy and izz small (0.01, 0.005 kg m^2)
  only to make each spatial inertia physical (positive definite, triangle inequality); no planar motion excites them.
  Not modelled: the rotors' reflected inertia (gear ratio 50, rotor 3.32e-4 kg m^2 in the same sources) and joint
  friction. The limits and efforts below are this file's, not the papers': the knee stops at -0.2 rad (a small
  hyperextension) and 2.6 rad, and 150 N m is a bound for checks, not RABBIT's rated torque.

  Plane and gravity: motion in the world x-z plane, x forward, z up, gravity along -z (as robots/planar_biped.urdf).
  Floating base (unactuated, effort 0): base_x (prismatic x) [m], base_z (prismatic z) [m], base_pitch (revolute +y)
  [rad], with massless dummy links; the base body is the torso, its origin the hip.
  Actuated: left_hip, right_hip (femur relative to the torso), left_knee, right_knee (tibia relative to the femur),
  revolute about +y [rad]. nq = nv = 7, q = [base_x, base_z, base_pitch, left_hip, left_knee, right_hip, right_knee].
  Angle convention (as robots/planar_biped.urdf): an absolute angle is the angle of a link's lower-to-upper-end vector
  from the vertical +z, positive toward +x: torso base_pitch, femur base_pitch + hip, tibia base_pitch + hip + knee.
  A positive knee angle bends the knee (the foot moves behind the knee). q = 0: hip at the origin, torso up, legs
  straight down (feet 0.8 m below the hip).
  Frames: left_foot, right_foot (point feet at the tibias' ends), torso_top (0.625 m above the hip).
-->
<robot name="rabbit">
  <link name="world"/>
  <link name="base_x_link"/>
  <link name="base_z_link"/>

  <link name="torso">
    <!-- 12 kg, centre of mass 0.24 m above the hip, 1.33 kg m^2 about it -->
    <inertial>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="1.33" ixy="0" ixz="0" iyy="1.33" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3125" rpy="0 0 0"/>
      <geometry><box size="0.12 0.2 0.625"/></geometry>
      <material name="torso_material"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
  </link>
  <link name="torso_top"/>

  <link name="left_femur">
    <!-- 6.8 kg, centre of mass 0.11 m below the hip along the femur, 0.47 kg m^2 about it -->
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.4"/></geometry>
      <material name="left_leg_material"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="left_tibia">
    <!-- 3.2 kg, centre of mass 0.24 m below the knee along the tibia, 0.20 kg m^2 about it -->
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.4"/></geometry>
      <material name="left_leg_material"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="left_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="foot_material"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_femur"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="150" velocity="20"/>
  </joint>
  <joint name="left_knee" type="revolute">
    <parent link="left_femur"/>
    <child link="left_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="2.6" effort="150" velocity="20"/>
  </joint>
  <joint name="left_foot_joint" type="fixed">
    <parent link="left_tibia"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>

  <link name="right_femur">
    <!-- 6.8 kg, centre of mass 0.11 m below the hip along the femur, 0.47 kg m^2 about it -->
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.4"/></geometry>
      <material name="right_leg_material"><color rgba="0.2 0.7 0.3 1"/></material>
    </visual>
  </link>
  <link name="right_tibia">
    <!-- 3.2 kg, centre of mass 0.24 m below the knee along the tibia, 0.20 kg m^2 about it -->
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.4"/></geometry>
      <material name="right_leg_material"><color rgba="0.2 0.7 0.3 1"/></material>
    </visual>
  </link>
  <link name="right_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="foot_material"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_femur"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="150" velocity="20"/>
  </joint>
  <joint name="right_knee" type="revolute">
    <parent link="right_femur"/>
    <child link="right_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="2.6" effort="150" velocity="20"/>
  </joint>
  <joint name="right_foot_joint" type="fixed">
    <parent link="right_tibia"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>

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
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="0" velocity="100"/>
  </joint>
  <joint name="torso_top_joint" type="fixed">
    <parent link="torso"/>
    <child link="torso_top"/>
    <origin xyz="0 0 0.625" rpy="0 0 0"/>
  </joint>
</robot>
