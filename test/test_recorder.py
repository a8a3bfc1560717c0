"""The recorder as users start it (a process), on a lockstep closed loop run in this process.

The bag is read back with ``rosbags`` and with the independent ``mcap`` + ``mcap_ros2`` readers
and compared with what a probe subscriber received from the same live run, byte for byte. Also
its parts: the stamp read from the CDR bytes, gap detection, and its acknowledgements (a node in
this process fed by a probe publisher).
"""

from __future__ import annotations

from pathlib import Path
import signal
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
import yaml

from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import ParameterEvent
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension

from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.core.names import (
    ACK_EVERY, answer_label, NS_PER_S, RECORD_WINDOW, RECORDER_NODE, stamp_label, stamp_ns)
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.ros.recorder import (
    answered_stamp_ns, Gap, header_stamp_ns, is_commands_topic, RecorderNode, seconds_text,
    StateStream)
from planar_arm_sim.ros.qos import ACK_QOS, RECORD_QOS

VENV_BIN = Path(sys.executable).parent
TYPES = {
    '/joint_states': ('sensor_msgs/msg/JointState', JointState),
    '/effort_controller/commands': ('std_msgs/msg/Float64MultiArray', Float64MultiArray),
    '/clock': ('rosgraph_msgs/msg/Clock', Clock),
    '/parameter_events': ('rcl_interfaces/msg/ParameterEvent', ParameterEvent),
}
DATA_TOPICS = ('/joint_states', '/effort_controller/commands', '/clock')
STEPS = 300  # 0.3 s of sim time at dt = 1 ms: a few seconds on a loaded machine
DT = 0.001
GUARD_S = 600.0  # a deadlock guard, never a figure: what is waited for is counted


class RawProbe:
    """Every message of the recorded topics as the DDS bytes this process received."""

    def __init__(self, ros) -> None:
        self.node = ros.node('recorder_probe')
        self.raw: dict[str, list[bytes]] = {t: [] for t in TYPES}
        for topic, (_, cls) in TYPES.items():
            self.node.create_subscription(cls, topic, self.raw[topic].append, RECORD_QOS,
                                          raw=True)

    def matched(self) -> bool:
        # The recorder subscribes a topic once it has a publisher (its offered QoS decides):
        # /parameter_events has one at once (the recorder's own); the data topics come with
        # the plant and controller.
        return self.node.count_subscribers('/parameter_events') >= 2 and all(
            self.node.count_subscribers(t) >= 1 for t in DATA_TOPICS)


