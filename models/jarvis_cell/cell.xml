<mujoco model="jarvis_cell">
  <!-- Workbench cell: floor, bench, lights and a Kinect-like depth camera.
       The camera pose here is the default; jarvis_mj.scene re-aims it from the scenario. -->
  <compiler angle="radian" autolimits="true"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <default>
    <default class="cell">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom group="1" contype="1" conaffinity="1"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.28 0.3" rgb2="0.2 0.22 0.25"
      width="300" height="300" mark="edge" markrgb="0.3 0.3 0.3"/>
    <material name="floor" texture="grid" texrepeat="5 5" reflectance="0.05"/>
    <material name="bench_top" rgba="0.55 0.45 0.35 1"/>
    <material name="bench_leg" rgba="0.3 0.3 0.32 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.5 -1.0 2.6" dir="0 0.4 -1" diffuse="0.7 0.7 0.7"/>
    <light name="fill" pos="1.5 1.0 2.4" dir="-0.4 -0.3 -1" diffuse="0.3 0.3 0.3"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" group="0"/>
    <body name="bench" pos="0.25 0 0" childclass="cell">
      <geom name="bench_top_visual" class="visual" type="box" size="0.6 0.6 0.02" pos="0 0 0.73"
        material="bench_top"/>
      <geom name="bench_top" class="collision" type="box" size="0.6 0.6 0.02" pos="0 0 0.73"
        group="3" material="bench_top"/>
      <geom name="bench_leg_0" class="visual" type="box" size="0.03 0.03 0.355" pos="0.55 0.55 0.355"
        material="bench_leg"/>
      <geom name="bench_leg_1" class="visual" type="box" size="0.03 0.03 0.355" pos="-0.55 0.55 0.355"
        material="bench_leg"/>
      <geom name="bench_leg_2" class="visual" type="box" size="0.03 0.03 0.355" pos="0.55 -0.55 0.355"
        material="bench_leg"/>
      <geom name="bench_leg_3" class="visual" type="box" size="0.03 0.03 0.355" pos="-0.55 -0.55 0.355"
        material="bench_leg"/>
      <site name="robot_mount" pos="-0.25 0 0.75"/>
    </body>
    <!-- Kinect-like depth camera: 640 x 480, fy = 525 px => fovy = 2 atan(240 / 525). -->
    <camera name="depth_camera" pos="0.25 -0.85 1.95" xyaxes="1 0 0 0 0.7 0.7"
      fovy="49.1343" resolution="640 480"/>
    <camera name="overview" pos="-0.6 -1.6 1.8" xyaxes="0.9 -0.44 0 0.2 0.4 0.9" fovy="50"/>
  </worldbody>
</mujoco>
