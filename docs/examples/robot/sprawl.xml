<!-- "sprawl": a small four-legged robot (8 hinge joints: hip yaw + knee per leg), for the
     new-robot example of docs/extending.md. Model of our own; units SI. -->
<mujoco model="sprawl">
  <compiler angle="degree"/>
  <option timestep="0.01" integrator="RK4"/>
  <default>
    <joint damping="0.5" armature="0.01" limited="true"/>
    <geom type="capsule" size="0.04" density="600" friction="1 0.5 0.5" rgba="0.4 0.5 0.7 1"/>
    <motor ctrlrange="-1 1" ctrllimited="true" gear="60"/>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="40 40 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="torso" pos="0 0 0.45">
      <freejoint name="root"/>
      <geom name="torso" type="box" size="0.25 0.15 0.05"/>
      <body name="fl" pos="0.25 0.15 0">
        <joint name="fl_hip" type="hinge" axis="0 0 1" range="-40 40"/>
        <geom fromto="0 0 0 0.2 0.2 0"/>
        <body pos="0.2 0.2 0">
          <joint name="fl_knee" type="hinge" axis="-1 1 0" range="30 90"/>
          <geom fromto="0 0 0 0.25 0.25 -0.3"/>
        </body>
      </body>
      <body name="fr" pos="0.25 -0.15 0">
        <joint name="fr_hip" type="hinge" axis="0 0 1" range="-40 40"/>
        <geom fromto="0 0 0 0.2 -0.2 0"/>
        <body pos="0.2 -0.2 0">
          <joint name="fr_knee" type="hinge" axis="1 1 0" range="30 90"/>
          <geom fromto="0 0 0 0.25 -0.25 -0.3"/>
        </body>
      </body>
      <body name="rl" pos="-0.25 0.15 0">
        <joint name="rl_hip" type="hinge" axis="0 0 1" range="-40 40"/>
        <geom fromto="0 0 0 -0.2 0.2 0"/>
        <body pos="-0.2 0.2 0">
          <joint name="rl_knee" type="hinge" axis="-1 -1 0" range="30 90"/>
          <geom fromto="0 0 0 -0.25 0.25 -0.3"/>
        </body>
      </body>
      <body name="rr" pos="-0.25 -0.15 0">
        <joint name="rr_hip" type="hinge" axis="0 0 1" range="-40 40"/>
        <geom fromto="0 0 0 -0.2 -0.2 0"/>
        <body pos="-0.2 -0.2 0">
          <joint name="rr_knee" type="hinge" axis="1 -1 0" range="30 90"/>
          <geom fromto="0 0 0 -0.25 -0.25 -0.3"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="fl_hip"/> <motor joint="fl_knee"/>
    <motor joint="fr_hip"/> <motor joint="fr_knee"/>
    <motor joint="rl_hip"/> <motor joint="rl_knee"/>
    <motor joint="rr_hip"/> <motor joint="rr_knee"/>
  </actuator>
</mujoco>
