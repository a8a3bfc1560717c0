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
The plant and the controller publish volatile (as joint_state_broadcaster does), so a reader gets
nothing sent before it was matched; a complete record from t = 0 comes from the plant instead:
its ``wait_for_readers`` (no state goes out before this node's reader is matched),
``start_paused`` (unpaused once the recorder runs) and ``recorders`` parameters. A plant told
about this node in ``recorders`` starts on its first acknowledgement and in lockstep never runs
more than RECORD_WINDOW steps past the newest one, so a recorder that falls behind slows the loop
and loses nothing.

Acknowledgements (``~/acknowledged``, std_msgs/Header, transient-local): for each recorded
JointState topic, ``frame_id`` the topic and ``stamp`` the header stamp of the newest state
written to the bag (0 before the first), read from the CDR bytes; for each requested commands
topic (sent first), ``stamp`` the newest state a command written answers (its label; -1 ns
before the first). A lockstep plant steps on no answer before the recorder has written one: the
first proves its reader matched with the controller's writer. One every ACK_EVERY states
written on the topic and one per topic every ACK_PERIOD_S of steady time, but only while the node
is matched: every requested topic that has publishers is subscribed, and the subscription is
matched with every publisher on the graph it can take (its type and a compatible QoS). Until
then there is no acknowledgement, so a plant waiting for one does not start (or stops within
its window).

Loss that can still happen (a realtime plant, a plant not told about this recorder) is detected
on the JointState topics: a copy of a state (the lockstep plant sends a state again, same stamp)
is counted as resent; the step is the smallest positive stamp increment seen, and an increment of
more than 1.5 steps is a gap, warned about once with its size and place. The report at the end
says per state topic: distinct states, copies, gaps and states missing, and whether the states
before the first one recorded were not.

``--namespace /arm2`` records that arm's pair (``/arm2/joint_states``,
``/arm2/effort_controller/commands``; ``/clock`` and ``/parameter_events`` are global).
The node runs in ``run.run_nodes``, the loop of every executable, on the executor of the other
nodes (``executors.make_executor``: EventsExecutor unless ``PLANAR_ARM_EXECUTOR=single``);
measured with 4 CPU burners on 2 cores, neither executor lost a state (docs/wire.md).
SIGINT/SIGTERM: drain what DDS still holds (a second signal ends the drain), close the bag
(index, summary and metadata.yaml written), print the messages written per topic, exit 0.
Exit 2: bad arguments, or an output name no new bag can have (``core/paths.py``: empty, too
long, or an existing directory: a bag is never overwritten), refused before anything is made.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import datetime
import importlib
import os
from pathlib import Path
import struct
import sys
import time
from typing import Any, Callable, Sequence

