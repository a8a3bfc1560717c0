"""A node's /diagnostics message: one status of its arm with its key-values, stamped now."""

from __future__ import annotations

from rclpy.node import Node

from planar_arm_sim.core.names import hardware_id


def diagnostics(node: Node, status, values: dict[str, object]):
    """Build a DiagnosticArray holding ``status`` with ``values`` as key-values, stamped now.

    The status's hardware_id names the arm: the node's namespace (``hardware_id``).
    """
    status.hardware_id = hardware_id(node.get_namespace())
    from diagnostic_msgs.msg import DiagnosticArray, KeyValue
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg
