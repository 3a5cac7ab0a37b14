<!--
  "biped25": a HOAP-2-like humanoid (25 DOF, 0.50 m, 7.0 kg) for balance_env.

  Written to show that RobotSpec.from_mjcf and the COG-Jacobian balancer work on a
  robot described by nothing but its MJCF, with a kinematic structure that differs
  from assets/hoap1.xml:
    * the floating base is a PELVIS body; the chest (with arms and head) sits on a
      waist-yaw joint above it;
    * a 2-DOF neck (yaw, pitch) carries the head;
    * the 3-DOF hip is ordered roll (x), pitch (y), yaw (z) (HOAP-1: yaw, roll, pitch),
      then knee (y), ankle pitch (y), ankle roll (x);
    * each arm: shoulder pitch (y), shoulder roll (x), elbow yaw (z), elbow pitch (y),
      wrist yaw (z);
    * body order: LEFT leg, right leg, then the chest (waist, neck, left arm, right
      arm), so qpos order is not HOAP's;
    * the sole box is 5 mm forward of the ankle axis.
  Hinges: 12 leg + 1 waist + 2 neck + 10 arm = 25.

  Deliberately incomplete, for the defaults of RobotSpec.from_mjcf:
    * no floor (the code adds one), no sole sites (the code puts one at the centre
      of the bottom face of each foot's lowest box), no keyframe (the standing posture
      is computed by IK from the default seed, which bends the one-sided knees);
    * position servos only on the 12 leg joints and the waist; the neck and arm joints
      get the default servo (balance_env.robot.DEFAULT_SERVO).

  Frames and signs as in hoap1.xml: world x forward, y left, z up; zero pose = straight
  legs, arms hanging, every body frame aligned with the world; every hinge axis is +x,
  +y or +z of its body frame, positive = right-handed.  Knee flexion is positive
  (0..130 deg); hip flexion and elbow flexion are negative; left abduction positive.

  Geometry (zero pose, sole bottom at z = 0): ankle 0.040, knee 0.140, hip 0.240,
  hips +-0.040 lateral; pelvis frame (free joint) 0.262; waist joint 0.300; shoulders
  0.415, +-0.090 lateral; upper arm 0.100, forearm 0.080, hand 0.045; neck 0.440;
  head top 0.500.  Hip roll/pitch/yaw axes intersect at the hip point, ankle
  pitch/roll at the ankle point, shoulder pitch/roll at the shoulder point.

  Masses (kg): pelvis 1.00, chest 1.90, neck link 0.02, head 0.35; per leg: hip-roll
  link 0.05, hip-pitch link 0.05, thigh 0.55, shank 0.30, ankle-pitch link 0.05,
  foot 0.33 (= 1.33); per arm: shoulder link 0.05, upper arm 0.25, elbow-yaw link 0.03,
  forearm 0.15, hand 0.05 (= 0.53).  Total 6.99 kg.  Each body's mass is in one geom
  whose shape gives the inertia; other geoms have mass 0.

  Soles: 0.100 x 0.066 x 0.010 m boxes, the lowest box of each foot; four touch
  sensors per sole at the corners (rf_fsr_1..4, lf_fsr_1..4: front-right, front-left,
  back-right, back-left).

  Servos (legs and waist): kp 2000, kv 8, forcerange +-9 N m, ctrlrange = joint range
  (inheritrange); joints: armature 0.01, damping 0.05 (as hoap1.xml).
  Contacts: robot geoms contype 2 / conaffinity 1 (robot-robot off, robot-floor on
  with a contype 1 / conaffinity 1 floor).
