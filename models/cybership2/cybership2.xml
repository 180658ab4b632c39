<!-- CyberShip II, a 1:70 model of a supply ship (NTNU Marine Cybernetics Laboratory).
     The vessel alone: planar joints at the waterline (x, y, yaw; z up), the rigid-body inertia of
     Skjetne, Smogeli & Fossen (2004), a hull from primitives with separate visual and collision
     geoms, three thruster sites with motors, and a generalized-force mode (surge, sway, yaw).
     Hydrodynamics (added mass, Coriolis of the added mass, damping) are NOT modelled by MuJoCo's
     fluid model (density 0): usv_mj applies them exactly through mjcb_passive. Every number and its
     source: README.md beside this file. usv_mj/scene.py renames every element per vessel. -->
<mujoco model="cybership2">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" density="0" viscosity="0"/>

  <default>
    <default class="cybership2">
      <joint damping="0" armature="0" frictionloss="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="1" group="3" density="0" rgba="0.8 0.2 0.2 0.3"
              condim="3" friction="0.3 0.005 0.0001" solref="0.02 1"/>
      </default>
      <default class="thruster">
        <!-- ctrl is thrust [N] along the site x axis: T+|n|n n_max^2 forward, T-|n|n n_max^2 astern at n_max = 33 rev/s. -->
        <motor ctrlrange="-5.56 3.98" gear="1 0 0 0 0 0"/>
      </default>
      <default class="generalized">
        <!-- Unlimited, as in the paper; controllers saturate with their own tau_max. -->
        <motor ctrllimited="false"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="hull" rgba="0.85 0.45 0.15 1"/>
    <material name="deck" rgba="0.92 0.92 0.88 1"/>
    <material name="bridge" rgba="0.25 0.3 0.4 1"/>
  </asset>

  <worldbody>
    <body name="vessel" childclass="cybership2">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <!-- m = 23.8 kg; CG at x_g = 0.046 m ahead of the origin; yaw inertia about the CG
           I_z - m x_g^2 = 1.760 - 23.8 * 0.046^2 = 1.70964 kg m^2 (I_z = 1.760 is about the origin).
           Roll and pitch inertias have no effect on the planar joints; set from a uniform box. -->
      <inertial pos="0.046 0 0" mass="23.8" diaginertia="0.25 1.6 1.70964"/>
      <geom name="hull_visual" class="visual" type="box" size="0.5025 0.145 0.06" pos="-0.07 0 0.0" material="hull"/>
      <geom name="bow_visual" class="visual" type="cylinder" size="0.145 0.06" pos="0.4325 0 0" material="hull"/>
      <geom name="deck_visual" class="visual" type="box" size="0.5 0.135 0.01" pos="-0.07 0 0.065" material="deck"/>
      <geom name="bridge_visual" class="visual" type="box" size="0.09 0.1 0.05" pos="0.3 0 0.12" material="bridge"/>
      <geom name="hull_collision" class="collision" type="capsule" size="0.145" fromto="-0.4825 0 0 0.4825 0 0"/>
      <site name="origin" pos="0 0 0" size="0.02" rgba="1 1 0 1" group="4"/>
      <site name="thruster_port" pos="-0.499 0.078 -0.05" size="0.015" rgba="0 1 0 1" group="4"/>
      <site name="thruster_stbd" pos="-0.499 -0.078 -0.05" size="0.015" rgba="1 0 0 1" group="4"/>
      <site name="thruster_bow" pos="0.466 0 -0.05" xyaxes="0 1 0 0 0 1" size="0.015" rgba="0 0 1 1" group="4"/>
    </body>
  </worldbody>

  <actuator>
    <!-- Generalized-force mode (the paper's tau = [X, Y, N] at the body origin). -->
    <motor name="tau_x" class="generalized" site="origin" gear="1 0 0 0 0 0"/>
    <motor name="tau_y" class="generalized" site="origin" gear="0 1 0 0 0 0"/>
    <motor name="tau_n" class="generalized" site="origin" gear="0 0 0 0 0 1"/>
    <!-- Thruster mode: thrust along each site's x axis (the bow tunnel thruster pushes to port). -->
    <motor name="thruster_port" class="thruster" site="thruster_port"/>
    <motor name="thruster_stbd" class="thruster" site="thruster_stbd"/>
    <motor name="thruster_bow" class="thruster" site="thruster_bow" ctrlrange="-0.171 0.171"/>
  </actuator>
</mujoco>
