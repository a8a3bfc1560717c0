"""The recorder as users start it (a process), on a lockstep closed loop run in this process.

The bag is read back with ``rosbags`` and with the independent ``mcap`` + ``mcap_ros2`` readers
and compared with what a probe subscriber received from the same live run, byte for byte.
"""

from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import sys

import numpy as np
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
import yaml

from rcl_interfaces.msg import ParameterEvent
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from planar_arm_sim.nodes.controller_node import ControllerNode
from planar_arm_sim.nodes.plant_node import PlantNode
from planar_arm_sim.nodes.ros_common import RECORD_QOS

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
        # the plant and controller, whose transient-local history it then catches up on.
        return self.node.count_subscribers('/parameter_events') >= 2 and all(
            self.node.count_subscribers(t) >= 1 for t in DATA_TOPICS)


def record_closed_loop(ros, procs, bag: Path, steps: int, sig: int):
    """Start the recorder process, then plant + controller; stop the plant after ``steps``."""
    rec = procs.start('recorder', '-o', str(bag))
    rec.wait_printed('recorder: recording')
    probe = RawProbe(ros)
    # The probe's and the recorder's subscriptions: both seen on the graph.
    assert ros.spin_until(probe.matched, timeout=30), 'recorder not on the graph'
    plant = ros.add(PlantNode)
    ctrl = ros.add(ControllerNode)
    assert ros.spin_until(lambda: plant.core.k >= steps // 2, timeout=120)
    # A parameter change mid-run, so /parameter_events carries something recorded live.
    assert ctrl.set_parameters([Parameter('velocity_bound', value=1.5)])[0].successful
    assert ros.spin_until(lambda: plant.core.k >= steps, timeout=120)
    hashes = {t: {str(i.topic_type_hash) for i in probe.node.get_publishers_info_by_topic(t)}
              for t in TYPES}
    ros.executor.remove_node(plant)  # the loop stops: no state after the last answered
    ros.spin_until(lambda: ctrl.stats['states'] == plant.core.k + 1, timeout=10)
    ros.spin_for(1.0)  # the recorder writes what it has queued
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

    # The directory rosbag2 expects: metadata version 9, MCAP, QoS profiles, type hashes.
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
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
        assert (qos['reliability'], qos['durability']) == ('reliable', 'transient_local')
    assert meta['message_count'] == sum(t['message_count'] for t in topics.values())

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
    assert (meta['storage_identifier'], meta['message_count']) == ('sqlite3', 0)
    with AnyReader([bag]) as reader:
        assert sorted(c.topic for c in reader.connections) == ['/clock', '/joint_states']
        assert all(c.msgcount == 0 for c in reader.connections)
