<!--
Planar biped for Biped2DImitation-v0, written for this project and modelled on Gymnasium's
Walker2d (same segment lengths, capsule geometry, planar root and self-collision-free legs).

Differences from Walker2d, and why:
  - The root frame is the pelvis (hip joint), so qpos[1] is the pelvis height and the hip angles
    are measured from the torso.
  - Segment masses follow anthropometric fractions of a 70 kg body (Winter, "Biomechanics and
    Motor Control of Human Movement": head-arms-trunk 0.678, thigh 0.100, shank 0.0465,
    foot 0.0145). Walker2d's uniform density puts most of the mass in the legs.
  - Every hinge axis is (0, -1, 0): an angle is positive counter-clockwise seen from the walker's
    right side (x forward, z up). Hip > 0 is flexion, knee < 0 is flexion, ankle > 0 is
    dorsiflexion (toes up), root pitch > 0 leans the torso back.
  - Actuators are PD servos (affine "general" actuators). Their gains and the map from the
    normalised control in [-1, 1] to a target angle inside the joint range are written by
    Biped2DImitationEnv from its kp/kd arguments; the forcerange here is the torque limit.
  - implicitfast integration treats the PD damping implicitly, so stiff gains stay stable at
    the 500 Hz simulation rate.
-->
<mujoco model="biped2d">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <joint armature="0.01" damping="0.1" limited="true"/>
    <geom conaffinity="0" condim="3" contype="1" friction="0.9 0.1 0.1" rgba="0.8 0.6 0.4 1"/>
    <general ctrllimited="true" ctrlrange="-1 1" forcelimited="true" gaintype="fixed" biastype="affine"/>
    <default class="left">
      <geom rgba="0.7 0.3 0.6 1"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.1 0.2 0.3" rgb2="0.2 0.3 0.4" width="100" height="100"/>
    <material name="grid" texture="grid" texrepeat="40 40"/>
  </asset>

  <worldbody>
    <light directional="true" pos="0 0 3" dir="0 0 -1" diffuse="1 1 1"/>
    <geom name="floor" type="plane" conaffinity="1" size="100 3 0.1" material="grid"/>

    <body name="torso" pos="0 0 1.05">
      <camera name="track" mode="trackcom" pos="0 -3.5 0" xyaxes="1 0 0 0 0 1"/>
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" ref="1.05" limited="false" armature="0" damping="0"/>
      <joint name="rooty" type="hinge" axis="0 -1 0" limited="false" armature="0" damping="0"/>
      <geom name="torso_geom" type="capsule" fromto="0 0 0 0 0 0.6" size="0.1" mass="47.5"/>

      <body name="thigh_right">
        <joint name="hip_right" axis="0 -1 0" range="-40 80"/>
        <geom name="thigh_right_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" mass="7"/>
        <body name="shin_right" pos="0 0 -0.45">
          <joint name="knee_right" axis="0 -1 0" range="-130 0"/>
          <geom name="shin_right_geom" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.04" mass="3.25"/>
          <body name="foot_right" pos="0 0 -0.5">
            <joint name="ankle_right" axis="0 -1 0" range="-40 40"/>
            <geom name="foot_right_geom" type="capsule" fromto="-0.06 0 -0.05 0.16 0 -0.05" size="0.05"
                  mass="1" friction="1.9 0.1 0.1"/>
          </body>
        </body>
      </body>

      <body name="thigh_left" childclass="left">
        <joint name="hip_left" axis="0 -1 0" range="-40 80"/>
        <geom name="thigh_left_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" mass="7"/>
        <body name="shin_left" pos="0 0 -0.45">
          <joint name="knee_left" axis="0 -1 0" range="-130 0"/>
          <geom name="shin_left_geom" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.04" mass="3.25"/>
          <body name="foot_left" pos="0 0 -0.5">
            <joint name="ankle_left" axis="0 -1 0" range="-40 40"/>
            <geom name="foot_left_geom" type="capsule" fromto="-0.06 0 -0.05 0.16 0 -0.05" size="0.05"
                  mass="1" friction="1.9 0.1 0.1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="hip_right" joint="hip_right" forcerange="-200 200"/>
    <general name="knee_right" joint="knee_right" forcerange="-200 200"/>
    <general name="ankle_right" joint="ankle_right" forcerange="-120 120"/>
    <general name="hip_left" joint="hip_left" forcerange="-200 200"/>
    <general name="knee_left" joint="knee_left" forcerange="-200 200"/>
    <general name="ankle_left" joint="ankle_left" forcerange="-120 120"/>
  </actuator>
</mujoco>
