"""What the plant and controller nodes share in ROS: QoS, parameters, the main loop.

The names (topics, nodes, frames, labels) are in the ROS-free ``planar_arm_sim.nodes.names``.
"""

from __future__ import annotations

import functools
import gc
import os
import re
import signal
import sys
import time
from typing import Any, Callable, Sequence

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
import rclpy.logging
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time
from rclpy.utilities import remove_ros_args

from planar_arm_sim.arm.model import ModelError
from planar_arm_sim.errors import EXIT_OK, EXIT_REFUSED, StartupError
from planar_arm_sim.nodes.names import resolve
from planar_arm_sim.nodes.ros_params import warn_unused_overrides


def _reliable(depth: int, durability: DurabilityPolicy) -> QoSProfile:
    """Return a reliable keep-last profile: every QoS of this package differs only so."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


# Writers (plant: states, end effector, clock; controller: commands): reliable, VOLATILE, as
# joint_state_broadcaster publishes, so a reader that joins (`ros2 topic echo`, PlotJuggler) gets
# the current sample and no backlog. The depth is the repair buffer of reliable delivery: a
# sample a reader has not acknowledged stays there for resending, so a reader that falls up to
# this many samples behind (a recorder on a loaded core) still gets every one.
STATE_QOS = _reliable(5000, DurabilityPolicy.VOLATILE)
COMMAND_QOS = STATE_QOS
CLOCK_QOS = STATE_QOS  # reliable publisher: matches rclpy's best-effort /clock reader too
# The loop's own readers (controller: states, plant: commands). The plant reads every command (a
# second answer to a state is seen and counted as late).
LOOP_READER_QOS = _reliable(5000, DurabilityPolicy.VOLATILE)
# The controller keeps only the newest state (keep-last 1): lockstep has one state in flight
# (and sends it again until it is answered), and in realtime a controller that fell behind must
# answer the newest state, not work through a backlog of old ones.
NEWEST_STATE_QOS = _reliable(1, DurabilityPolicy.VOLATILE)
# Readers that must see every sample (the recorder, the demo's monitor, test probes).
RECORD_QOS = _reliable(10000, DurabilityPolicy.VOLATILE)
# The recorder's acknowledgements: the newest per topic, kept for a plant that matches late.
ACK_QOS = _reliable(16, DurabilityPolicy.TRANSIENT_LOCAL)


def steady_clock() -> Clock:
    """Wall-clock timers that never wait on /clock (the plant owns sim time)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def quiet_on_shutdown(callback: Callable) -> Callable:
    """Make a node callback end silently if its context was shut down under it.

    ``run()`` never does that (a signal stops the spin loop before anything is torn down); this
    only guards a node spun by someone else's executor whose context is shut down mid-callback.
    Any error while the context is up still propagates.
    """
    @functools.wraps(callback)
    def wrapper(self, *args, **kwargs):
        try:
            return callback(self, *args, **kwargs)
        except Exception:
            if self.context.ok():
                raise
            return None
    return wrapper


# At exit, how long a node waits at most for its readers to take what it published (a guard:
# a reader that was killed stays matched until its lease runs out, 20 s).
FLUSH_GUARD_S = 3.0
FLUSH_POLL_S = 0.01


def flush_writers(node: Node, publishers: Sequence, guard_s: float = FLUSH_GUARD_S) -> list[str]:
    """Before a node leaves: every reader of ``publishers`` gets all that was published.

    A writer that is destroyed takes its unacknowledged samples with it, and a reader that fell
    behind (a recorder on a loaded core) may still be taking the last ones from the repair
    buffer when the node is told to stop; so first every reader the graph lists is matched,
    then every reliable reader acknowledges the whole history (rmw's wait_for_all_acked). No
    spinning: no callback runs, the loop does not step on. Return the topics whose readers had
    not done so within ``guard_s`` (then the node leaves anyway).
    """
    deadline = time.monotonic() + guard_s
    late = []
    for pub in publishers:
        topic = pub.topic_name
        while (pub.get_subscription_count() < len(node.get_subscriptions_info_by_topic(topic))
               and time.monotonic() < deadline):
            time.sleep(FLUSH_POLL_S)
        left = deadline - time.monotonic()
        if left <= 0 or not pub.wait_for_all_acked(Duration(seconds=left)):
            late.append(topic)
    return late


def diagnostics(node: Node, status, values: dict[str, object]):
    """Build a DiagnosticArray holding ``status`` with ``values`` as key-values, stamped now."""
    from diagnostic_msgs.msg import DiagnosticArray, KeyValue
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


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


