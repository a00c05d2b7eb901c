<!--
Planar seven-link walker with a powered right-ankle prosthesis (gaitdata, transtibial simulator).

Adapted from gymnasium's MuJoCo asset `walker2d_v5.xml` (gymnasium 1.4.0, MIT licence, see NOTICE.md beside this
file): the same planar structure (rootx / rootz / rooty root joints, thigh-leg-foot chains, torque motors),
re-dimensioned to a 50 kg adult-like body with explicit link masses, box feet with flat soles, the pelvis at the hip
joint and every hinge turning about -y (counter-clockwise positive seen from -y: hip flexion, knee extension, ankle
dorsiflexion and backward torso pitch are positive).  The "original" shank/foot masses are written below; the
"prosthesis" condition replaces the right shank and foot mass properties at load time (see model.py).
-->
<mujoco model="transtibial_walker">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="Euler"/>
  <default>
    <joint armature="0.01" damping="0.5" limited="true"/>
    <geom conaffinity="0" condim="3" contype="1" friction="0.9 0.1 0.1" rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <light diffuse="1 1 1" dir="0 0 -1.3" directional="true" pos="0 0 1.3"/>
    <geom name="floor" conaffinity="1" contype="1" condim="3" pos="0 0 0" size="0 0 0.05" type="plane" rgba="0.8 0.9 0.8 1"/>
    <body name="pelvis" pos="0 0 0.97">
      <joint name="rootx" type="slide" axis="1 0 0" armature="0" damping="0" limited="false"/>
      <joint name="rootz" type="slide" axis="0 0 1" armature="0" damping="0" limited="false"/>
      <joint name="rooty" type="hinge" axis="0 -1 0" armature="0" damping="0" limited="false"/>
      <geom name="torso_geom" type="capsule" fromto="0 0 0.08 0 0 0.6" size="0.1" mass="30"/>
      <body name="thigh_r" pos="0 0 0">
        <joint name="hip_r" type="hinge" axis="0 -1 0" range="-0.7 1.6"/>
        <geom name="thigh_r_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.06" mass="6"/>
        <body name="shank_r" pos="0 0 -0.45">
          <joint name="knee_r" type="hinge" axis="0 -1 0" range="-2.4 0.05"/>
          <geom name="shank_r_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.045" mass="3"/>
          <body name="foot_r" pos="0 0 -0.45">
            <joint name="ankle_r" type="hinge" axis="0 -1 0" range="-0.8 0.6"/>
            <geom name="foot_r_geom" type="box" pos="0.06 0 -0.045" size="0.11 0.04 0.025" mass="1"/>
          </body>
        </body>
      </body>
      <body name="thigh_l" pos="0 0 0">
        <joint name="hip_l" type="hinge" axis="0 -1 0" range="-0.7 1.6"/>
        <geom name="thigh_l_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.06" mass="6" rgba="0.7 0.3 0.6 1"/>
        <body name="shank_l" pos="0 0 -0.45">
          <joint name="knee_l" type="hinge" axis="0 -1 0" range="-2.4 0.05"/>
          <geom name="shank_l_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.045" mass="3" rgba="0.7 0.3 0.6 1"/>
          <body name="foot_l" pos="0 0 -0.45">
            <joint name="ankle_l" type="hinge" axis="0 -1 0" range="-0.8 0.6"/>
            <geom name="foot_l_geom" type="box" pos="0.06 0 -0.045" size="0.11 0.04 0.025" mass="1" rgba="0.7 0.3 0.6 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip_r_motor" joint="hip_r" gear="200"/>
    <motor name="knee_r_motor" joint="knee_r" gear="200"/>
    <motor name="ankle_r_motor" joint="ankle_r" gear="120"/>
    <motor name="hip_l_motor" joint="hip_l" gear="200"/>
    <motor name="knee_l_motor" joint="knee_l" gear="200"/>
    <motor name="ankle_l_motor" joint="ankle_l" gear="120"/>
  </actuator>
</mujoco>
