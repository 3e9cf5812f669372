<?xml version="1.0"?>
<!-- The 3D biped of SPEC 15 and 16 (walk.lateral): the robot of urdf/biped_sagittal.urdf
     with hip yaw, hip roll and ankle roll. Same lengths, masses, centres of mass and
     inertias: thigh 0.3 m, shank 0.3 m, hip width 0.12 m (the hip joints at y = +-0.06 m),
     ankle height 0.07 m, heel 0.08 m, toe 0.08 m, sole width 0.08 m (foot.width_m).
     Per leg, from the pelvis: <side>_hip_yaw (about +z), <side>_hip_roll (+x) and
     <side>_hip_pitch (+y) at the hip joint (their axes meet there), <side>_knee_pitch (+y)
     0.3 m below, <side>_ankle_pitch (+y) and <side>_ankle_roll (+x) at the ankle, 0.3 m below
     the knee. All zero = legs straight down, soles flat, feet straight ahead.
     The links between the three hip joints (<side>_hip_yaw_link, <side>_hip) and between the
     two ankle joints (<side>_ankle) carry no mass (the joints' housings are in the thigh and
     the foot; MuJoCo gives each 1e-9 kg, sim/model.py BOUND_MASS_KG).
     Roll limits +-0.5 rad: a hip sway of +-4 cm at 0.55 m from hip to ankle needs about
     0.1 rad; 0.5 rad is the pelvis roll at which the simulation calls a fall. Hip yaw limits
     +-0.8 rad: a foot turned by a step of step.max_turn_rad (0.35) from a pelvis turned the
     other way, with room. -->
<robot name="biped">
  <material name="trunk"><color rgba="0.55 0.55 0.6 1"/></material>
  <material name="left"><color rgba="0.2 0.45 0.85 1"/></material>
  <material name="right"><color rgba="0.85 0.35 0.2 1"/></material>

  <link name="pelvis">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.10 0.18 0.06"/></geometry>
      <material name="trunk"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.18" rpy="0 0 0"/>
      <geometry><box size="0.12 0.16 0.30"/></geometry>
      <material name="trunk"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.18 0.36"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.135" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.039"/>
    </inertial>
  </link>

  <link name="left_hip_yaw_link"/>

  <link name="left_hip"/>

  <link name="left_thigh">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
      <material name="left"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01545" ixy="0" ixz="0" iyy="0.01545" iyz="0" izz="0.0009"/>
    </inertial>
  </link>

  <link name="left_shank">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
      <material name="left"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0115875" ixy="0" ixz="0" iyy="0.0115875" iyz="0" izz="0.000675"/>
    </inertial>
  </link>

  <link name="left_ankle"/>

  <link name="left_foot">
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.16 0.08 0.02"/></geometry>
      <material name="left"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.07"/></geometry>
      <material name="left"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.16 0.08 0.02"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000470833" ixy="0" ixz="0" iyy="0.00127083" iyz="0" izz="0.00133333"/>
    </inertial>
  </link>

  <!-- left sole: the ground contact point under the ankle, fixed to the foot -->
  <link name="left_sole"/>

  <joint name="left_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="left_hip_yaw_link"/>
    <origin xyz="0 0.06 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="200" velocity="20"/>
  </joint>

  <joint name="left_hip_roll" type="revolute">
    <parent link="left_hip_yaw_link"/>
    <child link="left_hip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="200" velocity="20"/>
  </joint>

  <joint name="left_hip_pitch" type="revolute">
    <parent link="left_hip"/>
    <child link="left_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="200" velocity="20"/>
  </joint>

  <joint name="left_knee_pitch" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shank"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.6" effort="200" velocity="20"/>
  </joint>

  <joint name="left_ankle_pitch" type="revolute">
    <parent link="left_shank"/>
    <child link="left_ankle"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="200" velocity="20"/>
  </joint>

  <joint name="left_ankle_roll" type="revolute">
    <parent link="left_ankle"/>
    <child link="left_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="200" velocity="20"/>
  </joint>

  <joint name="left_sole_fixed" type="fixed">
    <parent link="left_foot"/>
    <child link="left_sole"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>

  <link name="right_hip_yaw_link"/>

  <link name="right_hip"/>

  <link name="right_thigh">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
      <material name="right"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01545" ixy="0" ixz="0" iyy="0.01545" iyz="0" izz="0.0009"/>
    </inertial>
  </link>

  <link name="right_shank">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
      <material name="right"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0115875" ixy="0" ixz="0" iyy="0.0115875" iyz="0" izz="0.000675"/>
    </inertial>
  </link>

  <link name="right_ankle"/>

  <link name="right_foot">
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.16 0.08 0.02"/></geometry>
      <material name="right"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.07"/></geometry>
      <material name="right"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.16 0.08 0.02"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000470833" ixy="0" ixz="0" iyy="0.00127083" iyz="0" izz="0.00133333"/>
    </inertial>
  </link>

  <!-- right sole: the ground contact point under the ankle, fixed to the foot -->
  <link name="right_sole"/>

  <joint name="right_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="right_hip_yaw_link"/>
    <origin xyz="0 -0.06 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="200" velocity="20"/>
  </joint>

  <joint name="right_hip_roll" type="revolute">
    <parent link="right_hip_yaw_link"/>
    <child link="right_hip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="200" velocity="20"/>
  </joint>

  <joint name="right_hip_pitch" type="revolute">
    <parent link="right_hip"/>
    <child link="right_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="200" velocity="20"/>
  </joint>

  <joint name="right_knee_pitch" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shank"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.6" effort="200" velocity="20"/>
  </joint>

  <joint name="right_ankle_pitch" type="revolute">
    <parent link="right_shank"/>
    <child link="right_ankle"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="200" velocity="20"/>
  </joint>

  <joint name="right_ankle_roll" type="revolute">
    <parent link="right_ankle"/>
    <child link="right_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="200" velocity="20"/>
  </joint>

  <joint name="right_sole_fixed" type="fixed">
    <parent link="right_foot"/>
    <child link="right_sole"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>
</robot>
