"""Session-wide set-up: DDS on loopback only, and a ROS domain id no other run is using.

Every test that touches ROS gets its own rclpy Context (``ros`` fixture) on that domain, an
executor, bounded spinning, and a teardown that always runs.
"""

from __future__ import annotations

import os
from pathlib import Path
import sys
import time
from typing import Callable, Iterator

import pytest

from planar_arm_sim.localhost import claim_domain_id, local_ros_env

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent
_lock_handle = None


def pytest_configure(config: pytest.Config) -> None:
    global _lock_handle
    if os.environ.get('PLANAR_ARM_TEST_DOMAIN_ID') is None:
        domain, _lock_handle = claim_domain_id()  # held for the whole session
        os.environ['PLANAR_ARM_TEST_DOMAIN_ID'] = str(domain)
    os.environ.update(local_ros_env(int(os.environ['PLANAR_ARM_TEST_DOMAIN_ID'])))
    venv = str(VENV_BIN.parent)
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '')
    if venv not in prefixes.split(os.pathsep):
        os.environ['AMENT_PREFIX_PATH'] = venv + (os.pathsep + prefixes if prefixes else '')


class RosHarness:
    """An rclpy Context + SingleThreadedExecutor; nodes added here are destroyed at teardown."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list = []

    def add(self, node_cls, **kwargs):
        node = node_cls(context=self.context, **kwargs)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name: str):
        """A plain helper node (probes, service clients) on this context."""
        from rclpy.node import Node
        node = Node(name, context=self.context)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 30.0,
                   max_cycles: int = 10_000_000) -> bool:
        """Spin until ``predicate()`` is true, ``timeout`` wall seconds pass, or max_cycles."""
        deadline = time.monotonic() + timeout
        cycles = 0
        while not predicate():
            if time.monotonic() > deadline or cycles >= max_cycles:
                return False
            self.executor.spin_once(timeout_sec=0.05)
            cycles += 1
        return True

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, client, request, timeout: float = 10.0):
        """Call a service and spin until the answer comes; fails the test on timeout."""
        assert client.wait_for_service(timeout_sec=timeout), f'{client.srv_name} not available'
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), f'{client.srv_name}: no answer'
        return future.result()

    def close(self) -> None:
        import rclpy
        self.executor.shutdown(timeout_sec=1.0)
        for node in reversed(self.nodes):
            try:
                node.destroy_node()
            except Exception:  # teardown must finish whatever a test left behind
                pass
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()


@pytest.fixture(scope='session')
def ros_env() -> dict[str, str]:
    """The environment for subprocesses that talk ROS: same domain, loopback only."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env
