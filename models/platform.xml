<!--
  Planar stabilized platform (Rohani et al. 2013, Fig. 1): the mechanism.

  Plane of motion: the paper's (x, y) is MuJoCo's (x, z); z is up. Every hinge turns
  about -y, so a positive angle is counter-clockwise seen from -y (x towards z), as in
  the paper. Units are SI.

  Every physical number here comes from platform_sim.params.Params (the source of truth,
  Table 1 of the paper in SI; models/README.md maps each attribute to its field);
  platform_sim.mjcf.load_spec() rewrites them from Params, and tests/test_mjcf.py checks
  that this file and Params agree. The comments name the fields, not their values.

  The default configuration (qpos0) is the level platform, θ = 0, with the loop closed:
    α0 = α(0) = 1.2314756201042425 rad and S0 = S(0) = 0.058840653463400644 m, from the
  closed form of eqs. (5)-(11): S(θ)² = A − B cos θ + C sin θ, with the constants
  A = e² − c² + (a − d)² + b², B = 2eb, C = 2b(a − d), and α(θ) = atan2(y_B − d, x_B − e)
  − atan2(S, c), where (x_B, y_B) = (b cos θ, a + b sin θ) is the pin B.
  Joint values are absolute: column_pivot = θ, motor_pivot = α, shaft_slide = S.
