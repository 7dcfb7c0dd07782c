<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE bodies_system SYSTEM "../../../../templates/bodies.dtd">
<bodies_system>
    <links display_range="-5 5 -4 4 0 6" view_angle="0 90">
      <link_rigid num="1" name="Spatial test platform">
        <joint type="SPATIAL_EULER_XYZ" q_initial="0.2 -0.1 2.5 0.05 -0.1 0.2"/>
        <physical>
          <mass>10.0</mass>
          <com_location>0.01 -0.02 0.5</com_location>
          <end_location>0.0 0.0 0.0</end_location>
          <inertia ref="com">
            <Ixx>1.2</Ixx>
            <Iyy>1.1</Iyy>
            <Izz>0.9</Izz>
            <Ixy>0.01</Ixy>
            <Ixz>-0.02</Ixz>
            <Iyz>0.015</Iyz>
          </inertia>
        </physical>
        <parent>
          <num>0</num>
          <location>0.0 0.0 0.0</location>
        </parent>
      </link_rigid>
    </links>
</bodies_system>
