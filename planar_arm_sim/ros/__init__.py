"""The rclpy layer: the plant, controller and recorder nodes, ``arm`` (all in one process).

Each node converts messages and parameters and calls its core in ``planar_arm_sim.core``.
"""
