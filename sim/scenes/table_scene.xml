<!--
  Base scene for the HOIGPT-ROS MuJoCo verification gate (hoigpt_ros/robot/mujoco_scene.py).

  The builder loads this file with MjSpec.from_file and adds the robot hand(s), the
  mocap wrist targets and the object. World frame: z up, metres, table plane at z = 0.

  Timestep 2 ms with the implicitfast integrator: finger links of robot hands weigh
  10-50 g; with armature ~1e-3 kg m^2 and position servos kp ~ 3-10 N m/rad the servo
  natural frequency is ~50-100 rad/s, so omega * dt stays far below the stability limit,
  and implicitfast integrates the joint/actuator damping implicitly (MuJoCo Menagerie's
  LEAP and Allegro models use the same integrator). The builder may override the
  timestep from config/verification.yaml (simulation.timestep_s).
-->
<mujoco model="hoigpt_table_scene">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81" cone="elliptic"
          impratio="10"/>
  <visual>
    <global offwidth="1280" offheight="960" azimuth="150" elevation="-25"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="table_grid" type="2d" builtin="checker" rgb1="0.82 0.80 0.76"
             rgb2="0.72 0.70 0.66" width="256" height="256"/>
    <material name="table_mat" texture="table_grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="object_mat" rgba="0.85 0.45 0.2 1"/>
    <material name="object_moving_mat" rgba="0.25 0.55 0.85 1"/>
    <material name="hand_mat" rgba="0.35 0.35 0.38 1"/>
  </asset>
  <default>
    <default class="table">
      <geom type="plane" friction="1.0 0.005 0.0001" condim="3" material="table_mat"/>
    </default>
    <default class="object">
      <geom friction="1.0 0.005 0.0001" condim="4" material="object_mat"/>
    </default>
    <default class="hand">
      <geom friction="1.2 0.005 0.0001" condim="4" material="hand_mat"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="0.4 -0.6 1.2" dir="-0.3 0.5 -1" castshadow="true"/>
    <light name="fill" pos="-0.6 0.4 1.0" dir="0.5 -0.3 -1" castshadow="false"
           diffuse="0.3 0.3 0.3"/>
    <geom name="table" class="table" size="2 2 0.05"/>
  </worldbody>
</mujoco>
