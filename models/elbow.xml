<!-- A single-joint arm: a fixed upper arm, a forearm on an elbow hinge, a load in the hand, gravity on.
  Two spatial tendons stand for the muscle–tendon paths: a flexor in front of the elbow, wrapping over
  a cylinder at the joint, and an extensor behind it, wrapping over the olecranon. hill_mj.models.elbow
  attaches a Hill muscle to each. SI units (m, kg, s). At qpos = 0 the elbow is flexed 90 degrees
  (forearm horizontal); positive angles flex further. -->
<mujoco model="elbow">
  <compiler angle="degree"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <geom rgba="0.8 0.7 0.6 1"/>
    <site size="0.006" rgba="0.9 0.2 0.2 1"/>
  </default>
  <worldbody>
    <light pos="0 -1 1" dir="0 1 -1"/>
    <body name="humerus" pos="0 0 0">
      <geom name="humerus" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="2"/>
      <site name="flexor_origin" pos="0.03 0 -0.02"/>
      <site name="extensor_origin" pos="-0.03 0 -0.06"/>
      <body name="forearm" pos="0 0 -0.3">
        <joint name="elbow" type="hinge" axis="0 -1 0" range="-60 60" damping="0.05"/>
        <geom name="forearm" type="capsule" fromto="0 0 0 0.28 0 0" size="0.022" mass="1.2"/>
        <geom name="elbow_wrap" type="cylinder" pos="0 0 0" euler="90 0 0" size="0.035 0.03" rgba="0.5 0.5 0.9 0.4" contype="0" conaffinity="0" mass="0"/>
        <geom name="olecranon" type="cylinder" pos="0 0 0" euler="90 0 0" size="0.025 0.03" rgba="0.5 0.9 0.5 0.4" contype="0" conaffinity="0" mass="0"/>
        <site name="flexor_insertion" pos="0.04 0 0.015"/>
        <site name="extensor_insertion" pos="-0.03 0 0"/>
        <site name="flexor_side" pos="0.03 0 0.04"/>
        <site name="extensor_side" pos="-0.04 0 -0.01"/>
        <body name="hand" pos="0.3 0 0">
          <geom name="load" type="sphere" size="0.04" mass="2" rgba="0.3 0.3 0.3 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="flexor_path" width="0.006" rgba="0.8 0.2 0.2 1">
      <site site="flexor_origin"/>
      <geom geom="elbow_wrap" sidesite="flexor_side"/>
      <site site="flexor_insertion"/>
    </spatial>
    <spatial name="extensor_path" width="0.006" rgba="0.2 0.4 0.8 1">
      <site site="extensor_origin"/>
      <geom geom="olecranon" sidesite="extensor_side"/>
      <site site="extensor_insertion"/>
    </spatial>
  </tendon>
</mujoco>
