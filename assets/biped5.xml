<!--
  Planar 5-link biped of "Active Force Control of a 5-Link Biped Robot" (single-leg support).
  Parameters: RABBIT (Chevallereau et al. 2003), see biped_env/model/params.py; the values written
  here are the defaults and biped_env/pinned/model.py re-applies the chosen parameter set on load.
  Units: m, kg, kg·m², rad, s. World axes: x forward, z up; every hinge turns about +y.
  Tree: world -> ankle -> stance_shank -> stance_knee -> stance_thigh -> stance_hip -> torso,
        torso -> swing_hip -> swing_thigh -> swing_knee -> swing_shank.
  Motors: gear is the motor constant Km = 0.263 N·m/A; biped_env/pinned/model.py sets each motor's gain
  to 1/Km, so ctrl is the torque command τ (N·m), the actuator force is the armature current
  I = τ/Km (A, read by the actuatorfrc sensors) and the joint torque is Km·I.
-->
<mujoco model="biped5">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <!-- warmstart off: the constraint solver (the motors' frictionloss) starts from the unconstrained
       acceleration every step, so a copy stepped by mujoco.rollout (which cannot carry a copy's
       warmstart from one call to the next) and one stepped in its own MjData agree bit for bit -->
  <option timestep="0.001" integrator="Euler">
    <flag warmstart="disable"/>
  </option>

  <default>
    <default class="biped">
      <joint type="hinge" axis="0 1 0" damping="0" armature="0" frictionloss="0"/>
      <motor gear="0.263"/>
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
      <default class="collision">
        <!-- Foot contact geoms for a later floor mode; the pinned model never collides. -->
        <geom type="sphere" size="0.02" contype="0" conaffinity="0" group="3" mass="0"/>
      </default>
      <default class="accel">
        <site/>
      </default>
    </default>
  </default>

  <asset>
    <material name="link" rgba="0.25 0.45 0.75 1"/>
    <material name="torso" rgba="0.75 0.35 0.25 1"/>
    <material name="joint" rgba="0.2 0.2 0.2 1"/>
    <material name="foot" rgba="0.3 0.3 0.3 1"/>
  </asset>

  <worldbody>
    <geom name="stance_foot_visual" class="visual" type="box" size="0.12 0.04 0.015"
          pos="0.03 0 -0.015" material="foot"/>
    <body name="stance_shank" childclass="biped" pos="0 0 0">
      <joint name="ankle"/>
      <inertial pos="0 0 0.16" mass="3.2" diaginertia="0.2 0.2 0.01"/>
      <geom name="stance_shank_visual" class="visual" fromto="0 0 0 0 0 0.4"/>
      <geom name="ankle_visual" class="visual_joint"/>
      <site name="stance_shank_accel_proximal" class="accel" pos="0 0 0.04"/>
      <site name="stance_shank_accel_distal" class="accel" pos="0 0 0.36"/>
      <body name="stance_thigh" pos="0 0 0.4">
        <joint name="stance_knee"/>
        <inertial pos="0 0 0.29" mass="6.8" diaginertia="0.47 0.47 0.02"/>
        <geom name="stance_thigh_visual" class="visual" fromto="0 0 0 0 0 0.4"/>
        <geom name="stance_knee_visual" class="visual_joint"/>
        <site name="stance_thigh_accel_proximal" class="accel" pos="0 0 0.04"/>
        <site name="stance_thigh_accel_distal" class="accel" pos="0 0 0.36"/>
        <body name="torso" pos="0 0 0.4">
          <joint name="stance_hip"/>
          <inertial pos="0 0 0.24" mass="12.0" diaginertia="1.33 1.33 0.05"/>
          <geom name="torso_visual" class="visual_torso" fromto="0 0 0 0 0 0.625"/>
          <geom name="hip_visual" class="visual_joint"/>
          <site name="torso_accel_proximal" class="accel" pos="0 0 0.0625"/>
          <site name="torso_accel_distal" class="accel" pos="0 0 0.5625"/>
          <body name="swing_thigh" pos="0 0 0">
            <joint name="swing_hip"/>
            <inertial pos="0 0 -0.11" mass="6.8" diaginertia="0.47 0.47 0.02"/>
            <geom name="swing_thigh_visual" class="visual" fromto="0 0 0 0 0 -0.4"/>
            <site name="swing_thigh_accel_proximal" class="accel" pos="0 0 -0.04"/>
            <site name="swing_thigh_accel_distal" class="accel" pos="0 0 -0.36"/>
            <body name="swing_shank" pos="0 0 -0.4">
              <joint name="swing_knee"/>
              <inertial pos="0 0 -0.24" mass="3.2" diaginertia="0.2 0.2 0.01"/>
              <geom name="swing_shank_visual" class="visual" fromto="0 0 0 0 0 -0.4"/>
              <geom name="swing_knee_visual" class="visual_joint"/>
              <geom name="swing_foot_collision" class="collision" pos="0 0 -0.4"/>
              <site name="swing_shank_accel_proximal" class="accel" pos="0 0 -0.04"/>
              <site name="swing_shank_accel_distal" class="accel" pos="0 0 -0.36"/>
              <site name="swing_foot" pos="0 0 -0.4"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="ankle" class="biped" joint="ankle"/>
    <motor name="stance_knee" class="biped" joint="stance_knee"/>
    <motor name="stance_hip" class="biped" joint="stance_hip"/>
    <motor name="swing_hip" class="biped" joint="swing_hip"/>
    <motor name="swing_knee" class="biped" joint="swing_knee"/>
  </actuator>

  <sensor>
    <!-- Two accelerometers per link, proximal then distal, link 1 ... link 5. -->
    <accelerometer name="stance_shank_accel_proximal" site="stance_shank_accel_proximal"/>
    <accelerometer name="stance_shank_accel_distal" site="stance_shank_accel_distal"/>
    <accelerometer name="stance_thigh_accel_proximal" site="stance_thigh_accel_proximal"/>
    <accelerometer name="stance_thigh_accel_distal" site="stance_thigh_accel_distal"/>
    <accelerometer name="torso_accel_proximal" site="torso_accel_proximal"/>
    <accelerometer name="torso_accel_distal" site="torso_accel_distal"/>
    <accelerometer name="swing_thigh_accel_proximal" site="swing_thigh_accel_proximal"/>
    <accelerometer name="swing_thigh_accel_distal" site="swing_thigh_accel_distal"/>
    <accelerometer name="swing_shank_accel_proximal" site="swing_shank_accel_proximal"/>
    <accelerometer name="swing_shank_accel_distal" site="swing_shank_accel_distal"/>
    <!-- Motor current sensors (A): the actuator force before the gear Km. -->
    <actuatorfrc name="ankle_current" actuator="ankle"/>
    <actuatorfrc name="stance_knee_current" actuator="stance_knee"/>
    <actuatorfrc name="stance_hip_current" actuator="stance_hip"/>
    <actuatorfrc name="swing_hip_current" actuator="swing_hip"/>
    <actuatorfrc name="swing_knee_current" actuator="swing_knee"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0 0 0"/>
  </keyframe>
</mujoco>
