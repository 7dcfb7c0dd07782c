<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE bodies_system SYSTEM "../../../../templates/bodies.dtd">
<bodies_system>
    <links display_range="-1.5 1.5 -1.25 1.25 -0.25 0.25" view_angle="0 90">
      <link_rigid num="1" name="Link 1">
        <joint type="PLANAR_XY" q_initial="0 0 0"/>
        <physical>
          <mass>1.0</mass>
          <com_location>0 0 0</com_location>
          <end_location>0.0 0.0 0.0</end_location>
          <inertia ref="com">
            <Ixx>0</Ixx>
            <Iyy>0</Iyy>
            <Izz>0.1</Izz>
            <Ixy>0</Ixy>
            <Ixz>0</Ixz>
            <Iyz>0</Iyz>
          </inertia>
        </physical>
        <parent>
          <num>0</num>
          <location>0.0 0.0 0.0</location>
        </parent>
      </link_rigid>
      <link_rigid num="2" name="Link 2">
        <joint type="PLANAR_XY" q_initial="0 0 0"/>
        <physical>
          <mass>1.0</mass>
          <com_location>0 0 0</com_location>
          <end_location>0.0 0.0 0.0</end_location>
          <inertia ref="com">
            <Ixx>0</Ixx>
            <Iyy>0</Iyy>
            <Izz>0.1</Izz>
            <Ixy>0</Ixy>
            <Ixz>0</Ixz>
            <Iyz>0</Iyz>
          </inertia>
        </physical>
        <parent>
          <num>1</num>
          <location>0.0 0.0 0.0</location>
        </parent>
      </link_rigid>
    </links>
</bodies_system>
