<?xml version="1.0"?>
<!--
  kneed_walker: a five-link planar biped of this test suite's own (not a published robot), to show that a walker
  with knees needs only a URDF and a config: robots/rabbit.urdf's structure (floating planar base base_x, base_z,
  base_pitch; hips and knees about +y; point feet), other masses, lengths and link names:
    link    mass [kg]  length [m]  centre of mass [m]            inertia about the centre of mass [kg m^2]
    torso   8          0.5         0.2 above the hip             0.6
    thigh   4.0        0.45        0.15 below the hip            0.25
    shank   2.0        0.45        0.25 below the knee           0.1
  Thigh and shank are 1.125 times RABBIT's: the swing foot's height under configs/rabbit_gait.csv's angles scales by
  the same factor, so that gait still lands inside the last control step of each step.
-->
<robot name="kneed_walker">
  <link name="world"/>
  <link name="base_x_link"/>
  <link name="base_z_link"/>

  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.6" ixy="0" ixz="0" iyy="0.6" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><box size="0.12 0.2 0.5"/></geometry>
      <material name="torso_material"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
  </link>
  <link name="torso_top"/>

  <link name="left_thigh">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.25" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.45"/></geometry>
      <material name="left_leg_material"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="left_shank">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.45"/></geometry>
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
    <child link="left_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="150" velocity="20"/>
  </joint>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shank"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="2.6" effort="150" velocity="20"/>
  </joint>
  <joint name="left_foot_joint" type="fixed">
    <parent link="left_shank"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
  </joint>

  <link name="right_thigh">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.25" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.45"/></geometry>
      <material name="right_leg_material"><color rgba="0.2 0.7 0.3 1"/></material>
    </visual>
  </link>
  <link name="right_shank">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.45"/></geometry>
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
    <child link="right_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="150" velocity="20"/>
  </joint>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shank"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="2.6" effort="150" velocity="20"/>
  </joint>
  <joint name="right_foot_joint" type="fixed">
    <parent link="right_shank"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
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
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
  </joint>
</robot>
