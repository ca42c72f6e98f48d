<!-- A 1-joint arm whose only geom is black, with no light and no headlight: on the renderer's
     neutral background it shows as a dark silhouette. -->
<mujoco model="black">
  <visual>
    <headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
    <rgba fog="0 0 0 1" haze="0 0 0 1"/>
  </visual>
  <worldbody>
    <body name="link1" pos="0 0 0.5">
      <joint name="joint1" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" rgba="0 0 0 1" mass="1"/>
    </body>
  </worldbody>
</mujoco>
