<?xml version="1.0"?>
<!--
  Two-link collaborative arm of Liu and Chen (2023), Table 1: the NOMINAL model.

  Conventions (see README, "Models"):
  - The arm moves in the vertical x-z plane of the world; gravity is -z (9.81 m/s^2).
  - Both joints turn about -y, so q = 0 is the link lying along +x (horizontal) and a
    positive angle lifts the link (angles measured from the horizontal, as in the paper).
  - Inertias: the paper's I1 = 7.561 and I2 = 0.116 kg m^2 (printed as "l1 (N m)") are used
    as given, about each link's centre of mass and parallel to the joint axis (iyy). They
    most likely include reflected rotor inertia. izz = iyy and a small ixx keep the tensor
    physical (triangle inequality A + B >= C).
  - Joint damping is not given by the paper; nominal s1 = 0.2, s2 = 0.1 N m s/rad.
-->
<robot name="two_link">
  <link name="base"/>

  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <dynamics damping="0.2" friction="0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.132 0 0" rpy="0 0 0"/>
      <mass value="4.8152"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="7.561" iyz="0" izz="7.561"/>
    </inertial>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.31 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.118 0 0" rpy="0 0 0"/>
      <mass value="0.7134"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.116" iyz="0" izz="0.116"/>
    </inertial>
  </link>

  <!-- End-effector frame at the tip of link 2 (massless, fixed). -->
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.278 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
