<?xml version="1.0" ?>
<robot name="cabinet">
  <link name="base"><visual><origin xyz="0 0 0.5"/><geometry><box size="0.6 0.4 1.0"/></geometry></visual></link>
  <link name="door"><visual><geometry><mesh filename="textured_objs/door.obj" scale="1 1 1"/></geometry></visual></link>
  <link name="knob"><visual><geometry><cylinder radius="0.01" length="0.05"/></geometry></visual></link>
  <link name="helper"/>
  <joint name="hinge" type="revolute"><origin xyz="0.3 0.2 0" rpy="0 0 1.5707963"/><axis xyz="0 0 2"/>
    <parent link="base"/><child link="door"/><limit lower="-0.0" upper="1.57"/></joint>
  <joint name="fix" type="fixed"><parent link="door"/><child link="knob"/></joint>
  <joint name="spin" type="continuous"><parent link="base"/><child link="helper"/><axis xyz="1 0 0"/></joint>
</robot>
