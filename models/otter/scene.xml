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
    <!-- As CyberShip II's scene: far plane and fog in units of the extent (4 m), fading the sea
         into a sky-coloured horizon for the cameras that see one. -->
    <map znear="0.01" zfar="500" fogstart="10" fogend="100" haze="0.3"/>
    <rgba fog="0.62 0.74 0.86 1" haze="0.62 0.74 0.86 1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.2 0.35" width="512" height="512"/>
    <!-- Sea: speckled blue, 8 m tiles (texuniform), as CyberShip II's scene (usv_mj/rendering/sea.py
         moves the plane with the video's camera by whole tiles). -->
    <texture name="water" type="2d" builtin="flat" rgb1="0.11 0.31 0.46" width="128" height="128" mark="random" random="0.05" markrgb="0.19 0.41 0.57"/>
    <material name="water" texture="water" texrepeat="0.125 0.125" texuniform="true" reflectance="0.15"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 50" dir="0.2 0.3 -1" directional="true" castshadow="true" diffuse="0.7 0.7 0.7"/>
    <!-- The water surface is visual only: usv_mj applies the hydrostatics. -->
    <geom name="water" type="plane" size="500 500 0.1" material="water" contype="0" conaffinity="0" group="0"/>
    <camera name="top" pos="0 0 25" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <camera name="overview" pos="-12 -12 10" xyaxes="1 -1 0 0.4 0.4 1" fovy="45"/>
  </worldbody>
</mujoco>
