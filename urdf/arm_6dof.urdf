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
  - Each joint's motor rotor, reflected through its gear (N^2 I_rotor), is part of the link the
    joint moves, since URDF has no armature tag: a = 0.3 kg m^2 for joint1-3 (the large drives)
    and 0.15 kg m^2 for joint4-6 (the wrist), the range of a UR-size arm (MuJoCo Menagerie's
    UR5e gives every joint an armature of 0.1). It is added as a I (the same about all three
    axes, joint axis included): unchanged by any rotation, so the tensor stays valid, and it
    puts the least configuration dependence into M (the k_c of eq. 94 measures it; a thin
    disk, a about the axis and a/2 about the others, gives a larger certified k_c). Every
    joint that moves the link sees a too: an overestimate of the base joints' inertia that URDF
    cannot avoid. Masses and CoMs are the cylinders': G(q) does not depend on the rotors.
      link1: ixx = iyy = 0.00735 + 0.3, izz = 0.0063 + 0.3
      link2: ixx = iyy = 0.11592 + 0.3, izz = 0.011344 + 0.3
      link3: ixx = iyy = 0.032688 + 0.3, izz = 0.002 + 0.3
      link4: ixx = izz = 0.00192 + 0.15, iyy = 0.00096 + 0.15; link5: the same, axes y and z
      swapped; link6: ixx = izz = 0.000131875 + 0.15, iyy = 0.00018375 + 0.15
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
      <inertia ixx="0.30735" ixy="0" ixz="0" iyy="0.30735" iyz="0" izz="0.3063"/>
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
      <inertia ixx="0.41592" ixy="0" ixz="0" iyy="0.41592" iyz="0" izz="0.311344"/>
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
      <inertia ixx="0.332688" ixy="0" ixz="0" iyy="0.332688" iyz="0" izz="0.302"/>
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
      <inertia ixx="0.15192" ixy="0" ixz="0" iyy="0.15096" iyz="0" izz="0.15192"/>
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
      <inertia ixx="0.15192" ixy="0" ixz="0" iyy="0.15192" iyz="0" izz="0.15096"/>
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
      <inertia ixx="0.150131875" ixy="0" ixz="0" iyy="0.15018375" iyz="0" izz="0.150131875"/>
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
