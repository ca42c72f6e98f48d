<!--
  A 6-DOF collaborative arm of UR5e class in MJCF for MuJoCo. Same arm as ur5e_class.urdf:
  same joint names (joint1..joint6), joint origins, link masses, centres of mass, inertia
  tensors, joint damping and ranges; see that file for the sources (Universal Robots,
  "DH parameters for calculations of kinematics and dynamics", UR5e row; UR5e technical
  specifications) and for the DH-to-link-frame layout. The base stands on the floor.

  Only here (URDF has no field for it): joint armature, the motor rotor inertia reflected
  through the gear, J_rotor N^2. Assumed, not published: strain-wave gears of ratio about
  100 and rotor inertias of about 1.5e-5 kg m^2 (size-3 joints 1-3) and 3e-6 kg m^2 (size-1
  wrists), giving 0.15 kg m^2 on joints 1-3 and 0.03 kg m^2 on joints 4-6. The nominal
  model read from the URDF has no armature, so M here is the URDF's H plus diag(armature).

  Joints are torque driven: motors with gear 1 whose ctrlrange and forcerange are the
  UR5e's torque limits (150 N m on joints 1-3, 28 N m on the wrists). cobot-track's plant
  writes torques into qfrc_applied and applies its own limits (plant.perturbation.joints
  torque_limit); the motors are there for other MuJoCo users of this file.
  Geoms are visual only (no contacts).
-->
<mujoco model="ur5e_class">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="120" elevation="-20"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.82 0.84 0.86" rgb2="0.72 0.74 0.76"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="base_grey" rgba="0.25 0.25 0.25 1"/>
    <material name="ur_blue" rgba="0.20 0.45 0.80 1"/>
    <material name="ur_silver" rgba="0.75 0.77 0.80 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0"/>
    <joint type="hinge" axis="0 0 1"/>
    <default class="big">
      <joint armature="0.15" damping="1.0" range="-6.283185307179586 6.283185307179586"/>
    </default>
    <default class="wrist">
      <joint armature="0.03" damping="0.3" range="-6.283185307179586 6.283185307179586"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.5 -1.5 2.5" dir="-0.2 0.5 -1" directional="true" castshadow="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor"/>
    <body name="base" pos="0 0 0">
      <geom name="base" type="cylinder" fromto="0 0 0 0 0 0.08" size="0.075" material="base_grey"/>

      <body name="link1" pos="0 0 0.1625">
        <joint name="joint1" class="big"/>
        <inertial pos="0 -0.00193 -0.02561" mass="3.761" diaginertia="0.010437 0.010437 0.006770"/>
        <geom name="shoulder_pan" type="cylinder" fromto="0 0 -0.085 0 0 0.005" size="0.06" material="ur_silver"/>
        <geom name="shoulder_lift" type="cylinder" fromto="0 0 0 0 -0.13 0" size="0.06" material="ur_silver"/>

        <body name="link2" pos="0 0 0" euler="1.5707963267948966 0 0">
          <joint name="joint2" class="big"/>
          <inertial pos="-0.2125 0 0.11336" mass="8.058" diaginertia="0.011749 0.12716 0.12716"/>
          <geom name="upper_arm" type="capsule" fromto="0 0 0.138 -0.425 0 0.138" size="0.054" material="ur_blue"/>
          <geom name="elbow" type="cylinder" fromto="-0.425 0 0 -0.425 0 0.16" size="0.05" material="ur_silver"/>

          <body name="link3" pos="-0.425 0 0">
            <joint name="joint3" class="big" range="-3.141592653589793 3.141592653589793"/>
            <inertial pos="-0.2422 0 0.0265" mass="2.846" diaginertia="0.0022768 0.03762 0.03762"/>
            <geom name="forearm" type="capsule" fromto="0 0 0.02 -0.3922 0 0.02" size="0.04" material="ur_blue"/>
            <geom name="wrist1_mount" type="cylinder" fromto="-0.3922 0 0.01 -0.3922 0 0.13" size="0.04" material="ur_silver"/>

            <body name="link4" pos="-0.3922 0 0.1333">
              <joint name="joint4" class="wrist"/>
              <inertial pos="0 -0.01634 -0.0018" mass="1.37" diaginertia="0.0023376 0.0013871 0.0023376"/>
              <geom name="wrist1" type="cylinder" fromto="0 0 -0.055 0 0 0.055" size="0.045" material="ur_silver"/>
              <geom name="wrist1_arm" type="cylinder" fromto="0 0 0 0 -0.1 0" size="0.04" material="ur_silver"/>

              <body name="link5" pos="0 -0.0997 0" euler="1.5707963267948966 0 0">
                <joint name="joint5" class="wrist"/>
                <inertial pos="0 0.01634 -0.0018" mass="1.3" diaginertia="0.0022181 0.0013163 0.0022181"/>
                <geom name="wrist2" type="cylinder" fromto="0 0 -0.055 0 0 0.055" size="0.045" material="ur_silver"/>
                <geom name="wrist2_arm" type="cylinder" fromto="0 0 0 0 0.1 0" size="0.04" material="ur_silver"/>

                <body name="link6" pos="0 0.0996 0" euler="-1.5707963267948966 0 0">
                  <joint name="joint6" class="wrist"/>
                  <inertial pos="0 0 -0.001159" mass="0.365" diaginertia="0.00017699 0.00017699 0.00025664"/>
                  <geom name="flange" type="cylinder" fromto="0 0 -0.04 0 0 0" size="0.0375" material="base_grey"/>
                  <site name="tip" pos="0 0 0" size="0.012" rgba="0.1 0.1 0.1 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="tau1" joint="joint1" gear="1" ctrlrange="-150 150" forcerange="-150 150"/>
    <motor name="tau2" joint="joint2" gear="1" ctrlrange="-150 150" forcerange="-150 150"/>
    <motor name="tau3" joint="joint3" gear="1" ctrlrange="-150 150" forcerange="-150 150"/>
    <motor name="tau4" joint="joint4" gear="1" ctrlrange="-28 28" forcerange="-28 28"/>
    <motor name="tau5" joint="joint5" gear="1" ctrlrange="-28 28" forcerange="-28 28"/>
    <motor name="tau6" joint="joint6" gear="1" ctrlrange="-28 28" forcerange="-28 28"/>
  </actuator>

  <keyframe>
    <!-- Upper arm up, forearm level, tool pointing down: away from the shoulder, elbow
         (q3 = 0, pi) and wrist (q5 = 0, pi) singularities. -->
    <key name="home" qpos="0 -1.57 1.57 -1.57 -1.57 0"/>
  </keyframe>
</mujoco>
