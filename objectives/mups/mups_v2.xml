<!-- MUPS v2 monoped (facts §1): URDF inertias and collision shapes, torso on a planar gantry.
     The gantry is three joints on the Torso body itself (slide x, slide z, pitch hinge) so that
     no extra mass moves with the robot; base position = Torso origin = hip joint. Box and
     cylinder sizes are half-extents (URDF gives full extents). Restitution (0.8 in the
     original) has no MuJoCo counterpart: contacts are soft and critically damped (solref). -->
<mujoco model="mups_v2">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <!-- Contacts (the simulator no longer overrides them; objective.sim.contact_solref can): solref
         0.01 s is the stiffest time constant at dt 0.005 (2 dt). A landing foot (~2.4 m/s) travels
         ~12 mm per step before a reactive contact sees it, so it sinks up to ~14 mm for one or two
         steps; stiffer solimp/solref only add bounces (one-step stances 122 -> 218..776 over 256
         designs) and a foot margin makes the foot stand on it (+0.9 mm at margin 2 mm, +10 mm at
         15 mm) and breaks the knee-limit bound. Measured: python -m objectives.mups.fidelity. -->
    <geom friction="1 0.005 0.0001" solref="0.01 1" solimp="0.9 0.95 0.001" condim="3"/>
    <joint damping="0" frictionloss="0"/>
    <!-- Hip and Knee limits (facts §1.2: hard in PhysX). A reactive limit acts only once the joint is
         past the range, i.e. a whole 5 ms step late: at the knee's 15 rad/s that is ~0.08 rad. So
         the limit looks ahead by margin 0.09 rad, with an impedance that is ~0 at the margin's edge
         and rises to 0.99 at the range itself (solimp width = margin, midpoint 0.75, power 2): a
         slow joint still reaches the range, a fast one is braked before it; solreflimit 0.01 s is
         the stiffest time constant at dt 0.005 (2 dt). Measured: python -m objectives.mups.fidelity. -->
    <default class="leg_joint">
      <joint armature="0.01" margin="0.09" solreflimit="0.01 1" solimplimit="0.0001 0.99 0.09 0.75 2"/>
    </default>
  </default>

  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="Torso" pos="0 0 0">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="-3.47978e-5 0 0.0123233506" mass="0.691606304" diaginertia="3.86050e-4 5.16450e-3 4.83980e-3"/>
      <geom name="torso" type="box" size="0.325 0.01 0.0075" pos="0 0.0025 0.060"/>
      <body name="Front_Weight" pos="0.30 0 0.08">
        <inertial pos="0 0 0" mass="0.252" diaginertia="1.3e-4 1.3e-4 2.55e-4"/>
        <geom name="front_weight" type="cylinder" size="0.04 0.01"/>
      </body>
      <body name="Back_Weight" pos="-0.30 0 0.08">
        <inertial pos="0 0 0" mass="0.252" diaginertia="1.3e-4 1.3e-4 2.55e-4"/>
        <geom name="back_weight" type="cylinder" size="0.04 0.01"/>
      </body>
      <body name="Thigh" pos="0 0 0">
        <joint name="Hip" class="leg_joint" type="hinge" axis="0 1 0" range="-0.60 1.57"/>
        <inertial pos="-0.0026650866 0 -0.0184404554" mass="0.680521374" diaginertia="1.21568e-3 1.56424e-3 4.04763e-4"/>
        <geom name="thigh" type="box" size="0.03 0.015 0.09" pos="-0.017 0 -0.085"/>
        <body name="Shank" pos="0 0 -0.22">
          <joint name="Knee" class="leg_joint" type="hinge" axis="0 1 0" range="-2.6 -1.3"/>
          <inertial pos="0.0091715795 0 -0.1042827124" mass="0.061349377" diaginertia="1.62590e-4 1.66902e-4 8.47093e-6"/>
          <geom name="shank" type="box" size="0.01 0.005 0.085" pos="0.01 0 -0.11" euler="0 -0.13 0"/>
          <body name="Foot" pos="0.019174 0 -0.21916">
            <inertial pos="-1.57588e-4 0 -8.93727e-4" mass="0.012296155" diaginertia="2.77122e-6 2.76529e-6 2.95606e-6"/>
            <geom name="foot" type="cylinder" size="0.02 0.025" euler="1.5708 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- PD motors: force = kp (target - q) - kd qdot, clipped to the URDF effort; kp/kd are set by
       the simulator from its gain setting. The spring actuators carry the UPS torque (and the
       part of the motor+spring clip the motor clip does not already apply). -->
  <actuator>
    <general name="hip_pd" joint="Hip" gainprm="40" biastype="affine" biasprm="0 -40 -1" forcerange="-35 35"/>
    <general name="knee_pd" joint="Knee" gainprm="40" biastype="affine" biasprm="0 -40 -1" forcerange="-35 35"/>
    <motor name="knee_spring" joint="Knee"/>
  </actuator>

  <sensor>
    <contact name="foot_contact" body1="Foot" data="force" reduce="netforce"/>
    <contact name="torso_contact" body1="Torso" data="force" reduce="netforce"/>
    <contact name="front_weight_contact" body1="Front_Weight" data="force" reduce="netforce"/>
    <contact name="back_weight_contact" body1="Back_Weight" data="force" reduce="netforce"/>
    <contact name="thigh_contact" body1="Thigh" data="force" reduce="netforce"/>
    <contact name="shank_contact" body1="Shank" data="force" reduce="netforce"/>
    <subtreeangmom name="angmom" body="Torso"/>
    <subtreecom name="com" body="Torso"/>
  </sensor>
</mujoco>
