<?xml version="1.0"?>
<!--
  two_link_arm_heavy: the paper's inverted two-link arm (Gopalan, Deisenroth, Peters, Sec. III-A).
  Motion in the world x-z plane, gravity along -z. Both joints turn about -y, so a positive angle lifts +x toward +z.
  q1 (shoulder): lower link angle from the horizontal (+x).  q2 (elbow): upper link relative to the lower link.
  The upper link is vertical (pointing up) when q1 + q2 = pi/2.
  Mass distribution: each link is a uniform rod of length 1 m (lower 15.0 kg, upper 40.0 kg), COM at its middle,
  inertia m l^2 / 12 about the centre; the tiny ixx only keeps the inertia tensor positive definite.
-->
<robot name="two_link_arm_heavy">
  <link name="base"/>
  <link name="lower_link">
    <!-- uniform rod, 1 m along local +x: COM at 0.5 m, I = m l^2 / 12 about its centre (y and z) -->
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="1.25" iyz="0" izz="1.25"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="lower_link_material"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="upper_link">
    <!-- uniform rod, 1 m along local +x: COM at 0.5 m, I = m l^2 / 12 about its centre (y and z) -->
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="40.0"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="3.333333333" iyz="0" izz="3.333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="upper_link_material"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="lower_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="5000" velocity="50"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="lower_link"/>
    <child link="upper_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="5000" velocity="50"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="upper_link"/>
    <child link="tip"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
