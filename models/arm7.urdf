<?xml version="1.0"?>
<!-- A 7-DOF spatial test arm with the proportions of a 14 kg-payload class, iiwa-like arm
     (link lengths 0.1575 / 0.2025 / 0.2045 / 0.2155 / 0.1845 / 0.2155 / 0.081 / 0.045 m,
     alternating z / y joint axes). All numbers are invented test values, not any real arm's.
     Made non-trivial on purpose: every joint origin is rotated by an rpy that is no multiple
     of 90 degrees and offset off the link axis; the joint axes mix directions (+z, +y, -y,
     -z and an oblique (0.06, 0, 1) that the readers must normalise); inertia tensors have
     off-diagonal terms, some in an inertial frame that is itself rotated (links 2, 4, 6);
     centres of mass are off the link axes; a fixed tool with mass is merged into link 7.
     Joint damping is given here; the joint armature (URDF has no field for it) is only in
     the MJCF twin arm7.xml, which is the same arm otherwise. The bundled 7-DOF arm of
     scenarios/arm7_learn.toml (a copy of the tests' tests/models/arm7.urdf). -->
<robot name="arm7">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0.012 -0.006 0.1575" rpy="0.03 -0.02 0.35"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="320" velocity="1.48"/>
    <dynamics damping="0.8" friction="0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.001 -0.034 0.118" rpy="0 0 0"/>
      <mass value="3.94"/>
      <inertia ixx="0.0455" ixy="0.0011" ixz="-0.0007" iyy="0.0442" iyz="0.0028" izz="0.0129"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 -0.002 0.2025" rpy="0.3 -0.12 0.25"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="320" velocity="1.48"/>
    <dynamics damping="0.8" friction="0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.003 0.015 0.09" rpy="0.4 0.1 -0.2"/>
      <mass value="4.5"/>
      <inertia ixx="0.0323" ixy="0" ixz="0" iyy="0.031" iyz="0" izz="0.0108"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.004 0 0.2045" rpy="-0.22 0.07 0.4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="1.75"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.03 0.13" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.0237" ixy="-0.0006" ixz="0.0009" iyy="0.0225" iyz="-0.0017" izz="0.0075"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.2155" rpy="0.2 0.1 -0.3"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="1.31"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.002 0.02 0.09" rpy="0.25 -0.15 0.5"/>
      <mass value="2.7"/>
      <inertia ixx="0.0171" ixy="0.0008" ixz="-0.0005" iyy="0.0163" iyz="0.0011" izz="0.0062"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0.006 0.1845" rpy="0.05 -0.2 0.6"/>
    <axis xyz="0.06 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="110" velocity="2.27"/>
    <dynamics damping="0.2" friction="0"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0.0001 0.021 0.076" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.0098" ixy="0.0002" ixz="-0.0003" iyy="0.0089" iyz="0.0009" izz="0.0035"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0.002 0 0.2155" rpy="-0.15 0.3 0.1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="40" velocity="2.36"/>
    <dynamics damping="0.2" friction="0"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.003 0.004 0.006" rpy="0.6 0.3 -0.4"/>
      <mass value="1.8"/>
      <inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0047" iyz="0" izz="0.0036"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0.081 0" rpy="-1.2 0.35 0.05"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.054" upper="3.054" effort="40" velocity="2.36"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0.00003" ixz="-0.00002" iyy="0.001" iyz="0.00001" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="link7"/><child link="tool"/>
    <origin xyz="0.001 0.002 0.045" rpy="0.1 0.2 0.3"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.01 0 0.03" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
</robot>
