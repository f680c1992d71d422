<?xml version="1.0"?>
<!-- geomimic's built-in planar arm: three revolute joints about z, in the x-y plane of its base,
     links of 0.4, 0.3 and 0.15 m (shoulder to elbow, elbow to wrist, wrist to tool tip); the tool
     frame `planar_tcp` has its x axis along the last link. Kinematic only (no inertias). -->
<robot name="planar_arm">
  <link name="planar_base"/>
  <link name="planar_link1"/>
  <link name="planar_link2"/>
  <link name="planar_link3"/>
  <link name="planar_tcp"/>
  <joint name="planar_joint1" type="revolute">
    <parent link="planar_base"/>
    <child link="planar_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="10" velocity="2.0"/>
  </joint>
  <joint name="planar_joint2" type="revolute">
    <parent link="planar_link1"/>
    <child link="planar_link2"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="10" velocity="2.0"/>
  </joint>
  <joint name="planar_joint3" type="revolute">
    <parent link="planar_link2"/>
    <child link="planar_link3"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="10" velocity="2.5"/>
  </joint>
  <joint name="planar_tcp_joint" type="fixed">
    <parent link="planar_link3"/>
    <child link="planar_tcp"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
  </joint>
</robot>