-->
<mujoco model="biped25">
  <compiler angle="degree" autolimits="true" inertiafromgeom="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint type="hinge" armature="0.01" damping="0.05" limited="true"/>
    <geom contype="2" conaffinity="1" condim="3" friction="1.0 0.005 0.0001"
          mass="0" rgba="0.80 0.82 0.86 1"/>
    <position kp="2000" kv="8" forcerange="-9 9" inheritrange="1"/>
    <site size="0.005" rgba="1 0.2 0.2 0.6" group="3"/>
    <default class="dark">
      <geom rgba="0.22 0.25 0.30 1"/>
    </default>
    <default class="corner">
      <site type="sphere" size="0.008" rgba="0.1 0.6 1 0.5" group="4"/>
    </default>
  </default>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <worldbody>
    <light name="key" pos="0.6 -0.6 1.5" dir="-0.4 0.4 -1" directional="true"/>

    <body name="pelvis" pos="0 0 0.262">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0.9 -0.9 0.25" xyaxes="0.707 0.707 0 -0.2 0.2 0.96"/>
      <camera name="front" mode="trackcom" pos="1.2 0 0.0" xyaxes="0 1 0 0 0 1"/>
      <camera name="side" mode="trackcom" pos="0 -1.2 0.0" xyaxes="1 0 0 0 0 1"/>
      <!-- pelvis 1.00 kg (battery, hip motors' housings) -->
      <geom name="pelvis" class="dark" type="box" pos="0 0 0.005" size="0.040 0.065 0.025" mass="1.0"/>
      <site name="imu" pos="0 0 0.0"/>

      <!-- left leg: hip roll, hip pitch, hip yaw, knee, ankle pitch, ankle roll -->
      <body name="l_hip_roll_link" pos="0 0.040 -0.022">
        <joint name="l_hip_roll" axis="1 0 0" range="-25 40"/>
        <geom name="l_hip_roll_bracket" class="dark" type="box" size="0.015 0.014 0.010" mass="0.05"/>
        <body name="l_hip_pitch_link">
          <joint name="l_hip_pitch" axis="0 1 0" range="-110 60"/>
          <geom name="l_hip_pitch_motor" class="dark" type="cylinder" fromto="0 -0.018 0 0 0.018 0" size="0.016" mass="0.05"/>
          <body name="l_thigh">
            <joint name="l_hip_yaw" axis="0 0 1" range="-30 60"/>
            <geom name="l_thigh" type="capsule" fromto="0 0 -0.015 0 0 -0.085" size="0.025" mass="0.55"/>
            <body name="l_shank" pos="0 0 -0.100">
              <joint name="l_knee" axis="0 1 0" range="0 130"/>
              <geom name="l_knee_cap" class="dark" type="sphere" size="0.018"/>
              <geom name="l_shank" type="capsule" fromto="0 0 -0.012 0 0 -0.085" size="0.020" mass="0.30"/>
              <body name="l_ankle_link" pos="0 0 -0.100">
                <joint name="l_ankle_pitch" axis="0 1 0" range="-60 60"/>
                <geom name="l_ankle_bracket" class="dark" type="box" size="0.013 0.015 0.008" mass="0.05"/>
                <body name="left_foot">
                  <joint name="l_ankle_roll" axis="1 0 0" range="-22 22"/>
                  <geom name="l_ankle_block" class="dark" type="box" pos="0 0 -0.016" size="0.026 0.022 0.013"/>
                  <geom name="l_sole" type="box" pos="0.005 0 -0.035" size="0.050 0.033 0.005" mass="0.33"/>
                  <site name="lf_fsr_1" class="corner" pos="0.055 -0.033 -0.040"/>
                  <site name="lf_fsr_2" class="corner" pos="0.055 0.033 -0.040"/>
                  <site name="lf_fsr_3" class="corner" pos="-0.045 -0.033 -0.040"/>
                  <site name="lf_fsr_4" class="corner" pos="-0.045 0.033 -0.040"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- right leg -->
      <body name="r_hip_roll_link" pos="0 -0.040 -0.022">
        <joint name="r_hip_roll" axis="1 0 0" range="-40 25"/>
        <geom name="r_hip_roll_bracket" class="dark" type="box" size="0.015 0.014 0.010" mass="0.05"/>
        <body name="r_hip_pitch_link">
          <joint name="r_hip_pitch" axis="0 1 0" range="-110 60"/>
          <geom name="r_hip_pitch_motor" class="dark" type="cylinder" fromto="0 -0.018 0 0 0.018 0" size="0.016" mass="0.05"/>
          <body name="r_thigh">
            <joint name="r_hip_yaw" axis="0 0 1" range="-60 30"/>
            <geom name="r_thigh" type="capsule" fromto="0 0 -0.015 0 0 -0.085" size="0.025" mass="0.55"/>
            <body name="r_shank" pos="0 0 -0.100">
              <joint name="r_knee" axis="0 1 0" range="0 130"/>
              <geom name="r_knee_cap" class="dark" type="sphere" size="0.018"/>
              <geom name="r_shank" type="capsule" fromto="0 0 -0.012 0 0 -0.085" size="0.020" mass="0.30"/>
              <body name="r_ankle_link" pos="0 0 -0.100">
                <joint name="r_ankle_pitch" axis="0 1 0" range="-60 60"/>
                <geom name="r_ankle_bracket" class="dark" type="box" size="0.013 0.015 0.008" mass="0.05"/>
                <body name="right_foot">
                  <joint name="r_ankle_roll" axis="1 0 0" range="-22 22"/>
                  <geom name="r_ankle_block" class="dark" type="box" pos="0 0 -0.016" size="0.026 0.022 0.013"/>
                  <geom name="r_sole" type="box" pos="0.005 0 -0.035" size="0.050 0.033 0.005" mass="0.33"/>
                  <site name="rf_fsr_1" class="corner" pos="0.055 -0.033 -0.040"/>
                  <site name="rf_fsr_2" class="corner" pos="0.055 0.033 -0.040"/>
                  <site name="rf_fsr_3" class="corner" pos="-0.045 -0.033 -0.040"/>
                  <site name="rf_fsr_4" class="corner" pos="-0.045 0.033 -0.040"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- chest on the waist-yaw joint -->
      <body name="chest" pos="0 0 0.038">
        <joint name="waist_yaw" axis="0 0 1" range="-90 90"/>
        <geom name="waist" class="dark" type="cylinder" fromto="0 0 0 0 0 0.016" size="0.03"/>
        <!-- chest 1.90 kg (CPU board, motor drivers) -->
        <geom name="chest" type="box" pos="0 0 0.068" size="0.045 0.070 0.055" mass="1.9"/>
        <geom name="backpack" class="dark" type="box" pos="-0.055 0 0.07" size="0.012 0.05 0.045"/>

        <!-- neck: yaw then pitch, head -->
        <body name="neck_link" pos="0 0 0.140">
          <joint name="neck_yaw" axis="0 0 1" range="-90 90"/>
          <geom name="neck" class="dark" type="cylinder" fromto="0 0 -0.015 0 0 0.0" size="0.012" mass="0.02"/>
          <body name="head" pos="0 0 0.005">
            <joint name="neck_pitch" axis="0 1 0" range="-40 50"/>
            <geom name="head" type="sphere" pos="0 0 0.015" size="0.040" mass="0.35"/>
            <geom name="visor" class="dark" type="box" pos="0.032 0 0.02" size="0.012 0.028 0.012"/>
          </body>
        </body>

        <!-- left arm: shoulder pitch, shoulder roll, elbow yaw, elbow pitch, wrist yaw -->
        <body name="l_shoulder_link" pos="0 0.090 0.115">
          <joint name="l_shoulder_pitch" axis="0 1 0" range="-150 90"/>
          <geom name="l_shoulder" class="dark" type="sphere" size="0.018" mass="0.05"/>
          <body name="l_upper_arm">
            <joint name="l_shoulder_roll" axis="1 0 0" range="-15 100"/>
            <geom name="l_upper_arm" type="capsule" fromto="0 0 -0.015 0 0 -0.088" size="0.018" mass="0.25"/>
            <body name="l_elbow_yaw_link" pos="0 0 -0.100">
              <joint name="l_elbow_yaw" axis="0 0 1" range="-90 90"/>
              <geom name="l_elbow_bracket" class="dark" type="box" size="0.012 0.014 0.008" mass="0.03"/>
              <body name="l_forearm">
                <joint name="l_elbow_pitch" axis="0 1 0" range="-120 20"/>
                <geom name="l_forearm" type="capsule" fromto="0 0 -0.012 0 0 -0.07" size="0.015" mass="0.15"/>
                <body name="l_hand" pos="0 0 -0.080">
                  <joint name="l_wrist_yaw" axis="0 0 1" range="-90 90"/>
                  <geom name="l_hand" class="dark" type="box" pos="0 0 -0.022" size="0.010 0.018 0.022" mass="0.05"/>
                </body>
              </body>
            </body>
          </body>
        </body>

        <!-- right arm -->
        <body name="r_shoulder_link" pos="0 -0.090 0.115">
          <joint name="r_shoulder_pitch" axis="0 1 0" range="-150 90"/>
          <geom name="r_shoulder" class="dark" type="sphere" size="0.018" mass="0.05"/>
          <body name="r_upper_arm">
            <joint name="r_shoulder_roll" axis="1 0 0" range="-100 15"/>
            <geom name="r_upper_arm" type="capsule" fromto="0 0 -0.015 0 0 -0.088" size="0.018" mass="0.25"/>
            <body name="r_elbow_yaw_link" pos="0 0 -0.100">
              <joint name="r_elbow_yaw" axis="0 0 1" range="-90 90"/>
              <geom name="r_elbow_bracket" class="dark" type="box" size="0.012 0.014 0.008" mass="0.03"/>
              <body name="r_forearm">
                <joint name="r_elbow_pitch" axis="0 1 0" range="-120 20"/>
                <geom name="r_forearm" type="capsule" fromto="0 0 -0.012 0 0 -0.07" size="0.015" mass="0.15"/>
                <body name="r_hand" pos="0 0 -0.080">
                  <joint name="r_wrist_yaw" axis="0 0 1" range="-90 90"/>
                  <geom name="r_hand" class="dark" type="box" pos="0 0 -0.022" size="0.010 0.018 0.022" mass="0.05"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- servos on the legs and the waist only; the neck and arms get the code's default -->
  <actuator>
    <position name="l_hip_roll" joint="l_hip_roll"/>
    <position name="l_hip_pitch" joint="l_hip_pitch"/>
    <position name="l_hip_yaw" joint="l_hip_yaw"/>
    <position name="l_knee" joint="l_knee"/>
    <position name="l_ankle_pitch" joint="l_ankle_pitch"/>
    <position name="l_ankle_roll" joint="l_ankle_roll"/>
    <position name="r_hip_roll" joint="r_hip_roll"/>
    <position name="r_hip_pitch" joint="r_hip_pitch"/>
    <position name="r_hip_yaw" joint="r_hip_yaw"/>
    <position name="r_knee" joint="r_knee"/>
    <position name="r_ankle_pitch" joint="r_ankle_pitch"/>
    <position name="r_ankle_roll" joint="r_ankle_roll"/>
    <position name="waist_yaw" joint="waist_yaw"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <touch name="rf_fsr_1" site="rf_fsr_1"/>
    <touch name="rf_fsr_2" site="rf_fsr_2"/>
    <touch name="rf_fsr_3" site="rf_fsr_3"/>
    <touch name="rf_fsr_4" site="rf_fsr_4"/>
    <touch name="lf_fsr_1" site="lf_fsr_1"/>
    <touch name="lf_fsr_2" site="lf_fsr_2"/>
    <touch name="lf_fsr_3" site="lf_fsr_3"/>
    <touch name="lf_fsr_4" site="lf_fsr_4"/>
  </sensor>
</mujoco>
