<?xml version="1.0"?>
<!-- An arm whose gripper has mimic leaves beside their coordinate's leaf: prismatic fingers (multiplier -0.5, offset 0.01), a revolute one (multiplier 2), a branch beside the hand; used by test_fast_crba.py for the merge of mimic leaves. -->
<robot name="mimic_gripper">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="0.1 0.02 0.3" rpy="0.1 0.2 0.3"/><mass value="2.0"/>
      <inertia ixx="0.05" iyy="0.06" izz="0.02" ixy="0.001" ixz="-0.002" iyz="0.003"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 0.2" rpy="0 0.3 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <link name="hand">
    <inertial><origin xyz="0.01 0 0.05"/><mass value="0.7"/>
      <inertia ixx="0.004" iyy="0.005" izz="0.003" ixy="0" ixz="0.0002" iyz="0"/></inertial>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="arm"/><child link="hand"/><origin xyz="0.3 0 0.4" rpy="1.2 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <link name="finger_a">
    <inertial><origin xyz="0 0.01 0.02"/><mass value="0.1"/>
      <inertia ixx="0.0002" iyy="0.00025" izz="0.0001" ixy="0" ixz="0" iyz="0.00001"/></inertial>
  </link>
  <joint name="finger_a_joint" type="prismatic">
    <parent link="hand"/><child link="finger_a"/><origin xyz="0 0.02 0.1" rpy="0 0 0.2"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="10" velocity="1"/>
  </joint>
  <link name="finger_b">
    <inertial><origin xyz="0.005 -0.01 0.02"/><mass value="0.12"/>
      <inertia ixx="0.0002" iyy="0.0002" izz="0.0001" ixy="0.00001" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="finger_b_joint" type="prismatic">
    <parent link="hand"/><child link="finger_b"/><origin xyz="0 -0.02 0.1" rpy="0.1 0 0"/>
    <axis xyz="0 -1 0.2"/><limit lower="0" upper="0.04" effort="10" velocity="1"/>
    <mimic joint="finger_a_joint" multiplier="-0.5" offset="0.01"/>
  </joint>
  <link name="thumb">
    <inertial><origin xyz="0.03 0 0.01"/><mass value="0.08"/>
      <inertia ixx="0.0001" iyy="0.0002" izz="0.0002" ixy="0" ixz="0.00001" iyz="0"/></inertial>
  </link>
  <joint name="thumb_joint" type="revolute">
    <parent link="hand"/><child link="thumb"/><origin xyz="0.02 0 0.08" rpy="0 0.5 0"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/>
    <mimic joint="finger_a_joint" multiplier="2.0"/>
  </joint>
  <link name="sensor">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.3"/>
      <inertia ixx="0.001" iyy="0.001" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="sensor_joint" type="revolute">
    <parent link="arm"/><child link="sensor"/><origin xyz="0 0.1 0.2"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
</robot>
