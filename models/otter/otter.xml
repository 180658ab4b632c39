<!-- The Maritime Robotics Otter USV (2.0 m catamaran) in 6 DOF, after Fossen (2021) and Fossen's
     PythonVehicleSimulator vehicles/otter.py. The vessel alone: one free joint; the body frame is
     Fossen's CO (midships, waterline) in FLU (x forward, y to port, z up: Fossen's FRD rotated by
     pi about x). MuJoCo integrates the rigid body only; gravity, buoyancy (G eta), added mass,
     damping, cross-flow drag, payload weight and thrust are applied exactly at every RK4 stage by
     usv_mj/coupling6.py. The inertial below is rounded for a standalone viewer; usv_mj writes the
     exact values from vessel.toml (m + m_p = 80 kg, r_g and I_g as Fossen forms them) before
     compiling. The propeller actuators carry the shaft state only (dyntype filter, T_n = 0.1 s;
     gain 0: the callback turns the shaft speed into thrust). Every number: README.md. -->
<mujoco model="otter">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" density="0" viscosity="0"/>

  <default>
    <default class="otter">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="1" group="3" density="0" rgba="0.8 0.2 0.2 0.3"/>
      </default>
      <default class="propeller">
        <!-- ctrl: commanded shaft speed [rad/s] within [n_min, n_max]; act: the shaft speed n. -->
        <general dyntype="filter" dynprm="0.1" gainprm="0" biasprm="0 0 0" ctrlrange="-101.7367 103.9309"
                 gear="1 0 0 0 0 0"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="pontoon" rgba="0.95 0.55 0.1 1"/>
    <material name="deck" rgba="0.2 0.2 0.22 1"/>
  </asset>

  <worldbody>
    <body name="vessel" childclass="otter">
      <freejoint name="free"/>
      <inertial pos="0.153125 0 0.246875" mass="80" fullinertia="16.679 21.517 15.102 0 -2.517 0"/>
      <geom name="pontoon_port_visual" class="visual" type="box" size="1.0 0.125 0.15" pos="0 0.395 0.0" material="pontoon"/>
      <geom name="pontoon_stbd_visual" class="visual" type="box" size="1.0 0.125 0.15" pos="0 -0.395 0.0" material="pontoon"/>
      <geom name="deck_visual" class="visual" type="box" size="0.45 0.4 0.05" pos="0.1 0 0.2" material="deck"/>
      <geom name="hull_collision" class="collision" type="box" size="1.0 0.54 0.15" pos="0 0 0"/>
      <site name="origin" pos="0 0 0" size="0.02" rgba="1 1 0 1" group="4"/>
      <site name="thruster_port" pos="-1.0 0.395 -0.2" size="0.03" rgba="0 1 0 1" group="4"/>
      <site name="thruster_stbd" pos="-1.0 -0.395 -0.2" size="0.03" rgba="1 0 0 1" group="4"/>
    </body>
  </worldbody>

  <actuator>
    <general name="thruster_port" class="propeller" site="thruster_port"/>
    <general name="thruster_stbd" class="propeller" site="thruster_stbd"/>
  </actuator>
</mujoco>
