<?xml version="1.0"?>
<!--
  PR2 left arm, written for this project from the public kinematic facts of
  pr2_description (joint origins, axes, position and velocity limits, link masses).

  Units: metres, radians, kilograms, seconds.

  * The world frame W of this project is `base_link`. The torso lift joint is
    FIXED here at a lift of 0.0 m (torso fully down), so `torso_lift_link` sits at
    (-0.05, 0, 0.739675) m in `base_link`.
  * Seven revolute joints, in chain order: l_shoulder_pan (z), l_shoulder_lift (y),
    l_upper_arm_roll (x), l_elbow_flex (y), l_forearm_roll (x, continuous),
    l_wrist_flex (y), l_wrist_roll (x, continuous).
  * `l_gripper_tool_frame` is 0.18 m along x of `l_wrist_roll_link` (through the
    gripper palm). At the zero configuration it is at (0.951, 0.188, 0.739675) m
    in `base_link`, with the orientation of `base_link`.
  * Visual and collision shapes are primitives (the meshes are not available);
    masses follow the public description, inertias are those of the primitive
    shapes with those masses. The real PR2 counterbalances its arm with springs;
    this model does not, so the effort limits below are raised above the PR2's
    nominal motor limits to let a simulated controller hold the arm against gravity.
  * Self-collision between arm links is filtered (collision filter group): the
    links overlap at the shoulder and wrist, as the real ones nearly do.
