<!-- BROKEN: unexpanded xacro source (<xacro:property>, <xacro:macro>); run xacro first. -->
<robot name="arm3" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="upper_len" value="0.3"/>
  <xacro:macro name="small_inertial">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.001"/>
    </inertial>
  </xacro:macro>
  <link name="base"/>
  <link name="upper_arm">
    <xacro:small_inertial/>
  </link>
  <link name="forearm">
    <xacro:small_inertial/>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper_arm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.57" upper="1.57" effort="50" velocity="2"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="30" velocity="3"/>
  </joint>
</robot>
