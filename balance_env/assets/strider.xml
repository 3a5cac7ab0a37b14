<!--
  "strider": a small humanoid (0.58 m, about 8 kg), written for balance_env in the style
  of public humanoid model collections (MuJoCo Menagerie, dm_control), to test that
  balance_env.mjcf.from_mjcf builds such a file by body names alone.  It is not a copy
  of any published model; every number here was chosen for this file.

  Like the files those collections ship, and unlike assets/hoap1.xml, it
  * draws and weighs its links with mesh geoms (convex meshes defined inline, no
    files; class "visual": no contacts, group 2) and collides with simple mass-less
    geoms (class "collision": density 0, group 3);
  * has its own actuators: soft position servos on the legs, "general" servos on the
    waist and arms, each with a force range;
  * leaves some hinges without a range (hip yaws, waist, shoulder pitches); the hip
    yaw servos carry a ctrlrange, the others none;
  * has a knee range that spans zero (-0.1 .. 2.5 rad) and straight legs at qpos0;
  * declares its floating base with <freejoint/> on a "pelvis" root, the torso as its
    child, hips ordered yaw, roll, pitch, and names everything "<part>_<side>";
  * has no floor, no sole sites, no touch sensors and no keyframe.

  Frames: x forward, y left, z up; every body frame aligned with the world at qpos0;
  sole bottoms at z = 0 at qpos0 (the pelvis at 0.335 m).
