<!-- A 3-joint arm with inertials and no geoms at all: what a dynamics-only model file looks
     like. The renderer must draw something (capsules between the joints), not black frames. -->
<mujoco model="no_geoms">
  <option timestep="0.001" integrator="RK4"/>
  <worldbody>
    <light pos="0 -1 2" dir="0 1 -1"/>
    <body name="link1" pos="0 0 0.5">
      <joint name="joint1" type="hinge" axis="0 1 0"/>
      <inertial pos="0.15 0 0" mass="1.0" diaginertia="0.01 0.01 0.01"/>
      <body name="link2" pos="0.3 0 0">
        <joint name="joint2" type="hinge" axis="0 1 0"/>
        <inertial pos="0.12 0 0" mass="0.6" diaginertia="0.005 0.005 0.005"/>
        <body name="link3" pos="0.25 0 0">
          <joint name="joint3" type="hinge" axis="0 1 0"/>
          <inertial pos="0.08 0 0" mass="0.3" diaginertia="0.002 0.002 0.002"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
