<!--
  ampbench's own Unitree Go2 model, written from shared/go2_facts.md (the published
  kinematic and inertial numbers of the robot). Primitive geometry only.

  Simplification: the inertias are the published principal (diagonal) inertias placed in the
  body axes; the published principal axes are slightly rotated from the body axes.

  Collision: only robot-vs-ground contacts exist (robot geoms contype=0 conaffinity=1, the
  ground added by ampbench.envs.go2.model has contype=1 conaffinity=0); no self-collision.
  Feet (spheres) carry the weight; trunk, thighs and calves also touch the ground so that
  touch sensors can report base/thigh contacts (termination) and thigh/calf contacts
  (collision penalty). Hips and head are visual only.

  Joint damping and friction loss are left out (the PD law of the position servos provides
  the damping; friction loss would add constraint rows to every world at every step).
  The ground, terrain and solver tuning are added by ampbench.envs.go2.model.
-->
<mujoco model="go2">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="Euler" cone="pyramidal" iterations="10" ls_iterations="20"/>

  <default>
    <default class="go2">
      <joint armature="0.01" damping="0" frictionloss="0"/>
      <geom contype="0" conaffinity="1" condim="3" friction="0.8 0.005 0.0001"/>
      <site group="5" rgba="1 0 0 0.1"/>
      <position kp="20" kv="0.5"/>
      <default class="hip">
        <joint axis="1 0 0" range="-1.0472 1.0472"/>
        <position forcerange="-23.7 23.7"/>
      </default>
      <default class="thigh_front">
        <joint axis="0 1 0" range="-1.5708 3.4907"/>
      </default>
      <default class="thigh_rear">
        <joint axis="0 1 0" range="-0.5236 4.5379"/>
      </default>
      <default class="calf">
        <joint axis="0 1 0" range="-2.7227 -0.83776"/>
        <position forcerange="-45.43 45.43"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="1" density="0" rgba="0.2 0.2 0.2 1"/>
      </default>
      <default class="link">
        <geom group="3" density="0" rgba="0.6 0.6 0.6 1"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.022" group="3" density="0" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="touch">
        <site group="5"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.445" childclass="go2">
      <freejoint name="root"/>
      <inertial pos="0.021112 0 -0.005366" mass="6.921" diaginertia="0.107027 0.0980771 0.0244531"/>
      <geom name="trunk" class="link" type="box" size="0.1881 0.04675 0.057"/>
      <geom name="head" class="visual" type="cylinder" size="0.05 0.045" pos="0.285 0 0.01" zaxis="0 1 0"/>
      <site name="base_touch" class="touch" type="box" size="0.1981 0.05675 0.067"/>
      <site name="imu" pos="0 0 0"/>
      <body name="FL_hip" pos="0.1934 0.0465 0">
        <inertial pos="-0.0054 0.00194 -0.000105" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="FL_hip" class="hip"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 0.08 0" zaxis="0 1 0"/>
        <body name="FL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="FL_thigh" class="thigh_front"/>
          <geom name="FL_thigh_geom" class="link" type="box" size="0.017 0.01225 0.1065" pos="0 0 -0.1065"/>
          <site name="FL_thigh_touch" class="touch" type="box" size="0.027 0.02225 0.1165" pos="0 0 -0.1065"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="FL_calf" class="calf"/>
            <geom name="FL_calf_geom" class="link" type="capsule" size="0.012" fromto="0 0 0 0 0 -0.16"/>
            <site name="FL_calf_touch" class="touch" type="capsule" size="0.022" fromto="0 0 0 0 0 -0.16"/>
            <geom name="FL_foot" class="foot" pos="-0.002 0 -0.213"/>
            <site name="FL_foot_touch" class="touch" type="sphere" size="0.032" pos="-0.002 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.1934 -0.0465 0">
        <inertial pos="-0.0054 -0.00194 -0.000105" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="FR_hip" class="hip"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 -0.08 0" zaxis="0 1 0"/>
        <body name="FR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="FR_thigh" class="thigh_front"/>
          <geom name="FR_thigh_geom" class="link" type="box" size="0.017 0.01225 0.1065" pos="0 0 -0.1065"/>
          <site name="FR_thigh_touch" class="touch" type="box" size="0.027 0.02225 0.1165" pos="0 0 -0.1065"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="FR_calf" class="calf"/>
            <geom name="FR_calf_geom" class="link" type="capsule" size="0.012" fromto="0 0 0 0 0 -0.16"/>
            <site name="FR_calf_touch" class="touch" type="capsule" size="0.022" fromto="0 0 0 0 0 -0.16"/>
            <geom name="FR_foot" class="foot" pos="-0.002 0 -0.213"/>
            <site name="FR_foot_touch" class="touch" type="sphere" size="0.032" pos="-0.002 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.1934 0.0465 0">
        <inertial pos="0.0054 0.00194 -0.000105" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="RL_hip" class="hip"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 0.08 0" zaxis="0 1 0"/>
        <body name="RL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="RL_thigh" class="thigh_rear"/>
          <geom name="RL_thigh_geom" class="link" type="box" size="0.017 0.01225 0.1065" pos="0 0 -0.1065"/>
          <site name="RL_thigh_touch" class="touch" type="box" size="0.027 0.02225 0.1165" pos="0 0 -0.1065"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="RL_calf" class="calf"/>
            <geom name="RL_calf_geom" class="link" type="capsule" size="0.012" fromto="0 0 0 0 0 -0.16"/>
            <site name="RL_calf_touch" class="touch" type="capsule" size="0.022" fromto="0 0 0 0 0 -0.16"/>
            <geom name="RL_foot" class="foot" pos="-0.002 0 -0.213"/>
            <site name="RL_foot_touch" class="touch" type="sphere" size="0.032" pos="-0.002 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.1934 -0.0465 0">
        <inertial pos="0.0054 -0.00194 -0.000105" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="RR_hip" class="hip"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 -0.08 0" zaxis="0 1 0"/>
        <body name="RR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="RR_thigh" class="thigh_rear"/>
          <geom name="RR_thigh_geom" class="link" type="box" size="0.017 0.01225 0.1065" pos="0 0 -0.1065"/>
          <site name="RR_thigh_touch" class="touch" type="box" size="0.027 0.02225 0.1165" pos="0 0 -0.1065"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="RR_calf" class="calf"/>
            <geom name="RR_calf_geom" class="link" type="capsule" size="0.012" fromto="0 0 0 0 0 -0.16"/>
            <site name="RR_calf_touch" class="touch" type="capsule" size="0.022" fromto="0 0 0 0 0 -0.16"/>
            <geom name="RR_foot" class="foot" pos="-0.002 0 -0.213"/>
            <site name="RR_foot_touch" class="touch" type="sphere" size="0.032" pos="-0.002 0 -0.213"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="FL_hip" joint="FL_hip" class="hip"/>
    <position name="FL_thigh" joint="FL_thigh" class="hip"/>
    <position name="FL_calf" joint="FL_calf" class="calf"/>
    <position name="FR_hip" joint="FR_hip" class="hip"/>
    <position name="FR_thigh" joint="FR_thigh" class="hip"/>
    <position name="FR_calf" joint="FR_calf" class="calf"/>
    <position name="RL_hip" joint="RL_hip" class="hip"/>
    <position name="RL_thigh" joint="RL_thigh" class="hip"/>
    <position name="RL_calf" joint="RL_calf" class="calf"/>
    <position name="RR_hip" joint="RR_hip" class="hip"/>
    <position name="RR_thigh" joint="RR_thigh" class="hip"/>
    <position name="RR_calf" joint="RR_calf" class="calf"/>
  </actuator>

  <sensor>
    <touch name="FL_foot_touch" site="FL_foot_touch"/>
    <touch name="FR_foot_touch" site="FR_foot_touch"/>
    <touch name="RL_foot_touch" site="RL_foot_touch"/>
    <touch name="RR_foot_touch" site="RR_foot_touch"/>
    <touch name="FL_thigh_touch" site="FL_thigh_touch"/>
    <touch name="FR_thigh_touch" site="FR_thigh_touch"/>
    <touch name="RL_thigh_touch" site="RL_thigh_touch"/>
    <touch name="RR_thigh_touch" site="RR_thigh_touch"/>
    <touch name="FL_calf_touch" site="FL_calf_touch"/>
    <touch name="FR_calf_touch" site="FR_calf_touch"/>
    <touch name="RL_calf_touch" site="RL_calf_touch"/>
    <touch name="RR_calf_touch" site="RR_calf_touch"/>
    <touch name="base_touch" site="base_touch"/>
    <actuatorfrc name="FL_hip_torque" actuator="FL_hip"/>
    <actuatorfrc name="FL_thigh_torque" actuator="FL_thigh"/>
    <actuatorfrc name="FL_calf_torque" actuator="FL_calf"/>
    <actuatorfrc name="FR_hip_torque" actuator="FR_hip"/>
    <actuatorfrc name="FR_thigh_torque" actuator="FR_thigh"/>
    <actuatorfrc name="FR_calf_torque" actuator="FR_calf"/>
    <actuatorfrc name="RL_hip_torque" actuator="RL_hip"/>
    <actuatorfrc name="RL_thigh_torque" actuator="RL_thigh"/>
    <actuatorfrc name="RL_calf_torque" actuator="RL_calf"/>
    <actuatorfrc name="RR_hip_torque" actuator="RR_hip"/>
    <actuatorfrc name="RR_thigh_torque" actuator="RR_thigh"/>
    <actuatorfrc name="RR_calf_torque" actuator="RR_calf"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.288 1 0 0 0  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8  0 0.9 -1.8"
         ctrl="0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8"/>
  </keyframe>
</mujoco>
