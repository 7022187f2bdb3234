<!-- VALID: three links connected only by fixed joints: nq == 0. -->
<robot name="statue">
  <link name="base">
    <inertial>
      <mass value="3.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/>
    </inertial>
  </link>
  <link name="post">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <link name="plate"/>
  <joint name="base_to_post" type="fixed">
    <parent link="base"/>
    <child link="post"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <joint name="post_to_plate" type="fixed">
    <parent link="post"/>
    <child link="plate"/>
    <origin xyz="0 0 0.4" rpy="0 0 0.5"/>
  </joint>
</robot>
