"""Many arms in one graph.

Namespaced pairs that are independent, duplicates that are detected (and a plant that never
applies an answer to another plant's state), recordings that start at t = 0, and parameter
input that is refused with a reason.

Where the point is about processes, the installed executables run as processes (venv console
scripts, as `ros2 run` starts them); the probe runs in this process.
"""

from __future__ import annotations

import json
from pathlib import Path
import re
import struct
import subprocess
import sys
import time
import warnings

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import (
    DescribeParameters, GetParameters, ListParameters, SetParameters, SetParametersAtomically)
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from planar_arm_sim.ros.controller_node import (
    ControllerNode, GRAPH_CHECK_S as CONTROLLER_GRAPH_CHECK_S)
from planar_arm_sim.arm.integrate import DIVERGENCE_RATE
from planar_arm_sim.core.names import (
    stamp_from_label, stamp_label, stamp_ns, state_from_label, state_id)
from planar_arm_sim.core.plant import StateLedger
from planar_arm_sim.ros.plant_node import GRAPH_CHECK_S, PlantNode
from planar_arm_sim.core.presets import preset_path
from planar_arm_sim.ros.duplicates import UNNAMED_PUBLISHER
from planar_arm_sim.ros.qos import RECORD_QOS
from test import samples
from test.samples import distinct_states

VENV_BIN = Path(sys.executable).parent
DT = 0.004  # the pairs run at 4 ms steps: short runs in sim time, few messages


def case_args(case_name: str, ns: str, *extra: str) -> list[str]:
    return ['--params-file', str(preset_path(case_name)), '-r', f'__ns:={ns}', *extra]


def offline(case_name: str, steps: int, q0=None):
    return samples.offline(case_name, steps, DT, q0)


class Diagnostics:
    """Every /diagnostics status with its receive time."""

    def __init__(self, node) -> None:
        self.seen: list[tuple[float, DiagnosticStatus]] = []
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on, 100)

    def _on(self, msg: DiagnosticArray) -> None:
        self.seen.extend((time.monotonic(), s) for s in msg.status)

    def errors(self, name_prefix: str) -> list[tuple[float, DiagnosticStatus]]:
        return [(t, s) for t, s in self.seen if s.name.startswith(name_prefix)
                and s.level == DiagnosticStatus.ERROR]

    def last(self, name_prefix: str) -> DiagnosticStatus | None:
        found = [s for _, s in self.seen if s.name.startswith(name_prefix)]
        return found[-1] if found else None


def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


# --- the label: stamp and state ------------------------------------------------------------

def test_answer_label_names_the_stamp_and_the_state():
    state = state_id([0.1, -0.2], [0.0, 1.5])
    label = stamp_label(12, 3_000_000, state)
    assert label == f'stamp=12.003000000;state={state}' and len(state) == 64
    assert bytes.fromhex(state) == struct.pack('<4d', 0.1, -0.2, 0.0, 1.5)  # the values' bits
    assert stamp_from_label(label) == 12_003_000_000
    assert stamp_from_label(stamp_label(12, 3_000_000)) == 12_003_000_000
    assert state_from_label(label) == state
    assert state_from_label(stamp_label(12, 3_000_000)) is None
    assert state_from_label('stamp=1.000000000;state=xyz') is None
    assert state_from_label(f'stamp=1.000000000;state={state[:-1]}') is None
    assert state_id([0.1, -0.2], [0.0, 1.5 + 1e-15]) != state  # bit-exact


def test_ledger_tells_own_answers_from_foreign_ones():
    ledger = StateLedger(size=3)
    mine = [state_id([k * 0.1, 0.0], [0.0, 0.0]) for k in range(5)]
    for k, d in enumerate(mine):
        ledger.published(k * 1000, d)
    other = state_id([9.0, 9.0], [0.0, 0.0])
    assert not ledger.foreign(stamp_label(0, 4000, mine[4]))
    assert ledger.foreign(stamp_label(0, 4000, other))  # same stamp, another plant's state
    assert ledger.foreign(stamp_label(0, 2500, mine[2]))  # a stamp this plant never had
    assert ledger.foreign(stamp_label(0, 9000, mine[4]))  # a future stamp
    assert not ledger.foreign(stamp_label(0, 0, other))  # older than the window: late, not
    assert not ledger.foreign(stamp_label(0, 4000))  # stamp-only: says nothing about the state
    assert not ledger.foreign('')  # unlabelled (ros2 topic pub): accepted


