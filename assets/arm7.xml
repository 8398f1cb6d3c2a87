<!--
  arm7.xml: a 7-joint torque-controlled manipulator built only from primitives.

  Proportions follow a modern collaborative arm (Franka Panda lengths on a
  KUKA iiwa-like kinematic structure with no link offsets):
    pedestal top (arm base) at z = 0.30 m
    base to shoulder (joint 2)   0.333 m
    shoulder to elbow (joint 4)  0.316 m
    elbow to wrist (joint 6)     0.384 m
    wrist to flange              0.107 m
    flange to tool point "ee"    0.105 m (between the fingertips)
  At q = 0 the arm stands straight up. Every body frame is parallel to its
  parent's; the joint axes are z, y, z, y, z, y, z in those local frames, so
  joints 1-2-3 form a spherical shoulder and joints 5-6-7 a spherical wrist.
  A positive angle about y tilts the next link towards +x.

  Masses [kg]: link1 3.0, link2 2.8, link3 2.5, link4 2.5, link5 2.2, link6 1.6,
  link7 0.6, hand 0.7 (welded to link7, fingers fixed) - 15.9 kg that moves.
  Inertias approximate solid cylinders (hand: a solid box).
  Joint damping 1.0 N m s/rad (joints 1-4) and 0.5 (joints 5-7), armature
  0.1 kg m^2. Torque motors: |tau| <= 87 N m (joints 1-4), 12 N m (5-7).
  Arm geoms never collide (contype = conaffinity = 0), nor does the ground.
