<!--
  stepstl tabletop: a UR3e-like 6-DOF arm with a parallel-jaw gripper over a table.

  Frame convention (the whole project): metres, +x to the robot's right, +y away from the
  robot, +z up; the robot base sits at the world origin on the table surface (z = 0).

  Link lengths are the UR3e's (d1 0.152, a2 0.244, a3 0.213, d4 0.131, d5 0.085, d6 0.092).
  The zero configuration has the arm stretched along +y with the tool pointing down, so that
  the tool-down, yaw-only orientations used by the Cartesian controller are near q = 0 for the
  wrist. Collision classes: arm geoms contype=2 conaffinity=1 (they never collide with each
  other), object geoms contype=1 conaffinity=3 (they collide with everything).

  The marker comment OBJECTS in the world body is replaced by the scene builder.
-->
<mujoco model="stepstl_tabletop">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <size memory="20M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="512" offsamples="0"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.25 0.25 0.25" specular="0.0 0.0 0.0"/>
    <map znear="0.01" zfar="10"/>
  </visual>
  <default>
    <default class="arm">
      <joint armature="0.05" damping="0.5"/>
      <geom contype="2" conaffinity="1" rgba="0.72 0.75 0.78 1" friction="0.8 0.01 0.001"/>
      <position dampratio="1"/>
    </default>
    <default class="finger">
      <geom contype="2" conaffinity="1" rgba="0.15 0.15 0.15 1" friction="2.0 0.02 0.002"
            condim="4" solref="0.004 1" solimp="0.95 0.99 0.001"/>
    </default>
    <default class="object">
      <geom contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"
            solref="0.004 1" solimp="0.95 0.99 0.001"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.80 0.74 0.62" rgb2="0.76 0.70 0.58"
             width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="6 6" reflectance="0"/>
  </asset>
  <worldbody>
    <light name="key" pos="0.3 -0.2 1.6" dir="-0.2 0.3 -1" diffuse="0.45 0.45 0.45" specular="0.1 0.1 0.1" castshadow="true"/>
    <light name="fill" pos="-0.5 0.8 1.2" dir="0.3 -0.4 -1" diffuse="0.2 0.2 0.2" specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0.3 -0.75" size="2 2 0.05" rgba="0.35 0.37 0.40 1"
          contype="1" conaffinity="1"/>
    <geom name="table" type="box" pos="0 0.3 -0.02" size="0.6 0.45 0.02" material="table"
          contype="1" conaffinity="1" friction="0.8 0.01 0.001"/>
    <camera name="front" pos="0 0.95 0.45" xyaxes="-1 0 0 0 -0.587 0.809" fovy="45"/>
    <camera name="top" pos="0 0.35 0.9" xyaxes="1 0 0 0 1 0" fovy="50"/>

    <body name="base" childclass="arm">
      <geom name="base_geom" type="cylinder" pos="0 0 0.03" size="0.065 0.03" contype="0" conaffinity="0"
            rgba="0.25 0.27 0.30 1"/>
      <body name="shoulder_link" gravcomp="1">
        <inertial pos="0 0 0.1" mass="2.0" diaginertia="0.008 0.008 0.004"/>
        <joint name="shoulder_pan" axis="0 0 1" range="-3.14159 3.14159"/>
        <geom name="shoulder_geom" type="cylinder" fromto="0 0 0.06 0 0 0.17" size="0.045"
              contype="0" conaffinity="0"/>
        <body name="upper_arm_link" pos="0 0 0.152" gravcomp="1">
          <inertial pos="0 0.12 0" mass="3.4" diaginertia="0.02 0.003 0.02"/>
          <joint name="shoulder_lift" axis="1 0 0" range="-0.5 3.14159"/>
          <geom name="shoulder_cap" type="cylinder" fromto="-0.06 0 0 0.06 0 0" size="0.046"/>
          <geom name="upper_arm_geom" type="capsule" fromto="0 0.03 0 0 0.214 0" size="0.038"/>
          <body name="forearm_link" pos="0 0.244 0" gravcomp="1">
            <inertial pos="0 0.1 0" mass="1.4" diaginertia="0.008 0.001 0.008"/>
            <joint name="elbow" axis="1 0 0" range="-3.05 3.05"/>
            <geom name="elbow_cap" type="cylinder" fromto="-0.045 0 0 0.045 0 0" size="0.04"/>
            <geom name="forearm_geom" type="capsule" fromto="0 0.03 0 0 0.19 0" size="0.03"/>
            <body name="wrist_1_link" pos="0 0.213 0" gravcomp="1">
              <inertial pos="0.06 0 0" mass="0.8" diaginertia="0.001 0.001 0.001"/>
              <joint name="wrist_1" axis="1 0 0" range="-3.14159 3.14159"/>
              <geom name="wrist_1_geom" type="cylinder" fromto="-0.03 0 0 0.16 0 0" size="0.032"/>
              <body name="wrist_2_link" pos="0.131 0 0" gravcomp="1">
                <inertial pos="0 0.05 0" mass="0.8" diaginertia="0.001 0.001 0.001"/>
                <joint name="wrist_2" axis="0 1 0" range="-3.14159 3.14159"/>
                <geom name="wrist_2_geom" type="cylinder" fromto="0 0 0 0 0.115 0" size="0.032"/>
                <body name="wrist_3_link" pos="0 0.085 0" gravcomp="1">
                  <inertial pos="0 0 -0.05" mass="0.35" diaginertia="0.0005 0.0005 0.0005"/>
                  <joint name="wrist_3" axis="0 0 1" range="-6.2832 6.2832"/>
                  <geom name="wrist_3_geom" type="cylinder" fromto="0 0 0 0 0 -0.085" size="0.032"/>
                  <body name="gripper" pos="0 0 -0.092" gravcomp="1">
                    <inertial pos="0 0 -0.015" mass="0.3" diaginertia="0.0004 0.0004 0.0004"/>
                    <geom name="palm" type="box" pos="0 0 -0.015" size="0.058 0.022 0.015"
                          rgba="0.2 0.2 0.22 1"/>
                    <camera name="wrist" pos="0 0.06 -0.01" xyaxes="1 0 0 0 0.878 -0.479" fovy="70"/>
                    <site name="tcp" pos="0 0 -0.073" size="0.004" rgba="1 0 0 0.6" group="3"/>
                    <body name="finger_left" pos="0 0 -0.03" gravcomp="1">
                      <inertial pos="0.007 0 -0.032" mass="0.05" diaginertia="2e-5 2e-5 1e-5"/>
                      <joint name="finger_left" type="slide" axis="1 0 0" range="0 0.042"
                             damping="2" armature="0.01"/>
                      <geom name="finger_left_pad" class="finger" type="box" pos="0.007 0 -0.0325"
                            size="0.007 0.013 0.0325"/>
                    </body>
                    <body name="finger_right" pos="0 0 -0.03" gravcomp="1">
                      <inertial pos="-0.007 0 -0.032" mass="0.05" diaginertia="2e-5 2e-5 1e-5"/>
                      <joint name="finger_right" type="slide" axis="-1 0 0" range="0 0.042"
                             damping="2" armature="0.01"/>
                      <geom name="finger_right_pad" class="finger" type="box" pos="-0.007 0 -0.0325"
                            size="0.007 0.013 0.0325"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <!-- OBJECTS -->
  </worldbody>
  <equality>
    <joint name="finger_coupling" joint1="finger_right" joint2="finger_left" polycoef="0 1 0 0 0"
           solref="0.005 1"/>
  </equality>
  <actuator>
    <position name="shoulder_pan" class="arm" joint="shoulder_pan" kp="3000" forcerange="-56 56"/>
    <position name="shoulder_lift" class="arm" joint="shoulder_lift" kp="3000" forcerange="-56 56"/>
    <position name="elbow" class="arm" joint="elbow" kp="2000" forcerange="-28 28"/>
    <position name="wrist_1" class="arm" joint="wrist_1" kp="500" forcerange="-12 12"/>
    <position name="wrist_2" class="arm" joint="wrist_2" kp="500" forcerange="-12 12"/>
    <position name="wrist_3" class="arm" joint="wrist_3" kp="500" forcerange="-12 12"/>
    <position name="gripper" joint="finger_left" kp="400" dampratio="1" ctrlrange="0 0.042"
              forcerange="-15 15"/>
  </actuator>
</mujoco>
