<?xml version="1.0"?>
<!--
  A KUKA LBR iiwa 14 R820-like arm, written for this project from public kinematic
  facts (joint offsets along z of 0.36, 0.42, 0.40 and 0.126 m; axes alternating
  z and y; position, velocity and effort limits of the iiwa 14 data sheet; link
  masses rounded). It is built differently from the PR2 arm on purpose (offsets
  along z instead of x, a negative joint axis, no coincident joint origins),
  so that tests and runs show nothing in this project is PR2-specific.

  Units: metres, radians, kilograms, seconds.

  * `iiwa_link_0` is the root (the world frame W in this project's runs).
  * At the zero configuration the arm is straight up; the flange is at
    z = 0.36 + 0.42 + 0.40 + 0.126 = 1.306 m.
  * `tool_frame` is 0.10 m beyond the flange (a stylus), at z = 1.406 m at the zero
    configuration, and rotated by pi about x: its z axis points back along the
    stylus, so a tool pressed down onto a plate has z_T along the plate normal.
  * Shapes are primitives; inertias are those of solid cylinders with the masses.
-->
<robot name="iiwa14_like" xmlns:drake="http://drake.mit.edu">
  <material name="iiwa_grey"><color rgba="0.85 0.85 0.85 1"/></material>
  <material name="iiwa_orange"><color rgba="0.95 0.45 0.10 1"/></material>
  <link name="iiwa_link_0">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.0195" ixy="0" ixz="0" iyy="0.0195" iyz="0" izz="0.02025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.15"/></geometry>
      <material name="iiwa_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.15"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_1" type="revolute">
    <origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <parent link="iiwa_link_0"/>
    <child link="iiwa_link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="320" velocity="1.483"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_1">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="3.95"/>
      <inertia ixx="0.0180054" ixy="0" ixz="0" iyy="0.0180054" iyz="0" izz="0.0096775"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
      <material name="iiwa_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_2" type="revolute">
    <origin xyz="0 0 0.2025" rpy="0 0 0"/>
    <parent link="iiwa_link_1"/>
    <child link="iiwa_link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="320" velocity="1.483"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_2">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="4.5"/>
      <inertia ixx="0.0205125" ixy="0" ixz="0" iyy="0.0205125" iyz="0" izz="0.011025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_3" type="revolute">
    <origin xyz="0 0 0.2045" rpy="0 0 0"/>
    <parent link="iiwa_link_2"/>
    <child link="iiwa_link_3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="1.745"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_3">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.46"/>
      <inertia ixx="0.0107984" ixy="0" ixz="0" iyy="0.0107984" iyz="0" izz="0.00519675"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.2"/></geometry>
      <material name="iiwa_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_4" type="revolute">
    <origin xyz="0 0 0.2155" rpy="0 0 0"/>
    <parent link="iiwa_link_3"/>
    <child link="iiwa_link_4"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="1.309"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_4">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.61"/>
      <inertia ixx="0.0123486" ixy="0" ixz="0" iyy="0.0123486" iyz="0" izz="0.00551363"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.21"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.21"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_5" type="revolute">
    <origin xyz="0 0 0.1845" rpy="0 0 0"/>
    <parent link="iiwa_link_4"/>
    <child link="iiwa_link_5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="110" velocity="2.269"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_5">
    <inertial>
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <mass value="3.41"/>
      <inertia ixx="0.012276" ixy="0" ixz="0" iyy="0.012276" iyz="0" izz="0.006138"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.18"/></geometry>
      <material name="iiwa_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.18"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_6" type="revolute">
    <origin xyz="0 0 0.2155" rpy="0 0 0"/>
    <parent link="iiwa_link_5"/>
    <child link="iiwa_link_6"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="40" velocity="2.356"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_6">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="3.39"/>
      <inertia ixx="0.004859" ixy="0" ixz="0" iyy="0.004859" iyz="0" izz="0.006102"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_7" type="revolute">
    <origin xyz="0 0 0.081" rpy="0 0 0"/>
    <parent link="iiwa_link_6"/>
    <child link="iiwa_link_7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.054" upper="3.054" effort="40" velocity="2.356"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="iiwa_link_7">
    <inertial>
      <origin xyz="0 0 0.022" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.00023625" ixy="0" ixz="0" iyy="0.00023625" iyz="0" izz="0.000354375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.022" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.045"/></geometry>
      <material name="iiwa_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.022" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.045"/></geometry>
    </collision>
  </link>
  <joint name="iiwa_flange_joint" type="fixed">
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <parent link="iiwa_link_7"/>
    <child link="iiwa_stylus"/>
  </joint>
  <link name="iiwa_stylus">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="8.4e-05" ixy="0" ixz="0" iyy="8.4e-05" iyz="0" izz="1.25e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.005" length="0.10"/></geometry>
      <material name="iiwa_orange"/>
    </visual>
  </link>
  <joint name="iiwa_tool_joint" type="fixed">
    <origin xyz="0 0 0.10" rpy="3.141592653589793 0 0"/>
    <parent link="iiwa_stylus"/>
    <child link="tool_frame"/>
  </joint>
  <!-- a frame, not a body: massless, no geometry -->
  <link name="tool_frame"/>
  <transmission name="iiwa_1_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_1"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_1_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_2_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_2"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_2_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_3_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_3"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_3_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_4_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_4"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_4_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_5_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_5"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_5_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_6_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_6"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_6_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="iiwa_7_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_7"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_7_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <drake:collision_filter_group name="iiwa_self">
    <drake:member link="iiwa_link_0"/>
    <drake:member link="iiwa_link_1"/>
    <drake:member link="iiwa_link_2"/>
    <drake:member link="iiwa_link_3"/>
    <drake:member link="iiwa_link_4"/>
    <drake:member link="iiwa_link_5"/>
    <drake:member link="iiwa_link_6"/>
    <drake:member link="iiwa_link_7"/>
    <drake:ignored_collision_filter_group name="iiwa_self"/>
  </drake:collision_filter_group>
</robot>
