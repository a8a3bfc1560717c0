"""A helper node on a Context of its own, spun by hand (a monitor inside a tool or the bench)."""

from __future__ import annotations

import rclpy
from rclpy.context import Context

from planar_arm_sim.ros.executors import make_executor


class LocalNode:
    """A helper node on a Context of its own (a monitor inside a tool), spun by hand."""

    def __init__(self, name: str, domain: int, namespace: str = '') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context, namespace=namespace or None)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)

    def spin_once(self, timeout: float = 0.05) -> None:
        """Run at most one callback, waiting up to ``timeout`` s for one."""
        self.executor.spin_once(timeout_sec=timeout)

    def close(self) -> None:
        """Shut the executor down, destroy the node, shut its context down."""
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
