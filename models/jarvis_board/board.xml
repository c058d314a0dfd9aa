<mujoco model="jarvis_board">
  <!-- The default circuit board: FR4 plate 100 x 80 x 1.6 mm, about 30 g with its parts.
       Other sizes and shapes (round, L-shape) are made by jarvis_mj.scene from the scenario. -->
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="board">
      <default class="collision">
        <geom type="box" group="1" contype="1" conaffinity="1" friction="0.9 0.005 0.0001"
          density="2340" condim="4" rgba="0.1 0.45 0.2 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="board" pos="0 0 0.5" childclass="board">
      <freejoint name="board_joint"/>
      <geom name="board_geom" class="collision" size="0.05 0.04 0.0008"/>
      <site name="board_center" size="0.003" group="4"/>
    </body>
  </worldbody>
</mujoco>
