<!-- humanoid01 (SkyAI, 5-DoF constrained): 18 links, 17 hinges, free root.
     Facts: docs/humanoid.md (links, joints) in the repository.
     Body frames are world-aligned at the link COM; hinge axes are the NEGATED ODE axes (docs/humanoid.md#sign-convention)
     so that MuJoCo angles/rates/torques equal the reference's. Masses = raw grams x 1.2/739.7 (1.200 kg).
     Generated once by a script (numbers only); wfjax/envs/humanoid_model.py edits the options
     (timestep, gains, solver) at load time. Self-collision pairs: see <contact>. -->
<mujoco model="humanoid01">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.8" integrator="implicitfast" cone="pyramidal"
          solver="Newton" iterations="4" ls_iterations="6">
    <flag eulerdamp="disable"/>
  </option>
  <size memory="1M"/>
  <default>
    <joint type="hinge" limited="true" damping="0" armature="0" solreflimit="0.005 1"/>
    <geom contype="0" conaffinity="0" condim="3" friction="2 0.005 0.0001" solref="0.005 1"
          solimp="0.9 0.95 0.001 0.5 2"/>
    <default class="link"><geom contype="1" conaffinity="0" rgba="0.7 0.7 0.9 1"/></default>
    <default class="pd">
      <position kp="5.0" kv="1.6" forcelimited="true" forcerange="-2.06 2.06" ctrllimited="false"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1" rgba="0.8 0.8 0.8 1"/>
    <body name="L0" pos="0 0 0.242095">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="0.3562525" diaginertia="0.00058722 0.00029824 0.00037026"/>
      <geom name="g0" class="link" type="box" size="0.0185 0.052685 0.046575"/>
      <body name="L1" pos="0.0184 0 0.066275">
        <joint name="J0" pos="-0.01 0 -0.0197" axis="0 0 -1" range="-1.5708 1.5708"/>
        <inertial pos="0 0 0" mass="0.05239962" diaginertia="8.704e-06 1.4119e-05 9.266e-06"/>
        <geom name="g1" class="link" type="box" size="0.0205 0.0105 0.0197"/>
      </body>
      <body name="L2" pos="0 0.06749 0.031075">
        <joint name="J1" pos="0 -0.014805 0" axis="0 -1 0" range="-1.5708 3.11018"/>
        <inertial pos="0 0 0" mass="0.008825199" diaginertia="6.81e-07 6.81e-07 5.41e-07"/>
        <geom name="g2" class="link" type="capsule" size="0.012" fromto="0 -0.002805 0 0 0.002805 0"/>
        <body name="L3" pos="0 0.014805 -0.02975">
          <joint name="J2" pos="0 0 0.02975" axis="-1 0 0" range="-3.11018 0.261799"/>
          <inertial pos="0 0 0" mass="0.06515074" diaginertia="1.711e-05 1.711e-05 4.399e-06"/>
          <geom name="g3" class="link" type="capsule" size="0.012" fromto="0 0 -0.01775 0 0 0.01775"/>
          <body name="L4" pos="0 0 -0.065885">
            <joint name="J3" pos="0 0 0.036135" axis="0 -1 0" range="-1.5708 1.5708"/>
            <inertial pos="0 0 0" mass="0.06067325" diaginertia="2.3438e-05 2.3438e-05 4.151e-06"/>
            <geom name="g4" class="link" type="capsule" size="0.012" fromto="0 0 -0.024135 0 0 0.024135"/>
          </body>
        </body>
      </body>
      <body name="L5" pos="0 -0.06749 0.031075">
        <joint name="J4" pos="0 0.014805 0" axis="0 -1 0" range="-1.5708 3.11018"/>
        <inertial pos="0 0 0" mass="0.008825199" diaginertia="6.81e-07 6.81e-07 5.41e-07"/>
        <geom name="g5" class="link" type="capsule" size="0.012" fromto="0 -0.002805 0 0 0.002805 0"/>
        <body name="L6" pos="0 -0.014805 -0.02975">
          <joint name="J5" pos="0 0 0.02975" axis="-1 0 0" range="-0.261799 3.11018"/>
          <inertial pos="0 0 0" mass="0.06515074" diaginertia="1.711e-05 1.711e-05 4.399e-06"/>
          <geom name="g6" class="link" type="capsule" size="0.012" fromto="0 0 -0.01775 0 0 0.01775"/>
          <body name="L7" pos="0 0 -0.065885">
            <joint name="J6" pos="0 0 0.036135" axis="0 -1 0" range="-1.5708 1.5708"/>
            <inertial pos="0 0 0" mass="0.06067325" diaginertia="2.3438e-05 2.3438e-05 4.151e-06"/>
            <geom name="g7" class="link" type="capsule" size="0.012" fromto="0 0 -0.024135 0 0 0.024135"/>
          </body>
        </body>
      </body>
      <body name="L8" pos="0 0.0282 -0.05619">
        <joint name="J7" pos="0 -0.0052 0.021385" axis="-1 0 0" range="-1.5708 0.349066"/>
        <inertial pos="0 0 0" mass="0.0145194" diaginertia="4.234e-06 4.234e-06 4.234e-06"/>
        <geom name="g8" class="link" type="sphere" size="0.027"/>
        <body name="L9" pos="0 0 -0.05038">
          <joint name="J8" pos="0 0 0.028995" axis="0 -1 0" range="-1.5708 1.5708"/>
          <inertial pos="0 0 0" mass="0.1100554" diaginertia="2.9571e-05 2.9571e-05 1.6924e-05"/>
          <geom name="g9" class="link" type="capsule" size="0.018575" fromto="0 0 -0.01042 0 0 0.01042"/>
          <body name="L10" pos="0 0 -0.057735">
            <joint name="J9" pos="0 0 0.02874" axis="0 -1 0" range="-2.45044 0.174533"/>
            <inertial pos="0 0 0" mass="0.06515074" diaginertia="1.7247e-05 1.7247e-05 1.0005e-05"/>
            <geom name="g10" class="link" type="capsule" size="0.018575" fromto="0 0 -0.010165 0 0 0.010165"/>
            <body name="L11" pos="0 0 -0.04446">
              <joint name="J10" pos="0 0 0.01572" axis="0 -1 0" limited="false"/>
              <inertial pos="0 0 0" mass="0.0145194" diaginertia="4.234e-06 4.234e-06 4.234e-06"/>
              <geom name="g11" class="link" type="sphere" size="0.027"/>
              <body name="L12" pos="0 0.0048 -0.01907">
                <joint name="J11" pos="0 -0.01 0.00335" axis="-1 0 0" limited="false"/>
                <inertial pos="0 0 0" mass="0.05677978" diaginertia="2.1455e-05 5.1165e-05 6.4923e-05"/>
                <geom name="g12" class="link" type="box" size="0.05 0.0305 0.01426"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="L13" pos="0 -0.0282 -0.05619">
        <joint name="J12" pos="0 0.0052 0.021385" axis="-1 0 0" range="-0.349066 1.5708"/>
        <inertial pos="0 0 0" mass="0.0145194" diaginertia="4.234e-06 4.234e-06 4.234e-06"/>
        <geom name="g13" class="link" type="sphere" size="0.027"/>
        <body name="L14" pos="0 0 -0.05038">
          <joint name="J13" pos="0 0 0.028995" axis="0 -1 0" range="-1.5708 1.5708"/>
          <inertial pos="0 0 0" mass="0.1100554" diaginertia="2.9571e-05 2.9571e-05 1.6924e-05"/>
          <geom name="g14" class="link" type="capsule" size="0.018575" fromto="0 0 -0.01042 0 0 0.01042"/>
          <body name="L15" pos="0 0 -0.057735">
            <joint name="J14" pos="0 0 0.02874" axis="0 -1 0" range="-2.45044 0.174533"/>
            <inertial pos="0 0 0" mass="0.06515074" diaginertia="1.7247e-05 1.7247e-05 1.0005e-05"/>
            <geom name="g15" class="link" type="capsule" size="0.018575" fromto="0 0 -0.010165 0 0 0.010165"/>
            <body name="L16" pos="0 0 -0.04446">
              <joint name="J15" pos="0 0 0.01572" axis="0 -1 0" limited="false"/>
              <inertial pos="0 0 0" mass="0.0145194" diaginertia="4.234e-06 4.234e-06 4.234e-06"/>
              <geom name="g16" class="link" type="sphere" size="0.027"/>
              <body name="L17" pos="0 -0.0048 -0.01907">
                <joint name="J16" pos="0 0.01 0.00335" axis="-1 0 0" limited="false"/>
                <inertial pos="0 0 0" mass="0.05677978" diaginertia="2.1455e-05 5.1165e-05 6.4923e-05"/>
                <geom name="g17" class="link" type="box" size="0.05 0.0305 0.01426"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- Self-collision between non-adjacent links that can meet in crawling (sagittal) motion:
         shanks and ankle spheres against the torso, left against right leg (thigh, shank, ankle),
         forearms against the same-side thigh and shank. Arms move in the planes y = ±82 mm and
         cannot reach torso/head/legs unless the held roll joints are back-driven. Box-box pairs
         (feet vs torso, foot vs foot) are left out: they cost ~40% of the MJX step on the CPU
         (results/humanoid_env.md). Reference (docs/humanoid.md#contacts): all non-jointed pairs collide. -->
    <pair geom1="g10" geom2="g0"/>
    <pair geom1="g15" geom2="g0"/>
    <pair geom1="g11" geom2="g0"/>
    <pair geom1="g16" geom2="g0"/>
    <pair geom1="g9" geom2="g14"/>
    <pair geom1="g10" geom2="g15"/>
    <pair geom1="g11" geom2="g16"/>
    <pair geom1="g4" geom2="g9"/>
    <pair geom1="g4" geom2="g10"/>
    <pair geom1="g7" geom2="g14"/>
    <pair geom1="g7" geom2="g15"/>
  </contact>
  <actuator>
    <position name="a0" joint="J0" class="pd"/>
    <position name="a1" joint="J1" class="pd"/>
    <position name="a2" joint="J2" class="pd"/>
    <position name="a3" joint="J3" class="pd"/>
    <position name="a4" joint="J4" class="pd"/>
    <position name="a5" joint="J5" class="pd"/>
    <position name="a6" joint="J6" class="pd"/>
    <position name="a7" joint="J7" class="pd"/>
    <position name="a8" joint="J8" class="pd"/>
    <position name="a9" joint="J9" class="pd"/>
    <position name="a10" joint="J10" class="pd"/>
    <position name="a11" joint="J11" class="pd"/>
    <position name="a12" joint="J12" class="pd"/>
    <position name="a13" joint="J13" class="pd"/>
    <position name="a14" joint="J14" class="pd"/>
    <position name="a15" joint="J15" class="pd"/>
    <position name="a16" joint="J16" class="pd"/>
  </actuator>
</mujoco>
