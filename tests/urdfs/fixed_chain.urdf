<?xml version="1.0"?>
<!-- VALID: fixed-joint chains to lump: at the root, under a moving body, and between moving joints. -->
<robot name="fixed_chain">
  <link name="base_link">
    <inertial>
      <mass value="4.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <link name="pedestal">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.02 0.01 0.12" rpy="0.2 0.1 -0.3"/>
      <mass value="1.2"/>
      <inertia ixx="0.012" ixy="0.0008" ixz="-0.0004" iyy="0.011" iyz="0.0006" izz="0.004"/>
    </inertial>
  </link>
  <link name="sensor">
    <inertial>
      <origin xyz="0.01 0 0.02" rpy="0 0.4 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0.00002" iyy="0.0004" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <link name="camera">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0.7"/>
      <mass value="0.15"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.08 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="tip">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00001" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.0008"/>
    </inertial>
  </link>
  <link name="tool">
    <inertial>
      <origin xyz="0.01 -0.01 0.04" rpy="0.5 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.0002" ixy="0.00001" ixz="0" iyy="0.00025" iyz="0" izz="0.00015"/>
    </inertial>
  </link>
  <link name="finger">
    <inertial>
      <origin xyz="0.02 0 0.01" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00003" iyz="0" izz="0.00003"/>
    </inertial>
  </link>
  <link name="marker"/>
  <joint name="base_to_pedestal" type="fixed">
    <parent link="base_link"/>
    <child link="pedestal"/>
    <origin xyz="0 0 0.05" rpy="0 0 0.2"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="pedestal"/>
    <child link="link1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0.3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="80" velocity="2"/>
  </joint>
  <joint name="f_sensor" type="fixed">
    <parent link="link1"/>
    <child link="sensor"/>
    <origin xyz="0.1 0 0.15" rpy="0.2 -0.1 0.4"/>
  </joint>
  <joint name="f_camera" type="fixed">
    <parent link="sensor"/>
    <child link="camera"/>
    <origin xyz="0 0.05 0.02" rpy="0 0.5 0"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="camera"/>
    <child link="link3"/>
    <origin xyz="0.05 0 0" rpy="0.1 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="5" velocity="4"/>
  </joint>
  <joint name="f_tip" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0 0.15 0" rpy="0 0 0"/>
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.3" rpy="0 0.2 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.1" effort="100" velocity="0.5"/>
  </joint>
  <joint name="f_tool" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0 0 0.1" rpy="0.3 0 0"/>
  </joint>
  <joint name="j4" type="continuous">
    <parent link="tool"/>
    <child link="finger"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="2" velocity="6"/>
  </joint>
  <joint name="f_marker" type="fixed">
    <parent link="finger"/>
    <child link="marker"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
  </joint>
</robot>
