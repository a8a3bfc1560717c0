"""``ros2 run planar_arm_sim plant``: the simulated arm (node ``planar_arm_plant``).

Publishes ``joint_states`` (joint1, joint2: relative joint angles, velocities, the efforts applied
over the step that just ended) and ``/clock``; takes ``effort_controller/commands``
(Float64MultiArray ``[u1, u2]``, N m); both node-relative. The plant owns sim time.

``lockstep`` (default): publish state k and the clock, wait for the answer to it, apply it over
[t_k, t_k + dt], repeat: deterministic whatever the load. While a controller is matched (a
publisher on the commands topic: the ROS graph says so) the plant waits however long the answer
takes, and reports a silent controller; only with no commands publisher matched does it step on
with zero effort, one step per ``lockstep_timeout``. The decisions are
``planar_arm_sim.core.plant.LockstepProtocol``'s; this node only wires it.
``realtime``: a wall-clock timer at 1/dt integrates with the latest command (zero-order hold); a
command answering a state more than ``command_timeout`` of sim time old (an unlabelled one:
received more than ``command_timeout`` ago) is stale: zero effort instead, counted, warned.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import Trigger

from planar_arm_sim.arm.model import JOINT_NAMES
from planar_arm_sim.errors import ConfigError, exact, StartupError
from planar_arm_sim.core.names import (
    ACK_TOPIC, CLOCK_TOPIC, COMMANDS_TOPIC, DIAGNOSTICS_TOPIC, END_EFFECTOR_TOPIC,
    JOINT_STATES_TOPIC, NS_PER_S, PLANT_NODE as NODE_NAME, RECORD_WINDOW, resolve,
    stamp_from_label, stamp_label, stamp_ns, state_id)
from planar_arm_sim.core.params import (
    ARM_PARAMETERS, arm_summary, MODEL_PREFIX, model_from, plain, urdf_arm_from)
from planar_arm_sim.core.plant import (
    ADVANCE, clock_every, command_lag_ns, HOLD, LockstepProtocol, node_names, parse_command,
    plant_parameters, plant_refusal, PlantCore, PUBLISH, realtime_stale, RESEND, StateLedger,
    UNANSWERED, UrdfPlantCore)
from planar_arm_sim.ros.clocks import steady_clock
from planar_arm_sim.ros.diagnostics import diagnostics
from planar_arm_sim.ros.duplicates import DuplicateWatch
from planar_arm_sim.ros.qos import ACK_QOS, CLOCK_QOS, LOOP_READER_QOS, STATE_QOS
from planar_arm_sim.ros.rclpy_internals import take_waiting
from planar_arm_sim.ros.ros_params import TableParameters
from planar_arm_sim.ros.run import ProcessNode, run
from planar_arm_sim.core.timing import LoopTiming

# After both peers are matched, give discovery a moment to finish on their side too, so the
# very first state is not sent before the controller's reader can take it.
START_SETTLE_S = 0.3
START_RESEND_S = 0.1  # a copy for a controller reader just matched, no sooner than this
WARN_PERIOD_S = 2.0
GRAPH_CHECK_S = 0.5  # duplicates (a second plant or controller) are reported within this


class PlantNode(TableParameters, ProcessNode):

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.declare_parameter_table(ARM_PARAMETERS)  # the arm first: it sizes the others
        try:
            self.arm = urdf_arm_from(self._values())  # None: the paper's arm
        except ConfigError as err:
            raise StartupError(f'{NODE_NAME}: {err}') from None
        self.declare_parameter_table(plant_parameters(self.arm))
        reason = plant_refusal(self._values(), self.arm)
        if reason:
            raise StartupError(f'{NODE_NAME}: {reason}')
        p = self._values()
        self.mode = p['mode']
        if self.arm is None:
            self.core = PlantCore(model_from(p), p['dt'], p['initial_positions'],
                                  p['initial_velocities'], p['effort_limit'])
        else:
            self.core = UrdfPlantCore(self.arm, p['dt'], p['initial_positions'],
                                      p['initial_velocities'], p['effort_limit'])
        self.joint_names = list(JOINT_NAMES if self.arm is None else self.arm.joint_names)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._state_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, STATE_QOS)
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, CLOCK_QOS) \
            if p['publish_clock'] else None
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        # The task is position control: the tip's position (forward kinematics), to plot.
        self._tip_pub = self.create_publisher(PointStamped, END_EFFECTOR_TOPIC, STATE_QOS)
        self._state_msg = JointState(name=self.joint_names)
        self._clock_msg = ClockMsg()
        self._tip_msg = PointStamped()
        self._tip_msg.header.frame_id = p['frame_id']
        self._clock_every = clock_every(p['clock_publish_rate'], self.core.dt)
        self._expected = ''  # the label of an answer to the state out
        self._halted = False  # halt_loop(): the process is stopping
        self._cmd_sub = self.create_subscription(
            Float64MultiArray, COMMANDS_TOPIC, self._on_command, LOOP_READER_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/unpause', self._on_unpause)
        # Completeness by design: readers and recorders the plant is told to wait for.
        self.paused = p['start_paused']
        namespace = self.get_namespace()
        self.recorders = node_names(p['recorders'], namespace)
        self.wait_for = list(dict.fromkeys(
            node_names(p['wait_for_readers'], namespace) + self.recorders))
        self._acks: dict[str, tuple[int, float]] = {}  # recorder -> (stamp ns, steady receipt)
        # recorder -> the newest state whose answer it wrote (ns; < 0: none yet), if it
        # records the commands
        self._answers: dict[str, int] = {}
        self._window_ns = RECORD_WINDOW * self.core.dt_ns
        for name in self.recorders:
            self.create_subscription(Header, resolve(name, ACK_TOPIC.lstrip('~/')),
                                     functools.partial(self._on_ack, name), ACK_QOS)

        self.stats = {'steps': 0, 'stale_commands': 0, 'invalid_commands': 0,
                      'foreign_commands': 0, 'overruns': 0, 'resets': 0}
        self._ledger = StateLedger()  # the states published lately: foreign answers dropped
        self._foreign_warned = -math.inf
        checks = {self._state_pub.topic_name: ('another plant publishes states', 1, 0),
                  self._cmd_sub.topic_name: ('several controllers publish commands', 0, 1)}
        if self._clock_pub is not None:
            checks[self._clock_pub.topic_name] = (
                'another plant publishes the sim clock (set publish_clock:=false on all but '
                'one)', 1, 0)
        self._duplicates = DuplicateWatch(self, checks)
        self._last_readers: dict[str, int] = {}  # as last reported on /diagnostics
        # realtime: the latest valid command (efforts, wall receipt time, stamp it answers)
        self._last_cmd: tuple[tuple[float, float], float, int | None] | None = None
        self.lockstep = LockstepProtocol(START_SETTLE_S, START_RESEND_S, self.core.zero)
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
            f'plant: mode {self.mode}, dt {self.core.dt:g} s, {arm_summary(self.arm)}, '
            f'initial joint positions {p["initial_positions"]} rad, command timeout '
            f'{p["command_timeout"]:g} s, '
            f'lockstep timeout {p["lockstep_timeout"]:g} s, effort limit '
            f'{plain(p["effort_limit"])} N m, publish_clock {p["publish_clock"]}'
            + (f', waiting for {", ".join(self.wait_for)}' if self.wait_for else '')
            + (', paused (~/unpause starts it)' if self.paused else ''))

    # --- parameters ------------------------------------------------------------------------

    def _values(self) -> dict:
        return self.parameter_values()

    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        # Validate only: no side effects here (the change may still be refused by another check).
        reason = plant_refusal(self.parameter_values(params), self.arm)
        return SetParametersResult(successful=not reason, reason=reason)

    def _on_parameters_set(self, params: Sequence[Parameter]) -> None:
        changed = self.applied_changes()
        values = self._values()
        model = {n: v for n, v in changed.items() if n.startswith(MODEL_PREFIX)}
        if model:
            self.core.model = model_from(values)
            self.get_logger().info('plant model changed: ' + ', '.join(
                f'{n[len(MODEL_PREFIX):]} = {v}' for n, v in model.items()))
        if 'effort_limit' in changed:
            self.core.effort_limit = tuple(values['effort_limit'])
        if 'clock_publish_rate' in changed:
            self._clock_every = clock_every(values['clock_publish_rate'], self.core.dt)

    # --- commands and stepping ---------------------------------------------------------------

    def halt_loop(self) -> None:
        """Stop stepping for good (the process is stopping): commands and ticks do nothing.

        The summary logged at exit is then the last word on how far the run got.
        """
        self._halted = True

    def _on_command(self, msg: Float64MultiArray, queued: bool = False) -> None:
        """Handle a command; ``queued``: taken before the state about to go out (lockstep)."""
        if self._halted:
            return
        layout = msg.layout
        label = layout.dim[0].label if layout.dim else ''
        if label and label == self._expected:
            answers: int | None = self.core.sim_time_ns  # the answer to the state out
        elif self._ledger.foreign(label):
            self._foreign(label)  # computed from a state this plant never published
            return
        else:
            answers = stamp_from_label(label) if layout.dim else None
        cmd = parse_command(msg.data, self.core.n, dims=[d.size for d in layout.dim],
                            data_offset=layout.data_offset)
        if cmd.efforts is None:
            if cmd.no_command:
                self._last_cmd = None
            else:
                self.stats['invalid_commands'] += 1
                self.get_logger().warning(f'command refused: {cmd.reason}',
                                          throttle_duration_sec=WARN_PERIOD_S)
            return
        if self.mode == 'realtime':
            self._last_cmd = (cmd.efforts, time.monotonic(), answers)
            return
        self._do(self.lockstep.command(cmd.efforts, answers, self.core.sim_time_ns,
                                       time.monotonic(), blocked=self._blocked(), queued=queued))

    def _take_queued_commands(self) -> None:
        """Take every command waiting in the reader, just before a new state goes out.

        Each was received before that state exists, so none can answer it: handled as queued
        (dropped, counted) instead of being taken after the publish, where an unlabelled one
        would look like the answer. Reception order decides, not a clock: what is in the
        reader now arrived before the state, what is taken by the executor afterwards after it.
        """
        for msg in take_waiting(self._cmd_sub):
            self._on_command(msg, queued=True)

    def _foreign(self, label: str) -> None:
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

    # --- pause, readers and recorders waited for --------------------------------------------

    def _blocked(self) -> bool:
        """Tell whether the next step must wait: paused, or a recorder is a window behind."""
        return self.paused or bool(self._behind())

    def _behind(self) -> list[str]:
        """Return the recorders the next step would run more than RECORD_WINDOW steps past.

        A recorder of the commands is behind until it has written an answer: the first answer
        it has proves its reader matched with the controller's writer, so none after it is lost.
        """
        limit = self.core.sim_time_ns + self.core.dt_ns - self._window_ns
        return [r for r in self.recorders if self._acks.get(r, (-1, 0.0))[0] < limit
                or self._unanswered(r)
                or self._answers.get(r, limit) < limit]

    def _unanswered(self, recorder: str) -> bool:
        """Whether a recorder of the commands has written no answer yet."""
        return self._answers.get(recorder, 0) < 0

    def _ready(self, since: float) -> bool:
        """Tell whether the run may start: not paused, every reader waited for is there.

        A recorder counts once it acknowledged at or after ``since`` (when the plant saw its
        controller): it then had its readers matched with the controller's writer too.
        """
        if self.paused:
            return False
        if not self.wait_for:
            return True
        readers = self._state_readers()
        # The graph lists the readers waited for (and in lockstep the controller's) before
        # the writer counts them matched: the count alone could be another reader's.
        if not all(n in readers for n in self.wait_for) or (
                self.mode == 'lockstep' and not self._controllers() & set(readers)):
            return False
        # and every reader the graph lists for the plant's topics is matched (a tip plot too)
        matched = all(pub.get_subscription_count() >= len(
            self.get_subscriptions_info_by_topic(pub.topic_name))
            for pub in self.flushed_on_exit())
        return matched and all(
            self._acks.get(r, (0, -math.inf))[1] >= since for r in self.recorders)

    def _controllers(self) -> set[str]:
        """Return the nodes that publish on the commands topic (fully qualified)."""
        return {resolve(i.node_namespace, i.node_name)
                for i in self.get_publishers_info_by_topic(self._cmd_sub.topic_name)}

    def _on_ack(self, recorder: str, msg: Header) -> None:
        if msg.frame_id == self._cmd_sub.topic_name:
            self._answers[recorder] = stamp_ns(msg.stamp)
        elif msg.frame_id == self._state_pub.topic_name:
            self._acks[recorder] = (stamp_ns(msg.stamp), time.monotonic())
        else:
            return  # the recorder's acknowledgement for another arm's topics
        if self.mode != 'lockstep':
            return
        if not self._blocked():
            self._do(self.lockstep.unblocked(time.monotonic()))
        elif self._unanswered(recorder) and msg.frame_id == self._cmd_sub.topic_name:
            self._do(self.lockstep.copy_held(time.monotonic()))

    def _on_pause(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        response.success = True
        response.message = (f'paused at t = {self.core.sim_time_ns * 1e-9:.6f} s'
                            if not self.paused else 'already paused')
        self.paused = True
        self.get_logger().info(response.message)
        return response

    def _on_unpause(self, request: Trigger.Request, response: Trigger.Response
                    ) -> Trigger.Response:
        response.success = True
        response.message = (f'running from t = {self.core.sim_time_ns * 1e-9:.6f} s'
                            if self.paused else 'not paused')
        self.paused = False
        self.get_logger().info(response.message)
        if self.mode == 'lockstep' and not self._blocked():
            self._do(self.lockstep.unblocked(time.monotonic()))
        return response

    def _do(self, action) -> None:
        """Carry out what the lockstep protocol decided (nothing once the loop is halted)."""
        if self._halted:
            return
        if action.kind == PUBLISH:
            self._take_queued_commands()
            self._publish_state()
            return
        if action.kind == RESEND:
            self.timing.published(time.monotonic())
            self._state_pub.publish(self._state_msg)  # the same message: same stamp, same bits
            return
        if action.kind == HOLD:
            self.core.hold()  # the answer was for the state before a reset
        elif action.kind in (ADVANCE, UNANSWERED):
            if not self._advance(action.effort):
                self.lockstep.halt()
                return
        else:
            return
        self._take_queued_commands()
        self._publish_state()

    def _advance(self, u: tuple[float, float]) -> bool:
        """One step with ``u``; False (logged) if integration stopped."""
        self.core.step(u)
        self.stats['steps'] += 1
        if self.core.diverged:
            self.get_logger().error(f'integration stopped: {self.core.diverged}')
            return False
        return True

    def _publish_state(self) -> None:
        # The messages are made once and refilled: rclpy serializes inside publish().
        msg = self._state_msg
        ns = self.core.sim_time_ns
        sec, nanosec = divmod(ns, NS_PER_S)
        stamp = msg.header.stamp
        stamp.sec, stamp.nanosec = sec, nanosec
        position, velocity = self.core.joint_state()
        msg.position, msg.velocity, msg.effort = position, velocity, self.core.applied
        self.timing.published(time.monotonic())
        self._state_pub.publish(msg)
        # The rest is done while the controller computes its answer (no callback of this
        # node runs before this one returns, so the label is ready before the answer).
        state = state_id(position, velocity)
        self._expected = stamp_label(sec, nanosec, state)
        self._ledger.published(ns, state)
        if self._clock_pub is not None and self.core.k % self._clock_every == 0:
            clock = self._clock_msg.clock
            clock.sec, clock.nanosec = sec, nanosec
            self._clock_pub.publish(self._clock_msg)
        if self._tip_pub.get_subscription_count():  # a plot's topic: only while it is read
            tip = self._tip_msg
            tip.header.stamp.sec, tip.header.stamp.nanosec = sec, nanosec
            tip.point.x, tip.point.y, tip.point.z = self.core.tip()
            self._tip_pub.publish(tip)

    def _lockstep_watchdog(self) -> None:
        if self._halted:
            return
        now = time.monotonic()
        timeout = self.get_parameter('lockstep_timeout').value
        controller = self._cmd_sub.get_publisher_count() > 0
        was_started = self.lockstep.started
        action = self.lockstep.tick(
            now, controller=controller, readers=self._state_pub.get_subscription_count() > 0,
            listening=self._controller_listening, timeout=timeout, blocked=self._blocked(),
            ready=self._ready)
        if not was_started and not self.lockstep.started:
            self.get_logger().info(f'waiting for {self._waiting_for()}',
                                   throttle_duration_sec=5.0)
        if action.kind == UNANSWERED:
            self.get_logger().warning(
                f'no controller on {self._cmd_sub.topic_name}: zero effort, one step per '
                f'lockstep_timeout ({self.lockstep.counts["unanswered_steps"]} steps so far)',
                throttle_duration_sec=WARN_PERIOD_S)
        waited = self.lockstep.waiting_s(now)
        if waited > timeout:
            self.get_logger().warning(
                f'a controller is connected but has not answered the state at t = '
                f'{self.core.sim_time_ns * 1e-9:.3f} s for {waited:.1f} s: waiting (lockstep '
                'never steps without the answer while a controller is connected)',
                throttle_duration_sec=WARN_PERIOD_S)
        self._do(action)

    def _controller_listening(self) -> bool:
        """Tell whether a controller's joint-state reader is matched.

        Some node both publishes commands and subscribes the joint states, and every reader
        the graph shows is matched here.
        """
        readers = self._state_readers()
        return (bool(self._controllers() & set(readers))
                and self._state_pub.get_subscription_count() >= len(readers))

    def _state_readers(self) -> list[str]:
        """Return the node of each reader the graph lists for the states (fully qualified)."""
        return [resolve(i.node_namespace, i.node_name)
                for i in self.get_subscriptions_info_by_topic(self._state_pub.topic_name)]

    def _waiting_for(self) -> str:
        if self.paused:
            return 'an ~/unpause (started paused)'
        what = [] if self.mode == 'realtime' else [
            f'a controller on {self._cmd_sub.topic_name} and {self._state_pub.topic_name}']
        what += [f'{n} (its reader of {self._state_pub.topic_name}'
                 + (', its first acknowledgement)' if n in self.recorders else ')')
                 for n in self.wait_for]
        return ', '.join(what)

    def _realtime_tick(self) -> None:
        now = time.monotonic()
        if self.core.diverged or self._halted:
            return
        if self.paused:
            self._last_tick = None  # no sim time passes; the period starts over on ~/unpause
            return
        if self._last_tick is None:
            if not self._ready(-math.inf):
                self.get_logger().info(f'waiting for {self._waiting_for()}',
                                       throttle_duration_sec=5.0)
                return
            self._last_tick = now
            self._publish_state()
            return
        if now - self._last_tick > 1.5 * self.core.dt:
            self.stats['overruns'] += 1
        self.timing.add('period', now - self._last_tick)
        self._last_tick = now
        if self._advance(self._realtime_command(now)):
            self._publish_state()

    def _realtime_command(self, now: float) -> tuple[float, float]:
        """Return the latest command, unless it is stale: then zero effort (counted, warned)."""
        if self._last_cmd is None:
            return self.core.zero
        efforts, received, answers = self._last_cmd
        timeout = self.get_parameter('command_timeout').value
        lag = command_lag_ns(self.core.sim_time_ns, answers)
        if lag is not None:
            self.timing.add('command_lag', lag * 1e-9)
        if not realtime_stale(lag, now - received, timeout):
            self.timing.add('command_age', now - received)
            return efforts
        self.stats['stale_commands'] += 1
        if lag is None:
            why = f'received {exact(now - received)} s ago (unlabelled: wall clock)'
        else:
            why = (f'answers the state at t = {answers * 1e-9:.3f} s, {exact(lag * 1e-9)} s '
                   f'({round(lag / self.core.dt_ns)} steps) of sim time ago')
        self.get_logger().warning(
            f'stale command at t = {self.core.sim_time_ns * 1e-9:.3f} s: it {why}, more than '
            f'command_timeout {exact(timeout)} s: zero effort, never applied '
            f'({self.stats["stale_commands"]} so far)', throttle_duration_sec=WARN_PERIOD_S)
        return self.core.zero

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        p = self._values()
        self.core.reset(p['initial_positions'], p['initial_velocities'])
        self._last_cmd = None
        self.stats['resets'] += 1
        response.success = True
        response.message = (f'reset to joint positions {list(p["initial_positions"])} rad at '
                            f't = {self.core.sim_time_ns * 1e-9:.6f} s')
        self.get_logger().info(response.message)
        if self.mode == 'lockstep':
            self._do(self.lockstep.reset(time.monotonic()))
        return response

    def _readers(self) -> dict[str, int]:
        """Return the matched readers of the states and the clock (a recorder is one)."""
        return {'state_readers': self._state_pub.get_subscription_count(),
                'clock_readers': self._clock_pub.get_subscription_count()
                if self._clock_pub is not None else 0}

    def _check_graph(self) -> None:
        readers = self._readers()
        # a duplicate, or a reader matched or gone, is on /diagnostics at once, not in 1 s
        if self._duplicates.poll() or readers != self._last_readers:
            self._publish_diagnostics()

    def flushed_on_exit(self) -> list:
        """Return the writers whose readers take every sample before the plant leaves."""
        return [p for p in (self._state_pub, self._clock_pub, self._tip_pub) if p is not None]

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name().lstrip("/")}: '
                                       'simulation')
        now = time.monotonic()
        waited = self.lockstep.waiting_s(now) if self.mode == 'lockstep' else 0.0
        timeout = self.get_parameter('lockstep_timeout').value
        if self._duplicates.problems:
            status.level = DiagnosticStatus.ERROR
            status.message = 'duplicate: ' + '; '.join(self._duplicates.problems)
        elif self.core.diverged:
            status.level, status.message = DiagnosticStatus.ERROR, self.core.diverged
        elif self.paused:
            status.level, status.message = DiagnosticStatus.OK, 'paused (~/unpause runs it)'
        elif self.mode == 'lockstep' and self.lockstep.held is not None:
            status.level = DiagnosticStatus.OK
            behind = self._behind()
            unanswered = [r for r in behind if self._unanswered(r)]
            written = min(min(self._acks.get(r, (0, 0.0))[0], self._answers.get(r, 0))
                          for r in behind) if behind else 0
            status.message = (
                f'lockstep: waiting for {", ".join(unanswered)}: no answer written yet, the '
                f'plant at t = {self.core.sim_time_ns * 1e-9:.3f} s' if unanswered else
                f'lockstep: waiting for {", ".join(behind) or "the block"}: '
                f'written up to t = {written * 1e-9:.3f} s, the plant at t = '
                f'{self.core.sim_time_ns * 1e-9:.3f} s (at most {RECORD_WINDOW} '
                'steps ahead of a recorder)')
        elif self.mode == 'lockstep' and not self.lockstep.started:
            status.level = DiagnosticStatus.WARN
            status.message = f'waiting for {self._waiting_for()}'
        elif waited > timeout:
            status.level = DiagnosticStatus.WARN
            status.message = (f'lockstep: the controller is connected but silent: the state at '
                              f't = {self.core.sim_time_ns * 1e-9:.3f} s has waited '
                              f'{waited:.1f} s for its answer (the plant keeps waiting)')
        elif self.mode == 'lockstep' and not self.lockstep.controller:
            status.level = DiagnosticStatus.WARN
            status.message = 'lockstep: no controller: zero effort, one step per lockstep_timeout'
        else:
            status.level, status.message = DiagnosticStatus.OK, f'{self.mode}, running'
        self._last_readers = self._readers()
        values = {'mode': self.mode, 'dt': self.core.dt,
                  'sim_time': self.core.sim_time_ns * 1e-9, 'paused': self.paused,
                  **self.stats, **self._last_readers}
        for name in self.recorders:
            acked = self._acks.get(name)
            values[f'acknowledged by {name}'] = 'nothing yet' if acked is None else \
                f't = {acked[0] * 1e-9:.3f} s'
            if name in self._answers:
                answered = self._answers[name]
                values[f'answers acknowledged by {name}'] = 'nothing yet' if answered < 0 \
                    else f't = {answered * 1e-9:.3f} s'
        if self.mode == 'lockstep':
            values.update(self.lockstep.counts, waiting_for_answer_s=round(waited, 3))
        values.update(self.timing.summary())
        self._diag_pub.publish(diagnostics(self, status, values))

    def summary(self) -> str:
        """Return the one line logged at exit."""
        extra = (f'{self.lockstep.counts["unanswered_steps"]} without an answer, '
                 f'{self.lockstep.counts["late_commands"]} late answers dropped, '
                 f'{self.lockstep.counts["queued_commands"]} queued unlabelled commands dropped'
                 if self.mode == 'lockstep' else
                 f'{self.stats["stale_commands"]} stale-command ticks, '
                 f'{self.stats["overruns"]} overruns')
        return (f'plant: stopped at t = {self.core.sim_time_ns * 1e-9:.3f} s of sim time after '
                f'{self.stats["steps"]} steps ({extra})')


def main(args: Sequence[str] | None = None) -> int:
    return run(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
