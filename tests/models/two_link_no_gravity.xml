<!--
  Two-link collaborative arm of Liu and Chen (2023), Table 1, in MJCF for MuJoCo.
  Same arm as two_link.urdf (same masses, COMs, inertias, joint axes and damping); the
  shoulder is lifted to z = 1 m so the arm can swing without meeting the floor.
  Joints are torque driven (motors with gear 1 and no control limits; the plant writes
  torques into qfrc_applied). Link geoms have no contacts with each other or the floor.
-->
<!-- The paper arm of models/two_link.xml without gravity: an arm at rest on its reference
     stays exactly there (the tests date a divergence that starts late in a run). -->
<mujoco model="two_link">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="90" elevation="-5"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.82 0.84 0.86" rgb2="0.72 0.74 0.76"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="link1" rgba="0.20 0.45 0.80 1"/>
    <material name="link2" rgba="0.90 0.50 0.15 1"/>
    <material name="joint" rgba="0.25 0.25 0.25 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0"/>
    <joint type="hinge" axis="0 -1 0" limited="false"/>
  </default>

  <worldbody>
    <light name="key" pos="0.3 -2 3" dir="-0.1 0.6 -1" directional="true" castshadow="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor"/>
    <body name="base" pos="0 0 1">
      <geom name="pedestal" type="cylinder" fromto="0 0 -1 0 0 -0.04" size="0.04" material="joint"/>
      <body name="link1" pos="0 0 0">
        <joint name="joint1" damping="0.2"/>
        <inertial pos="0.132 0 0" mass="4.8152" diaginertia="0.001 7.561 7.561"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.31 0 0" size="0.03" material="link1"/>
        <geom name="shoulder" type="cylinder" fromto="0 -0.045 0 0 0.045 0" size="0.045" material="joint"/>
        <body name="link2" pos="0.31 0 0">
          <joint name="joint2" damping="0.1"/>
          <inertial pos="0.118 0 0" mass="0.7134" diaginertia="0.001 0.116 0.116"/>
          <geom name="link2" type="capsule" fromto="0 0 0 0.278 0 0" size="0.022" material="link2"/>
          <geom name="elbow" type="cylinder" fromto="0 -0.035 0 0 0.035 0" size="0.035" material="joint"/>
          <site name="tip" pos="0.278 0 0" size="0.015" rgba="0.1 0.1 0.1 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="tau1" joint="joint1" gear="1"/>
    <motor name="tau2" joint="joint2" gear="1"/>
  </actuator>
</mujoco>