-->
<mujoco model="strider">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>

  <default>
    <default class="strider">
      <joint damping="0.1" armature="0.008" frictionloss="0.01"/>
      <default class="leg_servo">
        <position kp="250" kv="2" forcerange="-12 12"/>
      </default>
      <default class="arm_servo">
        <general gaintype="fixed" biastype="affine" gainprm="60" biasprm="0 -60 -1" forcerange="-5 5"/>
      </default>
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" rgba="0.55 0.6 0.68 1"/>
      </default>
      <default class="collision">
        <geom density="0" group="3" contype="1" conaffinity="1" condim="3" friction="0.9 0.02 0.001"
              rgba="0.8 0.3 0.3 0.4"/>
        <default class="sole">
          <geom type="box" size="0.056 0.034 0.006" pos="0.012 0 -0.039"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <!-- a tapered block: wide bottom (±0.5), narrower top (±0.4), unit height -->
    <mesh name="block_pelvis" scale="0.07 0.12 0.06"
          vertex="-0.5 -0.5 -0.5  0.5 -0.5 -0.5  0.5 0.5 -0.5  -0.5 0.5 -0.5
                  -0.4 -0.4 0.5  0.4 -0.4 0.5  0.4 0.4 0.5  -0.4 0.4 0.5"/>
    <mesh name="block_torso" scale="0.08 0.15 0.16"
          vertex="-0.5 -0.4 -0.5  0.5 -0.4 -0.5  0.5 0.4 -0.5  -0.5 0.4 -0.5
                  -0.5 -0.5 0.5  0.5 -0.5 0.5  0.5 0.5 0.5  -0.5 0.5 0.5"/>
    <mesh name="limb_thigh" scale="0.045 0.045 0.13"
          vertex="-0.5 -0.5 -1  0.5 -0.5 -1  0.5 0.5 -1  -0.5 0.5 -1
                  -0.6 -0.6 0  0.6 -0.6 0  0.6 0.6 0  -0.6 0.6 0"/>
    <mesh name="limb_shin" scale="0.038 0.038 0.13"
          vertex="-0.4 -0.5 -1  0.4 -0.5 -1  0.4 0.5 -1  -0.4 0.5 -1
                  -0.6 -0.6 0  0.6 -0.6 0  0.6 0.6 0  -0.6 0.6 0"/>
    <mesh name="limb_arm" scale="0.03 0.03 0.11"
          vertex="-0.5 -0.5 -1  0.5 -0.5 -1  0.5 0.5 -1  -0.5 0.5 -1
                  -0.5 -0.5 0  0.5 -0.5 0  0.5 0.5 0  -0.5 0.5 0"/>
    <mesh name="foot_shell" scale="0.11 0.066 0.03"
          vertex="-0.4 -0.5 -1  0.6 -0.5 -1  0.6 0.5 -1  -0.4 0.5 -1
                  -0.25 -0.3 0  0.2 -0.3 0  0.2 0.3 0  -0.25 0.3 0"/>
    <mesh name="knob" scale="0.02 0.02 0.02"
          vertex="1 0 0  -1 0 0  0 1 0  0 -1 0  0 0 1  0 0 -1"/>
    <mesh name="head_shell" scale="0.05 0.05 0.06"
          vertex="1 0 0  -1 0 0  0 1 0  0 -1 0  0 0 1  0 0 -1  0.7 0.7 0.7  -0.7 -0.7 0.7
                  0.7 -0.7 -0.7  -0.7 0.7 -0.7"/>
  </asset>

  <worldbody>
    <body name="pelvis" pos="0 0 0.335" childclass="strider">
      <freejoint name="floating_base"/>
      <geom class="visual" mesh="block_pelvis" mass="1.2"/>
      <geom class="collision" type="box" size="0.035 0.06 0.03"/>

      <body name="torso" pos="0 0 0.04">
        <joint name="waist_yaw" axis="0 0 1"/>
        <geom class="visual" mesh="block_torso" pos="0 0 0.09" mass="2.4"/>
        <geom class="collision" type="box" size="0.04 0.07 0.08" pos="0 0 0.09"/>
        <body name="head" pos="0 0 0.2">
          <geom class="visual" mesh="head_shell" pos="0 0 0.05" mass="0.4"/>
          <geom class="collision" type="sphere" size="0.05" pos="0 0 0.05"/>
        </body>
        <body name="shoulder_link_right" pos="0 -0.095 0.15">
          <joint name="shoulder_pitch_right" axis="0 1 0"/>
          <geom class="visual" mesh="knob" mass="0.05"/>
          <body name="upper_arm_right" pos="0 -0.02 0">
            <joint name="shoulder_roll_right" axis="1 0 0" range="-1.6 0.3"/>
            <geom class="visual" mesh="limb_arm" mass="0.25"/>
            <geom class="collision" type="capsule" fromto="0 0 0 0 0 -0.1" size="0.016"/>
            <body name="lower_arm_right" pos="0 0 -0.11">
              <joint name="elbow_right" axis="0 1 0" range="-2.2 0.1"/>
              <geom class="visual" mesh="limb_arm" mass="0.18"/>
              <geom class="collision" type="capsule" fromto="0 0 0 0 0 -0.1" size="0.014"/>
            </body>
          </body>
        </body>
        <body name="shoulder_link_left" pos="0 0.095 0.15">
          <joint name="shoulder_pitch_left" axis="0 1 0"/>
          <geom class="visual" mesh="knob" mass="0.05"/>
          <body name="upper_arm_left" pos="0 0.02 0">
            <joint name="shoulder_roll_left" axis="1 0 0" range="-0.3 1.6"/>
            <geom class="visual" mesh="limb_arm" mass="0.25"/>
            <geom class="collision" type="capsule" fromto="0 0 0 0 0 -0.1" size="0.016"/>
            <body name="lower_arm_left" pos="0 0 -0.11">
              <joint name="elbow_left" axis="0 1 0" range="-2.2 0.1"/>
              <geom class="visual" mesh="limb_arm" mass="0.18"/>
              <geom class="collision" type="capsule" fromto="0 0 0 0 0 -0.1" size="0.014"/>
            </body>
          </body>
        </body>
      </body>

      <body name="hip_yaw_link_right" pos="0 -0.045 -0.03">
        <joint name="hip_yaw_right" axis="0 0 1"/>
        <geom class="visual" mesh="knob" mass="0.05"/>
        <body name="hip_roll_link_right">
          <joint name="hip_roll_right" axis="1 0 0" range="-0.6 0.35"/>
          <geom class="visual" mesh="knob" mass="0.15"/>
          <body name="thigh_right">
            <joint name="hip_pitch_right" axis="0 1 0" range="-1.8 0.9"/>
            <geom class="visual" mesh="limb_thigh" mass="0.7"/>
            <geom class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.11" size="0.022"/>
            <body name="shin_right" pos="0 0 -0.13">
              <joint name="knee_right" axis="0 1 0" range="-0.1 2.5"/>
              <geom class="visual" mesh="limb_shin" mass="0.45"/>
              <geom class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.11" size="0.019"/>
              <body name="ankle_link_right" pos="0 0 -0.13">
                <joint name="ankle_pitch_right" axis="0 1 0" range="-1.0 1.0"/>
                <geom class="visual" mesh="knob" mass="0.05"/>
                <body name="foot_right">
                  <joint name="ankle_roll_right" axis="1 0 0" range="-0.4 0.4"/>
                  <geom class="visual" mesh="foot_shell" pos="0.012 0 -0.003" mass="0.35"/>
                  <geom class="sole" name="sole_right"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="hip_yaw_link_left" pos="0 0.045 -0.03">
        <joint name="hip_yaw_left" axis="0 0 1"/>
        <geom class="visual" mesh="knob" mass="0.05"/>
        <body name="hip_roll_link_left">
          <joint name="hip_roll_left" axis="1 0 0" range="-0.35 0.6"/>
          <geom class="visual" mesh="knob" mass="0.15"/>
          <body name="thigh_left">
            <joint name="hip_pitch_left" axis="0 1 0" range="-1.8 0.9"/>
            <geom class="visual" mesh="limb_thigh" mass="0.7"/>
            <geom class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.11" size="0.022"/>
            <body name="shin_left" pos="0 0 -0.13">
              <joint name="knee_left" axis="0 1 0" range="-0.1 2.5"/>
              <geom class="visual" mesh="limb_shin" mass="0.45"/>
              <geom class="collision" type="capsule" fromto="0 0 -0.02 0 0 -0.11" size="0.019"/>
              <body name="ankle_link_left" pos="0 0 -0.13">
                <joint name="ankle_pitch_left" axis="0 1 0" range="-1.0 1.0"/>
                <geom class="visual" mesh="knob" mass="0.05"/>
                <body name="foot_left">
                  <joint name="ankle_roll_left" axis="1 0 0" range="-0.4 0.4"/>
                  <geom class="visual" mesh="foot_shell" pos="0.012 0 -0.003" mass="0.35"/>
                  <geom class="sole" name="sole_left"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position class="leg_servo" name="hip_yaw_right" joint="hip_yaw_right" ctrlrange="-0.8 0.8"/>
    <position class="leg_servo" name="hip_roll_right" joint="hip_roll_right" ctrlrange="-0.6 0.35"/>
    <position class="leg_servo" name="hip_pitch_right" joint="hip_pitch_right" ctrlrange="-1.8 0.9"/>
    <position class="leg_servo" name="knee_right" joint="knee_right" ctrlrange="-0.1 2.5"/>
    <position class="leg_servo" name="ankle_pitch_right" joint="ankle_pitch_right" ctrlrange="-1.0 1.0"/>
    <position class="leg_servo" name="ankle_roll_right" joint="ankle_roll_right" ctrlrange="-0.4 0.4"/>
    <position class="leg_servo" name="hip_yaw_left" joint="hip_yaw_left" ctrlrange="-0.8 0.8"/>
    <position class="leg_servo" name="hip_roll_left" joint="hip_roll_left" ctrlrange="-0.35 0.6"/>
    <position class="leg_servo" name="hip_pitch_left" joint="hip_pitch_left" ctrlrange="-1.8 0.9"/>
    <position class="leg_servo" name="knee_left" joint="knee_left" ctrlrange="-0.1 2.5"/>
    <position class="leg_servo" name="ankle_pitch_left" joint="ankle_pitch_left" ctrlrange="-1.0 1.0"/>
    <position class="leg_servo" name="ankle_roll_left" joint="ankle_roll_left" ctrlrange="-0.4 0.4"/>
    <general class="arm_servo" name="waist_yaw" joint="waist_yaw"/>
    <general class="arm_servo" name="shoulder_pitch_right" joint="shoulder_pitch_right"/>
    <general class="arm_servo" name="shoulder_roll_right" joint="shoulder_roll_right" ctrlrange="-1.6 0.3"/>
    <general class="arm_servo" name="elbow_right" joint="elbow_right" ctrlrange="-2.2 0.1"/>
    <general class="arm_servo" name="shoulder_pitch_left" joint="shoulder_pitch_left"/>
    <general class="arm_servo" name="shoulder_roll_left" joint="shoulder_roll_left" ctrlrange="-0.3 1.6"/>
    <general class="arm_servo" name="elbow_left" joint="elbow_left" ctrlrange="-2.2 0.1"/>
  </actuator>
</mujoco>
