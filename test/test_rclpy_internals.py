"""Each use of rclpy beyond its public API (ros/rclpy_internals.py), checked on this rclpy.

One test per use: it fails with a message naming the rclpy attribute and the rclpy version
when an rclpy changes it, and each function refuses loudly (RclpyChanged) when the attribute
is gone, never silently returning nothing.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
import rclpy
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from std_msgs.msg import Float64MultiArray

from planar_arm_sim.ros import rclpy_internals
from planar_arm_sim.ros.rclpy_internals import (
    CheckedParameterChanges, enable_ros_time_override, RCLError, RclpyChanged, RCLPY_VERSION,
    received_overrides, take_waiting)

REPO = Path(__file__).resolve().parent.parent
ON = f'rclpy {RCLPY_VERSION}'
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


@pytest.mark.ros
def test_received_overrides_lists_rcl_and_constructor_overrides():
    context = rclpy.Context()
    rclpy.init(context=context, args=['x', '--ros-args', '-p', 'from_rcl:=1'])
    try:
        node = Node('internals_probe', context=context,
                    parameter_overrides=[Parameter('from_constructor', value=2.0)])
        got = received_overrides(node)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert sorted(got) == ['from_constructor', 'from_rcl'], \
        f'{ON}: Node._parameter_overrides no longer holds the start-up overrides: {got}'


def test_take_waiting_takes_what_the_reader_holds_in_order(ros):
    node = ros.node('internals_take')
    sub = node.create_subscription(Float64MultiArray, 'internals_take', lambda _: None,
                                   RELIABLE)
    ros.executor.remove_node(node)  # no callback may take them first
    pub = node.create_publisher(Float64MultiArray, 'internals_take', RELIABLE)
    assert ros.spin_until(lambda: pub.get_subscription_count() == 1)
    for k in range(3):
        pub.publish(Float64MultiArray(data=[float(k)]))
    # acknowledged by a reliable reader: all three are in its history
    assert pub.wait_for_all_acked(Duration(seconds=30))
    taken = [list(m.data) for m in take_waiting(sub)]
    assert taken == [[0.0], [1.0], [2.0]], \
        f'{ON}: Subscription.handle.take_message no longer takes the queued messages: {taken}'
    assert list(take_waiting(sub)) == []


def test_ros_time_override_makes_the_clock_report_the_time_set(ros):
    clock = ros.node('internals_clock').get_clock()
    enable_ros_time_override(clock)
    clock.set_ros_time_override(Time(seconds=12, nanoseconds=5, clock_type=ClockType.ROS_TIME))
    assert clock.ros_time_is_active, \
        f'{ON}: Clock.handle.set_ros_time_override_is_enabled did not activate ROS time'
    assert clock.now().nanoseconds == 12 * 10**9 + 5


class _Checked(CheckedParameterChanges, Node):
    """A node whose check refuses every value but 1.0, naming it."""

    def __init__(self, **kwargs) -> None:
        super().__init__('internals_checked', **kwargs)
        self.declare_parameter('p', 1.0)
        self.refused = 0

    def changes_and_refusal(self, params):
        bad = [p for p in params if p.value != 1.0]
        return list(params), (f'checked: {bad[0].name} = {bad[0].value!r}' if bad else '')

    def parameters_refused(self) -> None:
        self.refused += 1


def test_both_parameter_services_go_through_set_parameters_atomically(ros):
    node = ros.add(_Checked)
    client_node = ros.node('internals_client')
    msg = Parameter('p', value=2.0).to_parameter_msg()
    single = client_node.create_client(SetParameters, '/internals_checked/set_parameters')
    atomic = client_node.create_client(SetParametersAtomically,
                                       '/internals_checked/set_parameters_atomically')
    results = ros.call(single, SetParameters.Request(parameters=[msg])).results
    result = ros.call(atomic, SetParametersAtomically.Request(parameters=[msg])).result
    for what, res in (('set_parameters', results[0]), ('set_parameters_atomically', result)):
        assert res.reason == 'checked: p = 2.0', \
            (f'{ON}: the /{what} service no longer calls Node.set_parameters_atomically '
             f'(got {res.reason!r})')
    assert node.set_parameters([Parameter('p', value=3.0)])[0].reason == 'checked: p = 3.0'
    assert node.refused == 3 and node.get_parameter('p').value == 1.0
    ok = node.set_parameters_atomically([Parameter('p', value=1.0)])
    assert isinstance(ok, SetParametersResult) and ok.successful


@pytest.mark.ros
def test_rcl_error_is_what_rclpy_init_raises_on_a_bad_argument():
    context = rclpy.Context()
    with pytest.raises(RCLError):
        rclpy.init(context=context, args=['x', '--ros-args', '-p', 'no_value'])
    rclpy.try_shutdown(context=context)


def test_each_function_refuses_loudly_when_its_attribute_is_gone():
    class Bare:
        handle = object()
    with pytest.raises(RclpyChanged, match=r'rclpy .*Node\._parameter_overrides'):
        received_overrides(Bare())
    with pytest.raises(RclpyChanged, match=r'take_message'):
        list(take_waiting(Bare()))
    with pytest.raises(RclpyChanged, match=r'set_ros_time_override_is_enabled'):
        enable_ros_time_override(Bare())


# documented standard-library names that start with an underscore
STDLIB_UNDERSCORED = {('os', '_exit')}


def test_no_other_module_of_the_ros_layer_reads_a_private_rclpy_attribute():
    # `obj._name` on anything but self/cls, and rclpy's private modules, only in rclpy_internals
    bad = []
    for path in sorted((REPO / 'planar_arm_sim').rglob('*.py')):
        if path == Path(rclpy_internals.__file__):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and any(
                    part.startswith('_') for part in node.module.split('.')[1:]) \
                    and node.module.startswith('rclpy'):
                bad.append(f'{path.relative_to(REPO)}:{node.lineno}: import {node.module}')
            if path.parent.name == 'ros' and isinstance(node, ast.Attribute) \
                    and node.attr.startswith('_') and not node.attr.startswith('__') \
                    and not (isinstance(node.value, ast.Name)
                             and (node.value.id in ('self', 'cls')
                                  or (node.value.id, node.attr) in STDLIB_UNDERSCORED)):
                bad.append(f'{path.relative_to(REPO)}:{node.lineno}: .{node.attr}')
    assert not bad, 'private rclpy uses outside ros/rclpy_internals.py:\n' + '\n'.join(bad)
