<!-- A 2-joint arm laid out as Menagerie arms are: visual geoms in group 2 (drawn), collision
     geoms in group 3 (hidden by default). The arm has visible geoms, so the renderer must
     draw them and not fall back to capsules. -->
<mujoco model="visual_collision_groups">
  <option timestep="0.001"/>
  <default>
    <default class="visual">
      <geom group="2" contype="0" conaffinity="0" rgba="0.9 0.5 0.1 1"/>
    </default>
    <default class="collision">
      <geom group="3" rgba="0.2 0.8 0.2 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 -1 2" dir="0 1 -1"/>
    <body name="link1" pos="0 0 0.5">
      <joint name="joint1" type="hinge" axis="0 1 0"/>
      <geom class="visual" type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
      <geom class="collision" type="capsule" fromto="0 0 0 0.3 0 0" size="0.035" mass="0"/>
      <body name="link2" pos="0.3 0 0">
        <joint name="joint2" type="hinge" axis="0 1 0"/>
        <geom class="visual" type="capsule" fromto="0 0 0 0.25 0 0" size="0.025" mass="0.6"/>
        <geom class="collision" type="capsule" fromto="0 0 0 0.25 0 0" size="0.03" mass="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
