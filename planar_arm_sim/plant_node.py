"""``ros2 run planar_arm_sim plant``: the simulated arm (node ``planar_arm_plant``).

Publishes ``joint_states`` (joint1, joint2: relative joint angles, velocities, the efforts applied
over the step that just ended) and ``/clock``; takes ``effort_controller/commands``
(Float64MultiArray ``[u1, u2]``, N m); both node-relative. The plant owns sim time.

``lockstep`` (default): publish state k and the clock, wait for the first valid command after it,
apply it over [t_k, t_k + dt], repeat: deterministic whatever the load. No command within
``lockstep_timeout`` -> zero effort for that step (counted, warned): never a deadlock.
``realtime``: a wall-clock timer at 1/dt integrates with the latest command (zero-order hold);
a command older than ``command_timeout`` is replaced by zero effort.
"""

from __future__ import annotations

import math
import time
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from planar_arm_sim.controller import (
    check_angles, descriptor_refusal, float_list, MAX_ANGLE, unchanged_read_only)
from planar_arm_sim.model import JOINT_NAMES, ModelError
from planar_arm_sim.plant import (
    MAX_SPEED, parse_command, PlantCore, stamp_from_label, state_digest, StateLedger)
from planar_arm_sim.ros_common import (
    CLOCK_QOS, CLOCK_TOPIC, COMMANDS_TOPIC, current_values, declare_model_parameters, describe,
    diagnostics, DIAGNOSTICS_TOPIC, DuplicateWatch, JOINT_STATES_TOPIC, LOOP_READER_QOS,
    MODEL_PREFIX, model_from, plain, quiet_on_shutdown, run, STATE_QOS, StartupError,
    steady_clock)
from planar_arm_sim.timing import LoopTiming

NODE_NAME = 'planar_arm_plant'
MODES = ('lockstep', 'realtime')
# After both peers are matched, give discovery a moment to finish on their side too, so the
# very first state and command are not lost (which would cost a lockstep timeout).
START_SETTLE_S = 0.3
START_RESEND_S = 0.1
START_RESENDS = 5
WARN_PERIOD_S = 2.0
GRAPH_CHECK_S = 0.5  # duplicates (a second plant or controller) are reported within this
# effort_limit per joint, N m: below, the arm is effectively unactuated; above, no motor.
EFFORT_LIMIT_RANGE = (1e-3, 1e6)


