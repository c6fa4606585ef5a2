<?xml version="1.0"?>
<!--
  The 2-DOF arm of Liang et al. (2023), Sec. 4.1: a horizontal two-link arm, both joints
  about the vertical z axis, so gravity (along -z) gives no joint torque.

  The paper gives only the lumped inertia parameters
      M(q) = [[p1 + 2 p3 cos q2, p2 + p3 cos q2], [p2 + p3 cos q2, p2]],
      p1 = 3.473, p2 = 0.196, p3 = 0.242 kg m^2.
  For a planar two-link chain (link lengths l1, l2, masses m1, m2, centres of mass at
  lc1, lc2 along each link, inertias I1, I2 about z at the centre of mass):
      p1 = I1 + m1 lc1^2 + I2 + m2 (l1^2 + lc2^2),  p2 = I2 + m2 lc2^2,  p3 = m2 l1 lc2.
  Chosen (every number exact in decimal, so Pinocchio reproduces p1..p3 to rounding):
      link 1: l1 = 1.0 m, m1 = 8.0 kg, lc1 = 0.5 m, I1 = 0.793 kg m^2
              (a uniform rod would give 0.667; the extra is the elbow motor's housing)
      link 2: l2 = 1.0 m, m2 = 0.484 kg, lc2 = 0.5 m, I2 = 0.075 kg m^2
              (a uniform rod would give 0.0403; the extra is mass at both ends)
      p1 = 0.793 + 8.0*0.25 + 0.075 + 0.484*(1 + 0.25) = 3.473
      p2 = 0.075 + 0.484*0.25                         = 0.196
      p3 = 0.484*1.0*0.5                              = 0.242
  The inertia tensors satisfy the triangle inequalities (Ixx small along the link,
  Iyy = Izz across it). Friction fd1 = 5.3, fd2 = 1.1 N m s and the disturbance
  tau_d = [3 sin t, 0.2 sin t] are not in this file: they belong to the true plant
  (dobac_pin.plant), which the controller does not know.
-->
<robot name="two_link_planar">
  <material name="grey"><color rgba="0.6 0.6 0.65 1.0"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.8 1.0"/></material>
  <material name="orange"><color rgba="0.9 0.5 0.1 1.0"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.2"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="200" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.793" iyz="0" izz="0.793"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.1"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="50" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.484"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.075" iyz="0" izz="0.075"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.08"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <visual>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
</robot>