def record_closed_loop(ros, procs, bag: Path, steps: int, sig: int):
    """Start the recorder process, then plant + controller; stop the plant after ``steps``."""
    rec = procs.start('recorder', '-o', str(bag))
    rec.wait_printed('recorder: recording')
    probe = RawProbe(ros)
    # The probe's and the recorder's subscriptions: both seen on the graph.
    assert ros.spin_until(probe.matched, timeout=GUARD_S), 'recorder not on the graph'
    plant = ros.add(PlantNode, parameter_overrides=[  # the recorder is part of the loop
        Parameter('recorders', value=f'/{RECORDER_NODE}')])
    ctrl = ros.add(ControllerNode)
    assert ros.spin_until(lambda: plant.core.k >= steps // 2, timeout=120)
    # A parameter change mid-run, so /parameter_events carries something recorded live.
    assert ctrl.set_parameters([Parameter('velocity_bound', value=1.5)])[0].successful
    assert ros.spin_until(lambda: plant.core.k >= steps, timeout=120)
    hashes = {t: {str(i.topic_type_hash) for i in probe.node.get_publishers_info_by_topic(t)}
              for t in TYPES}
    ros.executor.remove_node(plant)  # the loop stops: no state after the last answered
    # Counted, not timed: the controller answers what it has, every reader (the recorder
    # process's too) acknowledges every message and the probe has taken them all
    ros.quiesce([plant, ctrl, probe.node], guard=GUARD_S)
    code, out, err = rec.stop(sig)
    ros.executor.add_node(plant)  # so the harness tears it down with the rest
    return code, out, err, probe, plant, hashes


def test_recorded_run_reads_back_with_rosbags_and_mcap(ros, procs, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    bag = tmp_path / 'run'
    code, out, err, probe, plant, hashes = record_closed_loop(ros, procs, bag, STEPS,
                                                              signal.SIGINT)
    assert code == 0, err
    assert 'Traceback' not in err
    n_states = plant.core.k + 1
    resent = plant.lockstep.counts['resent_states']  # a copy of a state: same stamp (README)
    assert len(probe.raw['/joint_states']) == n_states + resent
    # The recorder's report: messages per topic, as written.
    for topic in DATA_TOPICS:
        assert any(line.split()[:2] == [topic, str(len(probe.raw[topic]))]
                   for line in out.splitlines()), out
    # ... and for the states what they were: every step once, the copies, no gap.
    assert (f'      {n_states} distinct states, {resent} copies (resent), 0 gaps, 0 states '
            'missing\n') in out, out

    # The directory rosbag2 expects: metadata version 9, MCAP, QoS profiles, type hashes.
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert (meta['storage_identifier'], meta['ros_distro']) == ('mcap', 'jazzy')
    assert meta['relative_file_paths'] == ['run.mcap']
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert set(topics) == set(TYPES)
    for name, entry in topics.items():
        tm = entry['topic_metadata']
        assert tm['type'] == TYPES[name][0]
        assert tm['serialization_format'] == 'cdr'
        assert {tm['type_description_hash']} == hashes[name]  # RIHS01 as rmw announces it
        assert tm['offered_qos_profiles'], name
    for qos in topics['/joint_states']['topic_metadata']['offered_qos_profiles']:
        assert (qos['reliability'], qos['durability']) == ('reliable', 'volatile')
    assert meta['message_count'] == sum(t['message_count'] for t in topics.values())
    # its start and duration (what `ros2 bag info` prints): those of the messages' times
    with AnyReader([bag]) as reader:
        times = [timestamp for _, timestamp, _ in reader.messages()]
    assert meta['starting_time']['nanoseconds_since_epoch'] == min(times)
    assert meta['duration']['nanoseconds'] == max(times) - min(times)

    # rosbags: counts, order, the very bytes the live run published.
    got: dict[str, list[bytes]] = {t: [] for t in TYPES}
    log_times = []
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            t: v[0] for t, v in TYPES.items()}
        assert all(c.msgdef.data for c in reader.connections)  # definitions embedded
        for conn, ts, raw in reader.messages():
            got[conn.topic].append(bytes(raw))
            log_times.append(ts)
        stamps = [reader.deserialize(raw, TYPES['/joint_states'][0]).header.stamp
                  for raw in got['/joint_states']]
    assert np.all(np.diff(log_times) >= 0)
    for topic in DATA_TOPICS:
        assert got[topic] == probe.raw[topic], topic
        assert topics[topic]['message_count'] == len(probe.raw[topic])
    # Parameter events: the recorder may miss the declarations a node makes before discovery
    # reached it; everything it has must be what was published, and the live change is there.
    # The probe's own declarations (made as its node is created, before its subscription
    # exists) only the recorder can have: the probe is no witness for those.
    events = [deserialize_message(b, ParameterEvent) for b in got['/parameter_events']]
    witnessed = [b for b, e in zip(got['/parameter_events'], events)
                 if e.node != probe.node.get_fully_qualified_name()]
    assert witnessed and set(witnessed) <= set(probe.raw['/parameter_events'])
    assert any(e.node == '/planar_arm_controller'
               and [p.name for p in e.changed_parameters] == ['velocity_bound'] for e in events)
    t = np.array([s.sec + s.nanosec * 1e-9 for s in stamps])
    assert np.all(np.diff(t) >= 0) and len(t) == n_states + resent
    np.testing.assert_allclose(np.unique(t), np.arange(n_states) * DT, rtol=0, atol=1e-12)

    # mcap + mcap_ros2, an independent reader and decoder.
    with open(bag / 'run.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        channels = {ch.topic: ch for ch in summary.channels.values()}
        assert set(channels) == set(TYPES)
        for topic, ch in channels.items():
            schema = summary.schemas[ch.schema_id]
            assert (schema.name, schema.encoding, ch.message_encoding) == (
                TYPES[topic][0], 'ros2msg', 'cdr')
            assert summary.statistics.channel_message_counts[ch.id] == len(got[topic])
            # the keys rosbag2's MCAP storage gives a channel, the hash as rmw announces it
            assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert {ch.metadata['topic_type_hash']} == hashes[topic]
        records = list(reader.iter_metadata())
        assert [r.name for r in records] == ['rosbag2']
        inner = yaml.safe_load(records[0].metadata['serialized_metadata'])
        assert (inner['ros_distro'], inner['version']) == ('jazzy', 9)
        decoded: dict[str, list] = {t: [] for t in TYPES}
        last_log = 0
        for _, ch, msg, value in reader.iter_decoded_messages(log_time_order=False):
            assert msg.log_time >= last_log
            last_log = msg.log_time
            decoded[ch.topic].append(value)
    live_states = [deserialize_message(b, JointState) for b in probe.raw['/joint_states']]
    assert len(decoded['/joint_states']) == len(live_states)
    for a, b in zip(decoded['/joint_states'], live_states):
        assert (a.header.stamp.sec, a.header.stamp.nanosec) == (b.header.stamp.sec,
                                                                b.header.stamp.nanosec)
        assert list(a.name) == list(b.name)
        assert list(a.position) == list(b.position)
        assert list(a.velocity) == list(b.velocity)
        assert list(a.effort) == list(b.effort)
    live_cmds = [list(deserialize_message(b, Float64MultiArray).data)
                 for b in probe.raw['/effort_controller/commands']]
    assert [list(v.data) for v in decoded['/effort_controller/commands']] == live_cmds
    live_clock = [deserialize_message(b, Clock).clock for b in probe.raw['/clock']]
    assert [(v.clock.sec, v.clock.nanosec) for v in decoded['/clock']] == [
        (c.sec, c.nanosec) for c in live_clock]


@pytest.mark.process
def test_refuses_an_existing_output_directory(ros_env, tmp_path):
    bag = tmp_path / 'exists'
    bag.mkdir()
    (bag / 'keep.txt').write_text('mine')
    proc = subprocess.run([str(VENV_BIN / 'recorder'), '-o', str(bag)], env=ros_env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'already exists' in proc.stderr and str(bag) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in bag.iterdir()) == ['keep.txt']


def test_sigterm_closes_the_bag_with_no_publisher(procs, tmp_path):
    """Stopped with nothing published: a valid, empty bag that lists the topics with 0."""
    from rosbags.highlevel import AnyReader

    bag = tmp_path / 'quiet'
    rec = procs.start('recorder', '-o', str(bag), '--storage', 'sqlite3', '/joint_states',
                      'clock')
    rec.wait_printed('recorder: recording')
    code, out, err = rec.stop(signal.SIGTERM)
    assert code == 0, err
    assert 'closed' in out and '0 messages' in out
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert (meta['storage_identifier'], meta['message_count'], meta['ros_distro']) == (
        'sqlite3', 0, 'jazzy')
    with sqlite3.connect(bag / 'quiet.db3') as db:  # where rosbag2's sqlite3 storage says it
        assert db.execute('SELECT schema_version, ros_distro FROM schema').fetchall() == [
            (4, 'jazzy')]
        (stored,), = db.execute('SELECT metadata FROM metadata').fetchall()
    assert yaml.safe_load(stored)['ros_distro'] == 'jazzy'
    with AnyReader([bag]) as reader:
        assert sorted(c.topic for c in reader.connections) == ['/clock', '/joint_states']
        assert all(c.msgcount == 0 for c in reader.connections)


# --- the parts: the stamp in the CDR bytes, gaps, acknowledgements -----------------------------

STAMPS = [(0, 0), (0, 1), (1, 500_000_000), (12, 345_678_901), (2**31 - 1, 999_999_999),
          (-3, 7)]


@pytest.mark.parametrize('sec, nanosec', STAMPS)
def test_header_stamp_is_read_from_the_cdr_bytes(sec, nanosec):
    want = sec * NS_PER_S + nanosec
    state = JointState(name=['joint1', 'joint2'], position=[0.1, -0.2], velocity=[1.0, 2.0],
                       effort=[3.0, 4.0])
    state.header.stamp.sec, state.header.stamp.nanosec = sec, nanosec
    state.header.frame_id = 'a frame id of some length'
    point = PointStamped()
    point.header.stamp = state.header.stamp
    for msg in (state, point, Header(stamp=state.header.stamp)):
        assert header_stamp_ns(serialize_message(msg)) == want, type(msg).__name__
    # big-endian CDR (encapsulation 0x0000), as another DDS may send it
    ts = get_typestore(Stores.ROS2_JAZZY)
    msg = ts.deserialize_cdr(serialize_message(state), 'sensor_msgs/msg/JointState')
    big = bytes(ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState', little_endian=False))
    assert big[:2] == b'\x00\x00'
    assert header_stamp_ns(big) == want


def command(label: str | None) -> Float64MultiArray:
    """Return a command of two efforts, labelled ``label`` (None: unlabelled)."""
    msg = Float64MultiArray(data=[1.0, -2.0])
    if label is not None:
        msg.layout.dim = [MultiArrayDimension(label=label, size=2, stride=2)]
    return msg


def command_bytes(label: str | None, little_endian: bool = True) -> bytes:
    data = serialize_message(command(label))
    if little_endian:
        return data
    ts = get_typestore(Stores.ROS2_JAZZY)
    name = 'std_msgs/msg/Float64MultiArray'
    return bytes(ts.serialize_cdr(ts.deserialize_cdr(data, name), name, little_endian=False))


@pytest.mark.parametrize('little_endian', [True, False])
def test_the_state_a_command_answers_is_read_from_its_cdr_bytes(little_endian):
    def read(label):
        return answered_stamp_ns(command_bytes(label, little_endian))
    assert read(stamp_label(12, 345_678_901)) == 12 * NS_PER_S + 345_678_901
    assert read(answer_label(0, 4_000_000, [0.1, -0.2], [1.0, 2.0])) == 4_000_000
    assert read(None) is None  # unlabelled
    assert read('') is None and read('joint1') is None and read('stamp=1.5') is None
    assert answered_stamp_ns(b'\x00\x01\x00\x00') is None  # cut short
    assert answered_stamp_ns(command_bytes(stamp_label(1, 0))[:14]) is None
    assert is_commands_topic('/effort_controller/commands')
    assert is_commands_topic('/arm2/effort_controller/commands')
    assert not is_commands_topic('/my_effort_controller/commands')
    assert not is_commands_topic('/joint_states')


MS = 1_000_000


def feed(stamps_ms):
    stream = StateStream()
    gaps = [g for g in (stream.add(k * MS) for k in stamps_ms) if g is not None]
    return stream, gaps


def test_gaps_are_found_where_states_are_missing_and_copies_are_not_gaps():
    stamps = [*range(0, 40), 39, 39, *range(40, 100), *range(137, 150), 149, *range(152, 160)]
    stream, gaps = feed(stamps)
    assert gaps == [Gap(99 * MS, 137 * MS, 37), Gap(149 * MS, 152 * MS, 2)]
    assert (stream.distinct, stream.copies, stream.gaps, stream.missing) == (
        len(set(stamps)), 3, 2, 39)
    assert stream.newest == 159 * MS and stream.first == 0 and stream.step == MS
    assert stream.summary() == '121 distinct states, 3 copies (resent), 2 gaps, 39 states missing'
    assert [seconds_text(g.after_ns) for g in gaps] == ['0.099', '0.149']
    # up to 1.5 steps is not a gap (jitter of a stamp), more is one
    _, gaps = feed([0, 2, 4, 7, 9, 12])
    assert gaps == []
    _, gaps = feed([0, 2, 4, 8])
    assert gaps == [Gap(4 * MS, 8 * MS, 1)]


def test_a_late_start_and_a_restart_are_said_and_are_not_gaps():
    stream, gaps = feed([*range(500, 600), *range(0, 50)])
    assert gaps == [] and (stream.distinct, stream.restarts, stream.newest) == (150, 1, 49 * MS)
    assert stream.summary() == ('150 distinct states, 0 copies (resent), 0 gaps, 0 states '
                                'missing; the states before t = 0.5 s were not recorded; sim '
                                'time restarted 1 time(s)')
    assert StateStream().summary() == 'no state'


class AckProbe:
    """A JointState writer as the plant's (volatile) and a reader of the recorder's acks."""

    def __init__(self, ros) -> None:
        self.node = ros.node('ack_probe')
        self.states = self.node.create_publisher(JointState, '/joint_states', RECORD_QOS)
        self.acks: list[tuple[str, int]] = []
        self.node.create_subscription(
            Header, '/planar_arm_recorder/acknowledged',
            lambda m: self.acks.append((m.frame_id, m.stamp.sec * NS_PER_S + m.stamp.nanosec)),
            ACK_QOS)

    def publish(self, stamps_ms) -> None:
        msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0], velocity=[0.0, 0.0],
                         effort=[0.0, 0.0])
        for k in stamps_ms:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * MS, NS_PER_S)
            self.states.publish(msg)


