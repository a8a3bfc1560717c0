"""A stand-in for a ros2_control arm: mock hardware, joint_state_broadcaster, an effort controller.

What the controller node sees of such an arm (docs/ros2_control.md, from the sources of
ros2_controllers): ``joint_states`` (sensor_msgs/JointState) published by joint_state_broadcaster
with ``rclcpp::SystemDefaultsQoS``, every joint it has in its own order, position, velocity and
effort for each, stamped with the controller manager's clock; and ``<controller>/commands``
(std_msgs/Float64MultiArray) read by a JointGroupEffortController with the same QoS, ``data[i]``
for its ``joints[i]``, the layout ignored. A command of the wrong size or with a non-finite value
is not applied: the effort interfaces keep the last command applied.

The stand-in does that on one steady timer of its own, at a fixed rate: each tick publishes the
state, then moves the arm on by ``dt`` of simulated time with the latest command received
(zero-order hold), as ros2_control's read / update / write cycle does. No /clock, no lockstep: a
command answers whatever state the controller took last. The physics is the paper's arm
(``arm.model``, ``arm.integrate.rk4_step``); ``dt`` per tick (not the wall time between ticks)
keeps the run the same on a loaded machine, up to how many ticks a command takes to arrive
(``command_ages``, read from the label this package's controller writes: the physics ignores
the layout, as forward_command_controller does).

One liberty, so that no load can change the run beyond what the test proves offline: a tick
whose newest command answers a state more than ``max_age`` ticks old (before the first
command: every tick from tick ``max_age`` on) does not happen: the manager's loop waits for
the answer (``counts['waited']``). A real controller manager would tick on with the old
command.
"""

from __future__ import annotations

from collections import Counter
import math
from typing import Sequence

from rclpy.node import Node
from rclpy.qos import qos_profile_system_default
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from planar_arm_sim.arm.integrate import rk4_step
from planar_arm_sim.arm.model import ArmModel, joint_to_link, link_to_joint
from planar_arm_sim.core.names import stamp_from_label, stamp_ns
from planar_arm_sim.ros.clocks import steady_clock

# The arm's own names: the paper's joint 1 is its shoulder, joint 2 its elbow; the gripper is a
# joint the paper's controller does not control (joint_state_broadcaster publishes every joint).
SHOULDER, ELBOW, GRIPPER = 'shoulder', 'elbow', 'gripper'
STATE_NAMES = (GRIPPER, ELBOW, SHOULDER)  # the broadcaster's order, not the arm's
COMMAND_JOINTS = (SHOULDER, ELBOW)        # the effort controller's `joints` parameter
CONTROLLER_NAME = 'effort_controller'
TICK_PERIOD_S = 0.001                     # the controller manager's update period (wall)


class Ros2ControlStandIn(Node):
    """The arm, its broadcaster and its effort controller, as one node (see the module)."""

    def __init__(self, dt: float, q0_joint: Sequence[float], max_ticks: int, max_age: int,
                 model: ArmModel | None = None, **kwargs) -> None:
        super().__init__('ros2_control_standin', **kwargs)
        self.model = model or ArmModel()
        self.dt = dt
        self.max_ticks = max_ticks
        self.max_age = max_age
        q = joint_to_link(q0_joint)
        self.x = (float(q[0]), float(q[1]), 0.0, 0.0)  # link coordinates, at rest
        self.effort = {name: 0.0 for name in COMMAND_JOINTS}  # what the interfaces hold
        self.ticks = 0
        self.states: list[tuple[float, float, float, float]] = []  # x at each tick (link)
        self.stamps: list[int] = []  # ns, the stand-in's own clock
        self.command_ages: Counter = Counter()  # ticks between a state and its command's use
        self.counts = Counter()  # commands applied / wrong size / non-finite
        self._held_stamp: int | None = None  # the state the held command answers (its label)
        self._tick_of: dict[int, int] = {}  # stamp (ns) -> the tick that published it
        self._state_pub = self.create_publisher(JointState, 'joint_states',
                                                qos_profile_system_default)
        self._cmd_sub = self.create_subscription(Float64MultiArray, f'{CONTROLLER_NAME}/commands',
                                                 self._on_command, qos_profile_system_default)
        self._msg = JointState(name=list(STATE_NAMES))
        self._timer = None

    def start(self) -> None:
        """Start the controller manager's loop: one tick per TICK_PERIOD_S, steady clock."""
        self._timer = self.create_timer(TICK_PERIOD_S, self._tick, clock=steady_clock())

    def matched(self) -> bool:
        return self._state_pub.get_subscription_count() > 0 and self.matched_commands()

    def matched_commands(self) -> bool:
        return self._cmd_sub.get_publisher_count() > 0

    def _on_command(self, msg: Float64MultiArray) -> None:
        data = list(msg.data)
        if len(data) != len(COMMAND_JOINTS):  # forward_command_controller: not applied
            self.counts['wrong_size'] += 1
            return
        if not all(math.isfinite(v) for v in data):  # dropped on receipt
            self.counts['non_finite'] += 1
            return
        self.effort = dict(zip(COMMAND_JOINTS, data))
        self.counts['received'] += 1
        label = msg.layout.dim[0].label if msg.layout.dim else ''
        self._held_stamp = stamp_from_label(label)

    def _tick(self) -> None:
        if self.ticks >= self.max_ticks:
            self._timer.cancel()
            return
        answered = self._tick_of.get(self._held_stamp, -1)  # no answer yet: as if to tick -1
        if self.ticks - answered > self.max_age:
            self.counts['waited'] += 1  # the answer is late: this tick waits for it
            return
        # read + joint_state_broadcaster: the state now, by the stand-in's own clock
        theta, dtheta = link_to_joint(self.x[:2]), link_to_joint(self.x[2:])
        by_name = {SHOULDER: (theta[0], dtheta[0]), ELBOW: (theta[1], dtheta[1]),
                   GRIPPER: (0.0, 0.0)}
        msg = self._msg
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.position = [float(by_name[n][0]) for n in STATE_NAMES]
        msg.velocity = [float(by_name[n][1]) for n in STATE_NAMES]
        msg.effort = [float(self.effort.get(n, 0.0)) for n in STATE_NAMES]
        self._state_pub.publish(msg)
        self.states.append(self.x)
        self.stamps.append(stamp_ns(msg))
        self._tick_of[self.stamps[-1]] = self.ticks
        # the effort controller's update + write: the latest command, held over the tick
        if self._held_stamp in self._tick_of:
            self.command_ages[self.ticks - self._tick_of[self._held_stamp]] += 1
        self.x = rk4_step(self.model, self.x, self.effort[SHOULDER], self.effort[ELBOW],
                          self.dt)
        self.ticks += 1