class LocalNode:
    """A helper node on a Context of its own (a monitor inside a tool), spun by hand."""

    def __init__(self, name: str, domain: int, namespace: str = '') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context, namespace=namespace or None)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)

    def spin_once(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def follow_stamps(clock: Clock) -> Callable[[int, int], None]:
    """Make a node's ROS clock report sim time set by hand; return the setter ``(sec, nsec)``.

    A node that answers stamped states takes its time from them instead of subscribing to
    /clock: ``setter(sec, nanosec)`` makes ``clock.now()`` that time (ROS time override, as a
    TimeSource does from /clock). The override is enabled through the clock's handle (rclpy's
    ``ClockHandle.set_ros_time_override_is_enabled``); ``use_sim_time`` later set on the node
    hands the clock to /clock, as for any node.
    """
    with clock.handle:
        clock.handle.set_ros_time_override_is_enabled(True)

    def setter(sec: int, nanosec: int) -> None:
        clock.set_ros_time_override(Time(seconds=sec, nanoseconds=nanosec,
                                         clock_type=ClockType.ROS_TIME))
    return setter


EXECUTORS = ('events', 'single')


def make_executor(context: Context) -> Executor:
    """Make the executor the processes spin with: ``PLANAR_ARM_EXECUTOR`` = events | single.

    rclpy's EventsExecutor (experimental in Jazzy) costs less CPU per message than the
    SingleThreadedExecutor, which rebuilds its wait set for every callback; ``make bench``
    measures the two on its ping-pong (BENCHMARKS.md, section 3). Driven by
    ``spin_once(timeout)`` it idles instead of busy-spinning as its ``spin()`` does.
    ``single`` is the conservative fallback.
    """
    choice = os.environ.get('PLANAR_ARM_EXECUTOR', 'events')
    if choice not in EXECUTORS:
        raise StartupError(f'PLANAR_ARM_EXECUTOR must be one of {", ".join(EXECUTORS)}; '
                           f'got {choice!r}')
    if choice == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


class StopSignals:
    """SIGINT/SIGTERM handlers that only set a flag.

    The spin loop sees it, stops, and then the nodes are torn down and the context shut down,
    in that order, so no callback ever runs on a dead context.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, _frame) -> None:
        self.received = signum

    def __bool__(self) -> bool:
        return self.received is not None


def _init(args: Sequence[str] | None) -> None:
    """Call rclpy.init without rclpy's signal handlers (``run`` has its own).

    rcl's own "Failed to parse global arguments" log line is silenced: the RCLError raised with
    the reason is printed as one line instead.
    """
    rclpy.logging.set_logger_level('rcl', rclpy.logging.LoggingSeverity.FATAL)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    finally:
        rclpy.logging.set_logger_level('rcl', rclpy.logging.LoggingSeverity.UNSET)


def non_ros_args(argv: Sequence[str]) -> list[str] | None:
    """``argv[1:]`` without its ROS arguments; None (said in one line) if rcl cannot parse them."""
    try:
        return remove_ros_args(args=list(argv))[1:]
    except RCLError as err:
        print(f'[FATAL] cannot start: {_rcl_reason(err)}', file=sys.stderr, flush=True)
        return None


def _rcl_reason(err: Exception) -> str:
    """Return rcl's message without its source locations ("Couldn't parse params file: ...")."""
    text = ' '.join(str(err).split())
    text = text.replace('failed to initialize rcl: ', '')
    return re.sub(r',? at /\S+:\d+', '', text).replace('Error: error not set', '').strip(' .')


def run(node_factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Run one node: rclpy.init, spin until SIGINT/SIGTERM, exit 0 quietly; StartupError -> 1."""
    return run_nodes([node_factory], args)


def run_nodes(factories: Sequence[Callable[[], Node]], args: Sequence[str] | None = None,
              extra: Callable[[list[Node]], Any] | None = None) -> int:
    """Run nodes in one process and one executor; exit 0 on SIGINT/SIGTERM, 1 if one can't start.

    rclpy's own signal handlers are off: they shut the context down while a callback may be
    publishing ("context is invalid", [FATAL] in the executor). Here a signal ends the spin
    loop first; each node logs its one-line summary and waits (bounded) until the readers of
    its ``flushed_on_exit()`` writers took every sample (``flush_writers``); then the nodes are
    destroyed and rclpy shuts down. A params file or argument rcl cannot parse is one line and
    exit 1. ``extra(nodes)``, if given, makes one more node once these exist (the composed
    recorder), spun by the same executor; at the end the others leave the executor first and
    ``extra``'s ``stop(executor)`` spins it alone (the recorder drains) before everything is
    destroyed.
    """
    stop = StopSignals()
    nodes: list[Node] = []
    side = None
    code = EXIT_OK
    try:
        _init(args)
        for factory in factories:
            nodes.append(factory())
        side = extra(nodes) if extra is not None else None
        warn_unused_overrides(nodes + ([side.node] if side is not None else []), args)
        # Everything allocated so far (rclpy, numpy, scipy: ~10^5 objects) is permanent: keep
        # the cyclic GC from re-scanning it, which stalled the 1 kHz loop for up to ~20 ms.
        gc.freeze()
        executor = make_executor(nodes[0].context)
        for node in nodes + ([side.node] if side is not None else []):
            executor.add_node(node)
        # spin_once in a loop, never spin(): EventsExecutor.spin() busy-spins a core and would
        # not return to look at the flag.
        while not stop and nodes[0].context.ok():
            executor.spin_once(timeout_sec=0.1)
        for node in nodes:
            halt = getattr(node, 'halt_loop', None)
            if halt is not None:
                halt()  # no step after this, whatever is still queued for the node
            if side is not None:
                executor.remove_node(node)  # the loop stays stopped while the recorder drains
            summary = getattr(node, 'summary', None)
            if summary is not None:
                node.get_logger().info(summary())
            writers = getattr(node, 'flushed_on_exit', None)
            if writers is not None:
                late = flush_writers(node, writers())
                if late:
                    node.get_logger().warning(
                        f'exit: readers of {", ".join(late)} had not taken every sample within '
                        f'{FLUSH_GUARD_S:g} s (a reader gone without leaving the graph?)')
        if side is not None:
            side.stop(executor)
            side = None
    except ExternalShutdownException:
        pass  # someone else shut the context down: the same quiet end
    except (StartupError, ModelError, ParameterException) as err:
        print(f'[FATAL] {err}', file=sys.stderr, flush=True)
        code = EXIT_REFUSED
    except RCLError as err:
        if nodes:
            raise  # while running: a bug (signals never shut the context down under us)
        # unreadable params file, bad -p/-r argument: rcl says which
        print(f'[FATAL] cannot start: {_rcl_reason(err)}', file=sys.stderr, flush=True)
        code = EXIT_REFUSED
    finally:
        if side is not None:
            side.stop(None)
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return code