# --- namespaces ----------------------------------------------------------------------------

def test_two_namespaced_pairs_run_two_paper_cases_side_by_side(ros, procs):
    """Run fig4 under /arm1, fig6 under /arm2, four processes in one domain.

    Each pair equals its own offline run sample by sample (where that run ends:
    samples.py); neither sees the other.
    """
    steps = {'/arm1': samples.EQUIVALENCE_STEPS, '/arm2': samples.EQUIVALENCE_STEPS}
    cases = {'/arm1': 'fig4', '/arm2': 'fig6'}
    probe = ros.node('ns_probe')
    states: dict[str, list[JointState]] = {ns: [] for ns in cases}
    for ns in cases:
        # each plant waits for this reader (wait_for_readers): every state from t = 0
        probe.create_subscription(JointState, f'{ns}/joint_states', states[ns].append,
                                  RECORD_QOS)
    diags = Diagnostics(probe)
    assert ros.spin_until(lambda: True, timeout=1)
    for ns, name in cases.items():
        clock = [] if ns == '/arm1' else ['-p', 'publish_clock:=false']
        procs.start('plant', ros_args=case_args(name, ns, '-p', f'dt:={DT}', '-p',
                                                'wait_for_readers:=/ns_probe', *clock))
        procs.start('controller', ros_args=case_args(name, ns))
    assert ros.spin_until(lambda: procs.running() and all(
        len(states[ns]) > steps[ns] for ns in cases), timeout=300), {
        ns: len(s) for ns, s in states.items()}
    assert ros.spin_until(lambda: all(diags.last(f'{ns[1:]}/planar_arm_{node}')
                                      for ns in cases for node in ('plant', 'controller')),
                          timeout=120)
    for result in procs.stop_all():
        result.assert_clean()
        assert 'duplicate' not in result.text, result.text[-2000:]
    for ns, name in cases.items():
        samples.assert_equals_offline(states[ns], offline(name, steps[ns]), steps[ns], DT, ns)
        status = diags.last(f'{ns[1:]}/planar_arm_plant')
        assert status.level != DiagnosticStatus.ERROR, status.message
        assert values(status)['foreign_commands'] == '0'
        for node in ('plant', 'controller'):  # the hardware is the arm its namespace names
            assert diags.last(f'{ns[1:]}/planar_arm_{node}').hardware_id == f'planar_arm{ns}'
    assert not diags.errors('arm')


# --- duplicates ----------------------------------------------------------------------------

