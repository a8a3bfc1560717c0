"""A lockstep loop that cannot stall: whatever is lost, the state out goes again until answered.

Three ways a state or its answer gets lost, each with the installed executables as processes:
the controller killed (SIGKILL: it stays on the graph until its lease runs out) and a new one
started; garbage published on the states topic, displacing real states from the controller's
keep-last-1 queue; a second pair in the same domain that then leaves. Each time the run goes on
and equals ``planar_arm simulate`` step for step, with no step taken without an answer.
Everything waited for is counted in states; the wall-clock guards only end a hung test.
"""

from __future__ import annotations

import re
from typing import Iterator

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from sensor_msgs.msg import JointState

from planar_arm_sim.arm.model import link_to_joint
from planar_arm_sim.core.presets import preset_path
from planar_arm_sim.core.names import stamp_ns
from planar_arm_sim.ros.qos import RECORD_QOS
from planar_arm_sim.tools.localhost import claim_domain_id
from test.conftest import RosHarness
from test.samples import (
    assert_equals_offline, DistinctCount, is_state_of, offline, state_error, state_values)

DT = 0.004
PROBE = 'stall_probe'
GUARD_S = 600.0  # a deadlock guard, never a figure: the loop is counted in states


def plant_args(*extra: str) -> list[str]:
    return ['--params-file', str(preset_path('fig4')), '-p', f'dt:={DT}',
            '-p', f'wait_for_readers:=/{PROBE}', *extra]


def controller_args(*extra: str) -> list[str]:
    return ['--params-file', str(preset_path('fig4')), *extra]


class Probe:
    """The plant's own states (by name: joint1, joint2) and the plants' last diagnostics."""

    def __init__(self, ros, topic: str = '/joint_states') -> None:
        self.node = ros.node(PROBE)
        self.states: list[JointState] = []
        self.garbage = 0
        self.count = DistinctCount(self.states)
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.node.create_subscription(JointState, topic, self._on_state, RECORD_QOS)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.on_state = None  # called with each state of the plant's

    def _on_state(self, msg: JointState) -> None:
        if list(msg.name) != ['joint1', 'joint2']:
            self.garbage += 1
            return
        self.states.append(msg)
        if self.on_state is not None:
            self.on_state(msg)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.diagnostics[s.name] = {kv.key: kv.value for kv in s.values}


def unanswered(result) -> str:
    """Return the steps without an answer from the plant's exit summary ('(<n> without ...')."""
    line = next(x for x in result.text.splitlines() if 'plant: stopped at' in x)
    return line.split('(')[1].split(' without')[0]


@pytest.fixture
def own_domain(procs, monkeypatch) -> Iterator[RosHarness]:
    """Give the test a ROS domain of its own, for the probe and the processes.

    A killed node stays on the graph until its lease runs out (20 s): in the session's domain
    it would still be a reader and a publisher for the tests that come next.
    """
    domain, lock = claim_domain_id()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    procs.env['ROS_DOMAIN_ID'] = str(domain)
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()
        lock.close()


@pytest.mark.ros
def test_a_controller_killed_and_replaced_mid_run_resumes_the_loop_exactly(own_domain, procs):
    ros = own_domain
    probe = Probe(ros)
    plant = procs.start('plant', ros_args=plant_args())
    first = procs.start('controller', ros_args=controller_args())
    assert ros.spin_until(lambda: procs.running() and probe.count() > 150, timeout=GUARD_S)
    first.kill()  # no handler runs: the dead controller stays on the graph (its lease)
    at_kill = probe.count()
    procs.start('controller', ros_args=controller_args())
    steps = at_kill + 300
    assert ros.spin_until(lambda: plant.running() and probe.count() > steps, timeout=GUARD_S)
    results = procs.stop_all([p for p in procs.started if p is not first])
    assert_equals_offline(probe.states, offline('fig4', steps, DT), steps, DT, 'replaced')
    plant_result = next(r for r in results if 'plant: stopped at' in r.text)
    assert unanswered(plant_result) == '0', plant_result.text[-2000:]


def test_garbage_on_the_states_topic_costs_periods_never_the_loop(ros, procs):
    probe = Probe(ros)
    garbage = probe.node.create_publisher(JointState, '/joint_states', RECORD_QOS)
    bogus = JointState(name=['bogus'], position=[0.0], velocity=[0.0])
    sent = []

    def chase(msg: JointState) -> None:
        # right behind every 10th state from t = 0.2 s, 25 times, once the controller reads
        # the garbage too (this probe's reader and the controller's): it may take the state's
        # place in the controller's keep-last-1 queue before the controller takes it
        k = round(stamp_ns(msg) / (DT * 1e9))
        if (k >= 50 and k % 10 == 0 and len(sent) < 25 and (not sent or k > sent[-1])
                and garbage.get_subscription_count() >= 2):
            sent.append(k)
            garbage.publish(bogus)
    probe.on_state = chase
    procs.start('plant', ros_args=plant_args())
    procs.start('controller', ros_args=controller_args())
    assert ros.spin_until(lambda: procs.running() and len(sent) == 25, timeout=GUARD_S)
    steps = max(500, sent[-1] + 50)
    assert ros.spin_until(lambda: procs.running() and probe.count() > steps, timeout=GUARD_S)
    results = procs.stop_all()
    assert_equals_offline(probe.states, offline('fig4', steps, DT), steps, DT, 'garbage')
    plant_result = next(r for r in results if 'plant: stopped at' in r.text)
    assert unanswered(plant_result) == '0', plant_result.text[-2000:]
    controller = next(r for r in results if 'joint state ignored' in r.text)
    assert "missing joint(s) ['joint1', 'joint2']; unknown names ['bogus']" in controller.text


