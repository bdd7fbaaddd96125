<!--
  Spatial stabilized platform (docs/conventions.md §10): three copies of the planar leg of
  Rohani et al. (2013) around the column, an angular-only Stewart platform (roll, pitch, yaw).

  Frame: O at the base origin, x and y horizontal, z up; SI units. Leg i sits at azimuth
  γ_i = 90° + 120° i (leg 0 on +y), radial r_i = (cos γ_i, sin γ_i, 0), tangential t_i = z × r_i;
  its plane is vertical with outward direction o_i = cos β r_i + sin β t_i (the skew β).

  Every physical number here comes from platform_sim.spatial.params.SpatialParams (Table 1
  for each leg, β, the shaft radius; models/README.md maps each attribute to its field);
  platform_sim.spatial.mjcf.load_spec() rewrites them, and tests/test_spatial_mjcf.py checks
  that this file and the parameters agree. The comments name the fields, not their values.

  The default configuration (qpos0) is home: the platform level (R = I), every leg at
  pan 0, α = α0 = α(0) and S = S0 = S(0) of the planar leg, the loops closed.
  Joint values are absolute: column_ball holds the platform's quaternion, pan_i the pan,
  tilt_i the angle α_i, slide_i the stroke S_i, through each joint's ref.
-->
<mujoco model="platform3d">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <!-- RK4 at 1 ms, one step per CSV row. The loops' error is MuJoCo's soft closure: with the
       connects below and the regularization that platform_sim.spatial.mjcf.build_model
       scales down (MuJoCo caps solimp's impedance at 0.9999), they stay closed to about
       1e-10 m over every standard run and MuJoCo agrees with the analytic model to about
       1e-7 deg (docs/spatial.md, "The loop closures and the timestep"). Newton runs exactly
       two iterations (tolerance 0): the nearly hard loops make its Hessian ill-conditioned,
       and the second iteration refines the first to round-off (one leaves about 1e-8 deg
       of noise that breaks the 120-degree symmetry). Island discovery is off: the whole
       mechanism is one island. No energy flag: the energy sensors compute it themselves,
       once per step. -->
  <option timestep="1e-3" integrator="RK4" gravity="0 0 -9.81" solver="Newton" iterations="2" tolerance="0">
    <flag contact="disable" island="disable" />
  </option>

  <default>
    <default class="platform3d">
      <geom contype="0" conaffinity="0" density="0"/>
    </default>
  </default>

  <asset>
    <!-- Visual only: one colour per role, as in platform.xml; platform_sim.render's legend reads these. -->
    <material name="base" rgba="0.3 0.3 0.33 1"/>
    <material name="column" rgba="0.55 0.35 0.7 1"/>
    <material name="platform" rgba="0.2 0.45 0.8 1"/>
    <material name="motor_body" rgba="0.9 0.55 0.1 1"/>
    <material name="shaft" rgba="0.82 0.82 0.8 1" specular="0.8" shininess="0.6"/>
    <material name="joint_marker" rgba="0.9 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="platform3d">
      <!-- The base is fixed, so its mass enters no equation; Pinocchio's MJCF parser needs
           an inertial on every body. Its centre of mass at O keeps MuJoCo's potential
           energy as without it. -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>
      <geom name="base_plate" type="cylinder" fromto="0 0 -0.006 0 0 0" size="0.085" material="base"/>
      <!-- Column O -> A, of height a. -->
      <geom name="column" type="capsule" fromto="0 0 0 0 0 0.05748" size="0.003" material="column"/>
      <!-- Motor brackets under D_i, half height d/2. -->
      <geom name="motor_bracket_0" type="box" pos="-0.03953405968275962 0.058815000000000006 0.005015" size="0.004 0.004 0.005015" material="base"/>
      <geom name="motor_bracket_1" type="box" pos="-0.031168254282201945 -0.06364500000000001 0.005015" size="0.004 0.004 0.005015" material="base"/>
      <geom name="motor_bracket_2" type="box" pos="0.07070231396496159 0.004829999999999956 0.005015" size="0.004 0.004 0.005015" material="base"/>

      <!-- Platform on the ball at A = (0, 0, a); its centre of mass is at A. -->
      <body name="platform" pos="0 0 0.05748">
        <!-- Spherical joint; viscous c3 on the relative (here: the platform's) angular velocity. -->
        <joint name="column_ball" type="ball" damping="7.186609624325915e-07"/>
        <!-- Mass m_p, principal inertia (J_p22, J_p22, 2 J_p22) in the platform's axes. -->
        <inertial pos="0 0 0" mass="0.09233" diaginertia="5.387012e-05 5.387012e-05 0.00010774024"/>
        <geom name="platform_plate" type="cylinder" fromto="0 0 0.002 0 0 0.006" size="0.026" material="platform"/>
        <geom name="platform_lug_0" type="capsule" fromto="0 0 0 0 0.03599 0" size="0.003" material="platform"/>
        <geom name="platform_lug_1" type="capsule" fromto="0 0 0 -0.031168254282201945 -0.017995000000000004 0" size="0.003" material="platform"/>
        <geom name="platform_lug_2" type="capsule" fromto="0 0 0 0.03116825428220194 -0.017995000000000018 0" size="0.003" material="platform"/>
        <geom name="ball_marker" type="sphere" size="0.003" material="joint_marker"/>
        <!-- The pins B_i = A + R b r_i. -->
        <site name="platform_pin_0" pos="0 0.03599 0" size="0.0015"/>
        <site name="platform_pin_1" pos="-0.031168254282201945 -0.017995000000000004 0" size="0.0015"/>
        <site name="platform_pin_2" pos="0.03116825428220194 -0.017995000000000018 0" size="0.0015"/>
      </body>

    <!-- Leg 0: motor pivot D_0 = A + b r_0 + (e - b) o_0 + (d - a) z. The body's frame: x from D_0
         towards C_0 at home (cos α0 o_0 + sin α0 z), y = z × o_0, z the shaft axis u_0. -->
    <body name="motor_body_0" pos="-0.03953405968275962 0.058815000000000006 0.010029999999999997" xyaxes="-0.28825361836114266 0.1664233041556894 0.9429809835493034 -0.5000000000000001 -0.8660254037844386 0">
      <!-- Universal joint: pan_0 about the vertical through D_0 (world z, here in the body's
           axes), then tilt_0 = α_0 about o_0' × z, the body's -y (as the planar motor_pivot). -->
      <joint name="pan_0" type="hinge" axis="0.9429809835493034 0 0.33284660831137874" damping="8.743335953696362e-05"/>
      <joint name="tilt_0" type="hinge" axis="0 -1 0" ref="1.2314756201042427" damping="8.743335953696362e-05"/>
      <!-- Mass m_m at C_0 = D_0 + c (cos α o' + sin α z), isotropic inertia J_m22. -->
      <inertial pos="0.02955 0 0" mass="0.0481" diaginertia="1.11857e-05 1.11857e-05 1.11857e-05"/>
      <geom name="motor_arm_0" type="capsule" fromto="0 0 0 0.02955 0 0" size="0.002" material="motor_body"/>
      <geom name="motor_housing_0" type="cylinder" fromto="0.02955 0 -0.02 0.02955 0 0.02" size="0.006" material="motor_body"/>
      <geom name="universal_marker_0" type="cylinder" fromto="0 -0.007 0 0 0.007 0" size="0.002" material="joint_marker"/>
      <!-- Shaft: its frame's origin is the tip B_0 = C_0 + S_0 u_0, so slide_0 = S_0; its centre
           of mass sits S0 behind the tip, at C_0 + (S_0 - S0) u_0. -->
      <body name="shaft_0" pos="0.02955 0 0.05884065346340063">
        <joint name="slide_0" type="slide" axis="0 0 1" ref="0.05884065346340063" damping="8.9949e-06"/>
        <!-- Mass m_sh; J_sh22 across the shaft, m_sh r^2/2 about it. -->
        <inertial pos="0 0 -0.05884065346340063" mass="0.0191" diaginertia="1.294578e-05 1.294578e-05 3.0942e-08"/>
        <geom name="shaft_rod_0" type="capsule" fromto="0 0 0 0 0 -0.0623" size="0.0018" material="shaft"/>
        <geom name="pin_marker_0" type="sphere" size="0.0036" material="joint_marker"/>
        <site name="shaft_tip_0" pos="0 0 0" size="0.0015"/>
      </body>
    </body>
    <!-- Leg 1: motor pivot D_1 = A + b r_1 + (e - b) o_1 + (d - a) z. The body's frame: x from D_1
         towards C_1 at home (cos α0 o_1 + sin α0 z), y = z × o_1, z the shaft axis u_1. -->
    <body name="motor_body_1" pos="-0.031168254282201945 -0.06364500000000001 0.010029999999999997" xyaxes="0 -0.33284660831137874 0.9429809835493034 1.0 0 0">
      <!-- Universal joint: pan_1 about the vertical through D_1 (world z, here in the body's
           axes), then tilt_1 = α_1 about o_1' × z, the body's -y (as the planar motor_pivot). -->
      <joint name="pan_1" type="hinge" axis="0.9429809835493034 0 0.33284660831137874" damping="8.743335953696362e-05"/>
      <joint name="tilt_1" type="hinge" axis="0 -1 0" ref="1.2314756201042427" damping="8.743335953696362e-05"/>
      <!-- Mass m_m at C_1 = D_1 + c (cos α o' + sin α z), isotropic inertia J_m22. -->
      <inertial pos="0.02955 0 0" mass="0.0481" diaginertia="1.11857e-05 1.11857e-05 1.11857e-05"/>
      <geom name="motor_arm_1" type="capsule" fromto="0 0 0 0.02955 0 0" size="0.002" material="motor_body"/>
      <geom name="motor_housing_1" type="cylinder" fromto="0.02955 0 -0.02 0.02955 0 0.02" size="0.006" material="motor_body"/>
      <geom name="universal_marker_1" type="cylinder" fromto="0 -0.007 0 0 0.007 0" size="0.002" material="joint_marker"/>
      <!-- Shaft: its frame's origin is the tip B_1 = C_1 + S_1 u_1, so slide_1 = S_1; its centre
           of mass sits S0 behind the tip, at C_1 + (S_1 - S0) u_1. -->
      <body name="shaft_1" pos="0.02955 0 0.05884065346340063">
        <joint name="slide_1" type="slide" axis="0 0 1" ref="0.05884065346340063" damping="8.9949e-06"/>
        <!-- Mass m_sh; J_sh22 across the shaft, m_sh r^2/2 about it. -->
        <inertial pos="0 0 -0.05884065346340063" mass="0.0191" diaginertia="1.294578e-05 1.294578e-05 3.0942e-08"/>
        <geom name="shaft_rod_1" type="capsule" fromto="0 0 0 0 0 -0.0623" size="0.0018" material="shaft"/>
        <geom name="pin_marker_1" type="sphere" size="0.0036" material="joint_marker"/>
        <site name="shaft_tip_1" pos="0 0 0" size="0.0015"/>
      </body>
    </body>
    <!-- Leg 2: motor pivot D_2 = A + b r_2 + (e - b) o_2 + (d - a) z. The body's frame: x from D_2
         towards C_2 at home (cos α0 o_2 + sin α0 z), y = z × o_2, z the shaft axis u_2. -->
    <body name="motor_body_2" pos="0.07070231396496159 0.004829999999999956 0.010029999999999997" xyaxes="0.2882536183611428 0.16642330415568918 0.9429809835493034 -0.4999999999999994 0.866025403784439 0">
      <!-- Universal joint: pan_2 about the vertical through D_2 (world z, here in the body's
           axes), then tilt_2 = α_2 about o_2' × z, the body's -y (as the planar motor_pivot). -->
      <joint name="pan_2" type="hinge" axis="0.9429809835493034 0 0.33284660831137874" damping="8.743335953696362e-05"/>
      <joint name="tilt_2" type="hinge" axis="0 -1 0" ref="1.2314756201042427" damping="8.743335953696362e-05"/>
      <!-- Mass m_m at C_2 = D_2 + c (cos α o' + sin α z), isotropic inertia J_m22. -->
      <inertial pos="0.02955 0 0" mass="0.0481" diaginertia="1.11857e-05 1.11857e-05 1.11857e-05"/>
      <geom name="motor_arm_2" type="capsule" fromto="0 0 0 0.02955 0 0" size="0.002" material="motor_body"/>
      <geom name="motor_housing_2" type="cylinder" fromto="0.02955 0 -0.02 0.02955 0 0.02" size="0.006" material="motor_body"/>
      <geom name="universal_marker_2" type="cylinder" fromto="0 -0.007 0 0 0.007 0" size="0.002" material="joint_marker"/>
      <!-- Shaft: its frame's origin is the tip B_2 = C_2 + S_2 u_2, so slide_2 = S_2; its centre
           of mass sits S0 behind the tip, at C_2 + (S_2 - S0) u_2. -->
      <body name="shaft_2" pos="0.02955 0 0.05884065346340063">
        <joint name="slide_2" type="slide" axis="0 0 1" ref="0.05884065346340063" damping="8.9949e-06"/>
        <!-- Mass m_sh; J_sh22 across the shaft, m_sh r^2/2 about it. -->
        <inertial pos="0 0 -0.05884065346340063" mass="0.0191" diaginertia="1.294578e-05 1.294578e-05 3.0942e-08"/>
        <geom name="shaft_rod_2" type="capsule" fromto="0 0 0 0 0 -0.0623" size="0.0018" material="shaft"/>
        <geom name="pin_marker_2" type="sphere" size="0.0036" material="joint_marker"/>
        <site name="shaft_tip_2" pos="0 0 0" size="0.0015"/>
      </body>
    </body>
    </body>
  </worldbody>

  <equality>
    <!-- The pins B_i: shaft tip on the platform, spherical (a connect, undamped: MuJoCo
         cannot damp a connect). solref's time constant is 20 timesteps (20 ms): it only
         pulls a drift back, the loops are held by the impedance 0.9999 of solimp, whose
         leak build_model scales down. A stiffer solref opens the loops wider under RK4. -->
    <connect name="pin_0" site1="shaft_tip_0" site2="platform_pin_0" solref="0.02 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="pin_1" site1="shaft_tip_1" site2="platform_pin_1" solref="0.02 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="pin_2" site1="shaft_tip_2" site2="platform_pin_2" solref="0.02 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>

  <actuator>
    <!-- Linear motors: force F_i [N] on the shaft along +u_i (F_i > 0 extends S_i); the
         reaction acts on the motor body. Unlimited. -->
    <motor name="motor_0" joint="slide_0" gear="1"/>
    <motor name="motor_1" joint="slide_1" gear="1"/>
    <motor name="motor_2" joint="slide_2" gear="1"/>
  </actuator>

  <sensor>
    <!-- The platform's orientation (quaternion, world frame) and body-frame angular velocity. -->
    <framequat name="orientation" objtype="body" objname="platform"/>
    <ballangvel name="angular_velocity" joint="column_ball"/>
    <jointpos name="S0" joint="slide_0"/>
    <jointpos name="S1" joint="slide_1"/>
    <jointpos name="S2" joint="slide_2"/>
    <jointpos name="pan_0" joint="pan_0"/>
    <jointpos name="tilt_0" joint="tilt_0"/>
    <jointpos name="pan_1" joint="pan_1"/>
    <jointpos name="tilt_1" joint="tilt_1"/>
    <jointpos name="pan_2" joint="pan_2"/>
    <jointpos name="tilt_2" joint="tilt_2"/>
    <framepos name="loop_gap_0" objtype="site" objname="shaft_tip_0" reftype="site" refname="platform_pin_0"/>
    <framepos name="loop_gap_1" objtype="site" objname="shaft_tip_1" reftype="site" refname="platform_pin_1"/>
    <framepos name="loop_gap_2" objtype="site" objname="shaft_tip_2" reftype="site" refname="platform_pin_2"/>
    <e_potential name="potential_energy"/>
    <e_kinetic name="kinetic_energy"/>
  </sensor>

  <keyframe>
    <!-- The standard starts at rest (docs/conventions.md §10), loops closed by the closed-form
         inverse kinematics; qpos = (platform quaternion, then pan_i, tilt_i, slide_i per leg).
         load_spec() recomputes each leg's values from the key's orientation. -->
    <key name="home" qpos="1.0 0 0 0 0 1.2314756201042427 0.05884065346340063 0 1.2314756201042427 0.05884065346340063 0 1.2314756201042425 0.05884065346340064"/>
    <key name="roll10" qpos="0.9961946980917455 0.08715574274765817 0 0 -0.010310630254057398 1.1389889096754335 0.06418431097935716 0 1.2844614035837831 0.05657276897949602 -0.005201902141100147 1.282404002774061 0.05624089423941397"/>
    <key name="pitch10" qpos="0.9961946980917455 0 0.08715574274765817 0 0 1.2314756201042427 0.05884065346340063 -0.010372373184396 1.1491725731473634 0.06328797748918201 -0.005140152607149541 1.3247030046323731 0.05491403787812356"/>
    <key name="tilt7_7" qpos="0.996273075820661 0.06093467170257374 0.06093467170257374 -0.003726924179338982 0.0007555240234808667 1.1683344105728928 0.06284249152056952 0.000763162988940614 1.206684299662228 0.060257973180566846 -0.007952692352175245 1.3345076012001045 0.054447491633216966"/>
    <key name="yaw10" qpos="0.9961946980917455 0 0 0.08715574274765817 -0.08859050066914831 1.2011262931412414 0.0550671860545377 -0.08859050066914839 1.2011262931412414 0.0550671860545377 -0.08859050066914846 1.2011262931412412 0.055067186054537705"/>
  </keyframe>
</mujoco>
