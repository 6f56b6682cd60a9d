<!-- Table + floating Franka-style hand. Tasks add their obstacles, goal marker and (for Push)
     the cube through mujoco.MjSpec in envs/scene.py, so each geometry is written once.
     The hand body's frame is the end effector (EE): the point between the closed fingertips.
     Three slide joints move it; position actuators with implicit damping (implicitfast) servo
     each joint toward the target EE position computed by the env every control step. -->
<mujoco model="clfd_scene">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.008" integrator="implicitfast" iterations="10" ls_iterations="10" cone="pyramidal">
    <flag energy="disable"/>
  </option>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <geom friction="0.5 0.005 0.0001" solref="0.02 1" solimp="0.9 0.95 0.001"/>
    <default class="hand">
      <geom rgba="0.92 0.92 0.95 1" contype="2" conaffinity="1" friction="0.1 0.005 0.0001"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="table" type="plane" size="0.45 0.45 0.01" rgba="0.55 0.45 0.35 1" contype="1" conaffinity="3"/>
    <body name="hand" gravcomp="1">
      <joint name="hand_x" type="slide" axis="1 0 0" range="-0.4 0.4" armature="0.01"/>
      <joint name="hand_y" type="slide" axis="0 1 0" range="-0.4 0.4" armature="0.01"/>
      <joint name="hand_z" type="slide" axis="0 0 1" range="0.0 0.4" armature="0.01"/>
      <!-- palm: detection-only for obstacles (it sits above the cube, so it needs no contacts) -->
      <geom name="palm" class="hand" type="box" size="0.012 0.025 0.012" pos="0 0 0.042" mass="0.5" contype="0" conaffinity="0"/>
      <geom name="finger_left" class="hand" type="capsule" size="0.008 0.012" pos="0 0.012 0.01" mass="0.1"/>
      <geom name="finger_right" class="hand" type="capsule" size="0.008 0.012" pos="0 -0.012 0.01" mass="0.1"/>
      <site name="ee" size="0.005" rgba="1 0 0 1"/>
    </body>
  </worldbody>
  <actuator>
    <position name="act_x" joint="hand_x" kp="4000" kv="105" ctrlrange="-0.4 0.4"/>
    <position name="act_y" joint="hand_y" kp="4000" kv="105" ctrlrange="-0.4 0.4"/>
    <position name="act_z" joint="hand_z" kp="4000" kv="105" ctrlrange="0.0 0.4"/>
  </actuator>
</mujoco>
