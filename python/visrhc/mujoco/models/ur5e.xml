<mujoco model="ur5e">
  <!-- Universal Robots UR5e from UR's e-Series standard DH table (d1 = 0.1625, a2 = -0.425,
       a3 = -0.3922, d4 = 0.1333, d5 = 0.0997, d6 = 0.0996; alpha = pi/2, 0, 0, pi/2, -pi/2, 0):
       each body is frame i-1 of the table, its hinge the frame's z axis, and the next body sits at
       Tz(d) Tx(a) Rx(alpha). Masses are UR's published link masses; inertias those of a 5 cm rod
       between the frames (plausible, not the maker's). Joint range +-2 pi, speed pi rad/s (UR's manual),
       torque 150 Nm (size-3 joints) and 28 Nm (size-1 wrist joints). No contacts. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <visual>
    <!-- The flange camera's offscreen buffer; no multisampling, no shadows. -->
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.6 0.6 0.6" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
    <map znear="0.01"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>
  </default>
  <worldbody>
    <geom name="base" type="cylinder" size="0.06 0.02" pos="0 0 -0.02" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0" quat="1 0 0 0" gravcomp="1">
      <inertial pos="0 0 0.081250000000000003" mass="3.761" diaginertia="0.010626783854166669 0.010626783854166669 0.010626783854166669"/>
      <joint name="shoulder_pan" axis="0 0 1" range="-6.2831853071795862 6.2831853071795862" armature="0.5" damping="0.5" actuatorfrcrange="-150 150" actuatorgravcomp="true"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.16250000000000001" size="0.035"/>
      <body name="link2" pos="0 0 0.16250000000000001" quat="0.70710678118654757 0.70710678118654746 0 0" gravcomp="1">
        <inertial pos="-0.21249999999999999 0 0" mass="8.058" diaginertia="0.12632593749999999 0.12632593749999999 0.12632593749999999"/>
        <joint name="shoulder_lift" axis="0 0 1" range="-6.2831853071795862 6.2831853071795862" armature="0.5" damping="0.5" actuatorfrcrange="-150 150" actuatorgravcomp="true"/>
        <geom type="capsule" fromto="0 0 0 -0.42499999999999999 0 0" size="0.035"/>
        <body name="link3" pos="-0.42499999999999999 0 0" quat="1 0 0 0" gravcomp="1">
          <inertial pos="-0.1961 0 0" mass="2.846" diaginertia="0.038259925886666664 0.038259925886666664 0.038259925886666664"/>
          <joint name="elbow" axis="0 0 1" range="-6.2831853071795862 6.2831853071795862" armature="0.3" damping="0.5" actuatorfrcrange="-150 150" actuatorgravcomp="true"/>
          <geom type="capsule" fromto="0 0 0 -0.39219999999999999 0 0" size="0.035"/>
          <body name="link4" pos="-0.39219999999999999 0 0" quat="1 0 0 0" gravcomp="1">
            <inertial pos="0 0 0.066650000000000001" mass="1.37" diaginertia="0.0028848649416666674 0.0028848649416666674 0.0028848649416666674"/>
            <joint name="wrist_1" axis="0 0 1" range="-6.2831853071795862 6.2831853071795862" armature="0.1" damping="0.5" actuatorfrcrange="-28 28" actuatorgravcomp="true"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.1333" size="0.035"/>
            <body name="link5" pos="0 0 0.1333" quat="0.70710678118654757 0.70710678118654746 0 0" gravcomp="1">
              <inertial pos="0 0 0.049849999999999998" mass="1.3" diaginertia="0.0018893430833333332 0.0018893430833333332 0.0018893430833333332"/>
              <joint name="wrist_2" axis="0 0 1" range="-6.2831853071795862 6.2831853071795862" armature="0.1" damping="0.5" actuatorfrcrange="-28 28" actuatorgravcomp="true"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.099699999999999997" size="0.035"/>
              <body name="link6" pos="0 0 0.099699999999999997" quat="0.70710678118654757 -0.70710678118654746 0 0" gravcomp="1">
                <inertial pos="0 0 0.049799999999999997" mass="0.365" diaginertia="0.00052986319999999995 0.00052986319999999995 0.00052986319999999995"/>
                <joint name="wrist_3" axis="0 0 1" range="-6.2831853071795862 6.2831853071795862" armature="0.1" damping="0.5" actuatorfrcrange="-28 28" actuatorgravcomp="true"/>
                <geom type="capsule" fromto="0 0 0 0 0 0.099599999999999994" size="0.035"/>
                <body name="flange" pos="0 0 0.099599999999999994" quat="1 0 0 0" gravcomp="1">
                  <geom type="cylinder" size="0.03 0.005" pos="0 0 -0.005" rgba="0.2 0.2 0.2 1"/>
                  <!-- Looks along its own -z (y up): 5 cm out along the flange z axis, turned by pi about x. -->
                  <camera name="flange_camera" pos="0 0 0.050000000000000003" quat="0 1 0 0" fovy="39.597752709049864" resolution="640 480"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- The velocity interface: the command is a joint velocity (clamped to the joint's speed limit),
         integrated into a position set point tracked by a stiff PD servo (speedj / joint velocity control). -->
    <intvelocity name="shoulder_pan_velocity" joint="shoulder_pan" kp="5000" dampratio="1" ctrlrange="-3.141592653589793 3.141592653589793" actrange="-6.2831853071795862 6.2831853071795862"/>
    <intvelocity name="shoulder_lift_velocity" joint="shoulder_lift" kp="5000" dampratio="1" ctrlrange="-3.141592653589793 3.141592653589793" actrange="-6.2831853071795862 6.2831853071795862"/>
    <intvelocity name="elbow_velocity" joint="elbow" kp="3000" dampratio="1" ctrlrange="-3.141592653589793 3.141592653589793" actrange="-6.2831853071795862 6.2831853071795862"/>
    <intvelocity name="wrist_1_velocity" joint="wrist_1" kp="800" dampratio="1" ctrlrange="-3.141592653589793 3.141592653589793" actrange="-6.2831853071795862 6.2831853071795862"/>
    <intvelocity name="wrist_2_velocity" joint="wrist_2" kp="800" dampratio="1" ctrlrange="-3.141592653589793 3.141592653589793" actrange="-6.2831853071795862 6.2831853071795862"/>
    <intvelocity name="wrist_3_velocity" joint="wrist_3" kp="800" dampratio="1" ctrlrange="-3.141592653589793 3.141592653589793" actrange="-6.2831853071795862 6.2831853071795862"/>
  </actuator>
</mujoco>
