<!--
  Humanoid leg at human scale for reducer co-simulation (sagittal plane).

  Anthropometry: D. A. Winter, "Biomechanics and Motor Control of Human Movement",
  4th ed., Wiley 2009, Table 4.1 (segment mass / total mass, centre of mass from the
  proximal end / segment length, radius of gyration about the CoM / segment length)
  and Fig. 4.1 (segment lengths / height H). Subject (chosen): M = 75 kg, H = 1.75 m.

    segment  mass frac  length   CoM frac  rho_cg frac  ->  m [kg]   L [m]   I_cg [kg m^2]
    thigh    0.100      0.245H   0.433     0.323            7.5000   0.4287  0.14384
    shank    0.0465     0.246H   0.433     0.302            3.4875   0.4305  0.05895
    foot     0.0145     0.152H   0.50      0.475            1.0875   0.2660  0.01736
    pelvis   HAT 0.678 M shared by two legs: 0.339 M = 25.425 kg on a vertical guide
  Ankle height 0.039H = 0.068 m, foot width 0.055H = 0.096 m (Fig. 4.1). The foot
  segment length is taken as the foot length 0.152H (simplification, chosen); the
  ankle sits a quarter of the foot length in front of the heel (chosen). Inertias
  about the other two axes are set equal to the pitch inertia (only pitch moves).

  Joints: hip and ankle pitch are "extension -" / "flexion +" about -y, the knee about +y,
  so positive angles are hip flexion, knee flexion and ankle dorsiflexion, and the foot
  stays flat when ankle = knee - hip. Actuators: the knee is driven through the reducer
  FMU by <motor gear="1"> (ctrl = tau_out of the FMU, the rotor inertia lives in the
  FMU); hip and ankle are ideal MuJoCo motors with gear N and armature J_rotor N^2.
  Style after MuJoCo Menagerie: defaults classes, named sensors, cameras.
-->
<mujoco model="humanoid_leg">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <default class="leg">
      <joint type="hinge" damping="0.05" frictionloss="0" armature="0"/>
      <geom type="capsule" rgba="0.55 0.6 0.7 1" contype="0" conaffinity="0"/>
      <default class="ideal_joint">
        <!-- armature = rotor 4.96e-5 kg m^2 (Menagerie G1 knee 0.0251 / 22.5^2) x 25^2 -->
        <joint armature="0.031"/>
      </default>
      <default class="foot_sole">
        <geom type="box" rgba="0.3 0.3 0.35 1" contype="1" conaffinity="1" friction="1.0 0.005 0.0001"
              solref="0.004 1" solimp="0.95 0.99 0.001"/>
      </default>
    </default>
    <motor ctrllimited="false"/>
  </default>

  <worldbody>
    <light name="key" pos="0.5 -1.5 2.0" dir="-0.3 1 -1"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.85 0.85 0.8 1" contype="1" conaffinity="1"/>
    <camera name="side" pos="0.15 -2.2 0.6" xyaxes="1 0 0 0 0 1"/>
    <camera name="track" mode="trackcom" pos="0 -2.2 0.6" xyaxes="1 0 0 0 0 1"/>

    <body name="pelvis" pos="0 0 0.927">
      <joint name="slide" type="slide" axis="0 0 1" damping="1"/>
      <inertial pos="0 0 0" mass="25.425" diaginertia="0.5 0.5 0.5"/>
      <geom type="box" size="0.1 0.12 0.06" rgba="0.4 0.45 0.55 1" contype="0" conaffinity="0"/>

      <body name="thigh" pos="0 0 0">
        <joint name="hip" class="ideal_joint" axis="0 -1 0" range="-0.5 2.2"/>
        <inertial pos="0 0 -0.1856" mass="7.5" diaginertia="0.14384 0.14384 0.02"/>
        <geom class="leg" fromto="0 0 0 0 0 -0.4287" size="0.06"/>

        <body name="shank" pos="0 0 -0.4287">
          <joint name="knee" class="leg" axis="0 1 0" range="-0.05 2.4"/>
          <inertial pos="0 0 -0.1864" mass="3.4875" diaginertia="0.05895 0.05895 0.006"/>
          <geom class="leg" fromto="0 0 0 0 0 -0.4305" size="0.045"/>

          <body name="foot" pos="0 0 -0.4305">
            <joint name="ankle" class="ideal_joint" axis="0 -1 0" range="-0.9 0.7"/>
            <inertial pos="0.0665 0 -0.034" mass="1.0875" diaginertia="0.01736 0.01736 0.01736"/>
            <geom name="sole" class="foot_sole" pos="0.0665 0 -0.034" size="0.133 0.048 0.034"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- swing scenarios lock the pelvis on its guide (enabled by the master) -->
    <joint name="pelvis_lock" joint1="slide" polycoef="0 0 0 0 0" active="false"/>
  </equality>

  <actuator>
    <motor name="hip" joint="hip" gear="25"/>
    <motor name="knee" joint="knee" gear="1"/>
    <motor name="ankle" joint="ankle" gear="25"/>
  </actuator>

  <sensor>
    <jointpos name="hip_pos" joint="hip"/>
    <jointpos name="knee_pos" joint="knee"/>
    <jointpos name="ankle_pos" joint="ankle"/>
    <jointvel name="hip_vel" joint="hip"/>
    <jointvel name="knee_vel" joint="knee"/>
    <jointvel name="ankle_vel" joint="ankle"/>
    <actuatorfrc name="hip_frc" actuator="hip"/>
    <actuatorfrc name="knee_frc" actuator="knee"/>
    <actuatorfrc name="ankle_frc" actuator="ankle"/>
    <jointpos name="pelvis_height" joint="slide"/>
  </sensor>
</mujoco>
