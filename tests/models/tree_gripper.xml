<!--
  A 7-DOF arm with a two-finger gripper whose joints form a TREE: the left and right finger
  slides both hang from the hand, and the left finger carries a hinged tip. Rotated body
  frames, tilted joint axes, off-diagonal inertias, armature and damping on every joint.
  Used only by tests/plant/tree_dynamics.rs, which builds the same tree from plain descriptors
  (same numbers, in a different but still topological body order) and compares H and
  qfrc_bias with MuJoCo's. Bodies carry explicit inertials and no geoms.
-->
<mujoco model="tree_gripper">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81"/>

  <worldbody>
    <body name="link1" pos="0 0 0.333" axisangle="0 0 1 0.2">
      <joint name="j1" type="hinge" axis="0 0 1" damping="0.5" armature="0.1"/>
      <inertial pos="0.003 -0.03 -0.07" mass="4" fullinertia="0.05 0.048 0.012 0.001 -0.002 0.003"/>
      <body name="link2" pos="0 0 0" axisangle="1 0 0 -1.55">
        <joint name="j2" type="hinge" axis="0 0 1" damping="0.5" armature="0.1"/>
        <inertial pos="-0.003 -0.03 0.03" mass="3.5" fullinertia="0.03 0.01 0.028 -0.0008 0.0004 0.002"/>
        <body name="link3" pos="0 -0.316 0" axisangle="1 0 0 1.6">
          <joint name="j3" type="hinge" axis="0 0 1" damping="0.4" armature="0.08"/>
          <inertial pos="0.027 0.039 -0.066" mass="3" fullinertia="0.025 0.024 0.008 0.002 -0.0015 0.001"/>
          <body name="link4" pos="0.0825 0 0" axisangle="1 0.2 0 1.52">
            <joint name="j4" type="hinge" axis="0 0 1" damping="0.4" armature="0.08"/>
            <inertial pos="-0.053 0.104 0.027" mass="2.5" fullinertia="0.02 0.01 0.022 0.003 0.001 -0.0015"/>
            <body name="link5" pos="-0.0825 0.384 0" axisangle="1 0 0 -1.62">
              <joint name="j5" type="hinge" axis="0 0 1" damping="0.2" armature="0.04"/>
              <inertial pos="-0.012 0.041 -0.038" mass="1.8" fullinertia="0.03 0.028 0.006 0.0005 0.001 -0.004"/>
              <body name="link6" pos="0 0 0" axisangle="1 0 0.1 1.58">
                <joint name="j6" type="hinge" axis="0 0 1" damping="0.2" armature="0.04"/>
                <inertial pos="0.06 -0.014 -0.01" mass="1.5" fullinertia="0.004 0.006 0.008 0.0003 -0.0004 0.0002"/>
                <body name="hand" pos="0.088 0 0" axisangle="1 0 0 1.49">
                  <joint name="j7" type="hinge" axis="0.05 0 1" damping="0.1" armature="0.02"/>
                  <inertial pos="0.01 0.004 0.08" mass="1.2" fullinertia="0.008 0.007 0.004 -0.0005 0.0003 0.0002"/>
                  <body name="finger_l" pos="0 0.02 0.107" axisangle="0 0 1 0.1">
                    <joint name="finger_l" type="slide" axis="0 1 0" damping="2" armature="0.01"/>
                    <inertial pos="0 0.008 0.025" mass="0.15" fullinertia="6e-05 5e-05 2e-05 1e-06 0 -2e-06"/>
                    <body name="tip_l" pos="0 0.01 0.05" axisangle="0.3 0 1 0.4">
                      <joint name="tip_l" type="hinge" axis="1 0.2 0" damping="0.05" armature="0.001"/>
                      <inertial pos="0.005 0.004 0.012" mass="0.05" fullinertia="8e-06 9e-06 4e-06 5e-07 -3e-07 4e-07"/>
                    </body>
                  </body>
                  <body name="finger_r" pos="0 -0.02 0.107" axisangle="0 0 1 3.1">
                    <joint name="finger_r" type="slide" axis="0 1 0" damping="2" armature="0.01"/>
                    <inertial pos="0 0.008 0.025" mass="0.15" fullinertia="6e-05 5e-05 2e-05 -1e-06 0 2e-06"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
