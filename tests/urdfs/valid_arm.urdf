<?xml version="1.0"?>
<!-- VALID: a small arm with a revolute, a continuous, a prismatic and a fixed joint. -->
<robot name="valid_arm">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.08"/>
    </inertial>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.01 -0.02 0.08" rpy="0.1 0.2 0.3"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.025" iyz="0.0015" izz="0.015"/>
    </inertial>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.15 0 0.01" rpy="0 -0.4 0.2"/>
      <mass value="1.5"/>
      <inertia ixx="0.004" ixy="-0.0005" ixz="0.0003" iyy="0.012" iyz="0" izz="0.011"/>
    </inertial>
  </link>
  <link name="slider">
    <inertial>
      <origin xyz="0.05 0.01 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.003"/>
    </inertial>
  </link>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0.3 0 -0.2"/>
      <mass value="0.3"/>
      <inertia ixx="0.0004" ixy="0.00005" ixz="0" iyy="0.0005" iyz="-0.00002" izz="0.0003"/>
    </inertial>
  </link>
  <joint name="shoulder_pan" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="2.0"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="shoulder_link"/>
    <child link="upper_arm"/>
    <origin xyz="0.05 0 0.2" rpy="0 0.3 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="60" velocity="3.0"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="upper_arm"/>
    <child link="slider"/>
    <origin xyz="0.3 0 0" rpy="0.1 0 0.2"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.2" effort="200" velocity="0.5"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="slider"/>
    <child link="tool"/>
    <origin xyz="0.1 0.02 0" rpy="0 0 1.57"/>
  </joint>
</robot>
