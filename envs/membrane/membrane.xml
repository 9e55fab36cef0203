<!--
  The Membrane robot: a planar juggling mechanism of five servo-driven pins joined by passive
  sliding links. Everything moves in the x-z plane (x horizontal, z up, y out of the plane).

  Length unit: 1 u = 1 cm of the physical robot (frame 26.7 u wide, pin travel 6.5 u, ball
  diameter 4 u: the proportions of the original Box2D model). Time: seconds. Mass: an arbitrary
  unit, only ratios matter. See docs/membrane.md.

  The scene holds every object any task uses (the ball and two boxes); MembraneSim deletes the
  ones its task does not use before compiling. Loading this file directly (e.g. in MuJoCo's
  `simulate`) shows all of them.
-->
<mujoco model="membrane">
  <compiler angle="radian" autolimits="true"/>

  <!-- 10 physics substeps per 50 Hz control period. Gravity is strong for the scale (the
       original Box2D model's 65 u/s^2): a full-speed pin stroke tosses the ball ~5 u high. -->
  <option timestep="0.002" gravity="0 0 -65" integrator="implicitfast" cone="elliptic"/>

  <size memory="2M"/>

  <visual>
    <global offwidth="640" offheight="720"/>
  </visual>

  <default>
    <!-- Contact filtering: membrane parts (bit 2) touch objects but not each other or the
         frame; objects (bit 1) touch each other, the membrane and the frame (bit 4). -->
    <default class="frame">
      <geom type="box" contype="4" conaffinity="0" rgba="0.25 0.25 0.28 1"/>
    </default>
    <default class="membrane">
      <geom contype="2" conaffinity="0" friction="0.6 0.005 0.0001" rgba="0.2 0.8 0.85 1"/>
      <default class="pin">
        <joint type="slide" axis="0 0 1" range="0 6.5" damping="0.05" armature="0.01"/>
        <geom type="sphere" size="0.5" mass="0.2" rgba="0.1 0.2 0.8 1"/>
        <default class="pin_rod">
          <!-- the pin's shaft down to the servo: visual only -->
          <geom type="capsule" size="0.25" fromto="0 0 -5 0 0 0" contype="0" conaffinity="0"
                mass="0" rgba="0.55 0.55 0.6 1"/>
        </default>
      </default>
      <default class="link">
        <!-- passive: a hinge at the pin that carries the link and the slide between the two
             halves of a link pair -->
        <joint type="hinge" axis="0 -1 0" damping="0.002"/>
        <geom type="capsule" size="0.5" mass="0.03"/>
        <default class="link_slide">
          <joint type="slide" axis="1 0 0" range="-0.1 3" damping="0.002"/>
        </default>
      </default>
    </default>
    <default class="object">
      <geom contype="1" conaffinity="7" condim="3"/>
      <default class="ball">
        <!-- Air drag (a rate of 0.5/s on the light ball) on the slides, and rolling resistance on
             the hinge, so that a ball left alone comes to rest within a few seconds. -->
        <joint damping="0.015"/>
        <default class="ball_roll">
          <joint damping="0.06"/>
        </default>
        <!-- A light, hollow ball; the low damping ratio of its contact gives a little bounce and
             its high solmix makes its contact parameters win over the membrane's. -->
        <geom type="sphere" size="2" mass="0.03" shellinertia="true" friction="0.5 0.005 0.0001"
              solref="0.01 0.35" solmix="100" rgba="1 0.55 0 1"/>
      </default>
      <default class="box">
        <!-- As the original Box2D boxes: friction 0.6 (the membrane's too, so every box contact
             has 0.6; MuJoCo takes the larger of the two), no bounce, and a linear drag of 0.8/s
             (Box2D's linearDamping 0.8; damping = 0.8/s x mass 0.2) on the slides, none on the
             hinge. See docs/membrane.md, "The stack task". -->
        <joint damping="0.16"/>
        <default class="box_turn">
          <joint damping="0"/>
        </default>
        <geom type="box" size="2 2 2" mass="0.2" friction="0.6 0.005 0.0001" rgba="0.8 0.3 0.3 1"/>
      </default>
    </default>
    <default class="servo">
      <!-- A hobby servo commanded in velocity: the setpoint integrates the commanded velocity
           (clamped to the travel by actrange) and a stiff, force-limited PD tracks it. This holds
           a load without sagging, unlike a plain velocity-feedback actuator. -->
      <intvelocity kp="3000" kv="60" ctrlrange="-25 25" actrange="0 6.5" forcerange="-300 300"/>
    </default>
  </default>

  <worldbody>
    <light pos="13.35 -40 40" dir="0 1 -1" directional="true"/>
    <camera name="front" pos="13.35 -70 12.5" xyaxes="1 0 0 0 0 1" fovy="32"/>

    <!-- the frame: inner width 26.7, floor 5 below the pins' lowest position, ceiling at 30 -->
    <geom name="wall_left" class="frame" pos="-0.5 0 12.5" size="0.5 3 17.5"/>
    <geom name="wall_right" class="frame" pos="27.2 0 12.5" size="0.5 3 17.5"/>
    <geom name="floor" class="frame" pos="13.35 0 -5.5" size="14.35 3 0.5"/>
    <geom name="ceiling" class="frame" pos="13.35 0 30.5" size="14.35 3 0.5"/>

    <!-- Pins at x = 1.3 + 6.025 i. Link pair i: a half hinged at pin i (link{i}_a) and a half
         sliding on it (link{i}_b) whose far end is connected to pin i+1 by an equality
         constraint, closing the chain. Each half is 6 long, so the pair covers the gap between
         neighbouring pins for any height difference within the travel. -->
    <body name="pin0" pos="1.3 0 0" childclass="pin">
      <joint name="pin0"/>
      <geom name="pin0"/>
      <geom class="pin_rod"/>
      <body name="link0_a" childclass="link">
        <joint name="link0_hinge"/>
        <geom name="link0_a" fromto="0 0 0 6 0 0"/>
        <body name="link0_b" pos="6.025 0 0">
          <joint name="link0_slide" class="link_slide"/>
          <geom name="link0_b" fromto="-6 0 0 0 0 0"/>
        </body>
      </body>
    </body>
    <body name="pin1" pos="7.325 0 0" childclass="pin">
      <joint name="pin1"/>
      <geom name="pin1"/>
      <geom class="pin_rod"/>
      <body name="link1_a" childclass="link">
        <joint name="link1_hinge"/>
        <geom name="link1_a" fromto="0 0 0 6 0 0"/>
        <body name="link1_b" pos="6.025 0 0">
          <joint name="link1_slide" class="link_slide"/>
          <geom name="link1_b" fromto="-6 0 0 0 0 0"/>
        </body>
      </body>
    </body>
    <body name="pin2" pos="13.35 0 0" childclass="pin">
      <joint name="pin2"/>
      <geom name="pin2"/>
      <geom class="pin_rod"/>
      <body name="link2_a" childclass="link">
        <joint name="link2_hinge"/>
        <geom name="link2_a" fromto="0 0 0 6 0 0"/>
        <body name="link2_b" pos="6.025 0 0">
          <joint name="link2_slide" class="link_slide"/>
          <geom name="link2_b" fromto="-6 0 0 0 0 0"/>
        </body>
      </body>
    </body>
    <body name="pin3" pos="19.375 0 0" childclass="pin">
      <joint name="pin3"/>
      <geom name="pin3"/>
      <geom class="pin_rod"/>
      <body name="link3_a" childclass="link">
        <joint name="link3_hinge"/>
        <geom name="link3_a" fromto="0 0 0 6 0 0"/>
        <body name="link3_b" pos="6.025 0 0">
          <joint name="link3_slide" class="link_slide"/>
          <geom name="link3_b" fromto="-6 0 0 0 0 0"/>
        </body>
      </body>
    </body>
    <body name="pin4" pos="25.4 0 0" childclass="pin">
      <joint name="pin4"/>
      <geom name="pin4"/>
      <geom class="pin_rod"/>
    </body>

    <!-- Objects: planar bodies (slide x, slide z, hinge about -y: positive angles turn
         counter-clockwise seen from the front camera). -->
    <body name="ball" pos="13.35 0 12" childclass="ball">
      <joint name="ball_x" type="slide" axis="1 0 0"/>
      <joint name="ball_z" type="slide" axis="0 0 1"/>
      <joint name="ball_rot" type="hinge" axis="0 -1 0" class="ball_roll"/>
      <geom name="ball"/>
    </body>
    <body name="box0" pos="7 0 15" childclass="box">
      <joint name="box0_x" type="slide" axis="1 0 0"/>
      <joint name="box0_z" type="slide" axis="0 0 1"/>
      <joint name="box0_rot" type="hinge" axis="0 -1 0" class="box_turn"/>
      <geom name="box0"/>
    </body>
    <body name="box1" pos="19.7 0 15" childclass="box">
      <joint name="box1_x" type="slide" axis="1 0 0"/>
      <joint name="box1_z" type="slide" axis="0 0 1"/>
      <joint name="box1_rot" type="hinge" axis="0 -1 0" class="box_turn"/>
      <geom name="box1" rgba="0.3 0.45 0.85 1"/>
    </body>
  </worldbody>

  <equality>
    <connect name="close0" body1="link0_b" body2="pin1" anchor="0 0 0" solref="0.005 1"/>
    <connect name="close1" body1="link1_b" body2="pin2" anchor="0 0 0" solref="0.005 1"/>
    <connect name="close2" body1="link2_b" body2="pin3" anchor="0 0 0" solref="0.005 1"/>
    <connect name="close3" body1="link3_b" body2="pin4" anchor="0 0 0" solref="0.005 1"/>
  </equality>

  <actuator>
    <intvelocity name="pin0" joint="pin0" class="servo"/>
    <intvelocity name="pin1" joint="pin1" class="servo"/>
    <intvelocity name="pin2" joint="pin2" class="servo"/>
    <intvelocity name="pin3" joint="pin3" class="servo"/>
    <intvelocity name="pin4" joint="pin4" class="servo"/>
  </actuator>
</mujoco>
