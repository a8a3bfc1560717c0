"""The ROS 2 nodes (plant, controller, recorder, both in one process) and their shared ROS code.

The node cores (``plant``, ``controller``) and ``names`` import no rclpy; the nodes do.
"""
