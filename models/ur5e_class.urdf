<?xml version="1.0"?>
<!--
  A 6-DOF collaborative arm of UR5e class: the NOMINAL model. models/ur5e_class.xml is the
  same arm in MJCF (same kinematics, masses, centres of mass, inertias, damping), plus the
  joint armature, which URDF cannot express.

  Sources (facts only; every number below is typed in from them, nothing else is taken):
  - Kinematics, link masses and centres of mass: Universal Robots, "DH parameters for
    calculations of kinematics and dynamics" (support article on universal-robots.com),
    UR5e row, standard DH:
        joint  d [m]    a [m]    alpha    link mass [kg]  centre of mass [m] (DH frame i)
        1      0.1625   0        pi/2     3.761           (0, -0.02561, 0.00193)
        2      0        -0.425   0        8.058           (0.2125, 0, 0.11336)
        3      0        -0.3922  0        2.846           (0.15, 0, 0.0265)
        4      0.1333   0        pi/2     1.37            (0, -0.0018, 0.01634)
        5      0.0997   0        -pi/2    1.3             (0, 0.0018, 0.01634)
        6      0.0996   0        0        0.365           (0, 0, -0.001159)
    The page does not say in which frame the centres of mass are given; they are read here
    as given in DH frame i of each link (at the link's distal joint), which puts every one
    inside its link (e.g. link 2's 0.2125 m is half of |a2|, back toward the shoulder). If
    they were meant in another frame, the kinematics and masses above stay right and only
    the centres of mass move. The page gives no inertia tensors.
  - Torque limits: Universal Robots, "Max. joint torques" (support article): 150 N m for a
    size-3 joint, 28 N m for a size-1 joint; the UR5e has size-3 joints 1-3 and size-1
    wrists. Joint speed limit 180 deg/s (pi rad/s) on every joint: UR5e technical
    specifications.
  - Joint ranges: +-2 pi on every joint as on the real arm (same specifications), except
    the elbow, limited here to +-pi: beyond about +-pi the forearm meets the upper arm, and
    Universal Robots' ROS description (ur_description, joint_limits.yaml) limits it the same
    way for that reason.

  Layout (standard DH turned into URDF): because Rz(theta) and Tz(d) commute, the DH chain
  Tz(d1) Rz(q1) [Tx(a1) Rx(alpha1) Tz(d2)] Rz(q2) [Tx(a2) Rx(alpha2) Tz(d3)] Rz(q3) ...
  puts joint i at origin Tx(a_{i-1}) Rx(alpha_{i-1}) Tz(d_i) in its parent's frame, turning
  about its own z. DH frame i is then URDF link frame i times Tx(a_i) Rx(alpha_i), so a
  centre of mass c in DH frame i is (a_i, 0, 0) + Rx(alpha_i) c here. Link 6's frame is the
  tool flange (DH frame 6); q = 0 is UR's zero pose (arm stretched out along -x, flange at
  (-0.8172, -0.2329, 0.0628) m).
  Gravity is -z (9.81 m/s^2); base frame at the base's mounting face.

  Assumed, not published (stated as such):
  - Rotational inertias: each link taken as a solid cylinder of its own mass about its
    centre of mass, axes parallel to the link frame: along-axis m r^2 / 2, across
    m (3 r^2 + L^2) / 12. (r, L, axis): link1 (0.06, 0.15, z), link2 (0.054, 0.425, x),
    link3 (0.04, 0.3922, x), link4 (0.045, 0.12, y), link5 (0.045, 0.12, y),
    link6 (0.0375, 0.04, z) [m].
  - Viscous joint damping: 1.0 N m s/rad on joints 1-3, 0.3 on the wrists.
  - Armature (MJCF only): see ur5e_class.xml.
  Visual geometry is cylinders only (no meshes), so any URDF viewer can draw the arm.
-->
<robot name="ur5e_class">
  <material name="base_grey"><color rgba="0.25 0.25 0.25 1"/></material>
  <material name="ur_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="ur_silver"><color rgba="0.75 0.77 0.80 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.08"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
    <dynamics damping="1.0" friction="0"/>
  </joint>

  <!-- Shoulder: DH (0, -0.02561, 0.00193) in frame 1 is (0, -0.00193, -0.02561) here. -->
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.00193 -0.02561" rpy="0 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.010437" ixy="0" ixz="0" iyy="0.010437" iyz="0" izz="0.006770"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.09"/></geometry>
      <material name="ur_silver"/>
    </visual>
    <visual>
      <origin xyz="0 -0.065 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.13"/></geometry>
      <material name="ur_silver"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
    <dynamics damping="1.0" friction="0"/>
  </joint>

  <!-- Upper arm: DH (0.2125, 0, 0.11336) in frame 2 is (-0.2125, 0, 0.11336) here. -->
  <link name="link2">
    <inertial>
      <origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.011749" ixy="0" ixz="0" iyy="0.12716" iyz="0" izz="0.12716"/>
    </inertial>
    <visual>
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <visual>
      <origin xyz="-0.425 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.16"/></geometry>
      <material name="ur_silver"/>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.141592653589793"/>
    <dynamics damping="1.0" friction="0"/>
  </joint>

  <!-- Forearm: DH (0.15, 0, 0.0265) in frame 3 is (-0.2422, 0, 0.0265) here. -->
  <link name="link3">
    <inertial>
      <origin xyz="-0.2422 0 0.0265" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.0022768" ixy="0" ixz="0" iyy="0.03762" iyz="0" izz="0.03762"/>
    </inertial>
    <visual>
      <origin xyz="-0.1961 0 0.02" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.3922"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <visual>
      <origin xyz="-0.3922 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
      <material name="ur_silver"/>
    </visual>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
    <dynamics damping="0.3" friction="0"/>
  </joint>

  <!-- Wrist 1: DH (0, -0.0018, 0.01634) in frame 4 is (0, -0.01634, -0.0018) here. -->
  <link name="link4">
    <inertial>
      <origin xyz="0 -0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.0023376" ixy="0" ixz="0" iyy="0.0013871" iyz="0" izz="0.0023376"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.11"/></geometry>
      <material name="ur_silver"/>
    </visual>
    <visual>
      <origin xyz="0 -0.05 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
      <material name="ur_silver"/>
    </visual>
  </link>

  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 -0.0997 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
    <dynamics damping="0.3" friction="0"/>
  </joint>

  <!-- Wrist 2: DH (0, 0.0018, 0.01634) in frame 5 is (0, 0.01634, -0.0018) here. -->
  <link name="link5">
    <inertial>
      <origin xyz="0 0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.0022181" ixy="0" ixz="0" iyy="0.0013163" iyz="0" izz="0.0022181"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.11"/></geometry>
      <material name="ur_silver"/>
    </visual>
    <visual>
      <origin xyz="0 0.05 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
      <material name="ur_silver"/>
    </visual>
  </link>

  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0.0996 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
    <dynamics damping="0.3" friction="0"/>
  </joint>

  <!-- Wrist 3 and tool flange: DH frame 6 is this frame. -->
  <link name="link6">
    <inertial>
      <origin xyz="0 0 -0.001159" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.00017699" ixy="0" ixz="0" iyy="0.00017699" iyz="0" izz="0.00025664"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.04"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <!-- Tool flange frame (massless, fixed): the end effector. -->
  <joint name="flange_joint" type="fixed">
    <parent link="link6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>
</robot>