def test_a_second_plant_is_reported_and_never_driven_by_the_other_plants_state(ros, procs):
    """Two plants on /joint_states and one controller, as processes.

    The second plant starts from other initial positions. ERROR on /diagnostics and in the log
    of all three; each plant drops the answers to the other's states (counted) and runs its own
    closed loop exactly. The controller keeps only the newest state it has (keep-last 1), so
    a state of one plant's may be displaced by the other's: it goes out again a
    lockstep_timeout later. A misconfigured graph must never mix the loops.
    """
    q0_b = [0.5, -0.25]
    steps = 500
    probe = ros.node('dup_probe')
    diags = Diagnostics(probe)
    states: list[JointState] = []
    # both plants wait for this reader: every state either published, from t = 0
    probe.create_subscription(JointState, '/joint_states', states.append, RECORD_QOS)
    plant_args = ['--params-file', str(preset_path('fig4')), '-p', f'dt:={DT}',
                  '-p', 'wait_for_readers:=/dup_probe']
    procs.start('plant', ros_args=plant_args)
    procs.start('plant', ros_args=[*plant_args, '-r', '__node:=planar_arm_plant_b',
                                   '-p', f'initial_positions:={q0_b}'])
    procs.start('controller', ros_args=['--params-file', str(preset_path('fig4'))])
    names = ('planar_arm_plant:', 'planar_arm_plant_b', 'planar_arm_controller')

    def done() -> bool:  # a plant past the last step compared, all three reported by name
        plants = [diags.last(n) for n in names[:2]]
        return procs.running() and all(
            diags.errors(n) and UNNAMED_PUBLISHER not in diags.errors(n)[-1][1].message
            for n in names) and all(d is not None for d in plants) and any(
            float(values(d)['sim_time']) >= steps * DT for d in plants)
    assert ros.spin_until(done, timeout=300), [
        (n, diags.last(n) and (diags.last(n).message, values(diags.last(n)).get('sim_time')))
        for n in names]
    # the probe has the states up to the last one compared, and the first state of each plant
    # (one plant may start later and be far behind: they share one controller); the controller
    # stays: with it gone a waiting plant would take zero-effort steps
    first = {(0.0, 0.0), tuple(q0_b)}
    assert ros.spin_until(lambda: any(stamp_ns(m) == steps * int(DT * 1e9) for m in states)
                          and first <= {tuple(m.position) for m in states if stamp_ns(m) == 0},
                          timeout=120)
    # each plant counts the answers to the other's states it drops (/diagnostics, 1 Hz)
    plant_names = ('planar_arm_plant:', 'planar_arm_plant_b')

    def foreign() -> list[int]:
        return [int(values(diags.last(n))['foreign_commands']) for n in plant_names]
    assert ros.spin_until(lambda: procs.running() and sum(foreign()) > 0, timeout=120)
    dropped = foreign()
    results = procs.stop_all()
    for result in results:
        result.assert_clean()
        assert 'duplicate:' in result.text, result.text[-3000:]
        print([line for line in result.text.splitlines() if 'duplicate:' in line][0])
    assert ('another plant publishes states on /joint_states: /planar_arm_plant_b'
            in results[0].text)
    assert 'another plant publishes the sim clock' in results[1].text
    assert ('several plants publish states on /joint_states: /planar_arm_plant, '
            '/planar_arm_plant_b' in results[2].text)
    for name in ('planar_arm_plant:', 'planar_arm_plant_b', 'planar_arm_controller'):
        print(name, '->', diags.errors(name)[0][1].message)
    # Every state either plant published is its own closed loop's, to the last bit of 1e-9:
    # not one step applied a torque computed from the other plant's state.
    runs = {'a': offline('fig4', steps), 'b': offline('fig4', steps, q0_b)}
    by_plant: dict[str, list[int]] = {'a': [], 'b': []}
    for m in states:
        k = int(round(stamp_ns(m) / (DT * 1e9)))
        if k > steps:
            continue
        owner = [name for name, traj in runs.items() if samples.is_state_of(traj, k, m)]
        assert owner, f'state at step {k} is the closed loop of neither plant: {m}'
        by_plant[owner[0]].append(k)
    for name, ks in by_plant.items():  # each from t = 0, without a gap, as far as it got
        assert ks and set(range(max(ks) + 1)) <= set(ks), f'plant {name} is missing steps'
    assert any(set(range(steps + 1)) <= set(ks) for ks in by_plant.values())
    print('foreign_commands dropped:', dropped)


def test_a_second_controller_is_reported_by_the_plant_and_both_controllers(ros, procs):
    probe = ros.node('dup_ctrl_probe')
    diags = Diagnostics(probe)
    procs.start('plant', ros_args=['-p', f'dt:={DT}'])
    procs.start('controller')
    assert ros.spin_until(lambda: diags.last('planar_arm_plant') is not None
                          and diags.last('planar_arm_controller') is not None
                          and probe.count_publishers('/effort_controller/commands') == 1,
                          timeout=120)
    assert not diags.errors('planar_arm')
    procs.start('controller', ros_args=['-r', '__node:=planar_arm_controller_b',
                                        '-p', 'kp:=[-16.0, -1.0, -1.0, -20.0]'])
    assert ros.spin_until(
        lambda: probe.count_publishers('/effort_controller/commands') == 2, timeout=120)
    seen = time.monotonic()  # both controllers on the graph, as the probe sees it

    names = ('planar_arm_plant', 'planar_arm_controller:', 'planar_arm_controller_b')

    def reported() -> bool:  # by name: the graph may list an endpoint before its name
        return all(diags.errors(n) and UNNAMED_PUBLISHER not in
                   diags.errors(n)[-1][1].message for n in names)
    assert ros.spin_until(reported, timeout=120)
    latency = max(diags.errors(n)[0][0] for n in (
        'planar_arm_plant', 'planar_arm_controller:', 'planar_arm_controller_b')) - seen
    # measured, not asserted (a loaded machine stretches it): the report comes at the first
    # graph check that lists both (test_a_duplicate_is_reported_at_the_first_graph_check)
    print(f'second controller reported by all three nodes {latency:.2f} s after the probe '
          'saw it on the graph')
    results = procs.stop_all()
    for result in results:
        result.assert_clean()
    assert ('several controllers publish commands on /effort_controller/commands: '
            '/planar_arm_controller, /planar_arm_controller_b') in results[0].text
    assert ('another controller publishes commands on /effort_controller/commands: '
            '/planar_arm_controller_b') in results[1].text
    assert ('another controller publishes commands on /effort_controller/commands: '
            '/planar_arm_controller') in results[2].text
    for name in ('planar_arm_plant', 'planar_arm_controller:', 'planar_arm_controller_b'):
        print(name, '->', diags.errors(name)[0][1].message)


