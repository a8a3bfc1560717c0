"""A record that cannot lose a state: a recorder the plant waits for, stopped, loses nothing.

The recorder process the plant is told about is stopped with SIGSTOP (a core so loaded it gets
no time at all) and continued. Told about it (``recorders``), the lockstep plant runs at most a
window ahead and waits: the bag holds every state and every answer, counted as distinct stamps
against the plant's last step. Not told about it, the plant runs on; what the recorder cannot
get any more is reported by the recorder and by ``planar_arm analyze``, never passed over.
Everything is waited for in steps and events; wall-clock guards only end a hung test.

The recorder the plant is not told about runs in this process instead, and stops taking states
by leaving the executor: a process frozen while a writer overruns its shared-memory port may
never receive again once continued (Fast DDS; with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
rmw_fastrtps always adds that transport): an upstream limit (docs/recording.md), not what is
tested here.
"""

from __future__ import annotations

import json
from pathlib import Path
import re
import signal
import subprocess
import sys


from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from planar_arm_sim.core.names import (
    NS_PER_S, RECORD_WINDOW, RECORDER_NODE, stamp_from_label)
from planar_arm_sim.ros.qos import ACK_QOS, RECORD_QOS

VENV_BIN = Path(sys.executable).parent
DT = 0.004
DT_NS = int(DT * NS_PER_S)
GUARD_S = 600.0


