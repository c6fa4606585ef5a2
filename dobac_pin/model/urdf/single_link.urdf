<?xml version="1.0"?>
<!--
  The single-link rig of Liang et al. (2023), Sec. 4.2: a DC-motor-driven revolute joint
  turning one uniform link in a vertical plane, so gravity acts.

      J = Jr + Jl + Jp,  Jr = 0.3 kg m^2,  Jl = ml L^2 / 3,  Jp = mp L^2
      L = 0.5 m, ml = 0.5 kg  ->  J(mp = 0) = 0.3 + 0.5*0.25/3 = 0.341667 kg m^2
      G(q) = ml g (L/2) cos q, peak 0.5*9.81*0.25 = 1.226 N m at q = 0 (link horizontal)

  Modelled as:
    - link "hub": the motor rotor and gear as reflected to the joint: 1.0 kg with its
      centre of mass on the joint axis and Iyy = 0.3 kg m^2 (so it adds inertia, no
      gravity torque);
    - link "link": a uniform rod of 0.5 kg and 0.5 m along +x, centre of mass at 0.25 m,
      Iyy = ml L^2 / 12 = 0.0104166666667 about it (Pinocchio adds ml (L/2)^2, giving
      ml L^2 / 3 about the joint);
    - frame "tip" at x = L, where a payload is attached (dobac_pin.plant.Payload).
  The joint axis is -y, so q > 0 raises the link from the horizontal against gravity
  (gravity is -z). Friction and the disturbance torque belong to the plant code.
-->
<robot name="single_link">
  <material name="grey"><color rgba="0.6 0.6 0.65 1.0"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.8 1.0"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0.1 -0.2" rpy="0 0 0"/>
      <geometry><box size="0.2 0.1 0.5"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint" type="revolute">
    <parent link="base_link"/>
    <child link="hub"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="30" velocity="10"/>
  </joint>

  <link name="hub">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.15" ixy="0" ixz="0" iyy="0.3" iyz="0" izz="0.15"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.06"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="link_joint" type="fixed">
    <parent link="hub"/>
    <child link="link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="link">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0104166666666667" iyz="0" izz="0.0104166666666667"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.5"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link"/>
    <child link="tip"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip">
    <visual>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
</robot>