def test_a_duplicate_is_reported_at_the_first_graph_check(ros):
    """The README's "within about a second": the check that first lists both reports them.

    The nodes are not spun (their timer would run the check itself): one graph check of the
    plant's and of the controller's (each runs every GRAPH_CHECK_S), called once the graph
    lists both publishers, reports them, in /diagnostics' problems and in the log.
    """
    plant, ctrl = PlantNode(context=ros.context), ControllerNode(context=ros.context)
    ros.nodes += [plant, ctrl]  # destroyed at teardown
    for node in (plant, ctrl):
        assert not node._duplicates.poll() and not node._duplicates.problems
    second = ros.node('planar_arm_plant_b')
    second.create_publisher(JointState, '/joint_states', 10)
    topic = '/joint_states'
    assert ros.spin_until(lambda: {i.node_name for i in plant.get_publishers_info_by_topic(
        topic)} == {'planar_arm_plant', 'planar_arm_plant_b'}, timeout=60)
    for node in (plant, ctrl):
        assert node._duplicates.poll()  # the one check: the set of problems changed
    assert plant._duplicates.problems == [
        'another plant publishes states on /joint_states: /planar_arm_plant_b']
    assert ctrl._duplicates.problems == [
        'several plants publish states on /joint_states: /planar_arm_plant, /planar_arm_plant_b']
    assert GRAPH_CHECK_S == CONTROLLER_GRAPH_CHECK_S == 0.5  # the README's "every 0.5 s"


# --- recordings from t = 0 -----------------------------------------------------------------