from rosbags.interfaces import (
    Nodetype, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, WriterError
from rosbags.typesys import get_types_from_msg, get_typestore, Stores, TypesysError

from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from planar_arm_sim.errors import EXIT_BAD_INPUT, EXIT_FAILED, OutputPathError
from planar_arm_sim.core.bag_writer import BAG_VERSION, BagWriter
from planar_arm_sim.core.names import (
    ACK_EVERY, ACK_TOPIC, CLOCK_TOPIC, COMMANDS_TOPIC, JOINT_STATES_TOPIC, namespace_arg,
    NS_PER_S, PARAMETER_EVENTS_TOPIC, RECORDER_NODE as NODE_NAME, resolve, stamp_from_label,
    TOPIC_TYPES)
from planar_arm_sim.core.paths import output_path
from planar_arm_sim.ros.clocks import steady_clock
from planar_arm_sim.ros.qos import ACK_QOS, RECORD_QOS
from planar_arm_sim.ros.run import non_ros_args, ProcessNode, run_nodes, StopSignals

# Relative names resolve in --namespace (default /): one arm's pair, the global clock.
DEFAULT_TOPICS = (JOINT_STATES_TOPIC, COMMANDS_TOPIC, CLOCK_TOPIC, PARAMETER_EVENTS_TOPIC)
# The types of this package's topics: listed in the bag (0 messages) even if never published.
KNOWN_TYPES = TOPIC_TYPES
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
DISCOVERY_PERIOD_S = 0.1
ACK_PERIOD_S = 0.1  # steady time between two acknowledgements of every state topic
STATE_TYPE = TOPIC_TYPES[JOINT_STATES_TOPIC]  # the topics acknowledged and checked for gaps


# A stamped message's CDR: the 4-byte encapsulation header (its second byte odd for little
# endian), then std_msgs/Header's stamp: int32 sec, uint32 nanosec.
_STAMP_LE = struct.Struct('<iI').unpack_from
_STAMP_BE = struct.Struct('>iI').unpack_from
# A Float64MultiArray's CDR: the header, then layout.dim's length (uint32) and the first
# dimension's label (uint32 length, counting its NUL, then the bytes).
_COUNTS_LE = struct.Struct('<II').unpack_from
_COUNTS_BE = struct.Struct('>II').unpack_from
CDR_HEADER_BYTES = 4


def header_stamp_ns(data: bytes) -> int:
    """Return the header stamp (ns) of a serialized stamped message, read from its CDR bytes."""
    sec, nanosec = (_STAMP_LE if data[1] & 1 else _STAMP_BE)(data, CDR_HEADER_BYTES)
    return sec * NS_PER_S + nanosec


def answered_stamp_ns(data: bytes) -> int | None:
    """Return the stamp of the state a serialized command answers (its label), else None."""
    try:
        dims, size = (_COUNTS_LE if data[1] & 1 else _COUNTS_BE)(data, CDR_HEADER_BYTES)
    except (IndexError, struct.error):
        return None
    start = CDR_HEADER_BYTES + 8
    if not dims or not 0 < size <= len(data) - start:
        return None
    return stamp_from_label(data[start:start + size - 1].decode('utf-8', 'replace'))


def is_commands_topic(topic: str) -> bool:
    """Whether a resolved topic is an arm's commands topic (any namespace)."""
    return topic == f'/{COMMANDS_TOPIC}' or topic.endswith(f'/{COMMANDS_TOPIC}')


def seconds_text(ns: int) -> str:
    """Return a stamp in seconds, exact to the nanosecond, without trailing zeros ('1.234')."""
    sec, nanosec = divmod(ns, NS_PER_S)
    return f'{sec}.{nanosec:09d}'.rstrip('0').rstrip('.')


@dataclass(frozen=True)
class Gap:
    """States missing between two consecutive distinct states of a topic (stamps in ns)."""

    after_ns: int
    before_ns: int
    missing: int


class StateStream:
    """The header stamps of one state topic in the order written: copies, gaps, the newest.

    A copy (the stamp of the state before it) is counted as resent. The step is the smallest
    positive increment seen so far; an increment of more than 1.5 steps is a gap of
    round(increment / step) - 1 states. A stamp below the one before it is a restart of sim
    time (a new run), neither a gap nor a copy.
    """

    __slots__ = ('newest', 'first', 'step', 'distinct', 'copies', 'gaps', 'missing', 'restarts')

    def __init__(self) -> None:
        self.newest = 0  # the stamp of the newest state written (ns), 0 before the first
        self.first: int | None = None
        self.step: int | None = None
        self.distinct = self.copies = self.gaps = self.missing = self.restarts = 0

    def add(self, stamp: int) -> Gap | None:
        """Take the stamp of the next state written; return the gap before it, if any."""
        increment = stamp - self.newest
        self.newest = stamp
        if increment == self.step:  # the common case: the next step
            self.distinct += 1
            return None
        return self._irregular(stamp, increment)

    def _irregular(self, stamp: int, increment: int) -> Gap | None:
        if self.first is None:
            self.first = stamp
            self.distinct = 1
            return None
        if increment == 0:
            self.copies += 1
            return None
        self.distinct += 1
        if increment < 0:
            self.restarts += 1
            return None
        if self.step is None or increment < self.step:
            self.step = increment
            return None
        if 2 * increment <= 3 * self.step:
            return None
        missing = (increment + self.step // 2) // self.step - 1
        self.gaps += 1
        self.missing += missing
        return Gap(stamp - increment, stamp, missing)

    def summary(self) -> str:
        """Say what was recorded: distinct states, copies, gaps, states missing."""
        if self.first is None:
            return 'no state'
        text = (f'{self.distinct} distinct states, {self.copies} copies (resent), '
                f'{self.gaps} gap{"" if self.gaps == 1 else "s"}, {self.missing} states missing')
        if self.first > 0:
            text += f'; the states before t = {seconds_text(self.first)} s were not recorded'
        if self.restarts:
            text += f'; sim time restarted {self.restarts} time(s)'
        return text


@dataclass
class Recorded:
    """One topic: its subscription, the bag connection (made at the first message), the count.

    A state topic (JointState) also has its stamps (``states``), the states written since its
    last acknowledgement and the acknowledgement message it reuses.
    """

    topic: str
    msgtype: str
    subscription: Any = None
    connection: Any = None
    count: int = 0
    states: StateStream | None = None
    unacknowledged: int = 0
    ack: Any = None
    # the publishers on the graph when last counted, and how many of them it cannot take
    publishers: int = -1
    incompatible: int = 0
    offered: list | None = None  # a tapped writer's QoS (else the graph's, at the first)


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


class RecorderNode(ProcessNode):
    """Topics to the open bag ``writer``; at the stop it drains, and ``close()`` closes the bag.

    ``taps``: writers of other nodes of this process, recorded as they publish (``_tap``).
    ``path`` and ``storage`` name the bag in the lines printed at start and at the close
    (the per-topic counts); ``in_process``: it stops with the process it is in (``arm``).
    """

    drains_on_stop = True  # DDS may still hold messages published before the stop

    def __init__(self, writer: BagWriter, topics: Sequence[str], namespace: str | None = None,
                 taps: Sequence[Any] = (), path: Path | None = None, storage: str = 'mcap',
                 in_process: bool = False, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.path, self.storage, self.in_process = path, storage, in_process
        self._wall0 = time.monotonic()
        # First, so a plant that waits for acknowledgements can match it before it has any.
        self.acks = self.create_publisher(Header, ACK_TOPIC, ACK_QOS)
        # no --namespace: the node's own (-r __ns:=/arm2, a launch file's namespace=)
        namespace = self.get_namespace() if namespace is None else namespace
        self.writer = writer
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.records: dict[str, Recorded] = {}
        self.pending = list(dict.fromkeys(resolve(namespace, t) for t in topics))
        self.known = {resolve(namespace, t): v for t, v in KNOWN_TYPES.items()}
        # commands topics: the newest state answered in the bag is acknowledged too (-1 ns:
        # none yet), so a lockstep plant steps on no answer this node has not written
        self.answered = {t: -1 for t in self.pending if is_commands_topic(t)}
        self._answer_acks = {t: Header(frame_id=t) for t in self.answered}
        self.total = 0
        # the receive time: the node's clock; system time read directly unless on sim time
        self._now = self._receive_clock()
        self.add_post_set_parameters_callback(lambda _: setattr(
            self, '_now', self._receive_clock()))
        for publisher in taps:
            self._tap(publisher)
        self._discover()
        self.create_timer(DISCOVERY_PERIOD_S, self._discover, clock=steady_clock())
        self.create_timer(ACK_PERIOD_S, self._acknowledge_all, clock=steady_clock())

    def _tap(self, publisher: Any) -> None:
        """Record what ``publisher`` (a node's of this process) publishes, as it publishes it.

        In-process, as rclcpp's intra-process delivery is: each message is serialized once
        more (the CDR bytes DDS sends) and written in ``publish()``, so none waits in a reader
        queue or can be lost, and the loop pays no DDS delivery and take for it. The topic gets
        no DDS subscription: another process's messages on it are not recorded (the recorder
        process records a topic several processes share).
        """
        topic = publisher.topic_name
        if topic not in self.pending:
            return
        self.pending.remove(topic)
        cls = publisher.msg_type
        msgtype = f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'
        ensure_type(self.typestore, msgtype)
        rec = self._record(topic, msgtype)
        rec.offered = [bag_qos(publisher.qos_profile)]
        write = self._write_function(rec)
        send = publisher.publish

        def publish(msg: Any) -> None:
            send(msg)
            write(rec, serialize_message(msg))
        publisher.publish = publish

    def _record(self, topic: str, msgtype: str) -> Recorded:
        rec = self.records[topic] = Recorded(topic, msgtype)
        if msgtype == STATE_TYPE:
            rec.states = StateStream()
            rec.ack = Header(frame_id=topic)
        return rec

    def _write_function(self, rec: Recorded) -> Callable[[Recorded, bytes], None]:
        """Return what writes a message of ``rec``'s topic: states and answers are tracked."""
        if rec.states is not None:
            return self._on_state
        return self._on_answer if rec.topic in self.answered else self._on_message

    def _receive_clock(self) -> Callable[[], int]:
        """Return the node clock's now() in ns: time.time_ns while it is on system time."""
        clock = self.get_clock()
        if self.get_parameter('use_sim_time').value:
            return lambda: clock.now().nanoseconds
        return time.time_ns

    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile) -> None:
        try:
            cls = message_class(msgtype)
            ensure_type(self.typestore, msgtype)
        except (ImportError, AttributeError, ValueError, TypesysError) as err:
            self.get_logger().error(f'{topic}: cannot record {msgtype}: {err}')
            return
        rec = self._record(topic, msgtype)
        on_message = self._write_function(rec)
        # raw: the CDR bytes as DDS delivered them, which is what rosbag2 stores.
        rec.subscription = self.create_subscription(
            cls, topic, lambda data, rec=rec: on_message(rec, data), qos, raw=True)
        self.records[topic] = rec

    def _discover(self) -> None:
        """Subscribe to requested topics that have appeared, by their publishers' type and QoS."""
        for topic in list(self.pending):
            # Wait for a publisher (a topic seen only through a subscriber, e.g. the controller
            # started before the plant, has nothing to record yet), so the QoS requested is
            # adapted to what the writers offer (transient-local ones: their history too).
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
        offered = rec.offered if rec.offered is not None else [
            bag_qos(i.qos_profile) for i in self.get_publishers_info_by_topic(rec.topic)]
        rec.connection = self.writer.add_connection(
            rec.topic, rec.msgtype, typestore=self.typestore, offered_qos_profiles=offered)

    def _write(self, rec: Recorded, data: bytes) -> None:
        """Write one message, received now, to its connection.

        rosbags' ``Writer.write`` checks the connection against every one it has by value (a
        dataclass comparison per connection, per message: half the cost of a write); the
        connection is the writer's own here, so the storage is written directly and the
        writer's count and time span kept as ``Writer.write`` keeps them (metadata.yaml's
        message counts, starting_time and duration; test_recorder checks them).
        """
        now = self._now()
        writer = self.writer
        writer.storage.write(rec.connection, now, data)
        writer.counts[rec.connection.id] += 1
        if now < writer.min_timestamp:
            writer.min_timestamp = now
        if now > writer.max_timestamp:
            writer.max_timestamp = now

    def _on_message(self, rec: Recorded, data: bytes) -> None:
        if rec.connection is None:
            self._connect(rec)
        self._write(rec, data)
        rec.count += 1
        self.total += 1

    def _on_state(self, rec: Recorded, data: bytes) -> None:
        self._on_message(rec, data)
        gap = rec.states.add(header_stamp_ns(data))
        if gap is not None:
            self._warn(rec, gap)
        rec.unacknowledged += 1
        if rec.unacknowledged >= ACK_EVERY:
            rec.unacknowledged = 0
            if self.matched():
                self._acknowledge_answers()
                self._acknowledge(rec)

    def _on_answer(self, rec: Recorded, data: bytes) -> None:
        self._on_message(rec, data)
        stamp = answered_stamp_ns(data)
        if stamp is not None and stamp > self.answered[rec.topic]:
            self.answered[rec.topic] = stamp

    def _warn(self, rec: Recorded, gap: Gap) -> None:
        states = 'states' if gap.missing > 1 else 'state'
        self.get_logger().warning(
            f'gap on {rec.topic}: {gap.missing} {states} missing between '
            f't = {seconds_text(gap.after_ns)} s and t = {seconds_text(gap.before_ns)} s')

    def _acknowledge(self, rec: Recorded) -> None:
        """Publish the newest stamp written on a state topic."""
        rec.ack.stamp.sec, rec.ack.stamp.nanosec = divmod(rec.states.newest, NS_PER_S)
        self.acks.publish(rec.ack)

    def _acknowledge_answers(self) -> None:
        """Publish the newest state answered on each commands topic (before any state's)."""
        for topic, ack in self._answer_acks.items():
            ack.stamp.sec, ack.stamp.nanosec = divmod(self.answered[topic], NS_PER_S)
            self.acks.publish(ack)

    def _acknowledge_all(self) -> None:
        if not self.matched(recount=True):
            return
        self._acknowledge_answers()
        for rec in self.records.values():
            if rec.states is not None:
                self._acknowledge(rec)

    def matched(self, recount: bool = False) -> bool:
        """Whether every publisher of a requested topic on the graph delivers to this node.

        Every requested topic with publishers is subscribed, and each subscription is matched
        with every publisher it can take (the recorded type, a QoS compatible with its own). The
        graph's publisher count is cheap; which of them are incompatible is looked up again
        when that count changed (or with ``recount``).
        """
        if any(self.count_publishers(topic) for topic in self.pending):
            return False
        for rec in self.records.values():
            if rec.subscription is None:
                continue  # a tapped writer of this process: written as it is published
            publishers = self.count_publishers(rec.topic)
            if publishers != rec.publishers or recount:
                rec.publishers = publishers
                rec.incompatible = self._incompatible(rec)
            if rec.subscription.get_publisher_count() < publishers - rec.incompatible:
                return False
        return True

    def _incompatible(self, rec: Recorded) -> int:
        """Count the publishers of ``rec``'s topic its subscription can never be matched with."""
        qos = rec.subscription.qos_profile
        reliable = qos.reliability == ReliabilityPolicy.RELIABLE
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        return sum(
            1 for i in self.get_publishers_info_by_topic(rec.topic)
            if i.topic_type != rec.msgtype
            or (reliable and i.qos_profile.reliability != ReliabilityPolicy.RELIABLE)
            or (latched and i.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL))

    def started(self) -> None:
        """Print what is recorded where (tests and the demo wait for this line)."""
        recording = ' '.join([*self.records, *self.pending])
        if self.in_process:
            tail = '; stops with the process'
        else:
            sim = self.get_parameter('use_sim_time').value
            clock = 'sim time (/clock)' if sim else 'system time'
            tail = f', receive time on {clock}; Ctrl-C to stop'
        print(f'recorder: recording {recording} to {self.path} ({self.storage}){tail}',
              flush=True)

    def drained(self) -> int:
        """Return the messages written so far."""
        return self.total

    def close(self) -> None:
        """Close the bag (every topic in it, index, summary, metadata.yaml) and report."""
        try:
            self.finish()
        finally:
            self.writer.close()
            if self.path is not None:
                report(self, self.path, self.storage, time.monotonic() - self._wall0)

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


def report(node: RecorderNode, path: Path, storage: str, wall_s: float) -> None:
    total = sum(r.count for r in node.records.values())
    print(f'recorder: closed {path} ({storage}, rosbag2 metadata version {BAG_VERSION}): '
          f'{total} messages in {wall_s:.2f} s', flush=True)
    width = max([len(t) for t in node.records] + [5])
    for rec in node.records.values():
        print(f'  {rec.topic:<{width}}  {rec.count:>8}  {rec.msgtype}', flush=True)
        if rec.states is not None:
            print(f'      {rec.states.summary()}', flush=True)
    for topic in node.pending:
        print(f'  {topic:<{width}}  {0:>8}  (never appeared: not in the bag)', flush=True)


def open_writer(path: str | Path, storage: str, label: str = '-o') -> BagWriter | str:
    """Return an open bag writer at a new ``path``, or the one-line reason it cannot be.

    The reason starts with ``label``, the option that named the path.
    """
    try:
        path = output_path(str(path), label, directory=True, new=True)
    except OutputPathError as err:
        return str(err)
    writer = BagWriter(path, STORAGES[storage])
    try:
        writer.open()
    except (WriterError, OSError) as err:
        return f'{label}: cannot create {path}: {err}'
    return writer


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else ['recorder', *argv])
    own = non_ros_args(argv)
    if own is None:
        return EXIT_FAILED
    args = build_parser().parse_args(own)
    topics = list(dict.fromkeys(args.topics or DEFAULT_TOPICS))
    output = default_output() if args.output is None else args.output
    # Handlers first: a Ctrl-C from here on ends in a closed bag, never in a traceback.
    stop = StopSignals()
    writer = open_writer(output, args.storage)
    if isinstance(writer, str):
        print(f'recorder: error: {writer}', file=sys.stderr)
        return EXIT_BAD_INPUT

    def recorder() -> RecorderNode:
        node = RecorderNode(writer, topics, args.namespace, path=Path(output),
                            storage=args.storage)
        if args.use_sim_time:
            node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        return node
    try:
        return run_nodes([recorder], argv, stop=stop)
    except Exception as err:  # the bag is closed (run_nodes closes every node it made)
        print(f'recorder: error: {type(err).__name__}: {err}', file=sys.stderr, flush=True)
        return EXIT_FAILED
    finally:
        if writer.storage is not None:  # no node was made to close it
            writer.close()


if __name__ == '__main__':
    raise SystemExit(main())
