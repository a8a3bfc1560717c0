"""Every use of rclpy beyond its public API, each in one function (test_rclpy_internals).

rclpy 7.1 (Jazzy) offers no public way to do these; each function names the rclpy attribute
it relies on and raises ``RclpyChanged`` (naming it and the rclpy version) when it is gone,
so an rclpy that changes it fails at once and says where, never silently:

- ``received_overrides``: ``Node._parameter_overrides``, the start-up overrides a node got.
- ``take_waiting``: ``Subscription.handle.take_message``, a take outside the executor.
- ``enable_ros_time_override``: ``Clock.handle.set_ros_time_override_is_enabled``, which
  rclpy's TimeSource calls through the private ``ROSClock._set_ros_time_is_active``.
- ``CheckedParameterChanges``: overrides ``Node.set_parameters[_atomically]``, relying on
  rclpy's ParameterService calling ``node.set_parameters_atomically`` for both services.
- ``RCLError``: rcl's exception, exported only by the private ``rclpy._rclpy_pybind11``.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import Any, Iterator, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription

__all__ = ['CheckedParameterChanges', 'enable_ros_time_override', 'RCLError', 'RclpyChanged',
           'RCLPY_VERSION', 'received_overrides', 'take_waiting']

try:
    RCLPY_VERSION = version('rclpy')
except PackageNotFoundError:  # a colcon/apt install: no distribution metadata
    RCLPY_VERSION = 'of this install'


class RclpyChanged(RuntimeError):
    """An rclpy internal this package relies on is not what rclpy 7.1 had."""

    def __init__(self, attribute: str, what: str) -> None:
        super().__init__(f'rclpy {RCLPY_VERSION}: {attribute} is not what rclpy 7.1 (Jazzy) '
                         f'had ({what}); planar_arm_sim/ros/rclpy_internals.py must follow it')


def received_overrides(node: Node) -> list[str]:
    """Return the names of the start-up overrides ``node`` got, declared or not.

    rcl's (``-p``, the params-file sections that match the node) and the constructor's
    ``parameter_overrides``. rclpy keeps them only in ``Node._parameter_overrides`` (no public
    getter, and rcl's matching of sections to a node is not exposed either).
    """
    overrides = getattr(node, '_parameter_overrides', None)
    if not isinstance(overrides, dict):
        raise RclpyChanged('Node._parameter_overrides', 'a dict of name -> Parameter')
    return list(overrides)


def take_waiting(sub: Subscription) -> Iterator[Any]:
    """Take every message waiting in ``sub``'s reader now, outside the executor, in order.

    rclpy has no public take; its executors call ``sub.handle.take_message(msg_type, raw)``,
    which returns (message, info) or None when the reader is empty.
    """
    take = getattr(sub.handle, 'take_message', None)
    if take is None:
        raise RclpyChanged('Subscription.handle.take_message', 'take_message(type, raw)')
    with sub.handle:
        while (taken := take(sub.msg_type, sub.raw)) is not None:
            yield taken[0]


def enable_ros_time_override(clock: Clock) -> None:
    """Make ``clock`` (ROS time) report the time set with ``set_ros_time_override``.

    What a TimeSource does for /clock (through the private ``ROSClock._set_ros_time_is_active``).
    """
    enable = getattr(clock.handle, 'set_ros_time_override_is_enabled', None)
    if enable is None:
        raise RclpyChanged('Clock.handle.set_ros_time_override_is_enabled', 'a bool setter')
    with clock.handle:
        enable(True)


class CheckedParameterChanges:
    """Mixin for a Node: every parameter change goes through ``changes_and_refusal`` first.

    rclpy's ParameterService answers both /set_parameters (one parameter at a time) and
    /set_parameters_atomically with ``node.set_parameters_atomically``; overriding it (and
    ``set_parameters``, which rclpy routes past it) puts this node's check before rclpy's own.
    The pre-set callback cannot refuse with a reason, and the on-set callback runs after
    rclpy's type and read-only checks, whose reasons name neither the value nor the bound.
    The class that mixes this in defines ``changes_and_refusal(params) -> (changes, reason)``
    and ``parameters_refused()``.
    """

    def set_parameters(self: Any, parameter_list: Sequence[Parameter]
                       ) -> list[SetParametersResult]:
        """Set each parameter on its own, as rclpy does, each through the check first."""
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def set_parameters_atomically(self: Any, parameter_list: Sequence[Parameter]
                                  ) -> SetParametersResult:
        """Set all or none of ``parameter_list``, through the check first, then rclpy's."""
        changes, reason = self.changes_and_refusal(parameter_list)
        if reason:
            result = SetParametersResult(successful=False, reason=reason)
        elif not changes:
            result = SetParametersResult(successful=True)
        else:
            result = super().set_parameters_atomically(changes)
        if not result.successful:
            self.parameters_refused()
        return result
