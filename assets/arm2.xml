<!--
  arm2.xml: a two-link planar arm swinging in the vertical x-z plane.

  Built only from primitives. Used by the impedance / admittance and LQR lessons.

  Convention
    The shoulder is at S = (0, 0, z0) with z0 = 1.2 m. Both hinges turn about
    the world y axis; their MJCF axis is "0 -1 0", so a positive angle turns the
    arm counter-clockwise when seen from a camera at -y looking along +y (x to
    the right, z up). q = (0, 0) is the arm hanging straight down.

  Forward kinematics of site "ee" (the tip of link 2)
    x = l1 sin(q1) + l2 sin(q1 + q2)
    y = 0
    z = z0 - l1 cos(q1) - l2 cos(q1 + q2)

  Physical parameters (everything else is massless)
    link 1: l1 = 0.5 m,  m1 = 2.0 kg, COM at lc1 = 0.25 m from the shoulder,
            inertia about its COM diag(0.042, 0.042, 0.002) kg m^2 in the link
            frame (z along the link), so I1 = Iyy = 0.042 kg m^2.
    link 2: l2 = 0.4 m,  m2 = 1.5 kg, COM at lc2 = 0.20 m from the elbow,
            inertia about its COM diag(0.020, 0.020, 0.001) kg m^2,
            so I2 = Iyy = 0.020 kg m^2.
    joint viscous damping b = 0.1 N m s/rad on both joints; no armature,
    no friction loss. g = 9.81 m/s^2. Joints unlimited.
    Motors: torque, gear 1, |tau| <= 40 N m (hanging-to-upright gravity torque
    peaks at (m1 lc1 + m2 l1 + m2 lc2) g = 15.2 N m).

  Equations of motion  M(q) qdd + c(q, qd) + g(q) + b qd = tau
    M11 = I1 + I2 + m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2)
    M12 = M21 = I2 + m2 (lc2^2 + l1 lc2 cos q2)
    M22 = I2 + m2 lc2^2
    h   = m2 l1 lc2 sin q2
    c1  = -h (2 qd1 qd2 + qd2^2),   c2 = h qd1^2
    g1  = (m1 lc1 + m2 l1) g sin q1 + m2 lc2 g sin(q1 + q2)
    g2  = m2 lc2 g sin(q1 + q2)

  Wrist force/torque sensor
    Body "wrist" is massless (an explicit zero <inertial> at its origin, so
    xfrc_applied on it acts at the tip) and welded to the tip of link 2; it carries the
    tip sphere (the only arm geom that collides), site "ee" and site
    "ee_sensor". The force/torque sensors report the interaction between link 2
    and the wrist in the ee_sensor frame (axes aligned with link 2, z pointing
    from the tip back towards the elbow). Because the wrist has no mass, the
    reading is exactly minus the contact wrench the environment applies at the
    tip: F_env = -force, in that frame.

  Wall
    Body "wall" is fixed at x = 2.0 m, out of reach (reach is 0.93 m including
    the tip sphere). A lesson moves it by setting model.body_pos of "wall" and
    calling mj_forward. Only the tip sphere and the wall use collision bit 2;
    links, base and ground never collide with anything.
