<?xml version="1.0"?>
<!-- VALID: valid_arm.urdf with joints before links, links out of order, children reordered. -->
<robot name="valid_arm">
  <joint type="prismatic" name="slide">
    <limit velocity="0.5" effort="200" upper="0.2" lower="0"/>
    <axis xyz="1 0 0"/>
    <child link="slider"/>
    <origin rpy="0.1 0 0.2" xyz="0.3 0 0"/>
    <parent link="upper_arm"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <origin rpy="0 0 1.57" xyz="0.1 0.02 0"/>
    <child link="tool"/>
    <parent link="slider"/>
  </joint>
  <joint name="elbow" type="continuous">
    <child link="upper_arm"/>
    <limit velocity="3.0" effort="60"/>
    <axis xyz="0 1 0"/>
    <parent link="shoulder_link"/>
    <origin xyz="0.05 0 0.2" rpy="0 0.3 0"/>
  </joint>
  <joint name="shoulder_pan" type="revolute">
    <axis xyz="0 0 1"/>
    <origin rpy="0 0 0" xyz="0 0 0.1"/>
    <child link="shoulder_link"/>
    <parent link="base_link"/>
    <limit upper="2.9" lower="-2.9" velocity="2.0" effort="100"/>
  </joint>
  <link name="tool">
    <inertial>
      <inertia izz="0.0003" iyz="-0.00002" iyy="0.0005" ixz="0" ixy="0.00005" ixx="0.0004"/>
      <mass value="0.3"/>
      <origin rpy="0.3 0 -0.2" xyz="0 0 0.03"/>
    </inertial>
  </link>
  <link name="upper_arm">
    <inertial>
      <mass value="1.5"/>
      <inertia iyy="0.012" ixx="0.004" izz="0.011" ixy="-0.0005" iyz="0" ixz="0.0003"/>
      <origin xyz="0.15 0 0.01" rpy="0 -0.4 0.2"/>
    </inertial>
  </link>
  <link name="base_link">
    <inertial>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.08"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="5.0"/>
    </inertial>
  </link>
  <link name="slider">
    <inertial>
      <origin rpy="0 0 0" xyz="0.05 0.01 0"/>
      <inertia izz="0.003" iyy="0.003" ixx="0.001" ixy="0" ixz="0" iyz="0"/>
      <mass value="0.8"/>
    </inertial>
  </link>
  <link name="shoulder_link">
    <inertial>
      <inertia ixz="-0.002" ixy="0.001" ixx="0.02" izz="0.015" iyz="0.0015" iyy="0.025"/>
      <origin xyz="0.01 -0.02 0.08" rpy="0.1 0.2 0.3"/>
      <mass value="2.0"/>
    </inertial>
  </link>
</robot>