def acking_recorder(ros, bag):
    """Open a bag; start a RecorderNode of the states and an AckProbe: (writer, probe, node)."""
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    probe = AckProbe(ros)
    return writer, probe, ros.add(RecorderNode, writer=writer, topics=['joint_states'])


def test_recorder_acknowledges_the_newest_state_written(ros, tmp_path, capfd):
    writer, probe, rec = acking_recorder(ros, tmp_path / 'acks')
    try:
        # The first acknowledgement (the steady timer's, stamp 0) says the recorder is matched
        # with the probe's writer; the writer must see the reader too before it publishes.
        assert ros.spin_until(lambda: ('/joint_states', 0) in probe.acks, timeout=GUARD_S)
        assert ros.spin_until(lambda: probe.states.get_subscription_count() >= 1, timeout=GUARD_S)
        assert rec.matched()
        before = len(probe.acks)
        # a copy (state 50 again) and a gap (states 150..159 missing)
        stamps = [*range(0, 51), 50, *range(51, 150), *range(160, 2 * ACK_EVERY + 60)]
        probe.publish(stamps)
        assert ros.spin_until(lambda: rec.records['/joint_states'].count == len(stamps),
                              timeout=60)
        newest = stamps[-1] * MS
        assert ros.spin_until(lambda: ('/joint_states', newest) in probe.acks, timeout=GUARD_S)
    finally:
        writer.close()
    got = probe.acks[before:]
    assert {topic for topic, _ in got} == {'/joint_states'}
    written = {k * MS for k in stamps} | {0}
    assert all(stamp in written for _, stamp in got), got  # only stamps written
    assert [s for _, s in got] == sorted(s for _, s in got)  # never older than one before
    # one every ACK_EVERY states written (a copy is a state written), with its stamp
    due = [stamps[i] * MS for i in range(ACK_EVERY - 1, len(stamps), ACK_EVERY)]
    assert set(due) <= {s for _, s in got}, (due, got)
    states = rec.records['/joint_states'].states
    assert (states.distinct, states.copies, states.gaps, states.missing) == (
        len(set(stamps)), 1, 1, 10)
    assert states.newest == newest
    gaps = [ln for ln in capfd.readouterr().err.splitlines() if 'gap on' in ln]
    assert len(gaps) == 1 and gaps[0].endswith(
        '[planar_arm_recorder]: gap on /joint_states: 10 states missing between t = 0.149 s '
        'and t = 0.16 s'), gaps