def test_recorder_started_first_holds_every_state_from_t0_and_analyze_equals_simulate(
        ros, ros_env, tmp_path, procs):
    """Recorder process, then plant and controller processes started together, in /arm2.

    The bag holds states 0...N with no gap, and `analyze` equals `simulate` for the whole run:
    the plant is told about the recorder (``recorders``), so it starts on the recorder's first
    acknowledgement, whenever discovery gets there. The plant leaves only when its readers
    have acknowledged everything it sent, so the recorder gets every state even if the plant
    is stopped at once.
    """
    bag = tmp_path / 'arm2_run'
    probe = ros.node('rec_probe')
    diags = Diagnostics(probe)
    rec = procs.start('recorder', '-o', str(bag), '--namespace', '/arm2')
    # the recorder is up (its /parameter_events reader is on the graph) before the nodes
    assert ros.spin_until(lambda: procs.running() and probe.count_subscribers(
        '/parameter_events') >= 1, timeout=60)
    plant = procs.start('plant', ros_args=case_args('fig4', '/arm2', '-p', f'dt:={DT}', '-p',
                                                    'recorders:=/planar_arm_recorder'))
    ctrl = procs.start('controller', ros_args=case_args('fig4', '/arm2'))
    sub_states: list[JointState] = []
    probe.create_subscription(JointState, '/arm2/joint_states', sub_states.append, RECORD_QOS)
    answered: set[int] = set()  # the stamps the controller's commands answer
    answers = probe.create_subscription(
        Float64MultiArray, '/arm2/effort_controller/commands',
        lambda m: answered.add(stamp_from_label(m.layout.dim[0].label)), RECORD_QOS)

    def recorder_matched() -> bool:
        # the recorder subscribes a topic when it sees its publisher; the plant reports
        # how many readers it has matched: every one the graph lists, the recorder's too
        status = diags.last('arm2/planar_arm_plant: simulation')
        if status is None:
            return False
        matched = values(status)
        for topic, key in (('/arm2/joint_states', 'state_readers'),
                           ('/clock', 'clock_readers')):
            readers = probe.get_subscriptions_info_by_topic(topic)
            if not any(i.node_name == 'planar_arm_recorder' for i in readers) or int(
                    matched[key]) < len(readers):
                return False
        return True
    assert ros.spin_until(lambda: procs.running() and bool(sub_states) and stamp_ns(
        sub_states[-1]) >= int(2.0e9) and recorder_matched()
        and answers.get_publisher_count() >= 1, timeout=600), (
        diags.last('arm2/planar_arm_plant'), plant.tail())
    stopped = plant.stop()
    stopped.assert_clean()
    assert 'had not taken every sample' not in stopped.text, stopped.text[-2000:]
    # the controller answers the plant's last state (its exit summary's), then leaves: its
    # readers, the recorder's among them, take the answer before it does
    t_last = int(round(float(re.search(r'plant: stopped at t = ([0-9.]+) s',
                                       stopped.text)[1]) * 1e9))
    assert ros.spin_until(lambda: t_last in answered, timeout=600), sorted(answered)[-3:]
    ctrl.stop().assert_clean()
    recorded = rec.stop()
    recorded.assert_clean()
    print(recorded.out)

    proc = subprocess.run([str(VENV_BIN / 'planar_arm'), 'analyze', str(bag), '--json',
                           '--namespace', '/arm2'], env=ros_env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/arm2/joint_states']
        recorded = [reader.deserialize(raw, c.msgtype)
                    for c, _, raw in reader.messages(connections=conns)]
    stamps = [stamp_ns(m) for m in distinct_states(recorded)]  # a re-sent state is one sample
    n = len(stamps)
    print(f'bag: {n} states ({len(recorded) - n} re-sent), first at t = {stamps[0] * 1e-9:.3f} '
          f's, last at {stamps[-1] * 1e-9:.3f} s')
    assert stamps == [k * int(DT * 1e9) for k in range(n)], 'states 0...N, no gap'
    assert got['samples'] == n and got['resent_samples'] == len(recorded) - n
    assert got['t_start'] == 0.0 and got['missing_samples'] == 0
    assert n - 1 >= int(2.0 / DT)
    sim = subprocess.run([str(VENV_BIN / 'planar_arm'), 'simulate', '--preset', 'fig4',
                          '--dt', str(DT), '--duration', f'{got["t_final"]:.9f}', '--json'],
                         env=ros_env, capture_output=True, text=True, timeout=120)
    assert sim.returncode == 0, sim.stderr
    want = json.loads(sim.stdout)
    assert want['samples'] == n
    for key in ('q_final_link_deg', 'dq_final_link_deg_s', 'dq_max_link_deg_s',
                'dq_min_link_deg_s', 'u_max', 'u_min', 'settle_time_s', 'q0_joint_deg',
                'qd_joint_deg'):
        np.testing.assert_allclose(np.asarray(got[key], dtype=float),
                                   np.asarray(want[key], dtype=float), rtol=0, atol=1e-6,
                                   err_msg=key)


def test_a_reader_that_joins_gets_the_current_state_not_a_backlog(ros):
    """What `ros2 topic echo --once /joint_states` prints: the state out, at most a step old.

    The writers are volatile: a reader created after 200 steps gets no history; its first
    sample is the one the plant publishes next (or the one out, if a copy of it goes again).
    """
    plant = ros.add(PlantNode, parameter_overrides=[Parameter('dt', value=DT)])
    ros.add(ControllerNode)
    assert ros.spin_until(lambda: plant.core.k >= 200, timeout=120)
    joined_at = plant.core.sim_time_ns
    late = ros.node('late_reader')
    got: list[tuple[int, int]] = []  # (the sample's stamp, the plant's sim time when it came)
    late.create_subscription(JointState, '/joint_states', lambda m: got.append(
        (stamp_ns(m), plant.core.sim_time_ns)), QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE))
    assert ros.spin_until(lambda: len(got) >= 1, timeout=120)
    stamp, now = got[0]
    assert stamp >= joined_at, 'a sample from before the reader joined'
    assert now - stamp <= int(DT * 1e9), f'{(now - stamp) / (DT * 1e9):g} steps old'


# --- parameters ----------------------------------------------------------------------------

def call(ros, node, srv_type, name: str, request):
    client = node.create_client(srv_type, name)
    return ros.call(client, request)


def set_request(params: list[tuple[str, object]], atomic: bool = False):
    req = (SetParametersAtomically if atomic else SetParameters).Request()
    req.parameters = [Parameter(n, value=v).to_parameter_msg() for n, v in params]
    return req


