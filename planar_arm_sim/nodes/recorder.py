"""``ros2 run planar_arm_sim recorder``: topics to a rosbag2 bag (node ``planar_arm_recorder``).

For set-ups without rosbag2 (the PyPI wheels): the same directory ``ros2 bag record`` writes on
Jazzy — metadata version 9, MCAP by default (or sqlite3), the serialized CDR bytes exactly as DDS
delivered them (raw subscriptions, no deserialize/serialize round trip), the publishers' offered
QoS profiles and the message definitions with their RIHS01 type hashes (``rosbags`` library).

Timestamps are the receive time on the node's clock, as in ``ros2 bag record``: system (wall)
time by default, sim time from ``/clock`` with ``--use-sim-time`` (or ``-p use_sim_time:=true``).
The messages' own header stamps are untouched (the plant stamps ``/joint_states`` in sim time).

Every topic is subscribed once it appears on the graph, by the type its publishers announce, with
the QoS they offer, as ``ros2 bag record`` does: reliable if all are, transient-local if all are.
The plant and the controller offer transient-local with a deep history, so the samples they sent
before this reader was matched are delivered too: a run started after the recorder is recorded
from t = 0. ``--namespace /arm2`` records that arm's pair (``/arm2/joint_states``,
``/arm2/effort_controller/commands``; ``/clock`` and ``/parameter_events`` are global).
SIGINT/SIGTERM: drain what DDS still holds, close the bag
(index, summary and metadata.yaml written), print the messages written per topic, exit 0.
Exit 2: bad arguments or an output directory that already exists (a bag is never overwritten).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import datetime
import importlib
import os
from pathlib import Path
import signal
import sys
import time
from typing import Any, Sequence

from rosbags.interfaces import (
    Nodetype, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import get_types_from_msg, get_typestore, Stores, TypesysError

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from planar_arm_sim.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK
from planar_arm_sim.nodes.names import (
    CLOCK_TOPIC, COMMANDS_TOPIC, JOINT_STATES_TOPIC, namespace_arg, NS_PER_S,
    PARAMETER_EVENTS_TOPIC, RECORDER_NODE as NODE_NAME, resolve, TOPIC_TYPES)
from planar_arm_sim.nodes.ros_common import non_ros_args, RECORD_QOS, steady_clock

# Relative names resolve in --namespace (default /): one arm's pair, the global clock.
DEFAULT_TOPICS = (JOINT_STATES_TOPIC, COMMANDS_TOPIC, CLOCK_TOPIC, PARAMETER_EVENTS_TOPIC)
# The types of this package's topics: listed in the bag (0 messages) even if never published.
KNOWN_TYPES = TOPIC_TYPES
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION = 9  # what rosbag2 on Jazzy writes
DISCOVERY_PERIOD_S = 0.1
DRAIN_IDLE_S = 0.25  # after a stop signal: keep writing until the topics are quiet this long
DRAIN_MAX_S = 3.0


@dataclass
class Recorded:
    """One topic: its subscription, the bag connection (made at the first message), the count."""

    topic: str
    msgtype: str
    subscription: Any = None
    connection: Any = None
    count: int = 0


def bag_qos(profile: QoSProfile) -> Qos:
    """Convert an rclpy QoS profile to rosbags' Qos (the enums share rmw's numbering)."""
    def span(duration: Any) -> QosTime:
        sec, nsec = divmod(int(duration.nanoseconds), NS_PER_S)
        return QosTime(sec, nsec)
    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               span(profile.deadline), span(profile.lifespan),
               QosLiveliness(int(profile.liveliness)), span(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def message_class(msgtype: str) -> type:
    """``pkg/msg/Name`` -> the generated Python class."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def ensure_type(typestore: Any, msgtype: str) -> None:
    """Register ``msgtype`` (and what it uses) from the installed .msg files if unknown.

    The Jazzy typestore covers the standard interfaces; a project's own messages come from
    ``share/<pkg>/msg/<Name>.msg`` on AMENT_PREFIX_PATH, as rosbag2 would find them.
    """
    found: dict[str, Any] = {}
    pending = [msgtype]
    while pending:
        name = pending.pop()
        if name in typestore.fielddefs or name in found:
            continue
        pkg, _, short = name.split('/')
        for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
            path = Path(prefix) / 'share' / pkg / 'msg' / f'{short}.msg'
            if prefix and path.is_file():
                break
        else:
            raise TypesysError(f'no definition found for {name} (not in the Jazzy typestore, '
                               f'no share/{pkg}/msg/{short}.msg on AMENT_PREFIX_PATH)')
        types = get_types_from_msg(path.read_text(), name)
        found.update(types)
        for _, fields in types.values():
            pending.extend(_referenced(fields))
    if found:
        typestore.register(found)


