<!-- One Otter on calm water: water surface, sky, lights, a top-down and a chase camera.
     usv_mj/scene.py composes fleets from this scene by replacing the included vessel with N
     renamed copies of the vessel MJCF (MjSpec.attach). -->
<mujoco model="otter scene">
  <include file="otter.xml"/>

  <statistic center="0 0 0" extent="4"/>
  <visual>
    <!-- A 1024 shadow map keeps software (Mesa) rendering at ~12 ms per 640x480 frame. -->
    <quality shadowsize="1024" offsamples="4"/>
    <global offwidth="1920" offheight="1080" azimuth="-120" elevation="-25"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="500"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.2 0.35" width="512" height="512"/>
    <texture name="water" type="2d" builtin="checker" rgb1="0.12 0.32 0.48" rgb2="0.14 0.36 0.52" width="512" height="512" mark="edge" markrgb="0.2 0.42 0.58"/>
    <material name="water" texture="water" texrepeat="100 100" reflectance="0.15"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 50" dir="0.2 0.3 -1" directional="true" castshadow="true" diffuse="0.7 0.7 0.7"/>
    <!-- The water surface is visual only: usv_mj applies the hydrostatics. -->
    <geom name="water" type="plane" size="200 200 0.1" material="water" contype="0" conaffinity="0" group="0"/>
    <camera name="top" pos="0 0 25" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <camera name="overview" pos="-12 -12 10" xyaxes="1 -1 0 0.4 0.4 1" fovy="45"/>
  </worldbody>
</mujoco>