class PlantStatus:
    """The plant's /diagnostics: its sim time and status message, as they come."""

    def __init__(self, ros) -> None:
        self.seen: list[tuple[float, str]] = []
        self.written = -1.0  # the newest state the recorder says it has written, s
        node = ros.node('loss_probe')
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on, 100)
        self.pause = node.create_client(Trigger, '/planar_arm_plant/pause')
        self.unpause = node.create_client(Trigger, '/planar_arm_plant/unpause')
        node.create_subscription(Header, f'/{RECORDER_NODE}/acknowledged', self._on_ack,
                                 ACK_QOS)

    def _on_ack(self, msg: Header) -> None:
        if msg.frame_id == '/joint_states':
            self.written = max(self.written, msg.stamp.sec + msg.stamp.nanosec * 1e-9)

    def _on(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name == 'planar_arm_plant: simulation':
                values = {kv.key: kv.value for kv in s.values}
                self.seen.append((float(values['sim_time']), s.message))

    def sim_time(self) -> float:
        return self.seen[-1][0] if self.seen else -1.0


def bag_counts(bag: Path) -> tuple[list[int], set[int]]:
    """Return the distinct state stamps (in order) and the stamps the commands answer."""
    from rosbags.highlevel import AnyReader
    states, answered = [], set()
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic == '/joint_states':
                stamp = reader.deserialize(raw, conn.msgtype).header.stamp
                states.append(stamp.sec * NS_PER_S + stamp.nanosec)
            elif conn.topic == '/effort_controller/commands':
                msg = reader.deserialize(raw, conn.msgtype)
                answered.add(stamp_from_label(msg.layout.dim[0].label))
    return sorted(set(states)), answered


def plant_steps(result) -> int:
    return int(re.search(r'plant: stopped at .* after (\d+) steps', result.text)[1])


def paused_at(ros, status: PlantStatus) -> float:
    """Pause the plant (``~/pause``); return its sim time: no state past it goes out."""
    rsp = ros.call(status.pause, Trigger.Request(), timeout=GUARD_S)
    assert rsp.success and rsp.message.startswith('paused at t = '), rsp.message
    return float(rsp.message.split('t = ')[1].split()[0])


def run_with_stopped_recorder(ros, procs, bag: Path, plant_args: list[str], steps_stopped: int):
    """Run the loop with the recorder stopped (SIGSTOP) for a while; stop all three.

    Stopped at 0.4 s of sim time for ``steps_stopped`` steps (or until the plant waits for
    it), then continued (SIGCONT) for 250 steps more. The plant is paused around the SIGSTOP
    and before the end, so where the recorder stopped and what it has to take are known
    exactly: counted in the plant's steps and the recorder's acknowledgements, not timed.
    """
    status = PlantStatus(ros)
    rec = procs.start('recorder', '-o', str(bag))
    rec.wait_printed('recorder: recording')
    plant = procs.start('plant', ros_args=['-p', f'dt:={DT}', *plant_args])
    ctrl = procs.start('controller')
    assert ros.spin_until(lambda: procs.running() and status.sim_time() > 0.4, GUARD_S)
    # the recorder has no state past the paused one when it stops
    stopped_at = paused_at(ros, status)
    rec.send_signal(signal.SIGSTOP)
    assert ros.call(status.unpause, Trigger.Request(), timeout=GUARD_S).success
    waiting = f'waiting for /{RECORDER_NODE}'
    assert ros.spin_until(lambda: procs.running() and bool(status.seen) and (
        waiting in status.seen[-1][1]
        or status.sim_time() > stopped_at + steps_stopped * DT), GUARD_S), status.seen[-3:]
    held_at = status.sim_time()
    rec.send_signal(signal.SIGCONT)
    # a stop longer than the DDS lease unmatches the recorder: states sent before the plant
    # matched it again never reach it (volatile). Its acknowledgement of a state past the stop
    # says the plant sends to it again; 250 steps more from there.
    assert ros.spin_until(lambda: procs.running() and status.written > held_at, GUARD_S)
    resumed_at = status.sim_time()
    assert ros.spin_until(lambda: procs.running() and status.sim_time() > resumed_at + 250 * DT,
                          GUARD_S)
    # paused, and stopped once the recorder has written the last state (its
    # acknowledgements): the plant's exit has nothing left to wait for
    last = paused_at(ros, status)
    assert ros.spin_until(lambda: procs.running() and status.written >= last - 1e-7, GUARD_S)
    results = [plant.stop(), ctrl.stop(), rec.stop()]
    for result in results:
        result.assert_clean()
    return results, stopped_at, held_at, status


def test_a_recorder_the_plant_waits_for_loses_nothing_when_stopped(ros, procs, tmp_path):
    bag = tmp_path / 'told'
    (plant, _, rec), _, _, status = run_with_stopped_recorder(
        ros, procs, bag, ['-p', f'recorders:=/{RECORDER_NODE}'], steps_stopped=10**9)
    # the plant waited, at most the window past the newest state the recorder acknowledged
    waiting = [m for _, m in status.seen if f'waiting for /{RECORDER_NODE}: written' in m]
    assert waiting
    for message in waiting:
        written, at = (float(x) for x in re.search(
            r'written up to t = ([\d.]+) s, the plant at t = ([\d.]+) s', message).groups())
        assert 0 < at - written <= (RECORD_WINDOW + 1) * DT + 1e-3, message  # printed to 1 ms
    n = plant_steps(plant)
    states, answered = bag_counts(bag)
    assert states == [k * DT_NS for k in range(n + 1)], 'every state 0 ... N, no gap'
    assert set(range(0, n * DT_NS, DT_NS)) <= answered, 'every answer that stepped the plant'
    assert '0 gaps, 0 states missing' in rec.text, rec.text[-2000:]
    out = subprocess.run([str(VENV_BIN / 'planar_arm'), 'analyze', str(bag), '--json'],
                         capture_output=True, text=True, timeout=120)
    got = json.loads(out.stdout)
    assert got['missing_samples'] == 0 and got['gaps'] == [] and got['samples'] == n + 1


def test_a_recorder_the_plant_was_not_told_about_reports_what_it_lost(ros, procs, tmp_path):
    """A recorder that stops taking states (its executor lets go of it) loses the oldest.

    The recorder node runs in this process; while it is out of the executor, DDS keeps filling
    its reader (keep-last RECORD_QOS.depth) and, past that depth, drops the oldest states. The
    plant, not told about it, never waits. Counted in the plant's steps, not timed.
    """
    from planar_arm_sim.core.bag_writer import BagWriter
    from planar_arm_sim.ros.recorder import DEFAULT_TOPICS, RecorderNode, STORAGES
    bag = tmp_path / 'untold'
    beyond = RECORD_QOS.depth + 1500  # past what the recorder's reader holds
    status = PlantStatus(ros)
    writer = BagWriter(bag, STORAGES['mcap'])
    writer.open()
    rec = ros.add(RecorderNode, writer=writer, topics=list(DEFAULT_TOPICS))
    try:
        # matched before the first state (wait_for_readers), but not part of the loop
        plant = procs.start('plant', ros_args=['-p', f'dt:={DT}', '-p',
                                               f'wait_for_readers:=/{RECORDER_NODE}'])
        ctrl = procs.start('controller')
        assert ros.spin_until(lambda: procs.running() and status.sim_time() > 0.4, GUARD_S)
        stopped_at = paused_at(ros, status)
        assert ros.spin_until(lambda: status.written >= stopped_at - 1e-7, GUARD_S)
        ros.executor.remove_node(rec)  # it takes nothing from here on
        stalled = len(status.seen)  # the start's "waiting for" its peers came before this
        assert ros.call(status.unpause, Trigger.Request(), timeout=GUARD_S).success
        assert ros.spin_until(lambda: procs.running() and (
            status.sim_time() > stopped_at + beyond * DT), GUARD_S), status.seen[-3:]
        held_at = paused_at(ros, status)
        waited = [m for _, m in status.seen[stalled:] if 'waiting for' in m]
        assert not waited, f'the plant waited for a recorder it was not told about: {waited}'
        ros.executor.add_node(rec)
        assert ros.spin_until(lambda: status.written >= held_at - 1e-7, GUARD_S)
        results = [plant.stop(), ctrl.stop()]
        for result in results:
            result.assert_clean()
        summary = rec.records['/joint_states'].states.summary()
    finally:
        ros.executor.remove_node(rec)
        rec.close()
    n = plant_steps(results[0])
    states, _ = bag_counts(bag)
    missing = n + 1 - len(states)
    assert missing > 0, "the stall outlasted the reader's depth: states must be lost"
    assert states[0] == 0, 'the recorder was matched before the first state'
    reported = re.search(r'(\d+) gaps?, (\d+) states missing', summary)
    assert reported and int(reported[2]) == missing, summary
    out = subprocess.run([str(VENV_BIN / 'planar_arm'), 'analyze', str(bag), '--json'],
                         capture_output=True, text=True, timeout=120)
    got = json.loads(out.stdout)
    assert got['gaps'] and got['missing_samples'] == sum(g['missing'] for g in got['gaps'])
    assert got['missing_samples'] == (states[-1] - states[0]) // DT_NS + 1 - len(states)
