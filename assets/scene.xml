<!-- The biped with a floor, lights, a skybox and two cameras. -->
<mujoco model="biped5 scene">
  <include file="biped5.xml"/>

  <statistic center="0.1 0 0.7" extent="1.3"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="90" elevation="-10" offwidth="1920" offheight="1080"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0"
             width="512" height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.2"/>
  </asset>

  <worldbody>
    <light name="key" pos="0 -1.5 3" dir="0 0.5 -1" directional="true"/>
    <!-- Pinned mode: the floor is scenery (the robot's geoms have contype=0). -->
    <geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.03" material="groundplane"
          contype="0" conaffinity="0"/>
    <!-- Side view of the sagittal plane, looking along +y: x to the right, z up. -->
    <camera name="side" pos="0.2 -2.6 0.7" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <!-- Follows the torso from the side (for a later floor mode where the robot moves). -->
    <camera name="track" mode="targetbody" target="torso" pos="0.1 -2.6 0.9" fovy="45"/>
  </worldbody>

</mujoco>
