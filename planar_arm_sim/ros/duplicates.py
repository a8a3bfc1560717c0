"""Peers that must be unique on the graph (one plant, one controller per topic): DuplicateWatch."""

from __future__ import annotations

from rclpy.node import Node

from planar_arm_sim.core.names import resolve

# The DDS graph can list an endpoint before its node's name arrives (rmw_dds_common's
# graph cache fills it in later); such a publisher is counted but not given a wrong name.
UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'
UNNAMED_PUBLISHER = '(a node whose name is not yet on the graph)'


def other_publishers(node: Node, topic: str, own: int = 0) -> list[str]:
    """Fully qualified names of the publishers of ``topic`` (resolved) not ``node``'s own.

    ``own``: how many of them are this node's. Counted by name, less ``own`` of this node's
    name, so a second node with the *same* name (two plants both `planar_arm_plant`) counts.
    """
    names = sorted(resolve(i.node_namespace, i.node_name)
                   if i.node_name != UNKNOWN_NODE_NAME else UNNAMED_PUBLISHER
                   for i in node.get_publishers_info_by_topic(topic))
    me = node.get_fully_qualified_name()
    for _ in range(own):
        if me in names:
            names.remove(me)
    return names


class DuplicateWatch:
    """Peers on the graph that must be unique: ERROR in the log once per change of the set.

    ``checks`` maps a resolved topic to (what it means, how many of its publishers are this
    node's, how many other publishers are fine); ``problems`` is what /diagnostics reports
    (empty while the graph is sane).
    """

    def __init__(self, node: Node, checks: dict[str, tuple[str, int, int]]) -> None:
        self.node = node
        self.checks = checks
        self.problems: list[str] = []

    def poll(self) -> bool:
        """Re-read the graph; True if the set of problems changed."""
        problems = []
        for topic, (what, own, allowed) in self.checks.items():
            others = other_publishers(self.node, topic, own)
            if len(others) > allowed:
                problems.append(f'{what} on {topic}: {", ".join(others)}')
        changed = problems != self.problems
        self.problems = problems
        if changed:
            for text in problems:
                self.node.get_logger().error(f'duplicate: {text}')
            if not problems:
                self.node.get_logger().info('duplicates gone: one plant and one controller '
                                            'per topic again')
        return changed
