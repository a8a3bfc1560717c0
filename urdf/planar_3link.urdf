<?xml version="1.0"?>
<!--
  A planar three-link arm, made up for this package (SI units: m, kg, kg m^2, rad).

  Conventions (the same as planar_arm.urdf):
  - The arm moves in the vertical x-z plane of base_link; gravity is -z (9.81 m/s^2).
  - Every joint turns about -y, so a positive angle lifts +x toward +z; the joint angles are
    RELATIVE (theta_i is link i against link i-1). The absolute link angles from the horizontal
    are q = T theta with T the lower-triangular matrix of ones (docs/urdf_arms.md).
  - Each link frame sits at its proximal joint with +x along the link; the CoM is at the middle.
  - Links are solid aluminium-like rods (a cylinder of radius r, length l): about the CoM,
    ixx = m r^2 / 2 (along the link), iyy = izz = m (3 r^2 + l^2) / 12.
      link1: m = 3.0, l = 0.4, r = 0.03:  ixx = 0.00135,  iyy = izz = 0.040675
      link2: m = 2.0, l = 0.3, r = 0.025: ixx = 0.000625, iyy = izz = 0.0153125
      link3: m = 1.0, l = 0.2, r = 0.02:  ixx = 0.0002,   iyy = izz = 0.003433
  - Joints are continuous (no stop). <limit> effort is about 2.5 times the largest holding
    torque (arm stretched out horizontally: 24.5, 6.9 and 0.98 N m); velocity is a servo's
    rated speed. <dynamics> damping and friction 0: the model is frictionless.
  - base_link is the fixed root and carries no inertia; tip is a frame at the end of link3 with
    a negligible inertial (1e-12 kg), so no tool gives it a default mass.
  test/test_urdf_model.py checks this file's inertias and dynamics.
-->
<robot name="planar_3link">
  <material name="grey">
    <color rgba="0.6 0.6 0.6 1.0"/>
  </material>
  <material name="blue">
    <color rgba="0.2 0.4 0.8 1.0"/>
  </material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.1"/>
      </geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="60" velocity="3.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.00135" ixy="0" ixz="0" iyy="0.040675" iyz="0" izz="0.040675"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.03" length="0.4"/>
      </geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.03" length="0.4"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="25" velocity="4.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.000625" ixy="0" ixz="0" iyy="0.0153125" iyz="0" izz="0.0153125"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.3"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.3"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="8" velocity="6.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.003433" iyz="0" izz="0.003433"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.02" length="0.2"/>
      </geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.02" length="0.2"/>
      </geometry>
    </collision>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1e-12"/>
      <inertia ixx="1e-15" ixy="0" ixz="0" iyy="1e-15" iyz="0" izz="1e-15"/>
    </inertial>
  </link>
</robot>
