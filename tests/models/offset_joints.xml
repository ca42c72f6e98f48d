<!--
  A small tree for the MJCF-as-nominal tests (tests/plant/mjcf_nominal.rs): joints away from their
  body origins (non-zero jnt_pos), reference angles (ref), a jointless bracket between two
  moving bodies and jointless leaf bodies (merged into their moving parent), a rotated
  inertial frame (iquat), bodies whose mass and inertia come from their geoms (no
  <inertial>: inertiafromgeom="auto"), a hinge and a slide on one branch and a hinge beside
  them, and a tilted gravity. Geoms do not collide.
-->
<mujoco model="offset_joints">
  <compiler angle="radian" inertiafromgeom="auto"/>
  <option timestep="0.001" gravity="0.3 -0.2 -9.7"/>
  <default>
    <geom contype="0" conaffinity="0" density="800"/>
  </default>
  <worldbody>
    <body name="base" pos="0.1 0 0.2" quat="0.9 0.1 0.2 0.3">
      <geom type="box" size="0.1 0.1 0.05"/>
      <body name="link1" pos="0 0.05 0.1" euler="0.2 0 0.4">
        <joint name="j1" type="hinge" axis="0 0.3 1" pos="0.02 -0.01 0.05" ref="0.3"
               damping="0.2" armature="0.05"/>
        <inertial pos="0.1 0.02 0.01" quat="0.8 0.3 -0.2 0.4" mass="1.5"
                  diaginertia="0.02 0.015 0.01"/>
        <body name="bracket" pos="0.3 0 0" euler="0 0.5 0.1">
          <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.03"/>
          <body name="link2" pos="0.1 0.02 0">
            <joint name="j2" type="hinge" axis="1 0 0.2" pos="0.03 0.04 -0.02" armature="0.02"
                   damping="0.1"/>
            <geom type="box" size="0.15 0.02 0.03" pos="0.15 0 0" euler="0.1 0.2 0.3"/>
            <geom type="sphere" size="0.04" pos="0.3 0 0"/>
            <body name="slider" pos="0.3 0 0">
              <joint name="j3" type="slide" axis="0 1 1" pos="0.01 0.02 0.03" ref="0.05"
                     armature="0.3"/>
              <geom type="ellipsoid" size="0.03 0.05 0.02" euler="0.3 0.1 0"/>
              <body name="tip" pos="0.1 0 0" euler="0.4 0.2 0">
                <geom type="box" size="0.02 0.03 0.01" pos="0.01 0 0"/>
              </body>
            </body>
            <body name="finger" pos="0.2 0.05 0" euler="0 0 0.7">
              <joint name="j4" type="hinge" axis="0 0 1" pos="0 0 0.02" armature="0.01"/>
              <geom type="cylinder" size="0.01 0.04" pos="0 0.02 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
