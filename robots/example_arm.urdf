<?xml version="1.0"?>
<!-- A small 3-joint arm as a URDF, to try codegen's URDF input on: a waist about
     z, a shoulder and an elbow about y, 0.3 m and 0.25 m links, a tool 0.1 m beyond the
     elbow link (a fixed joint, merged). Made-up round numbers. Try it with
     `codegen example example_arm > arm.urdf && codegen arm.urdf`. -->
<robot name="example_arm">
  <link name="base_link"/>
  <link name="waist">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="2.0"/>
      <inertia ixx="0.004" iyy="0.004" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="waist_joint" type="revolute">
    <parent link="base_link"/><child link="waist"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="40" velocity="3"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 0.15" rpy="0 0 0"/><mass value="1.5"/>
      <inertia ixx="0.012" iyy="0.012" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="shoulder_joint" type="revolute">
    <parent link="waist"/><child link="upper_arm"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="3"/>
    <dynamics damping="0.1" friction="0.05"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0 0 0.12" rpy="0 0 0"/><mass value="0.8"/>
      <inertia ixx="0.005" iyy="0.005" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="3"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed">
    <parent link="forearm"/><child link="tool"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
  </joint>
</robot>
