<!-- A planar walker with MuJoCo's own muscles: the "native original" that hill_mj converts in
  benchmarks/real_model.py and tests/test_leg.py. A pelvis free to move in the sagittal plane (rootx,
  rootz, rooty), a torso on a lumbar hinge, two legs (hip, knee, ankle hinges; positive = flexion,
  dorsiflexion at the ankle) with 9 muscles each on spatial tendons (two wrapping over the knee's
  patellar cylinder), 2 trunk muscles, feet and limbs in contact with the floor, plus other actuators:
  position servos on the shoulders and a motor on the lumbar joint. SI units (m, kg, s, N). Muscle
  forces are of the order of OpenSim gait models' (Delp 1990); they are not fitted to anyone. Each
  muscle's lengthrange is set (MuJoCo's own computation does not converge for the wrapping rectus
  femoris) so that, as MuJoCo reads it (operating range 0.75-1.05 of the optimal fibre length), the
  fibres are at their optimal length in the initial pose and the optimal length is the tendon's
  excursion over the joints' ranges / 0.8, at most 0.8 of the tendon's initial length. -->
<mujoco model="leg">
  <compiler angle="degree"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <joint damping="0.5" armature="0.01"/>
    <geom rgba="0.8 0.7 0.6 1" friction="1 0.005 0.0001"/>
    <site size="0.008" rgba="0.9 0.2 0.2 1"/>
    <tendon width="0.006" rgba="0.8 0.2 0.2 1"/>
    <muscle ctrllimited="true" ctrlrange="0 1"/>
    <default class="wrap">
      <geom type="cylinder" rgba="0.5 0.5 0.9 0.3" contype="0" conaffinity="0" mass="0" euler="90 0 0"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="10 2 0.1" rgba="0.9 0.9 0.9 1"/>
    <body name="pelvis" pos="0 0 1.0">
      <joint name="rootx" type="slide" axis="1 0 0" damping="0" armature="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" damping="0" armature="0"/>
      <joint name="rooty" type="hinge" axis="0 -1 0" damping="0" armature="0"/>
      <geom name="pelvis" type="box" size="0.09 0.15 0.07" mass="10"/>
      <site name="es_o" pos="-0.07 0 0.06"/>
      <site name="ra_o" pos="0.08 0 0.03"/>
      <site name="ilio_o_r" pos="0.06 -0.1 0.08"/>
      <site name="glut_o_r" pos="-0.09 -0.1 0.05"/>
      <site name="ham_o_r" pos="-0.07 -0.1 -0.05"/>
      <site name="rf_o_r" pos="0.07 -0.1 -0.02"/>
      <site name="ilio_o_l" pos="0.06 0.1 0.08"/>
      <site name="glut_o_l" pos="-0.09 0.1 0.05"/>
      <site name="ham_o_l" pos="-0.07 0.1 -0.05"/>
      <site name="rf_o_l" pos="0.07 0.1 -0.02"/>
      <body name="torso" pos="0 0 0.1">
        <joint name="lumbar" type="hinge" axis="0 -1 0" range="-30 60"/>
        <geom name="torso" type="capsule" fromto="0 0 0.05 0 0 0.45" size="0.12" mass="30"/>
        <geom name="head" type="sphere" pos="0 0 0.65" size="0.1" mass="5"/>
        <site name="es_i" pos="-0.12 0 0.25"/>
        <site name="ra_i" pos="0.12 0 0.3"/>
        <body name="arm_l" pos="0 0.2 0.45">
          <joint name="shoulder_l" type="hinge" axis="0 -1 0" range="-60 150"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.55" size="0.04" mass="3.5"/>
        </body>
        <body name="arm_r" pos="0 -0.2 0.45">
          <joint name="shoulder_r" type="hinge" axis="0 -1 0" range="-60 150"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.55" size="0.04" mass="3.5"/>
        </body>
      </body>
      <!-- left leg -->
      <body name="thigh_l" pos="0 0.1 -0.05">
        <joint name="hip_l" type="hinge" axis="0 -1 0" range="-30 120"/>
        <geom name="thigh_l" type="capsule" fromto="0 0 0 0 0 -0.43" size="0.06" mass="8"/>
        <site name="ilio_i_l" pos="0.03 0 -0.08"/>
        <site name="glut_i_l" pos="-0.05 0 -0.12"/>
        <site name="vas_o_l" pos="0.05 0 -0.2"/>
        <site name="bfsh_o_l" pos="-0.04 0 -0.25"/>
        <site name="gas_o_l" pos="-0.03 0 -0.41"/>
        <geom name="patella_l" class="wrap" pos="0 0 -0.45" size="0.045 0.04"/>
        <site name="patella_side_l" pos="0.08 0 -0.45"/>
        <body name="shank_l" pos="0 0 -0.45">
          <joint name="knee_l" type="hinge" axis="0 1 0" range="0 140"/>
          <geom name="shank_l" type="capsule" fromto="0 0 -0.02 0 0 -0.41" size="0.045" mass="3.5"/>
          <site name="ham_i_l" pos="-0.04 0 -0.07"/>
          <site name="knee_ext_i_l" pos="0.05 0 -0.08"/>
          <site name="bfsh_i_l" pos="-0.04 0 -0.05"/>
          <site name="gas_via_l" pos="-0.06 0 -0.15"/>
          <site name="sol_o_l" pos="-0.03 0 -0.15"/>
          <site name="ta_o_l" pos="0.035 0 -0.12"/>
          <site name="ta_via_l" pos="0.05 0 -0.4"/>
          <body name="foot_l" pos="0 0 -0.45">
            <joint name="ankle_l" type="hinge" axis="0 -1 0" range="-50 30"/>
            <geom name="foot_l" type="box" pos="0.06 0 -0.03" size="0.12 0.05 0.025" mass="1.2"/>
            <site name="calc_l" pos="-0.06 0 -0.01"/>
            <site name="ta_i_l" pos="0.08 0 0.0"/>
          </body>
        </body>
      </body>
      <!-- right leg: the left one mirrored -->
      <body name="thigh_r" pos="0 -0.1 -0.05">
        <joint name="hip_r" type="hinge" axis="0 -1 0" range="-30 120"/>
        <geom name="thigh_r" type="capsule" fromto="0 0 0 0 0 -0.43" size="0.06" mass="8"/>
        <site name="ilio_i_r" pos="0.03 0 -0.08"/>
        <site name="glut_i_r" pos="-0.05 0 -0.12"/>
        <site name="vas_o_r" pos="0.05 0 -0.2"/>
        <site name="bfsh_o_r" pos="-0.04 0 -0.25"/>
        <site name="gas_o_r" pos="-0.03 0 -0.41"/>
        <geom name="patella_r" class="wrap" pos="0 0 -0.45" size="0.045 0.04"/>
        <site name="patella_side_r" pos="0.08 0 -0.45"/>
        <body name="shank_r" pos="0 0 -0.45">
          <joint name="knee_r" type="hinge" axis="0 1 0" range="0 140"/>
          <geom name="shank_r" type="capsule" fromto="0 0 -0.02 0 0 -0.41" size="0.045" mass="3.5"/>
          <site name="ham_i_r" pos="-0.04 0 -0.07"/>
          <site name="knee_ext_i_r" pos="0.05 0 -0.08"/>
          <site name="bfsh_i_r" pos="-0.04 0 -0.05"/>
          <site name="gas_via_r" pos="-0.06 0 -0.15"/>
          <site name="sol_o_r" pos="-0.03 0 -0.15"/>
          <site name="ta_o_r" pos="0.035 0 -0.12"/>
          <site name="ta_via_r" pos="0.05 0 -0.4"/>
          <body name="foot_r" pos="0 0 -0.45">
            <joint name="ankle_r" type="hinge" axis="0 -1 0" range="-50 30"/>
            <geom name="foot_r" type="box" pos="0.06 0 -0.03" size="0.12 0.05 0.025" mass="1.2"/>
            <site name="calc_r" pos="-0.06 0 -0.01"/>
            <site name="ta_i_r" pos="0.08 0 0.0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="erector_spinae"><site site="es_o"/><site site="es_i"/></spatial>
    <spatial name="rectus_abdominis"><site site="ra_o"/><site site="ra_i"/></spatial>
    <spatial name="iliopsoas_l"><site site="ilio_o_l"/><site site="ilio_i_l"/></spatial>
    <spatial name="gluteus_l"><site site="glut_o_l"/><site site="glut_i_l"/></spatial>
    <spatial name="hamstrings_l"><site site="ham_o_l"/><site site="ham_i_l"/></spatial>
    <spatial name="rectus_femoris_l"><site site="rf_o_l"/><geom geom="patella_l" sidesite="patella_side_l"/><site site="knee_ext_i_l"/></spatial>
    <spatial name="vasti_l"><site site="vas_o_l"/><geom geom="patella_l" sidesite="patella_side_l"/><site site="knee_ext_i_l"/></spatial>
    <spatial name="biceps_short_l"><site site="bfsh_o_l"/><site site="bfsh_i_l"/></spatial>
    <spatial name="gastrocnemius_l"><site site="gas_o_l"/><site site="gas_via_l"/><site site="calc_l"/></spatial>
    <spatial name="soleus_l"><site site="sol_o_l"/><site site="calc_l"/></spatial>
    <spatial name="tibialis_l"><site site="ta_o_l"/><site site="ta_via_l"/><site site="ta_i_l"/></spatial>
    <spatial name="iliopsoas_r"><site site="ilio_o_r"/><site site="ilio_i_r"/></spatial>
    <spatial name="gluteus_r"><site site="glut_o_r"/><site site="glut_i_r"/></spatial>
    <spatial name="hamstrings_r"><site site="ham_o_r"/><site site="ham_i_r"/></spatial>
    <spatial name="rectus_femoris_r"><site site="rf_o_r"/><geom geom="patella_r" sidesite="patella_side_r"/><site site="knee_ext_i_r"/></spatial>
    <spatial name="vasti_r"><site site="vas_o_r"/><geom geom="patella_r" sidesite="patella_side_r"/><site site="knee_ext_i_r"/></spatial>
    <spatial name="biceps_short_r"><site site="bfsh_o_r"/><site site="bfsh_i_r"/></spatial>
    <spatial name="gastrocnemius_r"><site site="gas_o_r"/><site site="gas_via_r"/><site site="calc_r"/></spatial>
    <spatial name="soleus_r"><site site="sol_o_r"/><site site="calc_r"/></spatial>
    <spatial name="tibialis_r"><site site="ta_o_r"/><site site="ta_via_r"/><site site="ta_i_r"/></spatial>
  </tendon>
  <actuator>
    <position name="shoulder_l" joint="shoulder_l" kp="100" kv="10" ctrlrange="-1 2.5"/>
    <muscle name="erector_spinae" tendon="erector_spinae" lengthrange="0.2587 0.3014" force="2500"/>
    <muscle name="rectus_abdominis" tendon="rectus_abdominis" lengthrange="0.3388 0.3789" force="1500"/>
    <muscle name="iliopsoas_l" tendon="iliopsoas_l" lengthrange="0.1697 0.2206" force="1500"/>
    <muscle name="gluteus_l" tendon="gluteus_l" lengthrange="0.1970 0.2289" force="1500"/>
    <muscle name="hamstrings_l" tendon="hamstrings_l" lengthrange="0.4421 0.5367" force="2500"/>
    <muscle name="rectus_femoris_l" tendon="rectus_femoris_l" lengthrange="0.4607 0.5803" force="1200"/>
    <muscle name="vasti_l" tendon="vasti_l" lengthrange="0.2827 0.3395" force="5000"/>
    <muscle name="biceps_short_l" tendon="biceps_short_l" lengthrange="0.2158 0.2568" force="600"/>
    <muscle name="gastrocnemius_l" tendon="gastrocnemius_l" lengthrange="0.4527 0.5123" force="2500"/>
    <muscle name="soleus_l" tendon="soleus_l" lengthrange="0.2870 0.3163" force="4000"/>
    <muscle name="tibialis_l" tendon="tibialis_l" lengthrange="0.3107 0.3443" force="1400"/>
    <muscle name="iliopsoas_r" tendon="iliopsoas_r" lengthrange="0.1697 0.2206" force="1500"/>
    <muscle name="gluteus_r" tendon="gluteus_r" lengthrange="0.1970 0.2289" force="1500"/>
    <muscle name="hamstrings_r" tendon="hamstrings_r" lengthrange="0.4421 0.5367" force="2500"/>
    <muscle name="rectus_femoris_r" tendon="rectus_femoris_r" lengthrange="0.4607 0.5803" force="1200"/>
    <muscle name="vasti_r" tendon="vasti_r" lengthrange="0.2827 0.3395" force="5000"/>
    <muscle name="biceps_short_r" tendon="biceps_short_r" lengthrange="0.2158 0.2568" force="600"/>
    <muscle name="gastrocnemius_r" tendon="gastrocnemius_r" lengthrange="0.4527 0.5123" force="2500"/>
    <muscle name="soleus_r" tendon="soleus_r" lengthrange="0.2870 0.3163" force="4000"/>
    <muscle name="tibialis_r" tendon="tibialis_r" lengthrange="0.3107 0.3443" force="1400"/>
    <position name="shoulder_r" joint="shoulder_r" kp="100" kv="10" ctrlrange="-1 2.5"/>
    <motor name="lumbar_assist" joint="lumbar" gear="50" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