def split_by_plant(states, mine, theirs, steps: int) -> tuple[list, list]:
    """Split the samples into the first plant's (``mine``) and the second's (``theirs``).

    At each stamp the first plant's state is the one nearest ``mine`` (it equals it: the same
    arithmetic), with its copies; every other state there must be ``theirs``. Once both arms
    have settled at q_d the two runs agree to 1e-9, so nearness, not a tolerance, tells them
    apart.
    """
    by_step: dict[int, list] = {}
    for m in states:
        by_step.setdefault(round(stamp_ns(m) / (DT * 1e9)), []).append(m)
    first, second = [], []
    for k in sorted(by_step):
        assert k <= steps, f'a state at t = {k * DT:.3f} s, past the run'
        msgs = by_step[k]
        nearest = min(msgs, key=lambda m: state_error(mine, k, m))
        for m in msgs:
            if state_values(m) == state_values(nearest) and is_state_of(mine, k, m):
                first.append(m)
            else:
                assert is_state_of(theirs, k, m), \
                    f'a state at t = {k * DT:.3f} s from neither offline run'
                second.append(m)
    return first, second


def test_the_pair_left_after_a_second_pair_goes_runs_on_exactly(ros, procs):
    """Two pairs on the same topics (a second started by mistake), then the second one goes.

    While both run, each plant applies only answers to its own states (the same law answers
    the same state with the same bits, whichever controller computed it); once the second pair
    has gone, the first goes on. Each sample is the first plant's or the second's, by its
    values against both offline runs; the first plant's are all there and exact.
    """
    probe = Probe(ros)
    q0_b = [0.5, -0.25]
    procs.start('plant', ros_args=plant_args())
    procs.start('controller', ros_args=controller_args())
    other = [procs.start('plant', ros_args=plant_args(
                 '-r', '__node:=planar_arm_plant_b', '-p', f'initial_positions:={q0_b}')),
             procs.start('controller', ros_args=controller_args(
                 '-r', '__node:=planar_arm_controller_b'))]
    # both plants stepping, each past 0.2 s of sim time (by its own diagnostics)
    assert ros.spin_until(lambda: procs.running() and all(
        float(probe.diagnostics.get(f'{name}: simulation', {}).get('sim_time', -1)) > 0.2
        for name in ('planar_arm_plant', 'planar_arm_plant_b')), timeout=GUARD_S), \
        probe.diagnostics
    gone = procs.stop_all(other)
    for result in gone:
        result.assert_clean()
    # 300 steps past the second plant's last state (its exit summary: states of it may still
    # be on their way to the probe), so only the first plant's states can count up to there
    last_b = int(re.search(r'plant: stopped at .* after (\d+) steps', gone[0].text)[1])
    steps = max(last_b, probe.count()) + 300
    assert ros.spin_until(lambda: procs.running() and probe.count() > steps, timeout=GUARD_S)
    results = procs.stop_all()
    for result in results:
        result.assert_clean()
    assert any('duplicate' in r.text for r in results)  # reported while the second was there
    mine, theirs = offline('fig4', steps, DT), offline('fig4', steps, DT, q0_b)
    first, second = split_by_plant(probe.states, mine, theirs, steps)
    assert second, 'the second plant never ran'
    assert_equals_offline(first, mine, steps, DT, 'the first pair')
    plant_result = next(r for r in results if 'plant: stopped at' in r.text)
    assert unanswered(plant_result) == '0', plant_result.text[-2000:]


def joint_state(traj, k: int) -> JointState:
    msg = JointState(name=['joint1', 'joint2'], position=list(link_to_joint(traj.q[k])),
                     velocity=list(link_to_joint(traj.dq[k])),
                     effort=[0.0, 0.0] if k == 0 else list(traj.u[k - 1]))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * round(DT * 1e9), 10**9)
    return msg


def test_two_settled_plants_states_are_told_apart_by_nearness():
    """Past ~10 s both Fig. 4 runs sit at q_d to 1e-9: a tolerance cannot tell them apart."""
    steps = round(12.0 / DT)
    mine, theirs = offline('fig4', steps, DT), offline('fig4', steps, DT, [0.5, -0.25])
    late = [k for k in range(steps + 1) if is_state_of(mine, k, joint_state(theirs, k))]
    assert late and min(late) * DT > 5.0  # the coincidence the split must not rely on
    states = []
    for k in range(steps + 1):  # both plants, the second first at every other stamp
        pair = [joint_state(mine, k), joint_state(theirs, k)]
        states += pair[::-1] if k % 2 else pair
    states.append(joint_state(mine, steps))  # a copy (a resent state)
    first, second = split_by_plant(states, mine, theirs, steps)
    assert [state_values(m) for m in first] == [
        state_values(joint_state(mine, k)) for k in [*range(steps + 1), steps]]
    assert [state_values(m) for m in second] == [state_values(joint_state(theirs, k))
                                                 for k in range(steps + 1)]
    assert_equals_offline(first, mine, steps, DT, 'the first plant')