-->
<mujoco model="platform">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <!-- RK4 at 0.1 ms: the analytic and MuJoCo runs then agree to about 1e-5°.
       The Newton solver only has the loop closure (and, in variants, limits and
       friction) to solve; the tight tolerance keeps its error below the integrator's. -->
  <option timestep="1e-4" integrator="RK4" gravity="0 0 -9.81" solver="Newton"
          iterations="100" tolerance="1e-12">
    <flag contact="disable" energy="enable"/>
  </option>

  <default>
    <default class="platform">
      <geom contype="0" conaffinity="0" density="0"/>
      <joint axis="0 -1 0"/>
    </default>
  </default>

  <asset>
    <!-- Visual only: one colour per role (base, column, platform, motor body, shaft)
         and red joint markers; platform_sim.render's legend reads these. -->
    <material name="base" rgba="0.3 0.3 0.33 1"/>
    <material name="column" rgba="0.55 0.35 0.7 1"/>
    <material name="platform" rgba="0.2 0.45 0.8 1"/>
    <material name="motor_body" rgba="0.9 0.55 0.1 1"/>
    <material name="shaft" rgba="0.82 0.82 0.8 1" specular="0.8" shininess="0.6"/>
    <material name="joint_marker" rgba="0.9 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="platform">
      <!-- The base is fixed, so its mass enters no equation; Pinocchio's MJCF parser needs
           an inertial on every body. Its centre of mass at O keeps MuJoCo's potential
           energy as without it. -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>
      <geom name="base_plate" type="box" pos="0.04 0 -0.003" size="0.065 0.02 0.003" material="base"/>
      <!-- Column O -> A, of height a. -->
      <geom name="column" type="capsule" fromto="0 0 0 0 0 0.05748" size="0.003" material="column"/>
      <!-- Motor bracket under D = (e, d), half height d/2. -->
      <geom name="motor_bracket" type="box" pos="0.08164 0 0.005015" size="0.004 0.006 0.005015" material="base"/>

      <!-- Platform on the column at A = (0, a); its centre of mass is at A (Table 1). -->
      <body name="platform" pos="0 0 0.05748">
        <joint name="column_pivot" type="hinge" damping="7.186609624325915e-07"/>
        <!-- Mass m_p, inertia J_p22 about A. Only the inertia about the hinge axis (y)
             acts in the plane; the other two are set equal to it. -->
        <inertial pos="0 0 0" mass="0.09233" diaginertia="5.387012e-05 5.387012e-05 5.387012e-05"/>
        <geom name="platform_plate" type="box" pos="0 0 0.004" size="0.045 0.03 0.002" material="platform"/>
        <geom name="platform_lug" type="capsule" fromto="0 0 0 0.03599 0 0" size="0.0025" material="platform"/>
        <geom name="column_pivot_marker" type="cylinder" fromto="0 -0.007 0 0 0.007 0" size="0.002" material="joint_marker"/>
        <!-- B = A + b (cos θ, sin θ). -->
        <site name="platform_pin" pos="0.03599 0 0" size="0.0015"/>
      </body>

      <!-- Motor body, pivoting at D = (e, d); its frame's x points D -> C, so it is
           declared turned by α0 about -y, and motor_pivot's ref is α0. -->
      <body name="motor_body" pos="0.08164 0 0.01003" axisangle="0 -1 0 1.2314756201042425">
        <joint name="motor_pivot" type="hinge" ref="1.2314756201042425" damping="8.743335953696362e-05"/>
        <!-- Mass m_m at C = D + c (cos α, sin α), inertia J_m22 about C. -->
        <inertial pos="0.02955 0 0" mass="0.0481" diaginertia="1.11857e-05 1.11857e-05 1.11857e-05"/>
        <geom name="motor_arm" type="capsule" fromto="0 0 0 0.02955 0 0" size="0.002" material="motor_body"/>
        <!-- The housing lies along the shaft axis u (local z) through C. -->
        <geom name="motor_housing" type="cylinder" fromto="0.02955 0 -0.02 0.02955 0 0.02" size="0.006" material="motor_body"/>
        <geom name="motor_pivot_marker" type="cylinder" fromto="0 -0.007 0 0 0.007 0" size="0.002" material="joint_marker"/>

        <!-- Shaft: its frame's origin is the tip B = C + S u, so shaft_slide = S; declared
             at S0 with ref S0. Its centre of mass sits S0 behind the tip, at
             C + (S - S0) u (docs/conventions.md §1). -->
        <body name="shaft" pos="0.02955 0 0.058840653463400644">
          <joint name="shaft_slide" type="slide" axis="0 0 1" ref="0.058840653463400644" damping="8.9949e-06"/>
          <!-- Mass m_sh, inertia J_sh22 about its centre of mass. -->
          <inertial pos="0 0 -0.058840653463400644" mass="0.0191" diaginertia="1.294578e-05 1.294578e-05 1.294578e-05"/>
          <!-- Visual only: 62.3 mm = (min S + max S) / 2 over |θ| <= 25° (S(θ) above),
               which centres the stroke in the motor housing (C ± 20 mm along u), so that
               the rod's back end stays inside it; platform_sim.render recomputes it. -->
          <geom name="shaft_rod" type="capsule" fromto="0 0 0 0 0 -0.0623" size="0.0018" material="shaft"/>
          <geom name="shaft_pin_marker" type="cylinder" fromto="0 -0.007 0 0 0.007 0" size="0.002" material="joint_marker"/>
          <site name="shaft_tip" pos="0 0 0" size="0.0015"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- shaft_pin: the platform-shaft revolute at B. The connect below is that pin; its
         rate is θ̇ - α̇ (the shaft turns with the motor body), so its viscous friction
         c2 goes on this fixed tendon. -->
    <fixed name="shaft_pin" damping="8.743335953696362e-05">
      <joint joint="column_pivot" coef="1"/>
      <joint joint="motor_pivot" coef="-1"/>
    </fixed>
  </tendon>

  <equality>
    <!-- Loop closure at B. solref's time constant is 2 x timestep, the stiffest MuJoCo
         allows without disabling refsafe; solimp's impedance 0.9999 makes the constraint
         almost hard, so the loop stays closed to about 1e-10 m. -->
    <connect name="loop_closure" site1="shaft_tip" site2="platform_pin"
             solref="2e-4 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>

  <actuator>
    <!-- Linear motor: force F [N] on the shaft along +u (F > 0 extends S); the reaction
         acts on the motor body. Unlimited, so the CLI's force reaches it unclipped. -->
    <motor name="motor" joint="shaft_slide" gear="1"/>
  </actuator>

  <sensor>
    <jointpos name="theta" joint="column_pivot"/>
    <jointpos name="alpha" joint="motor_pivot"/>
    <jointpos name="S" joint="shaft_slide"/>
    <jointvel name="theta_dot" joint="column_pivot"/>
    <!-- The loop's gap: the shaft tip in the platform pin's frame [m]; zero when closed. -->
    <framepos name="loop_gap" objtype="site" objname="shaft_tip" reftype="site" refname="platform_pin"/>
    <e_potential name="potential_energy"/>
    <e_kinetic name="kinetic_energy"/>
  </sensor>

  <keyframe>
    <!-- The standard starts (paper §5) at rest: fall and push from θ = −13°, pull from
         +13°; qpos = (θ, α(θ), S(θ)) by the closed form above, so the loop is closed.
         `python -m mujoco.viewer --mjcf=models/scene.xml` lists them; load_spec()
         recomputes α and S from Params. -->
    <key name="start_-13deg" qpos="-0.22689280275926285 1.3751590119600183 0.05333409938790736"/>
    <key name="start_+13deg" qpos="0.22689280275926285 1.1176391558533783 0.06619021653189236"/>
  </keyframe>
</mujoco>
