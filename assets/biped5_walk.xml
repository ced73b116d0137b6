<!--
  Planar 5-link biped on a floor (the walking mode, Biped5Walk-v0), RABBIT parameters
  (biped_env/model/params.py; biped_env/walking/model.py re-applies the chosen parameter set on load).
  Units: m, kg, kg·m², rad, s. World axes: x forward, z up; every hinge turns about +y.
  Floating base as in Gymnasium's Walker2d and dm_control's walker: slide x, slide z and a pitch
  hinge at the hip, on the torso. Both legs hang from the hip: thigh (hip hinge), shank (knee
  hinge), and a point foot (a sphere of radius 3 mm).
  Joint angles (the gait data's convention, assets/README.md, "Walking gait"): pitch > 0 leans
  the torso forward; hip = thigh relative to the torso, 0 = straight down, > 0 moves the knee
  backward; knee = shank relative to the thigh, 0 = straight, > 0 = flexion.
  Motors on the hips and knees: biped_env/walking/model.py sets gear, gain, armature and limits
  (the geared "rabbit" motors).
  Contact (documented in biped_env/walking/model.py): elliptic friction cone, impratio 10,
  friction 0.9, solref 0.002 s (2 timesteps) critically damped, solimp 0.95 0.99 0.001 m.
-->
<mujoco model="biped5 walk">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <statistic center="0.3 0 0.7" extent="1.5"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="90" elevation="-10" offwidth="1920" offheight="1080"/>
    <quality shadowsize="2048"/>
  </visual>

  <default>
    <default class="biped">
      <joint type="hinge" axis="0 1 0" damping="0" armature="0" frictionloss="0"/>
      <!-- Knee stops (MuJoCo joint limits; the range is this model's choice, RABBIT's own figures
           are not in its published data): a straight leg (0 rad, no hyperextension) to 2.0 rad of
           flexion, stiff as the contacts (solref 2 ms). The gait keeps its knees within
           0.50-1.04 rad, so the stops act only in a stumble or a fall. -->
      <default class="knee">
        <joint range="0 2.0" solreflimit="0.002 1" solimplimit="0.95 0.99 0.001"/>
      </default>
      <motor gear="1"/>
      <site type="sphere" size="0.012" group="4" rgba="0.9 0.6 0.1 1"/>
      <default class="visual">
        <geom type="capsule" size="0.025" contype="0" conaffinity="0" group="2" mass="0"
              material="link"/>
        <default class="visual_torso">
          <geom size="0.045" material="torso"/>
        </default>
        <default class="visual_joint">
          <geom type="cylinder" size="0.04 0.035" zaxis="0 1 0" material="joint"/>
        </default>
      </default>
      <!-- Links touch the floor only in a fall (contype 2); feet are the walking contacts. -->
      <default class="link_collision">
        <geom type="capsule" size="0.02" contype="2" conaffinity="0" group="3" mass="0"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.003" contype="1" conaffinity="0" group="3" mass="0"
              friction="0.9 0.005 0.0001" solref="0.002 1" solimp="0.95 0.99 0.001"
              material="foot"/>
      </default>
      <default class="accel">
        <site/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0"
             width="512" height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.2"/>
    <material name="link" rgba="0.25 0.45 0.75 1"/>
    <material name="link_far" rgba="0.45 0.55 0.7 1"/>
    <material name="torso" rgba="0.75 0.35 0.25 1"/>
    <material name="joint" rgba="0.2 0.2 0.2 1"/>
    <material name="foot" rgba="0.3 0.3 0.3 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0 -1.5 3" dir="0 0.5 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" contype="0"
          conaffinity="3" friction="0.9 0.005 0.0001" solref="0.002 1" solimp="0.95 0.99 0.001"/>
    <!-- A fixed side view of the first metres of the walk, looking along +y. -->
    <camera name="side" pos="1.5 -4.5 0.8" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <body name="torso" childclass="biped" pos="0 0 0">
      <joint name="rootx" type="slide" axis="1 0 0"/>
      <joint name="rootz" type="slide" axis="0 0 1"/>
      <joint name="pitch"/>
      <inertial pos="0 0 0.24" mass="12.0" diaginertia="1.33 1.33 0.05"/>
      <!-- Follows the hip from the side (position tracks the torso, orientation fixed). -->
      <camera name="track" mode="track" pos="0 -2.8 -0.2" xyaxes="1 0 0 0 0 1" fovy="45"/>
      <geom name="torso_visual" class="visual_torso" fromto="0 0 0 0 0 0.625"/>
      <geom name="torso_collision" class="link_collision" fromto="0 0 0.05 0 0 0.625"/>
      <geom name="hip_visual" class="visual_joint"/>
      <site name="torso_accel_proximal" class="accel" pos="0 0 0.0625"/>
      <site name="torso_accel_distal" class="accel" pos="0 0 0.5625"/>
      <site name="hip" pos="0 0 0"/>
      <body name="thigh_0" pos="0 0 0">
        <joint name="hip_0"/>
        <inertial pos="0 0 -0.11" mass="6.8" diaginertia="0.47 0.47 0.02"/>
        <geom name="thigh_0_visual" class="visual" fromto="0 0 0 0 0 -0.4"/>
        <geom name="thigh_0_collision" class="link_collision" fromto="0 0 -0.05 0 0 -0.4"/>
        <site name="thigh_0_accel_proximal" class="accel" pos="0 0 -0.04"/>
        <site name="thigh_0_accel_distal" class="accel" pos="0 0 -0.36"/>
        <body name="shank_0" pos="0 0 -0.4">
          <joint name="knee_0" class="knee"/>
          <inertial pos="0 0 -0.24" mass="3.2" diaginertia="0.2 0.2 0.01"/>
          <geom name="shank_0_visual" class="visual" fromto="0 0 0 0 0 -0.4"/>
          <geom name="knee_0_visual" class="visual_joint"/>
          <geom name="shank_0_collision" class="link_collision" fromto="0 0 0 0 0 -0.35"/>
          <geom name="foot_0" class="foot" pos="0 0 -0.4"/>
          <site name="shank_0_accel_proximal" class="accel" pos="0 0 -0.04"/>
          <site name="shank_0_accel_distal" class="accel" pos="0 0 -0.36"/>
          <site name="foot_0" pos="0 0 -0.4" size="0.01"/>
        </body>
      </body>
      <body name="thigh_1" pos="0 0 0">
        <joint name="hip_1"/>
        <inertial pos="0 0 -0.11" mass="6.8" diaginertia="0.47 0.47 0.02"/>
        <geom name="thigh_1_visual" class="visual" fromto="0 0 0 0 0 -0.4" material="link_far"/>
        <geom name="thigh_1_collision" class="link_collision" fromto="0 0 -0.05 0 0 -0.4"/>
        <site name="thigh_1_accel_proximal" class="accel" pos="0 0 -0.04"/>
        <site name="thigh_1_accel_distal" class="accel" pos="0 0 -0.36"/>
        <body name="shank_1" pos="0 0 -0.4">
          <joint name="knee_1" class="knee"/>
          <inertial pos="0 0 -0.24" mass="3.2" diaginertia="0.2 0.2 0.01"/>
          <geom name="shank_1_visual" class="visual" fromto="0 0 0 0 0 -0.4" material="link_far"/>
          <geom name="knee_1_visual" class="visual_joint"/>
          <geom name="shank_1_collision" class="link_collision" fromto="0 0 0 0 0 -0.35"/>
          <geom name="foot_1" class="foot" pos="0 0 -0.4"/>
          <site name="shank_1_accel_proximal" class="accel" pos="0 0 -0.04"/>
          <site name="shank_1_accel_distal" class="accel" pos="0 0 -0.36"/>
          <site name="foot_1" pos="0 0 -0.4" size="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="hip_0" class="biped" joint="hip_0"/>
    <motor name="knee_0" class="biped" joint="knee_0"/>
    <motor name="hip_1" class="biped" joint="hip_1"/>
    <motor name="knee_1" class="biped" joint="knee_1"/>
  </actuator>

  <sensor>
    <!-- Two accelerometers per link, nearer the link's joint first: torso, thigh 0, shank 0,
         thigh 1, shank 1. -->
    <accelerometer name="torso_accel_proximal" site="torso_accel_proximal"/>
    <accelerometer name="torso_accel_distal" site="torso_accel_distal"/>
    <accelerometer name="thigh_0_accel_proximal" site="thigh_0_accel_proximal"/>
    <accelerometer name="thigh_0_accel_distal" site="thigh_0_accel_distal"/>
    <accelerometer name="shank_0_accel_proximal" site="shank_0_accel_proximal"/>
    <accelerometer name="shank_0_accel_distal" site="shank_0_accel_distal"/>
    <accelerometer name="thigh_1_accel_proximal" site="thigh_1_accel_proximal"/>
    <accelerometer name="thigh_1_accel_distal" site="thigh_1_accel_distal"/>
    <accelerometer name="shank_1_accel_proximal" site="shank_1_accel_proximal"/>
    <accelerometer name="shank_1_accel_distal" site="shank_1_accel_distal"/>
    <!-- Motor current sensors (A): the actuator force before the gear. -->
    <actuatorfrc name="hip_0_current" actuator="hip_0"/>
    <actuatorfrc name="knee_0_current" actuator="knee_0"/>
    <actuatorfrc name="hip_1_current" actuator="hip_1"/>
    <actuatorfrc name="knee_1_current" actuator="knee_1"/>
    <!-- Foot force sensors: contact found (count) and the net contact force of the ground on
         the foot (N, global frame). geom1 only: every contact of the foot counts, with the floor
         plane or any terrain geom (boxes, heightfield; biped_env/world/terrain.py). -->
    <contact name="foot_0_force" geom1="foot_0" data="found force" reduce="netforce"/>
    <contact name="foot_1_force" geom1="foot_1" data="found force" reduce="netforce"/>
    <touch name="foot_0_touch" site="foot_0"/>
    <touch name="foot_1_touch" site="foot_1"/>
  </sensor>
</mujoco>