@pytest.mark.parametrize('node_cls, fqn', [(PlantNode, '/planar_arm_plant'),
                                           (ControllerNode, '/planar_arm_controller')])
def test_undeclared_parameters_are_refused_by_every_path(ros, node_cls, fqn):
    node = ros.add(node_cls)
    client = ros.node('param_client')
    before = sorted(node.list_parameters([], 0).names)
    for name in ('', 'bogus', 'model.m3'):
        res = call(ros, client, SetParameters, f'{fqn}/set_parameters',
                   set_request([(name, 2.0)])).results[0]
        assert not res.successful and f'parameter {name!r} is not declared' in res.reason
        res = call(ros, client, SetParametersAtomically, f'{fqn}/set_parameters_atomically',
                   set_request([(name, 2.0)], atomic=True)).result
        assert not res.successful and f'parameter {name!r} is not declared' in res.reason
        assert not node.set_parameters([Parameter(name, value=2.0)])[0].successful
    assert sorted(node.list_parameters([], 0).names) == before
    if node_cls is ControllerNode:
        for name in ('', 'bogus'):  # the dry run gives the same answer
            res = call(ros, client, SetParametersAtomically, f'{fqn}/validate_gains',
                       set_request([(name, 2.0)], atomic=True)).result
            assert not res.successful and f'parameter {name!r} is not declared' in res.reason
        # and agrees with the change on a declared parameter the validator does not own
        res = call(ros, client, SetParametersAtomically, f'{fqn}/validate_gains',
                   set_request([('use_sim_time', True)], atomic=True)).result
        assert res.successful, res.reason


@pytest.mark.parametrize('node_cls, fqn', [(PlantNode, '/planar_arm_plant'),
                                           (ControllerNode, '/planar_arm_controller')])
def test_a_parameter_dump_loads_back(ros, node_cls, fqn):
    """What `ros2 param dump` then `ros2 param load` do: every result succeeds.

    Get every parameter, set them all (read-only ones included, at their value): every result
    succeeds, nothing changes.
    """
    node = ros.add(node_cls)
    client = ros.node('dump_client')
    names = call(ros, client, ListParameters, f'{fqn}/list_parameters',
                 ListParameters.Request()).result.names
    assert 'dt' in names or 'diagnostics_period' in names
    got = call(ros, client, GetParameters, f'{fqn}/get_parameters',
               GetParameters.Request(names=names)).values
    req = SetParameters.Request(parameters=[ParameterMsg(name=n, value=v)
                                            for n, v in zip(names, got)])
    results = call(ros, client, SetParameters, f'{fqn}/set_parameters', req).results
    failed = [(n, r.reason) for n, r in zip(names, results) if not r.successful]
    assert not failed
    atomic = SetParametersAtomically.Request(parameters=req.parameters)
    assert call(ros, client, SetParametersAtomically, f'{fqn}/set_parameters_atomically',
                atomic).result.successful
    # a read-only parameter changed is still refused
    ro = 'dt' if node_cls is PlantNode else 'diagnostics_period'
    res = node.set_parameters([Parameter(ro, value=0.5)])[0]
    assert not res.successful and f'{ro} is read-only' in res.reason


def test_array_parameters_describe_their_size_and_bounds(ros):
    ros.add(PlantNode)
    ros.add(ControllerNode)
    client = ros.node('describe_client')
    want = {'/planar_arm_plant': {'initial_positions': '[-100, 100] rad',
                                  'initial_velocities': f'<= {DIVERGENCE_RATE:g} rad/s',
                                  'effort_limit': '[0.001, 1e+06] N m'},
            '/planar_arm_controller': {'kp': 'within [-1e+06, 1e+06]',
                                       'kv': 'within [-1e+06, 1e+06]',
                                       'q_desired': '[-100, 100] rad'}}
    for fqn, expected in want.items():
        descs = call(ros, client, DescribeParameters, f'{fqn}/describe_parameters',
                     DescribeParameters.Request(names=list(expected))).descriptors
        for d in descs:
            assert d.additional_constraints.startswith(('2 doubles', '4 doubles')), d
            assert expected[d.name] in d.additional_constraints, d


