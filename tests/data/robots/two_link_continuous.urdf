<?xml version="1.0"?>
<!-- A two-joint test arm whose second joint is continuous (no position limits). -->
<robot name="two_link_continuous">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" velocity="2.0" effort="10"/>
  </joint>
  <link name="arm">
    <collision><origin xyz="0 0 0.15"/><geometry><box size="0.04 0.04 0.3"/></geometry></collision>
  </link>
  <joint name="wrist_roll" type="continuous">
    <parent link="arm"/><child link="hand"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit velocity="3.0" effort="5"/>
  </joint>
  <link name="hand">
    <collision><origin xyz="0 0 0.03"/><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
</robot>
