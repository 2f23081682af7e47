<!--
  A small differential-drive warehouse AGV (about the size of a tote carrier), readable and loadable on its own:
  `python -c "import mujoco; mujoco.MjModel.from_xml_path('models/agv.xml')"`.

  Frame: the `agv` body origin is the midpoint of the wheel axle; body +x is the front, +y the left.
  The warehouse builder (agv_mujoco/worlds/mujoco/builder.py) loads this file as the base of every world, grows the
  floor to the map, adds the shelf colliders and walls to the world body and places the AGV at the start cell.
  Every figure below is listed, with the reason for it, in docs/explanation/physics.md.
-->
<mujoco model="agv">
  <compiler angle="degree" autolimits="true"/>
  <!-- implicitfast keeps the stiff velocity servos stable at 5 ms (10 ms is not: docs/explanation/physics.md); elliptic cones
       with impratio 10 stop the wheels creeping sideways under the steering torque. -->
  <option timestep="0.005" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <visual>
    <global offwidth="1920" offheight="1080"/>
    <quality shadowsize="0"/>
  </visual>

  <default>
    <default class="wheel">
      <!-- Rubber on concrete: sliding friction 1.0 and torsional 0.01 (the contact patch's spin resistance, m),
           which condim 4 makes MuJoCo apply (condim 3 ignores it). Rolling friction (condim 6) is left out: it cost
           a quarter of the world's speed for a rolling resistance the wheel servos overcome anyway
           (docs/explanation/physics.md). The tyre is an ellipsoid (radius 0.075 m, half width 0.02 m), so it touches the
           floor at one point under its centre line: a cylinder touches at its two rim edges, which scrub against
           each other when the AGV turns (it turned up to 14 % slower than its wheels). -->
      <geom type="ellipsoid" size="0.075 0.075 0.02" condim="4" friction="1.0 0.01 0.001" mass="1.5"
            rgba="0.1 0.1 0.1 1"/>
      <!-- Armature: the reflected inertia of the motor rotor through the gearbox, which also damps servo chatter. -->
      <joint type="hinge" axis="0 0 1" armature="0.02" damping="0.01"/>
    </default>
    <default class="caster">
      <!-- Frictionless ball casters: condim 1 (normal force only) and priority 1 so the floor's friction is ignored.
           Compliant: their contact is twice as soft as the tyres' (solref time constant 0.04 s against MuJoCo's
           0.02), a sprung caster mount, so they steady the chassis and leave most of the weight on the drive
           wheels, where the grip is; a rigid four-point support put it on the casters (42 % on the wheels). A
           spring-loaded slide joint per caster did the same at 30 % more cost per step (two more degrees of
           freedom; docs/explanation/physics.md). -->
      <geom type="sphere" size="0.03" condim="1" priority="1" solref="0.04 1" mass="0.2" rgba="0.6 0.6 0.6 1"/>
    </default>
    <default class="drive">
      <!-- Velocity servo on wheel speed (rad/s): torque = kv (ctrl - qvel), capped at the motor's stall torque. -->
      <velocity kv="20" forcerange="-12 12" ctrlrange="-20 20"/>
    </default>
    <default class="range">
      <site type="capsule" size="0.008 0.01" rgba="1 0.2 0.2 1" group="4"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.42 0.43 0.45" rgb2="0.38 0.39 0.41" width="64"
             height="64"/>
    <material name="floor" texture="grid" texuniform="true" texrepeat="1 1" reflectance="0"/>
    <material name="body" rgba="0.95 0.6 0.1 1"/>
    <material name="deck" rgba="0.2 0.2 0.22 1"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 10" dir="0 0 -1" diffuse="0.7 0.7 0.7" castshadow="false"/>
    <!-- The floor has a static body of its own, so that the world body holds exactly the obstacles: the builder
         puts every shelf collider and wall there (MuJoCo's broadphase sorts world geoms one by one, where a body
         with many geoms would be tested as one map-sized box), and the contact sensor `touch` watches them all. -->
    <body name="floor">
      <geom name="floor" type="plane" size="5 5 0.1" material="floor"/>
    </body>

    <body name="agv" pos="0 0 0.075">
      <freejoint name="agv_root"/>
      <!-- Chassis 0.50 x 0.36 x 0.14 m, 40 kg with its battery; inertia from the box. -->
      <!-- Collision bits (builder.FLOOR_CONTACT = 1, OBSTACLE_CONTACT = 2): the chassis is what touches shelves,
           walls and other AGVs (2); its outline holds the wheels and casters, which only roll on the floor (1, the
           default), and it rides 5.5 cm above the floor, so neither pair is ever tested. -->
      <geom name="chassis" type="box" pos="0 0 0.05" size="0.25 0.18 0.07" mass="40" material="body" contype="2"
            conaffinity="2"/>
      <geom name="deck" type="box" pos="0 0 0.125" size="0.23 0.16 0.005" mass="0.5" material="deck"
            contype="0" conaffinity="0" group="1"/>
      <geom name="caster_front" class="caster" pos="0.19 0 -0.045"/>
      <geom name="caster_back" class="caster" pos="-0.19 0 -0.045"/>
      <!-- Four rangefinders look along their site's +z; they sit on the deck, above the wheel tops (0.15 m), so
           their rays clear the wheels, which are other bodies and would otherwise be seen. The world casts their
           rays itself (agv_mujoco/worlds/mujoco/rangefinders.py: mj_ray against physical geom groups only, with a
           range limit, only when read), so they are sites, not MuJoCo rangefinder sensors: those test every geom,
           visual meshes included, at every step. -->
      <site name="range_front" class="range" pos="0.25 0 0.135" zaxis="1 0 0"/>
      <site name="range_left" class="range" pos="0 0.18 0.135" zaxis="0 1 0"/>
      <site name="range_back" class="range" pos="-0.25 0 0.135" zaxis="-1 0 0"/>
      <site name="range_right" class="range" pos="0 -0.18 0.135" zaxis="0 -1 0"/>
      <!-- Planar LiDAR (worlds/mujoco/lidar.py casts its beams with mj_multiRay): on the chassis axis, so it turns in
           place with the AGV, and above the deck and wheel tops, below the walls (0.5 m) and shelves. -->
      <!-- IMU at the chassis centre: its gyro's z axis is the yaw rate the odometry integrates
           (worlds/mujoco/odometry.py). -->
      <site name="imu" type="box" size="0.02 0.02 0.005" pos="0 0 0.03" rgba="0.2 0.6 0.2 1" group="4"/>
      <!-- Downward camera under the chassis centre that reads the floor codes at cell centres, when they are on
           (worlds/mujoco/floor_codes.py); its x axis is the chassis front. -->
      <site name="floor_camera" type="cylinder" size="0.01 0.002" pos="0 0 -0.015" euler="180 0 0" rgba="0.1 0.1 0.1 1"
            group="4"/>
      <site name="lidar" type="cylinder" size="0.03 0.01" pos="0 0 0.17" rgba="0.1 0.1 0.1 1" group="4"/>
      <!-- Chase camera: follows the AGV's position from above, keeps a fixed world orientation so turns do not swing
           it. 5 m up and 0.7 m behind, its line of sight to the AGV is 0.27 m from the AGV's centre at the racks'
           2 m tops, inside the AGV's own cell for any cell the AGV fits in (0.68 m): no rack can hide the AGV
           (1.9 m behind and 3.3 m up, racks hid it in ~9 % of frames). -->
      <camera name="chase" mode="track" pos="0 -0.7 5.0" xyaxes="1 0 0 0 0.990 0.139" fovy="55"/>

      <!-- Wheels: track 0.30 m (centre to centre), radius 0.075 m, in wheel wells inside the chassis outline (outer
           faces at 0.17 m < 0.18 m), so the footprint is the chassis; the hinge axis is the body's y axis. -->
      <body name="wheel_left" pos="0 0.15 0" euler="-90 0 0">
        <joint name="wheel_left" class="wheel"/>
        <geom name="wheel_left" class="wheel"/>
      </body>
      <body name="wheel_right" pos="0 -0.15 0" euler="-90 0 0">
        <joint name="wheel_right" class="wheel"/>
        <geom name="wheel_right" class="wheel"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="wheel_left" class="drive" joint="wheel_left"/>
    <velocity name="wheel_right" class="drive" joint="wheel_right"/>
  </actuator>

  <sensor>
    <!-- Number of contacts between anything of the AGV and any shelf or wall (world-body geoms): 0 in normal
         driving. -->
    <contact name="touch" subtree1="agv" body2="world" data="found" num="1"/>
    <!-- Wheel encoders (rad/s), what a real drive reports; telemetry reads them. -->
    <jointvel name="wheel_left_vel" joint="wheel_left"/>
    <jointvel name="wheel_right_vel" joint="wheel_right"/>
    <!-- Chassis gyro (rad/s, site frame): the heading source of the odometry. -->
    <gyro name="imu_gyro" site="imu"/>
  </sensor>
</mujoco>
