"""The nodes' ROS-free logic: plant and controller cores, lockstep, parameter tables, names.

Imports no rclpy and no message package (test_import_graph); ``planar_arm_sim.ros`` wraps it in
nodes. ``presets`` reads the shipped params files, ``paths`` checks output names, ``overrides``
the start-up parameter names, ``launch_support`` the launch file's arguments.
"""
