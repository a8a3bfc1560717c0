"""The ROS 2 nodes (plant, controller, recorder, both in one process) and their shared ROS code.

The node cores (``plant``, ``controller``: their parameter tables, the logic), ``params`` (the
table type and the one value check), ``names`` and ``launch_support`` import no rclpy; the nodes,
``ros_common`` and ``ros_params`` (descriptors, the one set_parameters path) do.
"""
