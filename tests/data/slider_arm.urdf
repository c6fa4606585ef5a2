<?xml version="1.0"?>
<!--
  A horizontal revolute-prismatic arm for the unit tests (tests/test_units.py,
  tests/test_metrics_json.py, tests/test_figures.py): "yaw" turns about z, "slide" moves
  the second link along the first one's x axis. Both move in the horizontal plane, so
  gravity needs no torque at home. The effort limits are the tests' EFFORT placeholders.
-->
<robot name="slider_arm">
  <link name="base_link"/>
  <joint name="yaw" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="EFFORT_YAW" velocity="5"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.3 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.06"/>
    </inertial>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.6 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="EFFORT_SLIDE" velocity="1"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.1 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>
</robot>
