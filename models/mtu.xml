<!-- The muscle–tendon unit (MTU) rig: one end fixed, the other end on a slider.

  Units are the Hill model's normalised ones (see hill_mj/physics/units.py): one length unit is L0, the
  MTU's initial length, and one force unit is 1 mN/mm² of muscle stress.

  The slide joint `length` has ref = 1, so its qpos IS the MTU length in L0 (1 at reset), and the
  fixed tendon `mtu` (coef 1) has that same length. hill_mj.models.mtu adds the Hill muscle to
  the tendon with MjSpec. The joint's armature stands for the inertia of the length-clamp motor
  (an ergometer): it is so large that the muscle force cannot move the end within a time step,
  so the clamp, which writes qpos and qvel at every step, holds the length exactly. -->
<mujoco model="mtu">
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <site name="origin" pos="0 0 0" size="0.02"/>
    <body name="end" pos="1 0 0">
      <joint name="length" type="slide" axis="1 0 0" ref="1" armature="1e9"/>
      <geom name="end" type="sphere" size="0.02" mass="0.001"/>
    </body>
  </worldbody>
  <tendon>
    <fixed name="mtu">
      <joint joint="length" coef="1"/>
    </fixed>
  </tendon>
</mujoco>
