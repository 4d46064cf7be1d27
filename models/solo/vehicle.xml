<mujoco model="log171 (solo-sim twin)">
  <!--The twin of the vehicle that flew log171.bin: solo-sim calibrate's output, written by MuJoCo from
  the model solo-sim flies (calibration/twin_xml.py). Every number's source is in README.md.
  Do not edit by hand: rerun solo-sim calibrate.-->
  <compiler angle="radian" inertiafromgeom="false"/>

  <option timestep="0.001"/>

  <size nkey="1"/>

  <statistic extent="1.5" center="0 0 1.5"/>

  <visual>
    <global azimuth="-120" elevation="-20" offwidth="1920" offheight="1080"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
  </visual>

  <default>
    <default class="solo">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
        <default class="rotor_disc">
          <geom size="0.127 0.002 0" type="cylinder" rgba="0.35 0.35 0.35 0.5"/>
        </default>
      </default>
      <default class="collision">
        <geom type="box" group="3" rgba="0.5 0.5 0.5 0.3" mass="0"/>
      </default>
      <default class="rotor">
        <general ctrlrange="0 9.94"/>
      </default>
    </default>
  </default>

  <asset>
    <texture type="skybox" colorspace="auto" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" colorspace="auto" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texrepeat="5 5" texuniform="true" reflectance="0.2"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane"/>
    <camera name="track" quat="-0.378943 -0.237491 0.474982 0.757886" pos="-1.6 1.2 2.8" mode="trackcom"/>
    <light pos="0 0 10" type="directional"/>
    <body name="base_link" childclass="solo" pos="0 0 2">
      <inertial pos="0 0 0" quat="0 0.707107 0 0.707107" mass="1.5" diaginertia="0.02309 0.0155 0.00885"/>
      <joint name="root" type="free"/>
      <geom name="hull" class="visual" size="0.09 0.06 0.04" type="box" rgba="0.1 0.1 0.1 1"/>
      <geom name="nose" class="visual" size="0.01 0.03 0.02" pos="0.09 0 0" type="box" rgba="0.9 0.4 0.1 1"/>
      <geom name="arm_x" class="visual" size="0.012 0.205" quat="0.707107 0.5 -0.5 0" type="capsule" rgba="0.15 0.15 0.15 1"/>
      <geom name="arm_y" class="visual" size="0.012 0.205" quat="0.707107 -0.5 -0.5 0" type="capsule" rgba="0.15 0.15 0.15 1"/>
      <geom name="rotor1_disc" class="rotor_disc" pos="0.144957 -0.144957 0.03"/>
      <geom name="rotor2_disc" class="rotor_disc" pos="-0.144957 0.144957 0.03"/>
      <geom name="rotor3_disc" class="rotor_disc" pos="0.144957 0.144957 0.03" rgba="0.9 0.4 0.1 0.5"/>
      <geom name="rotor4_disc" class="rotor_disc" pos="-0.144957 -0.144957 0.03"/>
      <geom name="collision_hull" class="collision" size="0.23 0.23 0.05"/>
      <site name="imu" size="0.01"/>
      <site name="rotor1" size="0.01" pos="0.144957 -0.144957 0"/>
      <site name="rotor2" size="0.01" pos="-0.144957 0.144957 0"/>
      <site name="rotor3" size="0.01" pos="0.144957 0.144957 0"/>
      <site name="rotor4" size="0.01" pos="-0.144957 -0.144957 0"/>
    </body>
  </worldbody>

  <actuator>
    <general name="thrust1" class="rotor" site="rotor1" ctrlrange="0 14.5381" gear="0 0 1 0 0 -0.0164"/>
    <general name="thrust2" class="rotor" site="rotor2" ctrlrange="0 14.5381" gear="0 0 1 0 0 -0.0164"/>
    <general name="thrust3" class="rotor" site="rotor3" ctrlrange="0 14.5381" gear="0 0 1 0 0 0.0164"/>
    <general name="thrust4" class="rotor" site="rotor4" ctrlrange="0 14.5381" gear="0 0 1 0 0 0.0164"/>
  </actuator>

  <keyframe>
    <key name="hover" ctrl="3.67875 3.67875 3.67875 3.67875"/>
  </keyframe>
</mujoco>
