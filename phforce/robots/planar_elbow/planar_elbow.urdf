<?xml version="1.0"?>
<!--
  planar_elbow: joints 2 and 3 of a 6-DOF arm (shoulder and elbow), mounted so that the motion
  plane is horizontal (joint axes vertical), as a two-link elbow of 0.29 m and 0.31 m links.
  Links are uniform rods: link1 5 kg, link2 3 kg; rod inertia m l^2 / 12 about the centre of mass
  (plus a small symmetric term about the rod axis so that every principal inertia is positive).
  The tool link carries the force sensor frame; its mass is negligible.
-->
<robot name="planar_elbow">
  <mujoco>
    <compiler discardvisual="true" fusestatic="false" balanceinertia="false"/>
  </mujoco>
  <link name="base_link"/>
  <joint name="joint2" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="200" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.145 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0350417" iyz="0" izz="0.0350417"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.29 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="200" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.155 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.024025" iyz="0" izz="0.024025"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.31 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
</robot>
