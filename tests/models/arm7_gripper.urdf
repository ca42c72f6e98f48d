<?xml version="1.0"?>
<!-- The 7-DOF test arm of arm7.urdf with a two-finger gripper, named the ROS way (arm_joint1..7,
     arm_link0..7, arm_hand, arm_finger_joint1/2): the hand is fixed to link 7 where arm7's
     tool sits, and carries two prismatic fingers opening along +y and -y; arm_finger_joint2
     is a mimic of arm_finger_joint1. Its MJCF twin tests/models/arm7_gripper.xml names the
     joints differently (joint1..7, finger_left, finger_right). All numbers are invented test
     values. Used only by the tests. -->
<robot name="arm7_gripper">
  <link name="arm_link0"/>
  <joint name="arm_joint1" type="revolute">
    <parent link="arm_link0"/><child link="arm_link1"/>
    <origin xyz="0.012 -0.006 0.1575" rpy="0.03 -0.02 0.35"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="320" velocity="1.48"/>
    <dynamics damping="0.8" friction="0"/>
  </joint>
  <link name="arm_link1">
    <inertial>
      <origin xyz="0.001 -0.034 0.118" rpy="0 0 0"/>
      <mass value="3.94"/>
      <inertia ixx="0.0455" ixy="0.0011" ixz="-0.0007" iyy="0.0442" iyz="0.0028" izz="0.0129"/>
    </inertial>
  </link>
  <joint name="arm_joint2" type="revolute">
    <parent link="arm_link1"/><child link="arm_link2"/>
    <origin xyz="0 -0.002 0.2025" rpy="0.3 -0.12 0.25"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="320" velocity="1.48"/>
    <dynamics damping="0.8" friction="0"/>
  </joint>
  <link name="arm_link2">
    <inertial>
      <origin xyz="0.003 0.015 0.09" rpy="0.4 0.1 -0.2"/>
      <mass value="4.5"/>
      <inertia ixx="0.0323" ixy="0" ixz="0" iyy="0.031" iyz="0" izz="0.0108"/>
    </inertial>
  </link>
  <joint name="arm_joint3" type="revolute">
    <parent link="arm_link2"/><child link="arm_link3"/>
    <origin xyz="0.004 0 0.2045" rpy="-0.22 0.07 0.4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="1.75"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="arm_link3">
    <inertial>
      <origin xyz="0 0.03 0.13" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.0237" ixy="-0.0006" ixz="0.0009" iyy="0.0225" iyz="-0.0017" izz="0.0075"/>
    </inertial>
  </link>
  <joint name="arm_joint4" type="revolute">
    <parent link="arm_link3"/><child link="arm_link4"/>
    <origin xyz="0 0 0.2155" rpy="0.2 0.1 -0.3"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="1.31"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="arm_link4">
    <inertial>
      <origin xyz="-0.002 0.02 0.09" rpy="0.25 -0.15 0.5"/>
      <mass value="2.7"/>
      <inertia ixx="0.0171" ixy="0.0008" ixz="-0.0005" iyy="0.0163" iyz="0.0011" izz="0.0062"/>
    </inertial>
  </link>
  <joint name="arm_joint5" type="revolute">
    <parent link="arm_link4"/><child link="arm_link5"/>
    <origin xyz="0 0.006 0.1845" rpy="0.05 -0.2 0.6"/>
    <axis xyz="0.06 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="110" velocity="2.27"/>
    <dynamics damping="0.2" friction="0"/>
  </joint>
  <link name="arm_link5">
    <inertial>
      <origin xyz="0.0001 0.021 0.076" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.0098" ixy="0.0002" ixz="-0.0003" iyy="0.0089" iyz="0.0009" izz="0.0035"/>
    </inertial>
  </link>
  <joint name="arm_joint6" type="revolute">
    <parent link="arm_link5"/><child link="arm_link6"/>
    <origin xyz="0.002 0 0.2155" rpy="-0.15 0.3 0.1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="40" velocity="2.36"/>
    <dynamics damping="0.2" friction="0"/>
  </joint>
  <link name="arm_link6">
    <inertial>
      <origin xyz="0.003 0.004 0.006" rpy="0.6 0.3 -0.4"/>
      <mass value="1.8"/>
      <inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0047" iyz="0" izz="0.0036"/>
    </inertial>
  </link>
  <joint name="arm_joint7" type="revolute">
    <parent link="arm_link6"/><child link="arm_link7"/>
    <origin xyz="0 0.081 0" rpy="-1.2 0.35 0.05"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.054" upper="3.054" effort="40" velocity="2.36"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="arm_link7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0.00003" ixz="-0.00002" iyy="0.001" iyz="0.00001" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="arm_hand_joint" type="fixed">
    <parent link="arm_link7"/><child link="arm_hand"/>
    <origin xyz="0.001 0.002 0.045" rpy="0.1 0.2 0.3"/>
  </joint>
  <link name="arm_hand">
    <inertial>
      <origin xyz="0.01 0 0.03" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <joint name="arm_finger_joint1" type="prismatic">
    <parent link="arm_hand"/><child link="arm_leftfinger"/>
    <origin xyz="0.01 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
    <dynamics damping="5" friction="0"/>
  </joint>
  <link name="arm_leftfinger">
    <inertial>
      <origin xyz="0 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
  <joint name="arm_finger_joint2" type="prismatic">
    <parent link="arm_hand"/><child link="arm_rightfinger"/>
    <origin xyz="0.01 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
    <dynamics damping="5" friction="0"/>
    <mimic joint="arm_finger_joint1" multiplier="1" offset="0"/>
  </joint>
  <link name="arm_rightfinger">
    <inertial>
      <origin xyz="0 -0.01 0.02" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
</robot>