def _referenced(fields: Any) -> list[str]:
    """Message type names a rosbags field list refers to (nested, arrays, sequences)."""
    out = []
    for _, (kind, detail) in fields:
        if kind == Nodetype.NAME:
            out.append(detail)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and detail[0][0] == Nodetype.NAME:
            out.append(detail[0][1])
    return out


class RecorderNode(Node):

    def __init__(self, writer: Writer, topics: Sequence[str], namespace: str | None = None,
                 **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        # no --namespace: the node's own (-r __ns:=/arm2, a launch file's namespace=)
        namespace = self.get_namespace() if namespace is None else namespace
        self.writer = writer
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.records: dict[str, Recorded] = {}
        self.pending = list(dict.fromkeys(resolve(namespace, t) for t in topics))
        self.known = {resolve(namespace, t): v for t, v in KNOWN_TYPES.items()}
        self.total = 0
        self._discover()
        self.create_timer(DISCOVERY_PERIOD_S, self._discover, clock=steady_clock())

    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile) -> None:
        try:
            cls = message_class(msgtype)
            ensure_type(self.typestore, msgtype)
        except (ImportError, AttributeError, ValueError, TypesysError) as err:
            self.get_logger().error(f'{topic}: cannot record {msgtype}: {err}')
            return
        rec = Recorded(topic, msgtype)
        # raw: the CDR bytes as DDS delivered them, which is what rosbag2 stores.
        rec.subscription = self.create_subscription(
            cls, topic, lambda data, rec=rec: self._on_message(rec, data), qos, raw=True)
        self.records[topic] = rec

    def _discover(self) -> None:
        """Subscribe to requested topics that have appeared, by their publishers' type and QoS."""
        for topic in list(self.pending):
            # Wait for a publisher (a topic seen only through a subscriber, e.g. the controller
            # started before the plant, has nothing to record yet), so the QoS requested is
            # adapted to what the writers offer: transient-local catches up their history.
            types = sorted({i.topic_type for i in self.get_publishers_info_by_topic(topic)})
            if not types:
                continue
            if len(types) > 1:
                self.get_logger().warning(f'{topic} has several types {types}: recording '
                                          f'{types[0]}')
            self.pending.remove(topic)
            self._subscribe(topic, types[0], self._adapted_qos(topic))

    def _adapted_qos(self, topic: str) -> QoSProfile:
        """Reliable / transient-local only if every publisher offers it (as rosbag2 adapts)."""
        offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
        reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
        latched = bool(offered) and all(
            p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=RECORD_QOS.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)

    def _connect(self, rec: Recorded) -> None:
        # At the first message the publishers are known: their QoS is what the bag must offer
        # again on `ros2 bag play`.
        offered = [bag_qos(i.qos_profile) for i in self.get_publishers_info_by_topic(rec.topic)]
        rec.connection = self.writer.add_connection(
            rec.topic, rec.msgtype, typestore=self.typestore, offered_qos_profiles=offered)

    def _on_message(self, rec: Recorded, data: bytes) -> None:
        if rec.connection is None:
            self._connect(rec)
        self.writer.write(rec.connection, self.get_clock().now().nanoseconds, data)
        rec.count += 1
        self.total += 1

    def finish(self) -> None:
        """Topics that got no message still appear in the bag, with a count of 0."""
        for rec in self.records.values():
            if rec.connection is None:
                self._connect(rec)
        for topic in [t for t in self.pending if t in self.known]:
            self.pending.remove(topic)
            ensure_type(self.typestore, self.known[topic])
            rec = self.records[topic] = Recorded(topic, self.known[topic])
            rec.connection = self.writer.add_connection(
                topic, rec.msgtype, typestore=self.typestore, offered_qos_profiles=[])


def default_output() -> str:
    return datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


def topic_name(text: str) -> str:
    """Return a topic as given: absolute, or relative to --namespace."""
    if not text or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f'not a topic name: {text!r}')
    return text


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='recorder', description='Record topics to a rosbag2 bag (MCAP or sqlite3, metadata '
        'version 9), like `ros2 bag record`. Ctrl-C closes the bag.')
    p.add_argument('topics', nargs='*', type=topic_name, metavar='TOPIC',
                   help=f'topics to record (default: {" ".join(DEFAULT_TOPICS)})')
    p.add_argument('-o', '--output', help='bag directory to create (must not exist; default '
                   'rosbag2_YYYY_MM_DD-HH_MM_SS)')
    p.add_argument('-s', '--storage', choices=sorted(STORAGES), default='mcap',
                   help='storage plugin (default mcap, as on Jazzy)')
    p.add_argument('--namespace', type=namespace_arg, default=None,
                   help='resolve relative topics (and the defaults joint_states, '
                   'effort_controller/commands) in this namespace, e.g. /arm2 (default: the '
                   "node's own namespace, / unless remapped with -r __ns:=...)")
    p.add_argument('--use-sim-time', action='store_true',
                   help='timestamp messages with /clock time instead of system time')
    return p


