<mujoco model="panda">
  <!-- Franka Emika Panda from Franka's modified DH table (after Craig): rows (a_{i-1}, d_i, alpha_{i-1}) =
       (0, 0.333, 0), (0, 0, -pi/2), (0, 0.316, pi/2), (0.0825, 0, pi/2), (-0.0825, 0.384, -pi/2),
       (0, 0, pi/2), (0.088, 0, pi/2), flange (0, 0.107, 0): body i sits at Rx(alpha_{i-1}) Tx(a_{i-1}) Tz(d_i)
       in body i-1, its hinge its own z axis. Limits from Franka's "Limits for Panda": positions, speeds
       2.175/2.61 rad/s, torques 87/12 Nm. Masses plausible (about 18 kg in all); inertias those of a rod. -->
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
    <body name="link1" pos="0 0 0.33300000000000002" quat="1 0 0 0" gravcomp="1">
      <inertial pos="0 0 0" mass="4.97" diaginertia="0.0041416666666666676 0.0041416666666666676 0.0041416666666666676"/>
      <joint name="joint1" axis="0 0 1" range="-2.8973 2.8973" armature="0.3" damping="0.5" actuatorfrcrange="-87 87" actuatorgravcomp="true"/>
      <geom type="sphere" size="0.045"/>
      <body name="link2" pos="0 0 0" quat="0.70710678118654757 -0.70710678118654746 0 0" gravcomp="1">
        <inertial pos="0 -0.158 9.6747097132640905e-18" mass="0.646" diaginertia="0.0057793313333333344 0.0057793313333333344 0.0057793313333333344"/>
        <joint name="joint2" axis="0 0 1" range="-1.7627999999999999 1.7627999999999999" armature="0.3" damping="0.5" actuatorfrcrange="-87 87" actuatorgravcomp="true"/>
        <geom type="capsule" fromto="0 0 0 0 -0.316 1.9349419426528181e-17" size="0.035"/>
        <body name="link3" pos="0 -0.316 1.9349419426528181e-17" quat="0.70710678118654757 0.70710678118654746 0 0" gravcomp="1">
          <inertial pos="0.041250000000000002 0 0" mass="3.228" diaginertia="0.0038483812500000013 0.0038483812500000013 0.0038483812500000013"/>
          <joint name="joint3" axis="0 0 1" range="-2.8973 2.8973" armature="0.3" damping="0.5" actuatorfrcrange="-87 87" actuatorgravcomp="true"/>
          <geom type="capsule" fromto="0 0 0 0.082500000000000004 0 0" size="0.035"/>
          <body name="link4" pos="0.082500000000000004 0 0" quat="0.70710678118654757 0.70710678118654746 0 0" gravcomp="1">
            <inertial pos="-0.041250000000000002 0.192 1.1756609271814591e-17" mass="3.587" diaginertia="0.048353432562500014 0.048353432562500014 0.048353432562500014"/>
            <joint name="joint4" axis="0 0 1" range="-3.0718000000000001 -0.069800000000000001" armature="0.3" damping="0.5" actuatorfrcrange="-87 87" actuatorgravcomp="true"/>
            <geom type="capsule" fromto="0 0 0 -0.082500000000000004 0.38400000000000001 2.3513218543629182e-17" size="0.035"/>
            <body name="link5" pos="-0.082500000000000004 0.38400000000000001 2.3513218543629182e-17" quat="0.70710678118654757 -0.70710678118654746 0 0" gravcomp="1">
              <inertial pos="0 0 0" mass="1.225" diaginertia="0.0010208333333333337 0.0010208333333333337 0.0010208333333333337"/>
              <joint name="joint5" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="0.5" actuatorfrcrange="-12 12" actuatorgravcomp="true"/>
              <geom type="sphere" size="0.045"/>
              <body name="link6" pos="0 0 0" quat="0.70710678118654757 0.70710678118654746 0 0" gravcomp="1">
                <inertial pos="0.043999999999999997 0 0" mass="1.666" diaginertia="0.0021163753333333334 0.0021163753333333334 0.0021163753333333334"/>
                <joint name="joint6" axis="0 0 1" range="-0.017500000000000002 3.7524999999999999" armature="0.1" damping="0.5" actuatorfrcrange="-12 12" actuatorgravcomp="true"/>
                <geom type="capsule" fromto="0 0 0 0.087999999999999995 0 0" size="0.035"/>
                <body name="link7" pos="0.087999999999999995 0 0" quat="0.70710678118654757 0.70710678118654746 0 0" gravcomp="1">
                  <inertial pos="0 0 0.053499999999999999" mass="0.735" diaginertia="0.00116062625 0.00116062625 0.00116062625"/>
                  <joint name="joint7" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="0.5" actuatorfrcrange="-12 12" actuatorgravcomp="true"/>
                  <geom type="capsule" fromto="0 0 0 0 0 0.107" size="0.035"/>
                  <body name="flange" pos="0 0 0.107" gravcomp="1">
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
    </body>
  </worldbody>
  <actuator>
    <!-- The velocity interface: the command is a joint velocity (clamped to the joint's speed limit),
         integrated into a position set point tracked by a stiff PD servo (speedj / joint velocity control). -->
    <intvelocity name="joint1_velocity" joint="joint1" kp="3000" dampratio="1" ctrlrange="-2.175 2.175" actrange="-2.8973 2.8973"/>
    <intvelocity name="joint2_velocity" joint="joint2" kp="3000" dampratio="1" ctrlrange="-2.175 2.175" actrange="-1.7627999999999999 1.7627999999999999"/>
    <intvelocity name="joint3_velocity" joint="joint3" kp="3000" dampratio="1" ctrlrange="-2.175 2.175" actrange="-2.8973 2.8973"/>
    <intvelocity name="joint4_velocity" joint="joint4" kp="3000" dampratio="1" ctrlrange="-2.175 2.175" actrange="-3.0718000000000001 -0.069800000000000001"/>
    <intvelocity name="joint5_velocity" joint="joint5" kp="600" dampratio="1" ctrlrange="-2.61 2.61" actrange="-2.8973 2.8973"/>
    <intvelocity name="joint6_velocity" joint="joint6" kp="600" dampratio="1" ctrlrange="-2.61 2.61" actrange="-0.017500000000000002 3.7524999999999999"/>
    <intvelocity name="joint7_velocity" joint="joint7" kp="600" dampratio="1" ctrlrange="-2.61 2.61" actrange="-2.8973 2.8973"/>
  </actuator>
</mujoco>
