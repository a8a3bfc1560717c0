<?xml version="1.0"?>
<!--
  A six-joint serial arm with a UR-like layout, made up for this package (SI units: m, kg,
  kg m^2, rad). Not any vendor's robot: the lengths, masses and inertias are invented.

  Conventions:
  - base_link is the fixed root (no inertia), z up; gravity is -z (9.81 m/s^2).
  - joint1 pans about z at 0.16 m; joint2 (shoulder) and joint3 (elbow) turn about y; at zero
    every joint angle the arm points straight up: upper arm 0.42 m, forearm 0.39 m along z, the
    shoulder and elbow offset 0.14 and -0.12 m along y. The wrist: joint4 about y, joint5 about z
    (0.1 m along y), joint6 about y (0.1 m along z); tool0 is a frame 0.06 m along y of link6.
  - Each link is a solid cylinder of radius r and length l about its CoM: m r^2 / 2 about its
    own axis, m (3 r^2 + l^2) / 12 about the two others.
      link1: m = 3.5, r = 0.06,  l = 0.12 (axis z), CoM on the joint1 axis
      link2: m = 7.5, r = 0.055, l = 0.42 (axis z), CoM 0.21 m up the upper arm
      link3: m = 2.5, r = 0.04,  l = 0.39 (axis z), CoM 0.195 m up the forearm
      link4: m = 1.2, r = 0.04,  l = 0.12 (axis y); link5: the same, axis z
      link6: m = 0.3, r = 0.035, l = 0.04 (axis y)
  - Joints are revolute with a two-turn range (-2 pi .. 2 pi); <limit> effort 150 N m for the
    three large joints (about 3 times the shoulder's holding torque with the arm stretched out
    horizontally, 53 N m) and 28 N m for the wrist; velocity 3 and 6 rad/s. <dynamics> damping
    and friction 0: the model is frictionless.
  test/test_urdf_model.py checks this file's inertias and dynamics.
-->
<robot name="arm_6dof">
  <material name="grey">
    <color rgba="0.6 0.6 0.6 1.0"/>
  </material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.16"/>
      </geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.16" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.00735" ixy="0" ixz="0" iyy="0.00735" iyz="0" izz="0.0063"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.12"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.12"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.14 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.21" rpy="0 0 0"/>
      <mass value="7.5"/>
      <inertia ixx="0.11592" ixy="0" ixz="0" iyy="0.11592" iyz="0" izz="0.011344"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.21" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.42"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.21" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.42"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.12 0.42" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.195" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.032688" ixy="0" ixz="0" iyy="0.032688" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.195" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.39"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.195" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.39"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.39" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="6.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link4">
    <inertial>
      <origin xyz="0 0.05 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00192" ixy="0" ixz="0" iyy="0.00096" iyz="0" izz="0.00192"/>
    </inertial>
    <visual>
      <origin xyz="0 0.05 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.12"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.05 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.12"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0.1 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="6.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00192" ixy="0" ixz="0" iyy="0.00192" iyz="0" izz="0.00096"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.12"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.12"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="6.0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link6">
    <inertial>
      <origin xyz="0 0.02 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000131875" ixy="0" ixz="0" iyy="0.00018375" iyz="0" izz="0.000131875"/>
    </inertial>
    <visual>
      <origin xyz="0 0.02 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.04"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.02 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.04"/>
      </geometry>
    </collision>
  </link>

  <joint name="tool0_joint" type="fixed">
    <parent link="link6"/>
    <child link="tool0"/>
    <origin xyz="0 0.06 0" rpy="0 0 0"/>
  </joint>

  <link name="tool0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1e-12"/>
      <inertia ixx="1e-15" ixy="0" ixz="0" iyy="1e-15" iyz="0" izz="1e-15"/>
    </inertial>
  </link>
</robot>