-->
<mujoco model="arm7">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>
    <global azimuth="135" elevation="-20" offwidth="1280" offheight="800"/>
    <quality shadowsize="4096"/>
    <map znear="0.01" zfar="50"/>
    <rgba haze="0.15 0.25 0.35 1"/>
  </visual>

  <asset>
    <!-- Only MuJoCo's own viewer draws a skybox (the lab's browser scene does not), and a
         gradient is as smooth at 32 px a face: at 512 it was 4.7 MB of the model's 5 MB, copied
         with every model copy (a simulation, a controller's private model: ~5 ms each). -->
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.75" rgb2="0.05 0.07 0.1"
             width="32" height="192"/>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.24 0.26 0.29" rgb2="0.32 0.34 0.37"
             mark="edge" markrgb="0.45 0.47 0.5" width="300" height="300"/>
    <material name="ground" texture="checker" texrepeat="6 6" texuniform="true" reflectance="0.15"/>
    <material name="shell" rgba="0.94 0.94 0.93 1" specular="0.5" shininess="0.5"/>
    <material name="light_grey" rgba="0.72 0.73 0.75 1" specular="0.4" shininess="0.4"/>
    <material name="ring" rgba="0.16 0.16 0.18 1" specular="0.3" shininess="0.3"/>
    <material name="pedestal" rgba="0.3 0.32 0.35 1" specular="0.2"/>
    <material name="led" rgba="0.3 0.75 1.0 1" emission="0.6"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0" density="0" mass="0"/>
    <site group="3"/>
    <joint type="hinge" armature="0.1" damping="1.0"/>
    <default class="wrist">
      <joint damping="0.5"/>
    </default>
    <motor gear="1" ctrllimited="true" ctrlrange="-87 87"/>
    <default class="wrist_motor">
      <motor ctrlrange="-12 12"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" type="directional" pos="1 -1 4" dir="-0.3 0.3 -1" diffuse="0.7 0.7 0.7"
           specular="0.2 0.2 0.2" castshadow="true"/>
    <geom name="ground" type="plane" size="3 3 0.05" material="ground"/>
    <geom name="pedestal" type="box" pos="0 0 0.15" size="0.16 0.16 0.15" material="pedestal"/>
    <geom name="pedestal_top" type="box" pos="0 0 0.295" size="0.165 0.165 0.005" material="ring"/>

    <body name="link0" pos="0 0 0.3">
      <inertial pos="-0.03 0 0.05" mass="4.0" diaginertia="0.013 0.013 0.016"/>
      <geom name="base_foot" type="cylinder" fromto="0 0 0 0 0 0.012" size="0.11" material="ring"/>
      <geom name="base_body" type="cylinder" fromto="0 0 0.012 0 0 0.1" size="0.085" material="shell"/>
      <geom name="base_back" type="box" pos="-0.07 0 0.05" size="0.07 0.07 0.038" material="shell"/>
      <geom name="base_led" type="cylinder" fromto="0 0 0.082 0 0 0.088" size="0.0855" material="led"/>

      <body name="link1" pos="0 0 0.1">
        <joint name="joint1" axis="0 0 1" range="-2.9671 2.9671"/>
        <inertial pos="0 0 0.14" mass="3.0" diaginertia="0.0206 0.0206 0.0074"/>
        <geom name="link1_ring" type="cylinder" fromto="0 0 0 0 0 0.012" size="0.078" material="ring"/>
        <geom name="link1_column" type="cylinder" fromto="0 0 0.012 0 0 0.233" size="0.07" material="shell"/>
        <geom name="shoulder_housing" type="cylinder" fromto="0 -0.078 0.233 0 0.078 0.233" size="0.072"
              material="shell"/>
        <geom name="shoulder_cap_left" type="cylinder" fromto="0 0.078 0.233 0 0.09 0.233" size="0.058"
              material="ring"/>
        <geom name="shoulder_cap_right" type="cylinder" fromto="0 -0.09 0.233 0 -0.078 0.233" size="0.058"
              material="ring"/>

        <body name="link2" pos="0 0 0.233">
          <joint name="joint2" axis="0 1 0" range="-2.0944 2.0944"/>
          <inertial pos="0 0 0.07" mass="2.8" diaginertia="0.012 0.012 0.0054"/>
          <geom name="link2_shell" type="cylinder" fromto="0 0 0 0 0 0.148" size="0.062" material="shell"/>
          <geom name="link2_ring" type="cylinder" fromto="0 0 0.148 0 0 0.16" size="0.066" material="ring"/>

          <body name="link3" pos="0 0 0.16">
            <joint name="joint3" axis="0 0 1" range="-2.9671 2.9671"/>
            <inertial pos="0 0 0.1" mass="2.5" diaginertia="0.0107 0.0107 0.0048"/>
            <geom name="link3_shell" type="cylinder" fromto="0 0 0 0 0 0.156" size="0.06" material="shell"/>
            <geom name="elbow_housing" type="cylinder" fromto="0 -0.07 0.156 0 0.07 0.156" size="0.065"
                  material="shell"/>
            <geom name="elbow_cap_left" type="cylinder" fromto="0 0.07 0.156 0 0.082 0.156" size="0.05"
                  material="ring"/>
            <geom name="elbow_cap_right" type="cylinder" fromto="0 -0.082 0.156 0 -0.07 0.156" size="0.05"
                  material="ring"/>

            <body name="link4" pos="0 0 0.156">
              <joint name="joint4" axis="0 1 0" range="-2.0944 2.0944"/>
              <inertial pos="0 0 0.08" mass="2.5" diaginertia="0.0103 0.0103 0.0039"/>
              <geom name="link4_shell" type="cylinder" fromto="0 0 0 0 0 0.178" size="0.055" material="shell"/>
              <geom name="link4_ring" type="cylinder" fromto="0 0 0.178 0 0 0.19" size="0.059" material="ring"/>

              <body name="link5" pos="0 0 0.19">
                <joint name="joint5" class="wrist" axis="0 0 1" range="-2.9671 2.9671"/>
                <inertial pos="0 0 0.11" mass="2.2" diaginertia="0.0104 0.0104 0.003"/>
                <geom name="link5_shell" type="cylinder" fromto="0 0 0 0 0 0.194" size="0.05" material="shell"/>
                <geom name="wrist_housing" type="cylinder" fromto="0 -0.06 0.194 0 0.06 0.194" size="0.055"
                      material="shell"/>
                <geom name="wrist_cap_left" type="cylinder" fromto="0 0.06 0.194 0 0.07 0.194" size="0.042"
                      material="ring"/>
                <geom name="wrist_cap_right" type="cylinder" fromto="0 -0.07 0.194 0 -0.06 0.194" size="0.042"
                      material="ring"/>

                <body name="link6" pos="0 0 0.194">
                  <joint name="joint6" class="wrist" axis="0 1 0" range="-2.0944 2.0944"/>
                  <inertial pos="0 0 0.03" mass="1.6" diaginertia="0.0022 0.0022 0.0018"/>
                  <geom name="link6_shell" type="cylinder" fromto="0 0 0 0 0 0.058" size="0.045" material="shell"/>
                  <geom name="link6_led" type="cylinder" fromto="0 0 0.058 0 0 0.062" size="0.0455"
                        material="led"/>
                  <geom name="link6_ring" type="cylinder" fromto="0 0 0.062 0 0 0.07" size="0.048" material="ring"/>

                  <body name="link7" pos="0 0 0.07">
                    <joint name="joint7" class="wrist" axis="0 0 1" range="-3.0543 3.0543"/>
                    <inertial pos="0 0 0.02" mass="0.6" diaginertia="0.0004 0.0004 0.0005"/>
                    <geom name="link7_shell" type="cylinder" fromto="0 0 0 0 0 0.03" size="0.042"
                          material="light_grey"/>
                    <geom name="flange" type="cylinder" fromto="0 0 0.03 0 0 0.037" size="0.04" material="ring"/>
                    <site name="flange" pos="0 0 0.037" size="0.01"/>

                    <body name="hand" pos="0 0 0.037">
                      <inertial pos="0 0 0.05" mass="0.7" diaginertia="0.0025 0.0008 0.0021"/>
                      <geom name="hand_mount" type="cylinder" fromto="0 0 0 0 0 0.014" size="0.033"
                            material="ring"/>
                      <geom name="palm" type="box" pos="0 0 0.043" size="0.028 0.09 0.03" material="shell"/>
                      <geom name="palm_bottom" type="box" pos="0 0 0.077" size="0.026 0.085 0.004"
                            material="ring"/>
                      <geom name="finger_left" type="box" pos="0 0.032 0.1" size="0.011 0.009 0.022"
                            material="light_grey"/>
                      <geom name="finger_right" type="box" pos="0 -0.032 0.1" size="0.011 0.009 0.022"
                            material="light_grey"/>
                      <geom name="pad_left" type="box" pos="0 0.0215 0.108" size="0.009 0.0015 0.012"
                            material="ring"/>
                      <geom name="pad_right" type="box" pos="0 -0.0215 0.108" size="0.009 0.0015 0.012"
                            material="ring"/>
                      <site name="ee" pos="0 0 0.105" size="0.01" rgba="1 0.45 0.05 1"/>
                    </body>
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
    <motor name="motor1" joint="joint1"/>
    <motor name="motor2" joint="joint2"/>
    <motor name="motor3" joint="joint3"/>
    <motor name="motor4" joint="joint4"/>
    <motor name="motor5" joint="joint5" class="wrist_motor"/>
    <motor name="motor6" joint="joint6" class="wrist_motor"/>
    <motor name="motor7" joint="joint7" class="wrist_motor"/>
  </actuator>

  <keyframe>
    <!-- Upper arm leaning forward, elbow bent, gripper pointing straight down. -->
    <key name="home" qpos="0 0.6 0 1.2 0 1.3416 0.7854"/>
  </keyframe>
</mujoco>
