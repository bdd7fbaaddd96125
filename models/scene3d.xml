<!-- The spatial platform in a lit scene with a fixed three-quarter camera, for the viewer
     and renders:
     python -m mujoco.viewer --mjcf=models/scene3d.xml
     platform_sim.spatial.render draws through the `three_quarter` camera; nothing here is physics. -->
<mujoco model="platform3d scene">
  <include file="platform3d.xml"/>

  <visual>
    <global offwidth="960" offheight="720"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.35 0.35 0.35" specular="0.1 0.1 0.1"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.97 0.98 1" rgb2="0.78 0.83 0.9" width="256" height="1536"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.92 0.92 0.92" rgb2="0.84 0.84 0.84" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="20 20"/>
  </asset>

  <worldbody>
    <!-- Key light above the camera's side; it casts the shadows on the floor. -->
    <light name="key" pos="0.25 -0.3 0.5" dir="-0.4 0.5 -0.8" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <!-- Fill from the other side, no shadow, so the far legs are not black. -->
    <light name="fill" pos="-0.3 0.2 0.35" dir="0.6 -0.3 -0.5" diffuse="0.25 0.25 0.25" castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0 -0.006" size="0.4 0.4 0.01" material="floor" contype="0" conaffinity="0"/>
    <!-- Three-quarter view: 0.36 m from (0, 0, 0.03) m, at azimuth -25 deg and 35 deg above the
         horizon, looking at the column, so that the far leg shows over the platform. World z
         is up in the image. -->
    <camera name="three_quarter" pos="0.2673 -0.1246 0.2365" xyaxes="0.422618 0.906308 0 -0.519837 0.242404 0.819152" fovy="30"/>
  </worldbody>
</mujoco>