-->
<robot name="pr2_left_arm" xmlns:drake="http://drake.mit.edu">
  <material name="pr2_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="pr2_dark"><color rgba="0.20 0.21 0.23 1"/></material>
  <material name="pr2_blue"><color rgba="0.18 0.40 0.70 1"/></material>
  <material name="pr2_red"><color rgba="0.75 0.20 0.15 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <mass value="116.0"/>
      <inertia ixx="5.5" ixy="0" ixz="0" iyy="5.5" iyz="0" izz="8.2"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <geometry><box size="0.65 0.65 0.26"/></geometry>
      <material name="pr2_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <geometry><box size="0.65 0.65 0.26"/></geometry>
    </collision>
  </link>

  <joint name="torso_lift_joint" type="fixed">
    <!-- lift fixed at 0.0 m (range 0 ... 0.33 m on the real robot) -->
    <origin xyz="-0.05 0 0.739675" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="torso_lift_link"/>
  </joint>

  <link name="torso_lift_link">
    <inertial>
      <origin xyz="-0.10 0 -0.20" rpy="0 0 0"/>
      <mass value="36.25"/>
      <inertia ixx="2.77" ixy="0" ixz="0" iyy="2.51" iyz="0" izz="0.53"/>
    </inertial>
    <visual>
      <!-- the column from the base up to the shoulders -->
      <origin xyz="-0.12 0 -0.33" rpy="0 0 0"/>
      <geometry><box size="0.22 0.26 0.42"/></geometry>
      <material name="pr2_grey"/>
    </visual>
    <visual>
      <!-- the shoulder bar that carries both arms -->
      <origin xyz="-0.12 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.24 0.30 0.28"/></geometry>
      <material name="pr2_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.12 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.22 0.30 0.70"/></geometry>
    </collision>
  </link>

  <joint name="l_shoulder_pan_joint" type="revolute">
    <origin xyz="0 0.188 0" rpy="0 0 0"/>
    <parent link="torso_lift_link"/>
    <child link="l_shoulder_pan_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7146" upper="2.2854" effort="100" velocity="3.48"/>
    <dynamics damping="1.0"/>
  </joint>

  <link name="l_shoulder_pan_link">
    <inertial>
      <origin xyz="-0.0012 0.0245 -0.0982" rpy="0 0 0"/>
      <mass value="25.7993"/>
      <inertia ixx="0.4085" ixy="0" ixz="0" iyy="0.4085" iyz="0" izz="0.129"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.30"/></geometry>
      <material name="pr2_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.30"/></geometry>
    </collision>
  </link>

  <joint name="l_shoulder_lift_joint" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <parent link="l_shoulder_pan_link"/>
    <child link="l_shoulder_lift_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5236" upper="1.3963" effort="100" velocity="3.47"/>
    <dynamics damping="1.0"/>
  </joint>

  <link name="l_shoulder_lift_link">
    <inertial>
      <origin xyz="0.02195 -0.02664 -0.03127" rpy="0 0 0"/>
      <mass value="2.74988"/>
      <inertia ixx="0.00786" ixy="0" ixz="0" iyy="0.006738" iyz="0" izz="0.00786"/>
    </inertial>
    <visual>
      <!-- cylinder along y (the joint axis) -->
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.14"/></geometry>
      <material name="pr2_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.14"/></geometry>
    </collision>
  </link>

  <joint name="l_upper_arm_roll_joint" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="l_shoulder_lift_link"/>
    <child link="l_upper_arm_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="3.9" effort="50" velocity="5.45"/>
    <dynamics damping="0.5"/>
  </joint>

  <link name="l_upper_arm_roll_link">
    <!-- the roll link and the upper arm (welded in pr2_description) as one body -->
    <inertial>
      <origin xyz="0.21 -0.016 0" rpy="0 0 0"/>
      <mass value="6.11769"/>
      <inertia ixx="0.01102" ixy="0" ixz="0" iyy="0.08711" iyz="0" izz="0.08711"/>
    </inertial>
    <visual>
      <!-- cylinder along x -->
      <origin xyz="0.20 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.30"/></geometry>
      <material name="pr2_grey"/>
    </visual>
    <collision>
      <origin xyz="0.20 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.30"/></geometry>
    </collision>
  </link>

  <joint name="l_elbow_flex_joint" type="revolute">
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <parent link="l_upper_arm_roll_link"/>
    <child link="l_elbow_flex_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.3213" upper="0.0" effort="50" velocity="5.5"/>
    <dynamics damping="0.5"/>
  </joint>

  <link name="l_elbow_flex_link">
    <inertial>
      <origin xyz="0.01014 0.00032 -0.01211" rpy="0 0 0"/>
      <mass value="1.90327"/>
      <inertia ixx="0.003717" ixy="0" ixz="0" iyy="0.002874" iyz="0" izz="0.003717"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="pr2_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="l_forearm_roll_joint" type="continuous">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="l_elbow_flex_link"/>
    <child link="l_forearm_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit effort="30" velocity="6.0"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="l_forearm_roll_link">
    <!-- the roll link and the forearm as one body -->
    <inertial>
      <origin xyz="0.18 0 -0.009" rpy="0 0 0"/>
      <mass value="2.67968"/>
      <inertia ixx="0.00335" ixy="0" ixz="0" iyy="0.02454" iyz="0" izz="0.02454"/>
    </inertial>
    <visual>
      <origin xyz="0.17 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.24"/></geometry>
      <material name="pr2_grey"/>
    </visual>
    <collision>
      <origin xyz="0.17 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.24"/></geometry>
    </collision>
  </link>

  <joint name="l_wrist_flex_joint" type="revolute">
    <origin xyz="0.321 0 0" rpy="0 0 0"/>
    <parent link="l_forearm_roll_link"/>
    <child link="l_wrist_flex_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="0.0" effort="20" velocity="5.13"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="l_wrist_flex_link">
    <inertial>
      <origin xyz="-0.00157 0 -0.00075" rpy="0 0 0"/>
      <mass value="0.61402"/>
      <inertia ixx="0.0005693" ixy="0" ixz="0" iyy="0.000488" iyz="0" izz="0.0005693"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
      <material name="pr2_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </collision>
  </link>

  <joint name="l_wrist_roll_joint" type="continuous">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="l_wrist_flex_link"/>
    <child link="l_wrist_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit effort="20" velocity="6.0"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="l_wrist_roll_link">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.28"/>
      <inertia ixx="0.0001715" ixy="0" ixz="0" iyy="0.0001698" iyz="0" izz="0.0001698"/>
    </inertial>
    <visual>
      <origin xyz="0.03 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.06"/></geometry>
      <material name="pr2_grey"/>
    </visual>
    <collision>
      <origin xyz="0.03 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.06"/></geometry>
    </collision>
  </link>

  <joint name="l_gripper_palm_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="l_wrist_roll_link"/>
    <child link="l_gripper_palm_link"/>
  </joint>

  <link name="l_gripper_palm_link">
    <!-- palm and the four finger links, closed -->
    <inertial>
      <origin xyz="0.09 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00136" ixy="0" ixz="0" iyy="0.00136" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <origin xyz="0.10 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.10 0.06"/></geometry>
      <material name="pr2_grey"/>
    </visual>
    <visual>
      <origin xyz="0.165 0.025 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.012 0.025"/></geometry>
      <material name="pr2_red"/>
    </visual>
    <visual>
      <origin xyz="0.165 -0.025 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.012 0.025"/></geometry>
      <material name="pr2_red"/>
    </visual>
    <collision>
      <origin xyz="0.12 0 0" rpy="0 0 0"/>
      <geometry><box size="0.12 0.10 0.06"/></geometry>
    </collision>
  </link>

  <joint name="l_gripper_tool_joint" type="fixed">
    <origin xyz="0.18 0 0" rpy="0 0 0"/>
    <parent link="l_gripper_palm_link"/>
    <child link="l_gripper_tool_frame"/>
  </joint>

  <!-- a frame, not a body: massless, no geometry -->
  <link name="l_gripper_tool_frame"/>

  <transmission name="l_shoulder_pan_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_shoulder_pan_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_shoulder_pan_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="l_shoulder_lift_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_shoulder_lift_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_shoulder_lift_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="l_upper_arm_roll_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_upper_arm_roll_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_upper_arm_roll_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="l_elbow_flex_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_elbow_flex_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_elbow_flex_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="l_forearm_roll_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_forearm_roll_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_forearm_roll_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="l_wrist_flex_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_wrist_flex_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_wrist_flex_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="l_wrist_roll_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_wrist_roll_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_wrist_roll_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>

  <drake:collision_filter_group name="pr2_arm_self">
    <drake:member link="base_link"/>
    <drake:member link="torso_lift_link"/>
    <drake:member link="l_shoulder_pan_link"/>
    <drake:member link="l_shoulder_lift_link"/>
    <drake:member link="l_upper_arm_roll_link"/>
    <drake:member link="l_elbow_flex_link"/>
    <drake:member link="l_forearm_roll_link"/>
    <drake:member link="l_wrist_flex_link"/>
    <drake:member link="l_wrist_roll_link"/>
    <drake:member link="l_gripper_palm_link"/>
    <drake:ignored_collision_filter_group name="pr2_arm_self"/>
  </drake:collision_filter_group>
</robot>
