<!--
  The 7-DOF spatial test arm of arm7.urdf in MJCF: same joint names, joint origins (body
  pos, and euler with eulerseq="XYZ", which is URDF's fixed-axis roll-pitch-yaw), joint axes,
  masses, centres of mass, inertias, ranges and damping. Link 4's URDF inertia is given in
  a rotated inertial frame together with off-diagonal terms; MJCF takes no orientation
  beside fullinertia, so that tensor is written here rotated into the body frame.
  Only here: joint armature (0.12, 0.12, 0.08, 0.08, 0.03, 0.03, 0.01 kg m^2; invented test
  values), so MuJoCo's M is the URDF's H plus diag(armature).
  The URDF's fixed tool is a body without joint inside link7 here. The nominal model merges
  it into link7, so an inventory lists link7's mass, centre of mass and inertia as differing
  from the model file although M and qfrc_bias agree.
  Torque-driven motors with gear 1; ctrlrange and forcerange are the URDF's effort limits.
  Geoms are visual only (no contacts). The bundled 7-DOF arm of
  scenarios/arm7_learn.toml (a copy of the tests' tests/models/arm7.xml).
-->
<mujoco model="arm7">
  <compiler angle="radian" eulerseq="XYZ" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>

  <visual>
    <global offwidth="640" offheight="480" azimuth="120" elevation="-15"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <asset>
    <material name="link" rgba="0.85 0.55 0.20 1"/>
    <material name="tool" rgba="0.25 0.25 0.25 1"/>
    <material name="floor" rgba="0.80 0.82 0.84 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0"/>
    <joint type="hinge"/>
  </default>

  <worldbody>
    <light name="key" pos="0.5 -1.5 2.5" dir="-0.2 0.5 -1" directional="true"/>
    <geom name="floor" type="plane" size="2 2 0.05" material="floor"/>
    <body name="base" pos="0 0 0">
      <geom name="base" type="cylinder" fromto="0 0 0 0 0 0.1" size="0.07" material="tool"/>
      <body name="link1" pos="0.012 -0.006 0.1575" euler="0.03 -0.02 0.35">
        <joint name="joint1" axis="0 0 1" range="-2.967 2.967" damping="0.8" armature="0.12"/>
        <inertial pos="0.001 -0.034 0.118" mass="3.94" fullinertia="0.0455 0.0442 0.0129 0.0011 -0.0007 0.0028"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0 -0.002 0.2025" size="0.060" material="link"/>
        <body name="link2" pos="0 -0.002 0.2025" euler="0.3 -0.12 0.25">
          <joint name="joint2" axis="0 1 0" range="-2.094 2.094" damping="0.8" armature="0.12"/>
          <inertial pos="0.003 0.015 0.09" euler="0.4 0.1 -0.2" mass="4.5" diaginertia="0.0323 0.031 0.0108"/>
          <geom name="link2" type="capsule" fromto="0 0 0 0.004 0 0.2045" size="0.055" material="link"/>
          <body name="link3" pos="0.004 0 0.2045" euler="-0.22 0.07 0.4">
            <joint name="joint3" axis="0 0 1" range="-2.967 2.967" damping="0.5" armature="0.08"/>
            <inertial pos="0 0.03 0.13" mass="3.2" fullinertia="0.0237 0.0225 0.0075 -0.0006 0.0009 -0.0017"/>
            <geom name="link3" type="capsule" fromto="0 0 0 0 0 0.2155" size="0.050" material="link"/>
            <body name="link4" pos="0 0 0.2155" euler="0.2 0.1 -0.3">
              <joint name="joint4" axis="0 -1 0" range="-2.094 2.094" damping="0.5" armature="0.08"/>
              <!-- URDF: inertia 0.0171 0.0163 0.0062 0.0008 -0.0005 0.0011 (xx yy zz xy xz yz) in a frame at rpy (0.25 -0.15 0.5); rotated into the body frame here. -->
              <inertial pos="-0.002 0.02 0.09" mass="2.7" fullinertia="0.016228249913609 0.015893016827949778 0.007478733258441218 0.000969309620689246 -0.0006450642270947099 0.003616153460610024"/>
              <geom name="link4" type="capsule" fromto="0 0 0 0 0.006 0.1845" size="0.045" material="link"/>
              <body name="link5" pos="0 0.006 0.1845" euler="0.05 -0.2 0.6">
                <joint name="joint5" axis="0.06 0 1" range="-2.967 2.967" damping="0.2" armature="0.03"/>
                <inertial pos="0.0001 0.021 0.076" mass="1.7" fullinertia="0.0098 0.0089 0.0035 0.0002 -0.0003 0.0009"/>
                <geom name="link5" type="capsule" fromto="0 0 0 0.002 0 0.2155" size="0.040" material="link"/>
                <body name="link6" pos="0.002 0 0.2155" euler="-0.15 0.3 0.1">
                  <joint name="joint6" axis="0 1 0" range="-2.094 2.094" damping="0.2" armature="0.03"/>
                  <inertial pos="0.003 0.004 0.006" euler="0.6 0.3 -0.4" mass="1.8" diaginertia="0.0049 0.0047 0.0036"/>
                  <geom name="link6" type="capsule" fromto="0 0 0 0 0.081 0" size="0.035" material="link"/>
                  <body name="link7" pos="0 0.081 0" euler="-1.2 0.35 0.05">
                    <joint name="joint7" axis="0 0 -1" range="-3.054 3.054" damping="0.1" armature="0.01"/>
                    <inertial pos="0 0 0.02" mass="0.3" fullinertia="0.001 0.001 0.0004 0.00003 -0.00002 0.00001"/>
                    <geom name="link7" type="capsule" fromto="0 0 0 0.001 0.002 0.045" size="0.030" material="link"/>
                    <body name="tool" pos="0.001 0.002 0.045" euler="0.1 0.2 0.3">
                      <inertial pos="0.01 0 0.03" mass="0.4" diaginertia="0.0006 0.0005 0.0003"/>
                      <geom name="tool" type="box" size="0.03 0.03 0.03" pos="0.01 0 0.03" material="tool"/>
                      <site name="tip" pos="0 0 0.06" size="0.01" rgba="0.1 0.1 0.1 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="tau1" joint="joint1" gear="1" ctrlrange="-320 320" forcerange="-320 320"/>
    <motor name="tau2" joint="joint2" gear="1" ctrlrange="-320 320" forcerange="-320 320"/>
    <motor name="tau3" joint="joint3" gear="1" ctrlrange="-176 176" forcerange="-176 176"/>
    <motor name="tau4" joint="joint4" gear="1" ctrlrange="-176 176" forcerange="-176 176"/>
    <motor name="tau5" joint="joint5" gear="1" ctrlrange="-110 110" forcerange="-110 110"/>
    <motor name="tau6" joint="joint6" gear="1" ctrlrange="-40 40" forcerange="-40 40"/>
    <motor name="tau7" joint="joint7" gear="1" ctrlrange="-40 40" forcerange="-40 40"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0.5 0 -1.2 0 0.8 0"/>
  </keyframe>
</mujoco>
