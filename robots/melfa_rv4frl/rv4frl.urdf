<?xml version="1.0"?>
<!--
  Mitsubishi MELFA RV-4FRL, kinematic model for reftraj.
  Joint origins, axes, position and velocity limits: Mitsubishi's public ROS 2 description
  (Apache-2.0), as collected in FACTS.md; see README.md beside this file.
  Collision geometry: primitives of plausible size (link shapes are not public).
  Every collision <cylinder> here is meant as a capsule (a cylinder with hemispherical caps of
  the same radius); robot.toml sets `cylinders_as_capsules = true`, and Robot converts them.
  Inertias are rough placeholders: reftraj's simulator is kinematic and never reads them.
-->
<robot name="melfa_rv4frl">
  <material name="white"><color rgba="0.92 0.92 0.90 1"/></material>
  <material name="grey"><color rgba="0.35 0.35 0.38 1"/></material>

  <link name="base_link">
    <inertial><origin xyz="0 0 0.1"/><mass value="8.0"/><inertia ixx="0.05" iyy="0.05" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.09" length="0.2"/></geometry><material name="grey"/></visual>
    <collision name="base_body"><origin xyz="0 0 0.16"/><geometry><cylinder radius="0.09" length="0.12"/></geometry></collision>
  </link>

  <joint name="J1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <!-- +-240 deg, 420 deg/s -->
    <limit lower="-4.18879020" upper="4.18879020" velocity="7.33038286" effort="100"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0 0 0.27"/><mass value="6.0"/><inertia ixx="0.04" iyy="0.04" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.275"/><geometry><cylinder radius="0.075" length="0.15"/></geometry><material name="white"/></visual>
    <collision name="shoulder"><origin xyz="0 0 0.275"/><geometry><cylinder radius="0.075" length="0.15"/></geometry></collision>
  </link>

  <joint name="J2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.350" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <!-- +-120 deg, 336 deg/s -->
    <limit lower="-2.09439510" upper="2.09439510" velocity="5.86430628" effort="100"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0 0.155"/><mass value="4.0"/><inertia ixx="0.04" iyy="0.04" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.155"/><geometry><cylinder radius="0.06" length="0.31"/></geometry><material name="white"/></visual>
    <collision name="upper_arm"><origin xyz="0 0 0.155"/><geometry><cylinder radius="0.06" length="0.31"/></geometry></collision>
  </link>

  <joint name="J3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.310" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <!-- 0 .. 164 deg, 250 deg/s -->
    <limit lower="0.0" upper="2.86233997" velocity="4.36332313" effort="60"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="-0.025 0 0"/><mass value="2.0"/><inertia ixx="0.005" iyy="0.005" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.025 0 0" rpy="0 1.57079633 0"/><geometry><cylinder radius="0.055" length="0.05"/></geometry><material name="white"/></visual>
    <collision name="elbow"><origin xyz="-0.025 0 0" rpy="0 1.57079633 0"/><geometry><cylinder radius="0.055" length="0.05"/></geometry></collision>
  </link>

  <joint name="J4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="-0.050 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <!-- +-200 deg, 540 deg/s -->
    <limit lower="-3.49065850" upper="3.49065850" velocity="9.42477796" effort="20"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.015" iyy="0.015" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.045" length="0.30"/></geometry><material name="white"/></visual>
    <collision name="forearm"><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.045" length="0.30"/></geometry></collision>
  </link>

  <joint name="J5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.335" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <!-- +-120 deg, 623 deg/s -->
    <limit lower="-2.09439510" upper="2.09439510" velocity="10.87339625" effort="10"/>
  </joint>
  <link name="link5">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.8"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.04" length="0.06"/></geometry><material name="white"/></visual>
    <collision name="wrist"><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.04" length="0.06"/></geometry></collision>
  </link>

  <joint name="J6" type="revolute">
    <parent link="link5"/><child link="flange"/>
    <origin xyz="0 0 0.085" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <!-- +-360 deg, 720 deg/s -->
    <limit lower="-6.28318531" upper="6.28318531" velocity="12.56637061" effort="5"/>
  </joint>
  <link name="flange">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.4"/><inertia ixx="0.0005" iyy="0.0005" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>

  <!-- A simple straight tool (gripper + part) on the flange; its tip is the TCP, 0.15 m out. -->
  <joint name="tool_mount" type="fixed">
    <parent link="flange"/><child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <visual><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.02" length="0.11"/></geometry><material name="grey"/></visual>
    <collision name="tool_body"><origin xyz="0 0 0.075"/><geometry><cylinder radius="0.02" length="0.11"/></geometry></collision>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="tool"/><child link="tcp"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
