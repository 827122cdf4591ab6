<?xml version="1.0"?>
<!--
  three_link_arm: a planar three-link arm, the paper's inverted two-link arm with a light third link on top.
  Motion in the world x-z plane, gravity along -z. All joints turn about -y, so a positive angle lifts +x toward +z.
  q1 (shoulder): lower link angle from the horizontal (+x).  q2 (elbow): middle link relative to the lower link.
  q3 (wrist): end link relative to the middle link. The end link is vertical (pointing up) when q1 + q2 + q3 = pi/2.
  Mass distribution: each link is a uniform rod along its local +x, COM at its middle, inertia m l^2 / 12 about the
  centre (y and z): lower 1.0 kg and middle 1.0 kg, each 1 m long (as robots/two_link_arm.urdf); end 0.5 kg, 0.4 m.
  The tiny ixx only keeps the inertia tensors positive definite.
-->
<robot name="three_link_arm">
  <link name="base"/>
  <link name="lower_link">
    <!-- uniform rod, 1 m along local +x: COM at 0.5 m, I = m l^2 / 12 about its centre (y and z) -->
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.08333333333" iyz="0" izz="0.08333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="lower_link_material"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="middle_link">
    <!-- uniform rod, 1 m along local +x: COM at 0.5 m, I = m l^2 / 12 about its centre (y and z) -->
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.08333333333" iyz="0" izz="0.08333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="middle_link_material"><color rgba="0.3 0.7 0.4 1"/></material>
    </visual>
  </link>
  <link name="end_link">
    <!-- uniform rod, 0.4 m along local +x: COM at 0.2 m, I = m l^2 / 12 = 0.5 * 0.16 / 12 about its centre -->
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.006666666667" iyz="0" izz="0.006666666667"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry>
      <material name="end_link_material"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="lower_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="lower_link"/>
    <child link="middle_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="middle_link"/>
    <child link="end_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="end_link"/>
    <child link="tip"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
</robot>