class _Stop:
    """SIGINT/SIGTERM set a flag; the loop then drains and closes the bag itself."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self.count = 0

    def __call__(self, signum: int, _frame: Any) -> None:
        self.signal = signum
        self.count += 1


def _spin(executor: Executor, node: RecorderNode, stop: _Stop) -> None:
    while stop.signal is None:
        executor.spin_once(timeout_sec=0.1)
    # DDS may still hold messages published before the signal: write them too.
    deadline = time.monotonic() + DRAIN_MAX_S
    last_total, quiet_since = node.total, time.monotonic()
    while stop.count < 2 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if node.total != last_total:
            last_total, quiet_since = node.total, time.monotonic()
        elif time.monotonic() - quiet_since >= DRAIN_IDLE_S:
            break


def report(node: RecorderNode, path: Path, storage: str, wall_s: float) -> None:
    total = sum(r.count for r in node.records.values())
    print(f'recorder: closed {path} ({storage}, rosbag2 metadata version {BAG_VERSION}): '
          f'{total} messages in {wall_s:.2f} s', flush=True)
    width = max([len(t) for t in node.records] + [5])
    for rec in node.records.values():
        print(f'  {rec.topic:<{width}}  {rec.count:>8}  {rec.msgtype}', flush=True)
    for topic in node.pending:
        print(f'  {topic:<{width}}  {0:>8}  (never appeared: not in the bag)', flush=True)


def open_writer(path: Path, storage: str) -> Writer | str:
    """Return an open bag writer at a new ``path``, or the one-line reason it cannot be."""
    if path.exists():
        return (f'output directory {path} already exists; bags are never overwritten: choose '
                'a new -o')
    writer = Writer(path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
    try:
        writer.open()
    except (WriterError, OSError) as err:
        return f'cannot create {path}: {err}'
    return writer


class ComposedRecorder:
    """The recorder node beside other nodes of the same process (``arm --record``).

    ``node`` is spun by the process's executor with the others (a thread of its own would
    queue every message behind Python's GIL hand-over, ~5 ms each). ``stop(executor)``, with
    the other nodes already out of it, drains what DDS still holds, closes the bag and prints
    the per-topic counts, as the recorder process does on SIGINT.
    """

    def __init__(self, writer: Writer, path: Path, storage: str,
                 topics: Sequence[str] = DEFAULT_TOPICS) -> None:
        self.writer, self.path, self.storage = writer, path, storage
        self.node = RecorderNode(writer, list(topics))
        self._wall0 = time.monotonic()
        recording = ' '.join([*self.node.records, *self.node.pending])
        print(f'recorder: recording {recording} to {path} ({storage}); stops with the '
              'process', flush=True)

    def stop(self, executor: Executor | None) -> None:
        """Drain (if an executor is given), close the bag, report; the node is destroyed."""
        try:
            if executor is not None:
                stop = _Stop()
                stop(signal.SIGINT, None)
                _spin(executor, self.node, stop)
            self.node.finish()
        finally:
            self.writer.close()
            report(self.node, self.path, self.storage, time.monotonic() - self._wall0)
            self.node.destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else ['recorder', *argv])
    own = non_ros_args(argv)
    if own is None:
        return EXIT_FAILED
    args = build_parser().parse_args(own)
    topics = list(dict.fromkeys(args.topics or DEFAULT_TOPICS))
    path = Path(args.output or default_output())
    # Handlers first: a Ctrl-C from here on ends in a closed bag, never in a traceback.
    stop = _Stop()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    writer = open_writer(path, args.storage)
    if isinstance(writer, str):
        print(f'recorder: error: {writer}', file=sys.stderr)
        return EXIT_BAD_INPUT
    node = None
    code = EXIT_OK
    wall0 = time.monotonic()
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        node = RecorderNode(writer, topics, args.namespace)
        if args.use_sim_time:
            node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        # Never the EventsExecutor here: with it (rclpy 7.1.6) the recorder lost messages, all
        # of a topic's in some runs (seen: /clock 72 of 2811, states 0 of 500 while every
        # command came); the SingleThreadedExecutor took every one.
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        clock = 'sim time (/clock)' if node.get_parameter('use_sim_time').value else 'system time'
        recording = ' '.join([*node.records, *node.pending])
        print(f'recorder: recording {recording} to {path} ({args.storage}), receive '
              f'time on {clock}; Ctrl-C to stop', flush=True)
        _spin(executor, node, stop)
    except ExternalShutdownException:
        pass
    except Exception as err:  # the bag must still be closed and readable
        print(f'recorder: error: {type(err).__name__}: {err}', file=sys.stderr, flush=True)
        code = EXIT_FAILED
    finally:
        try:
            if node is not None:
                node.finish()
        finally:
            writer.close()
            if node is not None:
                report(node, path, args.storage, time.monotonic() - wall0)
                node.destroy_node()
            rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    raise SystemExit(main())
