<!--
  Fujitsu HOAP-1 humanoid (20 DOF, 0.48 m, 6.5 kg) for balance_env.

  Sources: the paper's Fig. 4 (20 DOF, 480 mm, 6.5 kg) and the data collected in
  shared/design/method.md section 5 (link lengths, link masses, joint limits).

  Frames and sign convention (one convention for every joint):
    * world: x forward, y left, z up.  Zero pose = straight legs, arms hanging down,
      every body frame aligned with the world.
    * every hinge axis is +x (roll), +y (pitch) or +z (yaw) of its body frame, and a
      positive angle is a right-handed rotation about that axis.  Consequences:
        hip/knee/ankle pitch, shoulder pitch, elbow: positive = the distal link swings
          backward; so knee flexion is positive (0..120 deg), hip flexion (thigh
          forward) and elbow flexion (forearm forward) are negative;
        hip roll, ankle roll, shoulder roll: positive = the distal link swings to the
          robot's left; so left-side abduction is positive, right-side negative;
        yaw: positive = toes / hand turn to the left.
    * joint order is HOAP's: right leg 1-6, right arm 1-4, left leg 1-6, left arm 1-4
      (the order of the bodies below, hence of qpos, qvel and the actuators).

  Geometry (zero pose, sole at z = 0): ankle 0.040, knee 0.140, hip 0.237 above the
  sole; hips +-0.039 lateral; waist (trunk frame) 0.262; shoulders 0.150 above the
  waist and +-0.090 lateral; upper arm 0.115, forearm 0.072; head top at 0.480.
  Hip yaw/roll/pitch axes intersect at the hip point, ankle pitch/roll at the ankle.

  Masses (method.md section 5): trunk with chest and head 2.367 kg, thigh 0.717,
  shank 0.286, foot 0.321, upper arm 0.314, forearm 0.121 (sum 5.885 kg).  The paper's
  robot weighs 6.5 kg: the remaining 0.615 kg (electronics, battery, harness) is put in
  trunk and the joint brackets: the hip-yaw, hip-roll, ankle-pitch, shoulder-pitch and
  shoulder-roll links (joint frames whose motors the table lumps into the neighbouring
  links) get 5 g brackets each (10 x 0.005 = 0.05 kg, MuJoCo needs a moving body to
  have mass), and the trunk gets the other 0.565 kg: trunk 2.932 kg (torso 2.532 +
  head 0.400).  Each link's mass sits in one geom whose shape gives the inertia (MuJoCo
  computes it from the geom, so inertias are positive and satisfy the triangle
  inequality); every other geom has mass 0.

  Soles: 0.095 x 0.065 m boxes.  Four touch sensors per sole sit on the sole corners,
  like HOAP's four force sensors per foot; a box on a plane makes its contacts at the
  corners, so each corner's normal force is read by its own sensor and the measured
  ZMP is the force-weighted mean of the corner positions.  A site "*_sole" marks each
  sole's centre (on its bottom face).  IMU: gyro, accelerometer and orientation of
  the site "imu" in the trunk.

  Servos: position actuators on all 20 joints, ctrlrange = joint range (a servo clamps
  what it is told to its range, like the real one).
    kp = 2000 N m/rad: stiff tracking; method.md section 7 reports that the balancer's
      loop holds with stiff servos and fails with soft ones (kp 200).
    kv = 8 N m s/rad with armature 0.01 kg m^2: critical damping of a joint whose own
      load is small is 2*sqrt(kp*I) = 2*sqrt(2000*0.01) = 8.9; kv is integrated
      implicitly (implicitfast) so it is stable at any value.  The armature models the
      geared motor's reflected inertia (rotor ~1e-6 kg m^2 times a gear ratio near
      100 squared); it keeps the stiffness explicit-step stable at 1 ms:
      sqrt(kp / armature) * dt = 0.45 < 2 even for a joint with no load at all.
    forcerange = +-9 N m: HOAP-2's simulator setting (method.md section 5).  Standing
      needs under 2 N m at the knees; single support about 4.5 N m.
    joint damping 0.05 N m s/rad (gearbox friction), no joint stiffness.
  HOAP's 5 rad/s servo speed limit is not modelled (MuJoCo has no velocity clamp).

  Contacts: stiff soft-contact (solref 0.005 s, damping ratio 1; MuJoCo's default 0.02
  lets a standing sole sink 0.34 mm and roll 0.7 deg in single support; 0.005 = 5 dt
  stays stable at 1 ms).  Every geom can touch the floor (so that a fall is detected by contact);
  robot-robot contacts are off (contype 2 / conaffinity 1, floor 1 / 1), because
  self-collisions of neighbouring links only add noise in balance studies.
