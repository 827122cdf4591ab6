<?xml version="1.0"?>
<!--
  two_link_arm_plant_heavy: a plant for configs/arm.yaml that is not its model (robots/two_link_arm.urdf): masses +20 % (lower) / +30 % (upper), centres of mass moved.
  Same joints, frames and geometry; the lower link 1.2 kg with its centre of mass at 0.55 m, the upper link
  1.3 kg at 0.45 m (the model: 1 kg at 0.5 m each). Inertia about each centre scaled with the mass (m l^2 / 12).
  Used by tests/test_model_learning.py and benchmarks/robustness.py as `plant.urdf`.
-->
<robot name="two_link_arm_plant_heavy">
  <link name="base"/>
  <link name="lower_link">
    <!-- uniform rod, 1 m along local +x: COM at 0.5 m, I = m l^2 / 12 about its centre (y and z) -->
    <inertial>
      <origin xyz="0.55 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.10000000000" iyz="0" izz="0.10000000000"/>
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
      <origin xyz="0.45 0 0" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.10833333333" iyz="0" izz="0.10833333333"/>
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
    <limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="lower_link"/>
    <child link="upper_link"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="500" velocity="50"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="upper_link"/>
    <child link="tip"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