@pytest.mark.parametrize('node_cls, name, value, reason', [
    (ControllerNode, 'kv', [-1e-300, 0.0, 0.0, -1e-300], 'definiteness tolerance'),
    (ControllerNode, 'q_desired', [1e300, 0.0], 'q_desired must lie within +-100 rad'),
    (ControllerNode, 'q_desired', [1e308, 1e308], 'q_desired must lie within +-100 rad'),
    (PlantNode, 'initial_positions', [1e300, 0.0], 'initial_positions must lie within +-100'),
    (PlantNode, 'effort_limit', [1e-300, 1e-300], 'effort_limit must lie in [0.001, 1e+06]'),
    (PlantNode, 'effort_limit', [1e308, 1.0], 'effort_limit must lie in [0.001, 1e+06]'),
])
def test_degenerate_finite_values_are_refused_without_a_numpy_warning(
        ros, node_cls, name, value, reason):
    node = ros.add(node_cls)
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # a RuntimeWarning fails the test
        res = node.set_parameters([Parameter(name, value=value)])[0]
    assert not res.successful and reason in res.reason, res.reason


@pytest.mark.parametrize('executable', ['plant', 'controller'])
@pytest.mark.parametrize('args, says', [
    (['--params-file', '/nonexistent.yaml'], "Couldn't parse params file"),
    (['--params-file', '{broken}'], "Couldn't parse params file"),
    (['-p', 'dt:='], "Couldn't parse parameter override rule: '-p dt:='"),
])
@pytest.mark.process
def test_start_errors_give_one_line_and_exit_1(ros_env, tmp_path, executable, args, says):
    if args[1] == '{broken}':
        bad = tmp_path / 'broken.yaml'
        bad.write_text('planar_arm_plant:\n  ros__parameters:\n    dt: [0.001\n', 'utf-8')
        args = [args[0], str(bad)]
    proc = subprocess.run([str(VENV_BIN / executable), '--ros-args', *args], env=ros_env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith('[FATAL] cannot start: ') and says in lines[0], lines
    print(lines[0])


def test_logs_show_plain_lists_and_no_numpy_warning(ros, procs):
    client = ros.node('log_client')
    ctrl = procs.start('controller')
    for params in ([('kp', [-16.0, -1.0, -1.0, -20.0])], [('q_desired', [1e308, 1e308])]):
        res = call(ros, client, SetParameters, '/planar_arm_controller/set_parameters',
                   set_request(params)).results[0]
        assert res.successful == (params[0][0] == 'kp'), res.reason
    result = ctrl.stop()
    result.assert_clean()
    text = result.text
    assert 'applied kp=[-16.0, -1.0, -1.0, -20.0]' in text, text[-2000:]
    assert "array('d'" not in text and 'Warning' not in text, text[-2000:]


def test_rosbag2_override_file_requests_what_the_writers_offer():
    """Check config/rosbag2_qos.yaml (for `ros2 bag record --qos-profile-overrides-path`).

    Every topic this package writes, reliable and volatile as the writers offer (a
    transient-local request would not match them), at least as deep as their repair buffer.
    """
    import yaml
    from planar_arm_sim.ros.qos import STATE_QOS
    doc = yaml.safe_load((Path(__file__).resolve().parent.parent / 'config' /
                          'rosbag2_qos.yaml').read_text(encoding='utf-8'))
    assert set(doc) == {'/joint_states', '/effort_controller/commands', '/clock'}
    for topic, qos in doc.items():
        assert (qos['reliability'], qos['durability'], qos['history']) == (
            'reliable', 'volatile', 'keep_last'), topic
        assert qos['depth'] >= STATE_QOS.depth
    assert STATE_QOS.durability == DurabilityPolicy.VOLATILE


@pytest.mark.process
def test_demo_runs_a_pair_in_a_namespace(ros_env, tmp_path):
    bag = tmp_path / 'demo_ns'
    proc = subprocess.run([str(VENV_BIN / 'planar_arm'), 'demo', '--preset', 'fig4',
                           '--duration', '0.5', '--namespace', '/arm3', '--no-clock',
                           '--record', str(bag)], env=ros_env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'namespace /arm3' in proc.stdout
    assert "exit codes: {'recorder': 0, 'plant': 0, 'controller': 0}" in proc.stdout
    out = subprocess.run([str(VENV_BIN / 'planar_arm'), 'analyze', str(bag), '--json',
                          '--namespace', '/arm3'], env=ros_env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got['t_start'] == 0.0 and got['missing_samples'] == 0 and got['samples'] >= 501
    assert '/clock' not in got['topics'] or got['topics']['/clock']['messages'] == 0