-->
<mujoco model="hoap1">
  <compiler angle="degree" autolimits="true" inertiafromgeom="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint type="hinge" armature="0.01" damping="0.05" limited="true"/>
    <geom contype="2" conaffinity="1" condim="3" friction="1.0 0.005 0.0001" solref="0.005 1"
          mass="0" rgba="0.85 0.85 0.88 1"/>
    <position kp="2000" kv="8" forcerange="-9 9" inheritrange="1"/>
    <site size="0.005" rgba="1 0.2 0.2 0.6" group="3"/>
    <default class="dark">
      <geom rgba="0.25 0.27 0.32 1"/>
    </default>
    <default class="corner">
      <site type="sphere" size="0.008" rgba="0.1 0.6 1 0.5" group="4"/>
    </default>
  </default>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.22 0.26 0.3" rgb2="0.3 0.34 0.38"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.7 0.8" rgb2="0.1 0.12 0.15"
             width="256" height="256"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.6 -0.6 1.5" dir="-0.4 0.4 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.05" material="grid" contype="1" conaffinity="1"/>

    <body name="trunk" pos="0 0 0.262">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0.9 -0.9 0.25" xyaxes="0.707 0.707 0 -0.2 0.2 0.96"/>
      <camera name="front" mode="trackcom" pos="1.2 0 0.0" xyaxes="0 1 0 0 0 1"/>
      <camera name="side" mode="trackcom" pos="0 -1.2 0.0" xyaxes="1 0 0 0 0 1"/>
      <!-- trunk + chest + head 2.367 kg, plus 0.565 kg of electronics: 2.932 kg -->
      <geom name="torso" type="box" pos="0 0 0.075" size="0.045 0.065 0.09" mass="2.532"/>
      <geom name="pelvis" class="dark" type="box" pos="0 0 -0.005" size="0.035 0.06 0.02"/>
      <geom name="head" type="sphere" pos="0 0 0.178" size="0.04" mass="0.4"/>
      <geom name="visor" class="dark" type="box" pos="0.03 0 0.185" size="0.015 0.03 0.012"/>
      <site name="imu" pos="0 0 0.05"/>
      <site name="push_point" pos="0 0 0.0"/>

      <!-- right leg -->
      <body name="r_hip_yaw_link" pos="0 -0.039 -0.025">
        <joint name="r_hip_yaw" axis="0 0 1" range="-90 30"/>
        <geom name="r_hip_yaw_bracket" class="dark" type="box" pos="0 0 0.008" size="0.012 0.012 0.006" mass="0.005"/>
        <body name="r_hip_roll_link">
          <joint name="r_hip_roll" axis="1 0 0" range="-30 20"/>
          <geom name="r_hip_roll_bracket" class="dark" type="box" size="0.012 0.012 0.006" mass="0.005"/>
          <body name="r_thigh">
            <joint name="r_hip_pitch" axis="0 1 0" range="-115 70"/>
            <geom name="r_thigh" type="capsule" fromto="0 0 -0.01 0 0 -0.087" size="0.024" mass="0.717"/>
            <geom name="r_hip_motor" class="dark" type="sphere" size="0.02"/>
            <body name="r_shank" pos="0 0 -0.097">
              <joint name="r_knee" axis="0 1 0" range="0 120"/>
              <geom name="r_knee_cap" class="dark" type="sphere" size="0.018"/>
              <geom name="r_shank" type="capsule" fromto="0 0 -0.01 0 0 -0.085" size="0.019" mass="0.286"/>
              <body name="r_ankle_link" pos="0 0 -0.100">
                <joint name="r_ankle_pitch" axis="0 1 0" range="-60 60"/>
                <geom name="r_ankle_bracket" class="dark" type="box" size="0.012 0.012 0.006" mass="0.005"/>
                <body name="r_foot">
                  <joint name="r_ankle_roll" axis="1 0 0" range="-18 18"/>
                  <geom name="r_ankle_block" class="dark" type="box" pos="0 0 -0.015" size="0.025 0.022 0.014" mass="0.131"/>
                  <geom name="r_sole" type="box" pos="0 0 -0.035" size="0.0475 0.0325 0.005" mass="0.19"/>
                  <site name="r_sole" pos="0 0 -0.040"/>
                  <site name="r_fsr_fr" class="corner" pos="0.0475 -0.0325 -0.040"/>
                  <site name="r_fsr_fl" class="corner" pos="0.0475 0.0325 -0.040"/>
                  <site name="r_fsr_br" class="corner" pos="-0.0475 -0.0325 -0.040"/>
                  <site name="r_fsr_bl" class="corner" pos="-0.0475 0.0325 -0.040"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- right arm -->
      <body name="r_shoulder_link" pos="0 -0.090 0.150">
        <joint name="r_shoulder_pitch" axis="0 1 0" range="-90 150"/>
        <geom name="r_shoulder" class="dark" type="sphere" size="0.02" mass="0.005"/>
        <body name="r_shoulder_roll_link">
          <joint name="r_shoulder_roll" axis="1 0 0" range="-95 0"/>
          <geom name="r_shoulder_bracket" class="dark" type="box" pos="0 0 -0.01" size="0.01 0.01 0.006" mass="0.005"/>
          <body name="r_upper_arm">
            <joint name="r_upper_arm_yaw" axis="0 0 1" range="-90 90"/>
            <geom name="r_upper_arm" type="capsule" fromto="0 0 -0.015 0 0 -0.1" size="0.018" mass="0.314"/>
            <body name="r_forearm" pos="0 0 -0.115">
              <joint name="r_elbow" axis="0 1 0" range="-90 1"/>
              <geom name="r_elbow" class="dark" type="sphere" size="0.016"/>
              <geom name="r_forearm" type="capsule" fromto="0 0 -0.01 0 0 -0.062" size="0.015" mass="0.121"/>
            </body>
          </body>
        </body>
      </body>

      <!-- left leg -->
      <body name="l_hip_yaw_link" pos="0 0.039 -0.025">
        <joint name="l_hip_yaw" axis="0 0 1" range="-30 90"/>
        <geom name="l_hip_yaw_bracket" class="dark" type="box" pos="0 0 0.008" size="0.012 0.012 0.006" mass="0.005"/>
        <body name="l_hip_roll_link">
          <joint name="l_hip_roll" axis="1 0 0" range="-20 30"/>
          <geom name="l_hip_roll_bracket" class="dark" type="box" size="0.012 0.012 0.006" mass="0.005"/>
          <body name="l_thigh">
            <joint name="l_hip_pitch" axis="0 1 0" range="-115 70"/>
            <geom name="l_thigh" type="capsule" fromto="0 0 -0.01 0 0 -0.087" size="0.024" mass="0.717"/>
            <geom name="l_hip_motor" class="dark" type="sphere" size="0.02"/>
            <body name="l_shank" pos="0 0 -0.097">
              <joint name="l_knee" axis="0 1 0" range="0 120"/>
              <geom name="l_knee_cap" class="dark" type="sphere" size="0.018"/>
              <geom name="l_shank" type="capsule" fromto="0 0 -0.01 0 0 -0.085" size="0.019" mass="0.286"/>
              <body name="l_ankle_link" pos="0 0 -0.100">
                <joint name="l_ankle_pitch" axis="0 1 0" range="-60 60"/>
                <geom name="l_ankle_bracket" class="dark" type="box" size="0.012 0.012 0.006" mass="0.005"/>
                <body name="l_foot">
                  <joint name="l_ankle_roll" axis="1 0 0" range="-18 18"/>
                  <geom name="l_ankle_block" class="dark" type="box" pos="0 0 -0.015" size="0.025 0.022 0.014" mass="0.131"/>
                  <geom name="l_sole" type="box" pos="0 0 -0.035" size="0.0475 0.0325 0.005" mass="0.19"/>
                  <site name="l_sole" pos="0 0 -0.040"/>
                  <site name="l_fsr_fr" class="corner" pos="0.0475 -0.0325 -0.040"/>
                  <site name="l_fsr_fl" class="corner" pos="0.0475 0.0325 -0.040"/>
                  <site name="l_fsr_br" class="corner" pos="-0.0475 -0.0325 -0.040"/>
                  <site name="l_fsr_bl" class="corner" pos="-0.0475 0.0325 -0.040"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- left arm -->
      <body name="l_shoulder_link" pos="0 0.090 0.150">
        <joint name="l_shoulder_pitch" axis="0 1 0" range="-90 150"/>
        <geom name="l_shoulder" class="dark" type="sphere" size="0.02" mass="0.005"/>
        <body name="l_shoulder_roll_link">
          <joint name="l_shoulder_roll" axis="1 0 0" range="0 95"/>
          <geom name="l_shoulder_bracket" class="dark" type="box" pos="0 0 -0.01" size="0.01 0.01 0.006" mass="0.005"/>
          <body name="l_upper_arm">
            <joint name="l_upper_arm_yaw" axis="0 0 1" range="-90 90"/>
            <geom name="l_upper_arm" type="capsule" fromto="0 0 -0.015 0 0 -0.1" size="0.018" mass="0.314"/>
            <body name="l_forearm" pos="0 0 -0.115">
              <joint name="l_elbow" axis="0 1 0" range="-90 1"/>
              <geom name="l_elbow" class="dark" type="sphere" size="0.016"/>
              <geom name="l_forearm" type="capsule" fromto="0 0 -0.01 0 0 -0.062" size="0.015" mass="0.121"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="r_hip_yaw" joint="r_hip_yaw"/>
    <position name="r_hip_roll" joint="r_hip_roll"/>
    <position name="r_hip_pitch" joint="r_hip_pitch"/>
    <position name="r_knee" joint="r_knee"/>
    <position name="r_ankle_pitch" joint="r_ankle_pitch"/>
    <position name="r_ankle_roll" joint="r_ankle_roll"/>
    <position name="r_shoulder_pitch" joint="r_shoulder_pitch"/>
    <position name="r_shoulder_roll" joint="r_shoulder_roll"/>
    <position name="r_upper_arm_yaw" joint="r_upper_arm_yaw"/>
    <position name="r_elbow" joint="r_elbow"/>
    <position name="l_hip_yaw" joint="l_hip_yaw"/>
    <position name="l_hip_roll" joint="l_hip_roll"/>
    <position name="l_hip_pitch" joint="l_hip_pitch"/>
    <position name="l_knee" joint="l_knee"/>
    <position name="l_ankle_pitch" joint="l_ankle_pitch"/>
    <position name="l_ankle_roll" joint="l_ankle_roll"/>
    <position name="l_shoulder_pitch" joint="l_shoulder_pitch"/>
    <position name="l_shoulder_roll" joint="l_shoulder_roll"/>
    <position name="l_upper_arm_yaw" joint="l_upper_arm_yaw"/>
    <position name="l_elbow" joint="l_elbow"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <touch name="r_fsr_fr" site="r_fsr_fr"/>
    <touch name="r_fsr_fl" site="r_fsr_fl"/>
    <touch name="r_fsr_br" site="r_fsr_br"/>
    <touch name="r_fsr_bl" site="r_fsr_bl"/>
    <touch name="l_fsr_fr" site="l_fsr_fr"/>
    <touch name="l_fsr_fl" site="l_fsr_fl"/>
    <touch name="l_fsr_br" site="l_fsr_br"/>
    <touch name="l_fsr_bl" site="l_fsr_bl"/>
  </sensor>
  <!-- Standing posture: knees bent, soles flat on z = 0, COG over the centre of the
       support polygon, every joint >= 10 deg inside its limits.  Computed by
       balance_env.posture.standing_posture from balance_env.robot.HOAP1_STAND_SEED. -->
  <keyframe>
    <key name="stand"
         qpos="-0.007465365371899679 0 0.2501194462952787 1.0 0 0 0 0 0 -0.39267789005286224 0.6937353636655484 -0.3010574736195986 0 0.006879339997132539 -0.20943258746194113 4.2077308875181623e-07 -0.5228555603533518 0 0 -0.3926778899960008 0.693735363672626 -0.3010574736746474 0 0.006879339997132392 0.20943258746196206 -4.2077308745869995e-07 -0.5228555603533515"
         ctrl="0 0 -0.39267789005286224 0.6937353636655484 -0.3010574736195986 0 0.006879339997132539 -0.20943258746194113 4.2077308875181623e-07 -0.5228555603533518 0 0 -0.3926778899960008 0.693735363672626 -0.3010574736746474 0 0.006879339997132392 0.20943258746196206 -4.2077308745869995e-07 -0.5228555603533515"/>
  </keyframe>
</mujoco>