class PlantNode(Node):

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        inherited = set(self._parameters)  # use_sim_time and rclpy's own
        declare_model_parameters(self)
        self.declare_parameter('initial_positions', [0.0, 0.0], describe(
            'initial joint positions [theta1, theta2], rad (URDF convention); used at start '
            'and on ~/reset', type_=ParameterType.PARAMETER_DOUBLE_ARRAY,
            constraints=f'2 doubles, each within [-{MAX_ANGLE:g}, {MAX_ANGLE:g}] rad'))
        self.declare_parameter('initial_velocities', [0.0, 0.0], describe(
            'initial joint velocities, rad/s', type_=ParameterType.PARAMETER_DOUBLE_ARRAY,
            constraints=f'2 doubles; link rates |dq1| = |dtheta1|, |dq2| = |dtheta1 + '
                        f'dtheta2| <= {MAX_SPEED:g} rad/s'))
        self.declare_parameter('dt', 0.001, describe(
            'integration step, s (RK4, command held over the step)', read_only=True,
            low=1e-5, high=0.1))
        self.declare_parameter('mode', 'lockstep', describe(
            'lockstep: one step per command (deterministic); realtime: wall-clock timer at 1/dt',
            read_only=True, constraints='lockstep | realtime'))
        self.declare_parameter('command_timeout', 0.1, describe(
            'a command older than this (wall clock, s) is replaced by zero effort',
            low=1e-4, high=60.0))
        self.declare_parameter('lockstep_timeout', 0.5, describe(
            'lockstep: apply zero effort for a step if no command came within this (s)',
            low=1e-3, high=60.0))
        self.declare_parameter('effort_limit', [1000.0, 1000.0], describe(
            'per-joint effort saturation |u_i| <= limit_i, N m',
            type_=ParameterType.PARAMETER_DOUBLE_ARRAY,
            constraints=f'2 doubles, each within [{EFFORT_LIMIT_RANGE[0]:g}, '
                        f'{EFFORT_LIMIT_RANGE[1]:g}] N m'))
        self.declare_parameter('publish_clock', True, describe(
            'publish /clock (sim time). /clock is global: with several plants in one graph '
            '(namespaces), at most one may publish it; a second is reported as an ERROR',
            read_only=True))
        self._param_names = [n for n in self._parameters if n not in inherited]
        try:
            self._check(current_values(self, self._param_names))
        except (ValueError, ModelError) as err:
            raise StartupError(f'{NODE_NAME}: {err}') from None
        p = self._values()
        self.mode = p['mode']
        self.core = PlantCore(model_from(p), p['dt'], p['initial_positions'],
                              p['initial_velocities'], p['effort_limit'])
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._state_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, STATE_QOS)
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, CLOCK_QOS) \
            if p['publish_clock'] else None
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._cmd_sub = self.create_subscription(
            Float64MultiArray, COMMANDS_TOPIC, self._on_command, LOOP_READER_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)

        self.stats = {'steps': 0, 'lockstep_timeouts': 0, 'stale_commands': 0,
                      'invalid_commands': 0, 'late_commands': 0, 'foreign_commands': 0,
                      'overruns': 0, 'resets': 0}
        self._ledger = StateLedger()  # the states published lately: foreign answers dropped
        self._foreign_warned = -math.inf
        checks = {self._state_pub.topic_name: ('another plant publishes states', 1, 0),
                  self._cmd_sub.topic_name: ('several controllers publish commands', 0, 1)}
        if self._clock_pub is not None:
            checks[self._clock_pub.topic_name] = (
                'another plant publishes the sim clock (set publish_clock:=false on all but '
                'one)', 1, 0)
        self._duplicates = DuplicateWatch(self, checks)
        self._last_cmd: tuple[tuple[float, float], float] | None = None  # (efforts, wall time)
        self._awaiting = False
        self._answered = False  # no command applied yet: the first state may be re-sent
        self._resends = 0
        self._reset_pending = False
        self._started = False
        self._sent_at = 0.0
        self._peers_since: float | None = None
        self._last_tick: float | None = None
        self.timing = LoopTiming(self.core.dt)  # wall-clock loop timing, on /diagnostics
        clock = steady_clock()
        self.create_timer(1.0, self._publish_diagnostics, clock=clock)
        self.create_timer(GRAPH_CHECK_S, self._check_graph, clock=clock)
        if self.mode == 'lockstep':
            period = min(0.01, p['lockstep_timeout'] / 5)
            self._timer = self.create_timer(period, self._lockstep_watchdog, clock=clock)
        else:
            self._timer = self.create_timer(p['dt'], self._realtime_tick, clock=clock)
        self.get_logger().info(
            f'plant: mode {self.mode}, dt {self.core.dt:g} s, initial joint positions '
            f'{p["initial_positions"]} rad, command timeout {p["command_timeout"]:g} s, '
            f'lockstep timeout {p["lockstep_timeout"]:g} s, effort limit '
            f'{plain(p["effort_limit"])} N m, publish_clock {p["publish_clock"]}')

    # --- parameters ------------------------------------------------------------------------

    def _values(self) -> dict:
        return current_values(self, self._param_names)

    @staticmethod
    def _check(values: dict) -> None:
        """Raise ValueError/ModelError naming the parameter, the value and what is allowed."""
        if values['mode'] not in MODES:
            raise ValueError(f'mode must be one of {", ".join(MODES)}; got {values["mode"]!r}')
        check_angles(values['initial_positions'], 'initial_positions')
        dq0 = float_list(values['initial_velocities'], 'initial_velocities', 2)
        # the state lives in link coordinates (q2 = theta1 + theta2): it must be inside the
        # divergence bound there, or the plant would stop at once
        if not max(abs(dq0[0]), abs(dq0[0] + dq0[1])) <= MAX_SPEED:
            raise ValueError(f'initial_velocities must keep |dq| <= {MAX_SPEED:g} rad/s (link '
                             f'coordinates); got {dq0}')
        limits = float_list(values['effort_limit'], 'effort_limit', 2)
        low, high = EFFORT_LIMIT_RANGE
        if not all(low <= x <= high for x in limits):
            raise ValueError(f'effort_limit must lie in [{low:g}, {high:g}] N m per joint; '
                             f'got {limits}')
        model_from(values)

    def set_parameters(self, parameter_list: Sequence[Parameter]) -> list[SetParametersResult]:
        # One at a time, as rclpy does, but through the check below.
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def set_parameters_atomically(self, parameter_list: Sequence[Parameter]
                                  ) -> SetParametersResult:
        # Also what the /set_parameters services call: undeclared, type and read-only refusals
        # with a reason naming the parameter and the value (rclpy's own names neither). A
        # read-only parameter set to its value (a loaded dump) is no change: it succeeds.
        same = unchanged_read_only(parameter_list, self.has_parameter, self.describe_parameter,
                                   lambda n: self.get_parameter(n).value)
        changes = [p for p in parameter_list if p not in same]
        reason = descriptor_refusal(changes, self.has_parameter, self.describe_parameter)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        if not changes:
            return SetParametersResult(successful=True)
        return super().set_parameters_atomically(changes)

    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        values = self._values()
        values.update({p.name: p.value for p in params})
        try:
            self._check(values)
        except (ValueError, ModelError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params: Sequence[Parameter]) -> None:
        names = {p.name for p in params}
        values = self._values()
        if any(n.startswith(MODEL_PREFIX) for n in names):
            self.core.model = model_from(values)
            self.get_logger().info(f'plant model changed: {self.core.model.to_dict()}')
        if 'effort_limit' in names:
            self.core.effort_limit = tuple(values['effort_limit'])

    # --- commands and stepping ---------------------------------------------------------------

    @quiet_on_shutdown
    def _on_command(self, msg: Float64MultiArray) -> None:
        layout = msg.layout
        cmd = parse_command(msg.data, dims=[d.size for d in layout.dim],
                            data_offset=layout.data_offset)
        label = layout.dim[0].label if layout.dim else ''
        if self._ledger.foreign(label):
            # computed from a state this plant never published: another plant's
            self.stats['foreign_commands'] += 1
            now = time.monotonic()
            if now - self._foreign_warned > WARN_PERIOD_S:
                # throttled by hand: rclpy's throttle inspects the stack on every call, too
                # slow for a flood of another loop's answers (this plant would starve)
                self._foreign_warned = now
                self.get_logger().warning(
                    f'command dropped: it answers a state this plant did not publish ({label}); '
                    f'{self.stats["foreign_commands"]} so far (another plant on '
                    f'{self._state_pub.topic_name}?)')
            return
        if cmd.efforts is None:
            if cmd.no_command:
                self._last_cmd = None
            else:
                self.stats['invalid_commands'] += 1
                self.get_logger().warning(f'command refused: {cmd.reason}',
                                          throttle_duration_sec=WARN_PERIOD_S)
            return
        if self.mode == 'lockstep':
            answers = stamp_from_label(layout.dim[0].label) if layout.dim else None
            if answers is not None and answers != self.core.sim_time_ns:
                # the answer to a state that already timed out: applying it, now or as the
                # command held through a later timeout, would act on the wrong state
                self.stats['late_commands'] += 1
                return
        self._last_cmd = (cmd.efforts, time.monotonic())
        if self.mode == 'lockstep' and self._awaiting:
            self._answered = True
            self._advance(cmd.efforts)

    def _fresh_command(self, now: float) -> tuple[float, float] | None:
        if self._last_cmd is None:
            return None
        efforts, stamp = self._last_cmd
        if now - stamp <= self.get_parameter('command_timeout').value:
            return efforts
        return None

    def _advance(self, u: tuple[float, float]) -> None:
        if self._reset_pending:
            # The command in flight was computed for the state before the reset: discard it
            # and publish the reset state as the next sample, so the loop stays in step.
            self._reset_pending = False
            self.core.hold()
            self._publish_state()
            return
        self.core.step(u)
        self.stats['steps'] += 1
        if self.core.diverged:
            self._awaiting = False
            self.get_logger().error(f'integration stopped: {self.core.diverged}')
            return
        self._publish_state()

    def _publish_state(self) -> None:
        ns = self.core.sim_time_ns
        stamp = ClockMsg().clock
        stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
        if self._clock_pub is not None:
            self._clock_pub.publish(ClockMsg(clock=stamp))
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = list(JOINT_NAMES)
        msg.position, msg.velocity = self.core.joint_state()
        self._ledger.published(ns, state_digest(msg.position, msg.velocity))
        msg.effort = list(self.core.applied)
        self._awaiting = True
        self._sent_at = time.monotonic()
        self.timing.published(self._sent_at)
        self._state_pub.publish(msg)

    @quiet_on_shutdown
    def _lockstep_watchdog(self) -> None:
        now = time.monotonic()
        if not self._started:
            peers = (self._cmd_sub.get_publisher_count() > 0
                     and self._state_pub.get_subscription_count() > 0)
            if not peers:
                self._peers_since = None
                self.get_logger().info(
                    f'waiting for a controller on {COMMANDS_TOPIC} and {JOINT_STATES_TOPIC}',
                    throttle_duration_sec=5.0)
                return
            self._peers_since = self._peers_since or now
            if now - self._peers_since >= START_SETTLE_S:
                self._started = True
                # Re-sending the first state is only needed when the gate opened before any
                # controller's /joint_states reader was discovered (another reader, e.g. a
                # recorder, satisfied it); otherwise a copy would only show up as a duplicate.
                self._resends = 0 if not self._controller_listening() else START_RESENDS
                self._publish_state()
            return
        timeout = self.get_parameter('lockstep_timeout').value
        if (self._awaiting and not self._answered and self._resends < START_RESENDS
                and now - self._sent_at > min(START_RESEND_S, timeout / 2)):
            # The first state can go out before the controller's reader has matched this
            # writer (other readers, a recorder, made the gate pass): send the same state
            # again. Our controller labels its answers, so an answer to the copy is dropped.
            self._resends += 1
            self._publish_state()
            return
        if self._awaiting and now - self._sent_at > timeout:
            self.stats['lockstep_timeouts'] += 1
            self.get_logger().warning(
                f'no command within lockstep_timeout at t = {self.core.sim_time_ns * 1e-9:.3f} s:'
                f' zero effort for this step ({self.stats["lockstep_timeouts"]} so far)',
                throttle_duration_sec=WARN_PERIOD_S)
            self._advance(self._fresh_command(now) or (0.0, 0.0))

    def _controller_listening(self) -> bool:
        """Some node both publishes commands and subscribes /joint_states (a controller)."""
        def nodes(infos) -> set[tuple[str, str]]:
            return {(i.node_namespace, i.node_name) for i in infos}
        return bool(nodes(self.get_publishers_info_by_topic(COMMANDS_TOPIC))
                    & nodes(self.get_subscriptions_info_by_topic(JOINT_STATES_TOPIC)))

    @quiet_on_shutdown
    def _realtime_tick(self) -> None:
        now = time.monotonic()
        if self.core.diverged:
            return
        if self._last_tick is None:
            self._last_tick = now
            self._publish_state()
            return
        if now - self._last_tick > 1.5 * self.core.dt:
            self.stats['overruns'] += 1
        self.timing.add('period', now - self._last_tick)
        self._last_tick = now
        u = self._fresh_command(now)
        if u is not None:
            self.timing.add('command_age', now - self._last_cmd[1])
        else:
            if self._last_cmd is not None:
                self.stats['stale_commands'] += 1
                self.get_logger().warning('command older than command_timeout: zero effort',
                                          throttle_duration_sec=WARN_PERIOD_S)
            u = (0.0, 0.0)
        self._advance(u)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        p = self._values()
        self.core.reset(p['initial_positions'], p['initial_velocities'])
        self._last_cmd = None
        self.stats['resets'] += 1
        response.success = True
        response.message = (f'reset to joint positions {list(p["initial_positions"])} rad at '
                            f't = {self.core.sim_time_ns * 1e-9:.6f} s')
        self.get_logger().info(response.message)
        if self.mode == 'lockstep' and self._started:
            if self._awaiting:
                self._reset_pending = True
            else:  # integration had stopped (diverged): restart the loop from here
                self._publish_state()
        return response

    @quiet_on_shutdown
    def _check_graph(self) -> None:
        if self._duplicates.poll():
            self._publish_diagnostics()  # a duplicate is on /diagnostics at once, not in 1 s

    @quiet_on_shutdown
    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name().lstrip("/")}: '
                                       'simulation', hardware_id='planar_arm')
        if self._duplicates.problems:
            status.level = DiagnosticStatus.ERROR
            status.message = 'duplicate: ' + '; '.join(self._duplicates.problems)
        elif self.core.diverged:
            status.level, status.message = DiagnosticStatus.ERROR, self.core.diverged
        elif self.mode == 'lockstep' and not self._started:
            status.level, status.message = DiagnosticStatus.WARN, 'waiting for a controller'
        else:
            status.level, status.message = DiagnosticStatus.OK, f'{self.mode}, running'
        values = {'mode': self.mode, 'dt': self.core.dt,
                  'sim_time': self.core.sim_time_ns * 1e-9, **self.stats,
                  **self.timing.summary()}
        self._diag_pub.publish(diagnostics(self, status, values))


def main(args: Sequence[str] | None = None) -> int:
    return run(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
