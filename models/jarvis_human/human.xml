<mujoco model="jarvis_human">
  <!-- A standing person, in its own frame facing +x (left +y, up +z), with a 7-DoF right arm:
       shoulder (flexion, abduction, rotation), elbow, wrist (pronation, flexion, deviation) and a
       hand that pinches the board's near edge between thumb and fingers. Arm joints are position
       servos with gravity compensation, so the arm follows its script when nothing touches it.
       The sites `elbow` and `hand` are what the skeleton tracker observes (OpenNI joints). -->
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="human">
      <joint damping="2" armature="0.02"/>
      <position kp="2500" dampratio="1" forcerange="-150 150"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom group="1" contype="1" conaffinity="1" material="skin"/>
      </default>
      <site size="0.01" group="4" rgba="1 0.2 0.2 1"/>
    </default>
  </default>

  <asset>
    <material name="shirt" rgba="0.25 0.35 0.6 1"/>
    <material name="skin" rgba="0.85 0.68 0.55 1"/>
  </asset>

  <worldbody>
    <body name="torso" childclass="human">
      <geom name="torso_geom" class="collision" type="box" size="0.11 0.19 0.3" pos="0 0 1.15"
        material="shirt"/>
      <geom name="legs_geom" class="collision" type="box" size="0.1 0.16 0.42" pos="0 0 0.42"
        material="shirt"/>
      <geom name="head_geom" class="collision" type="sphere" size="0.1" pos="0 0 1.6" material="skin"/>
      <site name="head" pos="0 0 1.6"/>
      <body name="upper_arm" pos="0 -0.24 1.4" gravcomp="1">
        <inertial pos="0 0 -0.14" mass="2.0" diaginertia="0.014 0.014 0.002"/>
        <joint name="shoulder_flexion" axis="0 -1 0" range="-1.0 2.6"/>
        <joint name="shoulder_abduction" axis="-1 0 0" range="-0.6 1.8"/>
        <joint name="shoulder_rotation" axis="0 0 1" range="-1.5 1.5"/>
        <geom name="upper_arm_geom" class="collision" type="capsule" size="0.045"
          fromto="0 0 0 0 0 -0.28" material="shirt"/>
        <site name="shoulder"/>
        <body name="forearm" pos="0 0 -0.28" gravcomp="1">
          <inertial pos="0 0 -0.12" mass="1.2" diaginertia="0.007 0.007 0.001"/>
          <joint name="elbow" axis="0 -1 0" range="0 2.5"/>
          <geom name="forearm_geom" class="collision" type="capsule" size="0.035"
            fromto="0 0 0 0 0 -0.25"/>
          <site name="elbow"/>
          <body name="hand" pos="0 0 -0.25" gravcomp="1">
            <inertial pos="0 0 -0.05" mass="0.4" diaginertia="0.0008 0.0008 0.0003"/>
            <joint name="wrist_pronation" axis="0 0 1" range="-1.6 1.6"/>
            <joint name="wrist_flexion" axis="0 -1 0" range="-1.2 1.2"/>
            <joint name="wrist_deviation" axis="1 0 0" range="-0.5 0.5"/>
            <!-- A handshake-oriented pinch: the palm's broad faces look sideways (+-y), the
                 thumb rests on the board and the fingers curl under it, so no large hand
                 surface lies parallel to the board. -->
            <geom name="palm_geom" class="collision" type="box" size="0.035 0.013 0.034"
              pos="0 0 -0.038"/>
            <geom name="thumb_geom" class="collision" type="capsule" size="0.009"
              fromto="0.014 -0.02 -0.07 0.011 -0.015 -0.093"/>
            <geom name="fingers_geom" class="collision" type="capsule" size="0.009"
              fromto="-0.012 -0.03 -0.092 -0.012 0.03 -0.092"/>
            <site name="hand" pos="0 0 -0.038"/>
            <site name="grip" pos="0 0 -0.092"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="torso" body2="upper_arm"/>
    <exclude body1="torso" body2="forearm"/>
    <exclude body1="torso" body2="hand"/>
    <exclude body1="upper_arm" body2="hand"/>
  </contact>

  <actuator>
    <position class="human" name="shoulder_flexion" joint="shoulder_flexion" ctrlrange="-1.0 2.6"/>
    <position class="human" name="shoulder_abduction" joint="shoulder_abduction"
      ctrlrange="-0.6 1.8"/>
    <position class="human" name="shoulder_rotation" joint="shoulder_rotation"
      ctrlrange="-1.5 1.5"/>
    <position class="human" name="elbow" joint="elbow" ctrlrange="0 2.5"/>
    <position class="human" name="wrist_pronation" joint="wrist_pronation" ctrlrange="-1.6 1.6"
      kp="300"/>
    <position class="human" name="wrist_flexion" joint="wrist_flexion" ctrlrange="-1.2 1.2" kp="300"/>
    <position class="human" name="wrist_deviation" joint="wrist_deviation" ctrlrange="-0.5 0.5"
      kp="300"/>
  </actuator>
</mujoco>