def test_a_publisher_the_recorder_cannot_take_does_not_stop_its_acks(ros, tmp_path):
    writer, probe, rec = acking_recorder(ros, tmp_path / 'other')
    try:
        assert ros.spin_until(lambda: ('/joint_states', 0) in probe.acks, timeout=GUARD_S)
        # A best-effort writer joins: the recorder's reliable reader never matches it.
        other = ros.node('best_effort_states')
        other.create_publisher(JointState, '/joint_states', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        assert ros.spin_until(lambda: rec.count_publishers('/joint_states') == 2, timeout=GUARD_S)
        before = len(probe.acks)
        assert ros.spin_until(lambda: len(probe.acks) >= before + 3, timeout=GUARD_S)
        assert rec.records['/joint_states'].subscription.get_publisher_count() == 1
        assert rec.matched()
    finally:
        writer.close()


def test_recorder_acknowledges_the_newest_state_answered_before_any_state(ros, tmp_path):
    writer = Writer(tmp_path / 'answers', version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    probe = AckProbe(ros)
    commands = probe.node.create_publisher(
        Float64MultiArray, '/effort_controller/commands', RECORD_QOS)
    rec = ros.add(RecorderNode, writer=writer,
                  topics=['joint_states', 'effort_controller/commands'])
    answers = ('/effort_controller/commands', -1)
    try:
        # before the commands have a writer: -1 ns (no answer), ahead of the state's
        assert ros.spin_until(lambda: ('/joint_states', 0) in probe.acks, timeout=GUARD_S)
        first = probe.acks.index(('/joint_states', 0))
        assert first > 0 and probe.acks[first - 1] == answers
        assert ros.spin_until(lambda: rec.records.get('/effort_controller/commands')
                              and rec.matched() and commands.get_subscription_count() >= 1,
                              timeout=GUARD_S)
        labels = [stamp_label(0, 7 * MS), None, 'not a label', stamp_label(0, 3 * MS)]
        for label in labels:
            commands.publish(command(label))
        assert ros.spin_until(
            lambda: rec.records['/effort_controller/commands'].count == len(labels), GUARD_S)
        assert rec.answered == {'/effort_controller/commands': 7 * MS}  # the newest answered
        assert ros.spin_until(lambda: ('/effort_controller/commands', 7 * MS) in probe.acks,
                              timeout=GUARD_S)
    finally:
        writer.close()
    got = [s for topic, s in probe.acks if topic == '/effort_controller/commands']
    assert set(got) == {-1, 7 * MS} and got == sorted(got)
    # each answers acknowledgement is followed by the state's, in the same batch
    pairs = zip(probe.acks, probe.acks[1:])
    assert all(b[0] == '/joint_states' for a, b in pairs if a[0] != '/joint_states')


class LateRecorder:
    """A recorder of states and commands that has not matched the controller's writer yet.

    It reads the states and acknowledges, on its steady timer as the recorder does, the newest
    state it has and ``answered`` (-1 ns: it has written no answer).
    """

    NAME = 'late_recorder'

    def __init__(self, ros) -> None:
        self.node = ros.node(self.NAME)
        self.states: list[int] = []
        self.answered = -1
        self.node.create_subscription(
            JointState, '/joint_states', lambda m: self.states.append(stamp_ns(m.header.stamp)),
            RECORD_QOS)
        self.acks = self.node.create_publisher(Header, f'/{self.NAME}/acknowledged', ACK_QOS)
        self.node.create_timer(0.05, self.acknowledge)

    def acknowledge(self) -> None:
        for topic, stamp in (('/effort_controller/commands', self.answered),
                             ('/joint_states', max(self.states, default=0))):
            msg = Header(frame_id=topic)
            msg.stamp.sec, msg.stamp.nanosec = divmod(stamp, NS_PER_S)
            self.acks.publish(msg)


def test_a_lockstep_plant_steps_on_no_answer_its_recorder_has_not_written(ros):
    """A recorder that has no answer yet holds the first step; later the window holds.

    The recorder can discover the controller after the plant: answers sent before its reader
    matched never reach it. The plant holds its first step, sending the state again on each
    acknowledgement with no answer, until the recorder has one; later, its window applies to
    the answers as to the states.
    """
    rec = LateRecorder(ros)
    plant = ros.add(PlantNode, parameter_overrides=[
        Parameter('recorders', value=f'/{LateRecorder.NAME}')])
    ros.add(ControllerNode)
    assert ros.spin_until(lambda: (plant.lockstep.counts['resent_states'] >= 5
                                   and len(rec.states) >= 6) or plant.core.k > 0,
                          timeout=GUARD_S)
    assert plant.core.k == 0 and plant.lockstep.held is not None, 'stepped, answer unrecorded'
    assert plant.lockstep.counts['late_commands'] >= 4  # the copies' answers
    assert set(rec.states) == {0} and len(rec.states) >= 6
    rec.answered = 0  # its first answer (to state 0) is written
    assert ros.spin_until(lambda: plant.core.k > RECORD_WINDOW or (
        plant.lockstep.held is not None and plant.core.k == RECORD_WINDOW), timeout=GUARD_S)
    assert plant.core.k == RECORD_WINDOW, 'ran more than the window past the newest answer'
    rec.answered = RECORD_WINDOW * plant.core.dt_ns
    assert ros.spin_until(lambda: plant.core.k >= RECORD_WINDOW + 10, timeout=GUARD_S)