-->
<mujoco model="arm2">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>
    <global azimuth="90" elevation="-15" offwidth="1280" offheight="800"/>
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
    <material name="link" rgba="0.82 0.83 0.85 1" specular="0.4" shininess="0.4"/>
    <material name="housing" rgba="0.2 0.21 0.23 1" specular="0.3" shininess="0.3"/>
    <material name="accent" rgba="1.0 0.45 0.05 1" specular="0.3" shininess="0.3"/>
    <material name="pedestal" rgba="0.35 0.37 0.4 1" specular="0.2"/>
    <material name="rubber" rgba="0.08 0.08 0.09 1" specular="0.1"/>
    <material name="wall" rgba="0.55 0.62 0.7 1" specular="0.1"/>
  </asset>

  <default>
    <joint damping="0.1" armature="0"/>
    <geom contype="0" conaffinity="0" density="0" mass="0"/>
    <site group="3"/>
    <motor gear="1" ctrllimited="true" ctrlrange="-40 40"/>
  </default>

  <worldbody>
    <light name="sun" type="directional" pos="1 -2 4" dir="-0.25 0.5 -1" diffuse="0.7 0.7 0.7"
           specular="0.2 0.2 0.2" castshadow="true"/>
    <geom name="ground" type="plane" size="3 3 0.05" material="ground"/>

    <!-- Pedestal: a column behind the arm plane (y > 0), so the links swing freely in front. -->
    <geom name="base_plate" type="box" pos="0 0.18 0.02" size="0.18 0.14 0.02" material="housing"/>
    <geom name="column" type="box" pos="0 0.18 0.64" size="0.07 0.05 0.6" material="pedestal"/>
    <geom name="column_stripe" type="box" pos="0 0.128 0.9" size="0.071 0.003 0.03" material="accent"/>
    <geom name="shoulder_motor_housing" type="cylinder" fromto="0 0.1 1.2 0 0.13 1.2" size="0.075"
          material="housing"/>

    <body name="link1" pos="0 0 1.2">
      <joint name="shoulder" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 -0.25" mass="2.0" diaginertia="0.042 0.042 0.002"/>
      <geom name="shoulder_hub" type="cylinder" fromto="0 -0.1 0 0 0.1 0" size="0.068" material="housing"/>
      <geom name="shoulder_cap" type="cylinder" fromto="0 -0.11 0 0 -0.1 0" size="0.045" material="accent"/>
      <!-- Link 1 is a fork of two side plates, so link 2 can fold between them. -->
      <geom name="link1_front" type="capsule" fromto="0 -0.068 0 0 -0.068 -0.5" size="0.03"
            material="link"/>
      <geom name="link1_back" type="capsule" fromto="0 0.068 0 0 0.068 -0.5" size="0.03" material="link"/>
      <geom name="elbow_hub" type="cylinder" fromto="0 -0.1 -0.5 0 0.1 -0.5" size="0.05"
            material="housing"/>
      <geom name="elbow_cap" type="cylinder" fromto="0 -0.11 -0.5 0 -0.1 -0.5" size="0.032"
            material="accent"/>

      <body name="link2" pos="0 0 -0.5">
        <joint name="elbow" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 -0.2" mass="1.5" diaginertia="0.02 0.02 0.001"/>
        <geom name="link2_bar" type="capsule" fromto="0 0 0 0 0 -0.36" size="0.03" material="link"/>

        <body name="wrist" pos="0 0 -0.4">
          <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
          <geom name="wrist_flange" type="cylinder" fromto="0 0 0.05 0 0 0.02" size="0.036"
                material="accent"/>
          <geom name="tip" type="sphere" size="0.03" material="rubber" contype="2" conaffinity="2"
                condim="3" friction="0.6 0.005 0.0001"/>
          <site name="ee" size="0.01" rgba="1 0.45 0.05 1"/>
          <site name="ee_sensor" size="0.012" rgba="0.2 0.6 1 1"/>
        </body>
      </body>
    </body>

    <body name="wall" pos="2.0 0 0.9">
      <geom name="wall_box" type="box" size="0.05 0.4 0.9" material="wall" contype="2" conaffinity="2"
            condim="3" friction="0.6 0.005 0.0001"/>
    </body>

    <body name="target_ghost" mocap="true" pos="0.6 0 0.9">
      <!-- group 3: hidden in the browser (mjviser shows groups 0-2); a lesson draws its own marker -->
      <geom name="target_ghost" type="sphere" size="0.04" rgba="1.0 0.45 0.05 0.3" group="3"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder_motor" joint="shoulder"/>
    <motor name="elbow_motor" joint="elbow"/>
  </actuator>

  <sensor>
    <force name="ee_force" site="ee_sensor"/>
    <torque name="ee_torque" site="ee_sensor"/>
  </sensor>
</mujoco>
