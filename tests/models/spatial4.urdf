<?xml version="1.0"?>
<!-- A 4-DOF spatial test arm: non-parallel axes, offset and rotated joint origins, a
     prismatic joint, a fixed child with mass (merged into its parent), off-diagonal
     inertias and off-axis centres of mass. Used only by the tests. -->
<robot name="spatial4">
  <link name="base"/>
  <joint name="j1" type="continuous">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0.05 -0.02 0.1" rpy="0.1 -0.2 0.3"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.3"/>
  </joint>
  <link name="l1">
    <inertial>
      <origin xyz="0.02 0.01 0.15" rpy="0.2 0.1 -0.1"/>
      <mass value="2.5"/>
      <inertia ixx="0.03" ixy="0.002" ixz="-0.001" iyy="0.025" iyz="0.003" izz="0.012"/>
    </inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.0 0.04 0.3" rpy="-0.4 0.25 0.0"/>
    <axis xyz="1 1 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="10"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.12 -0.03 0.02" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.004" ixy="0.0005" ixz="0" iyy="0.018" iyz="-0.0004" izz="0.017"/>
    </inertial>
  </link>
  <joint name="j3" type="prismatic">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.25 0.0 -0.03" rpy="0 0.6 0.2"/>
    <axis xyz="0.3 -0.2 1"/>
    <limit lower="-10" upper="10" effort="100" velocity="10"/>
    <dynamics damping="1.5"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0.0 0.02 0.05" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="sensor_mount" type="fixed">
    <parent link="l3"/><child link="sensor"/>
    <origin xyz="0.03 -0.01 0.08" rpy="0.3 0 0.5"/>
  </joint>
  <link name="sensor">
    <inertial>
      <origin xyz="0.01 0 0.01" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="j4" type="continuous">
    <parent link="sensor"/><child link="l4"/>
    <origin xyz="0.0 0.05 0.04" rpy="0.7 -0.3 0.1"/>
    <axis xyz="0.2 1 -0.3"/>
  </joint>
  <link name="l4">
    <inertial>
      <origin xyz="0.06 0.01 -0.02" rpy="0.1 0.2 0.3"/>
      <mass value="0.6"/>
      <inertia ixx="0.0011" ixy="0.0001" ixz="0.00005" iyy="0.0016" iyz="0" izz="0.0009"/>
    </inertial>
  </link>
</robot>
