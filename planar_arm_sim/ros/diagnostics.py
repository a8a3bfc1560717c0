"""A node's /diagnostics message: one status with its key-values, stamped now."""

from __future__ import annotations

from rclpy.node import Node


def diagnostics(node: Node, status, values: dict[str, object]):
    """Build a DiagnosticArray holding ``status`` with ``values`` as key-values, stamped now."""
    from diagnostic_msgs.msg import DiagnosticArray, KeyValue
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg
