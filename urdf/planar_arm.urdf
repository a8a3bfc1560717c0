<?xml version="1.0"?>
<!--
  The planar two-link arm of the paper, Table 1 (SI units: m, kg, kg m^2, rad).

  Conventions:
  - The arm moves in the vertical x-z plane of base_link; gravity is -z (standard, 9.81 m/s^2).
  - Both joints turn about -y, so a positive angle lifts +x toward +z: joint1 = 90 deg is link 1
    straight up, as the paper's q1.
  - joint2 is RELATIVE (theta2 = q2 - q1 of the paper's absolute link angles); /joint_states uses
    these joint angles (docs/contract.md §5).
  - Each link frame sits at its proximal joint with +x along the link: CoM at x = a_i, inertia
    about the CoM with iyy = I_i (the axis of rotation; the only term the planar dynamics see),
    izz = I_i and a tiny ixx so the tensor satisfies the triangle inequality.
  - Table 1: m1 = 2, a1 = 0.375, l1 = 0.5, I1 = 0.02; m2 = 1, a2 = 0.25, l2 = 0.4, I2 = 0.01.
  - base_link is the fixed root and carries no inertia (KDL warns about an inertial on the root).
  - tip is a frame at l2 along link 2, fixed to it, with a negligible inertial (1e-12 kg): a link
    with no <inertial> gets a default 1 kg in some tools (PyBullet), which would add a payload.
    Nothing the dynamics see changes by more than ~1e-12 (test/test_pinocchio.py).
  - Visuals: link cylinders from joint to joint (length l_i), spheres at the elbow and the tip;
    collisions are the link cylinders. Frames for robot_state_publisher/RViz: base_link, link1,
    link2, tip.
  - Joints are continuous: the plant integrates the angles unwrapped, with no stop.
    <limit> effort = the plant's effort_limit default (1000 N m a joint, planar_arm_sim/limits.py).
    <limit> velocity: the plant bounds no rate; a run stops only past its divergence rule,
    |q_i'| > 1e6 rad/s in link rates (arm/integrate.py), so theta1' = q1' reaches 1e6 and
    theta2' = q2' - q1' reaches 2e6 rad/s. ros2_control zeroes an effort that pushes a joint
    past its URDF velocity, so a tighter number would change the runs (docs/urdf.md).
    <dynamics> damping and friction 0: the model of eq. (101) is frictionless.
  - <ros2_control>: the interfaces config/controllers.yaml's controllers claim (docs/urdf.md).
  test/test_pinocchio.py checks this file against planar_arm_sim/arm/model.py, test/test_urdf.py
  its limits and its ros2_control block against the code and config/controllers.yaml.
-->
<robot name="planar_arm">
  <material name="grey">
    <color rgba="0.6 0.6 0.6 1.0"/>
  </material>
  <material name="blue">
    <color rgba="0.2 0.4 0.8 1.0"/>
  </material>
  <material name="orange">
    <color rgba="0.9 0.5 0.1 1.0"/>
  </material>

  <link name="base_link">
    <!-- A small post under joint 1, drawn only. -->
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.1"/>
      </geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1000" velocity="1e6"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.375 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
    <!-- Cylinders lie along +x: rotate the URDF cylinder (along z) by 90 deg about y. -->
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.02" length="0.5"/>
      </geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.02" length="0.5"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1000" velocity="2e6"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <!-- the elbow -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.03"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.015" length="0.4"/>
      </geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.015" length="0.4"/>
      </geometry>
    </collision>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1e-12"/>
      <inertia ixx="1e-15" ixy="0" ixz="0" iyy="1e-15" iyz="0" izz="1e-15"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.025"/>
      </geometry>
      <material name="grey"/>
    </visual>
  </link>

  <!--
    ros2_control (hardware_interface's component parser): one system, both joints, an effort
    command interface and position, velocity and effort state interfaces each, as
    config/controllers.yaml's effort_controller and joint_state_broadcaster claim. The position
    starts at the paper's q0 (arm/paper.py Q0_JOINT).
    mock_components/GenericSystem mirrors each command to the state of the same name: it moves
    nothing (no dynamics), it checks the plumbing. For Gazebo, change this one plugin name to
    gz_ros2_control/GazeboSimSystem (no other hardware parameter depends on it); the <gazebo>
    plugin block and the world joint Gazebo also needs are in docs/urdf.md.
  -->
  <ros2_control name="planar_arm" type="system">
    <hardware>
      <plugin>mock_components/GenericSystem</plugin>
    </hardware>
    <joint name="joint1">
      <command_interface name="effort"/>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
      <state_interface name="effort"/>
    </joint>
    <joint name="joint2">
      <command_interface name="effort"/>
      <state_interface name="position">
        <param name="initial_value">0.0</param>
      </state_interface>
      <state_interface name="velocity"/>
      <state_interface name="effort"/>
    </joint>
  </ros2_control>
</robot>
