# ros2_control for urdf/planar_arm.urdf (its <ros2_control> block): the controller manager, a
# joint_state_broadcaster and an effort controller, in ROS 2 Jazzy's syntax. How to run them:
# docs/urdf.md. test/test_urdf.py checks this file against the URDF and the package's names.
controller_manager:
  ros__parameters:
    # Hz: one update per plant step (dt = 1 ms, the plant's default and the step of every
    # offline run), so the hardware holds each effort command over one step as the plant does.
    update_rate: 1000

    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    effort_controller:
      type: effort_controllers/JointGroupEffortController

# Publishes joint_states (/joint_states in the root namespace) as the plant does: joint1, joint2,
# with position, velocity and effort (the URDF's state interfaces, each claimed by name).
joint_state_broadcaster:
  ros__parameters:
    joints: [joint1, joint2]
    interfaces: [position, velocity, effort]

# Subscribes ~/commands = /effort_controller/commands (std_msgs/Float64MultiArray, [u1, u2] in
# joint order, N m): the topic this package's controller node publishes its commands on
# (planar_arm_sim/core/names.py, COMMANDS_TOPIC) and its plant reads. Claims each joint's effort
# command interface.
effort_controller:
  ros__parameters:
    joints: [joint1, joint2]
