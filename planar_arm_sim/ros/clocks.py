"""The nodes' clocks: steady timers, and a ROS clock that follows the stamps it answers."""

from __future__ import annotations

from typing import Callable

from rclpy.clock import Clock, ClockType
from rclpy.time import Time

from planar_arm_sim.ros.rclpy_internals import enable_ros_time_override


def steady_clock() -> Clock:
    """Wall-clock timers that never wait on /clock (the plant owns sim time)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def follow_stamps(clock: Clock) -> Callable[[int, int], None]:
    """Make a node's ROS clock report sim time set by hand; return the setter ``(sec, nsec)``.

    A node that answers stamped states takes its time from them instead of subscribing to
    /clock: ``setter(sec, nanosec)`` makes ``clock.now()`` that time (ROS time override, as a
    TimeSource does from /clock). ``use_sim_time`` later set on the node hands the clock to
    /clock, as for any node.
    """
    enable_ros_time_override(clock)

    def setter(sec: int, nanosec: int) -> None:
        clock.set_ros_time_override(Time(seconds=sec, nanoseconds=nanosec,
                                         clock_type=ClockType.ROS_TIME))
    return setter
