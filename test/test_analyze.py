"""``planar_arm analyze``: recorded lockstep runs against ``planar_arm simulate``.

Also a gain change mid-run, bags written by another writer, and bad input.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from planar_arm_sim.tools import analyze
from planar_arm_sim.tools.cli import main
from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.arm.integrate import simulate
from planar_arm_sim.arm.metrics import run_metrics
from planar_arm_sim.arm.model import ArmModel, JOINT_TO_LINK, joint_to_link, LINK_TO_JOINT
from planar_arm_sim.core.names import RECORDER_NODE, seconds_to_stamp
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.ros.recorder import DEFAULT_TOPICS, RecorderNode

VENV_BIN = Path(sys.executable).parent
METRIC_KEYS = ('t_final', 'samples', 'q_final_link_deg', 'q_final_joint_deg',
               'q_desired_link_deg', 'final_error_link_deg', 'dq_final_link_deg_s', 'u_final',
               'dq_max_link_deg_s', 'dq_min_link_deg_s', 'u_max', 'u_min', 'settle_time_s',
               'settle_band_deg')
STORAGE = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
NEW_KP = [-30.0, -2.0, -2.0, -25.0]  # accepted for pd_desired_gravity with the Fig. 4 Kv
TS = get_typestore(Stores.ROS2_JAZZY)


def assert_close(a, b, key: str, tol: float = 1e-6) -> None:
    if a is None or b is None or isinstance(a, (str, bool)):
        assert a == b, key
    else:
        np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                                   rtol=0, atol=tol, err_msg=key)


# --- recorded lockstep runs --------------------------------------------------------------------

# The plant waits for the recorder and never runs more than a window ahead of it.
RECORDED = Parameter('recorders', value=f'/{RECORDER_NODE}')


class InProcessRecording:
    """The recorder node on the test's own executor, writing ``bag`` until :meth:`close`."""

    def __init__(self, ros, bag: Path, storage: str) -> None:
        self.writer = Writer(bag, version=9, storage_plugin=STORAGE[storage])
        self.writer.open()
        self.node = ros.add(RecorderNode, writer=self.writer, topics=DEFAULT_TOPICS)

    def close(self) -> None:
        self.node.finish()
        self.writer.close()


def stop_loop(ros, plant, ctrl, rec: InProcessRecording) -> None:
    """Take the plant off the executor; the controller answers, the recorder takes everything.

    Counted, not timed (``ros.quiesce``): nothing is on its way or waiting to be taken.
    """
    ros.executor.remove_node(plant)
    ros.quiesce([plant, ctrl, rec.node])


@pytest.mark.process
def test_analyze_equals_simulate_for_the_recorded_fig4_run(ros, ros_env, tmp_path):
    bag = tmp_path / 'fig4'
    rec = InProcessRecording(ros, bag, 'mcap')
    plant = ros.add(PlantNode, parameter_overrides=[RECORDED])  # the recorder in the loop
    ctrl = ros.add(ControllerNode)  # defaults: the paper's Fig. 4 case
    assert ros.spin_until(lambda: plant.core.k >= 300, timeout=120)
    stop_loop(ros, plant, ctrl, rec)
    rec.close()
    ros.executor.add_node(plant)
    steps = plant.core.k

    png = tmp_path / 'fig4.png'
    proc = subprocess.run([str(VENV_BIN / 'planar_arm'), 'analyze', str(bag), '--json',
                           '--plot', str(png)], env=ros_env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got['samples'] == steps + 1 and got['t_start'] == 0.0
    assert got['last_command_recorded'] and got['missing_samples'] == 0
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

    duration = f'{got["t_final"]:.9f}'
    proc = subprocess.run([str(VENV_BIN / 'planar_arm'), 'simulate', '--preset', 'fig4',
                           '--duration', duration, '--json'], env=ros_env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    want = json.loads(proc.stdout)
    assert want['samples'] == got['samples']
    for key in METRIC_KEYS + ('dt', 'q0_joint_deg', 'qd_joint_deg'):
        assert_close(got[key], want[key], key)
    # The gains in the analysis come from /parameter_events when the recorder saw them.
    if got['law'] is not None:
        assert (got['law'], got['kp'], got['kv']) == (want['law'], want['kp'], want['kv'])


def test_gain_change_mid_run_is_placed_at_its_sim_time(ros, tmp_path):
    case = load_case('fig4')
    bag = tmp_path / 'switch'
    rec = InProcessRecording(ros, bag, 'sqlite3')
    # A long lockstep timeout: the pause below must not turn into a zero-effort step.
    plant = ros.add(PlantNode, parameter_overrides=[Parameter('lockstep_timeout', value=60.0),
                                                    RECORDED])
    ctrl = ros.add(ControllerNode)
    helper = ros.node('gain_changer')
    client = helper.create_client(SetParameters, '/planar_arm_controller/set_parameters')
    assert ros.spin_until(lambda: plant.core.k >= 150, timeout=120)

    # Pause the loop where the controller has answered state k, so the change falls between
    # state k (old gains) and state k + 1 (new gains) exactly: counted, not timed
    # (``ros.quiesce``), the recorder has state k and its answer before the changes, and both
    # changes before state k + 1.
    ros.executor.remove_node(plant)
    k, t_k_ns = plant.core.k, plant.core.sim_time_ns
    ros.quiesce([plant, ctrl, helper, rec.node])
    request = SetParameters.Request(parameters=[Parameter('kp', value=NEW_KP).to_parameter_msg()])
    assert ros.call(client, request).results[0].successful  # through the parameter service
    # A node on wall-clock time (the plant): placed by the order the recorder received it in.
    assert plant.set_parameters([Parameter('command_timeout', value=0.25)])[0].successful
    ros.quiesce([plant, ctrl, helper, rec.node])
    ros.executor.add_node(plant)
    assert ros.spin_until(lambda: plant.core.k >= k + 150, timeout=120)
    stop_loop(ros, plant, ctrl, rec)
    rec.close()

    run = analyze.read_bag(bag)
    out = analyze.analyze_run(run)
    assert out['storage'] == 'sqlite3'
    t_k = t_k_ns * 1e-9
    changes = {(c['node'], c['name']): c for c in out['parameter_changes']}
    kp = changes[('/planar_arm_controller', 'kp')]
    assert kp['value'] == NEW_KP and kp['time_source'] == 'node_clock'
    assert kp['time_s'] == pytest.approx(t_k, abs=1e-12)
    timeout = changes[('/planar_arm_plant', 'command_timeout')]
    assert timeout['value'] == 0.25 and timeout['time_source'] == 'receive_order'
    assert timeout['time_s'] == pytest.approx(t_k, abs=1e-12)
    assert out['kp'] == NEW_KP

    # The data agree: every command up to the state at time_s is the old law's, every later one
    # the new law's (command of sample j = effort of sample j + 1).
    q_d = joint_to_link(np.array(case.q_desired_joint))
    old = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)), q_d,
                     ArmModel())
    new = ControlLaw(case.law, np.reshape(NEW_KP, (2, 2)), np.reshape(case.kv, (2, 2)), q_d,
                     ArmModel())
    q = run.position @ JOINT_TO_LINK.T
    dq = run.velocity @ JOINT_TO_LINK.T
    u = np.vstack([run.effort[1:], run.last_command[None, :]])
    j = int(np.flatnonzero(np.isclose(run.t, kp['time_s'], rtol=0, atol=1e-12))[0])
    assert j == k
    for i in (0, j - 1, j):
        np.testing.assert_allclose(u[i], old(q[i], dq[i]), rtol=0, atol=1e-12)
    for i in (j + 1, j + 2, len(u) - 1):
        np.testing.assert_allclose(u[i], new(q[i], dq[i]), rtol=0, atol=1e-12)
    assert np.max(np.abs(new(q[j + 1], dq[j + 1]) - old(q[j + 1], dq[j + 1]))) > 1e-3

    # The figure marks both changes in all three panels at t_k.
    fig = analyze.plot_run(run, out, tmp_path / 'switch.png')
    assert (tmp_path / 'switch.png').read_bytes()[:4] == b'\x89PNG'
    for ax in fig.axes:
        marks = [ln for ln in ax.get_lines()
                 if len(set(ln.get_xdata())) == 1 and ln.get_linestyle() == '-.']
        assert len(marks) == 2
        assert all(float(ln.get_xdata()[0]) == pytest.approx(t_k, abs=1e-12) for ln in marks)
    annotations = [t.get_text() for t in fig.axes[0].texts]
    assert 'kp' in annotations and 'command_timeout' in annotations


# --- bags written by another writer (as `ros2 bag record` would) --------------------------------

def _time(seconds: float):
    sec, nsec = seconds_to_stamp(seconds)
    return TS.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec)


def _param_event(node: str, stamp_s: float, name: str, value: list[float], new: bool):
    P = TS.types['rcl_interfaces/msg/Parameter']
    V = TS.types['rcl_interfaces/msg/ParameterValue']
    val = V(type=8, bool_value=False, integer_value=0, double_value=0.0, string_value='',
            byte_array_value=np.array([], dtype=np.uint8),
            bool_array_value=np.array([], dtype=bool),
            integer_array_value=np.array([], dtype=np.int64),
            double_array_value=np.array(value, dtype=float), string_array_value=[])
    params = [P(name=name, value=val)]
    return TS.types['rcl_interfaces/msg/ParameterEvent'](
        stamp=_time(stamp_s), node=node, new_parameters=params if new else [],
        changed_parameters=[] if new else params, deleted_parameters=[])


def write_run_bag(path: Path, storage: str, traj, extra=(), joint_states: bool = True,
                  copies=(), lost=(), qos=()) -> None:
    """Write an offline trajectory as /joint_states, commands, /clock in another writer's bag.

    Sample k in ``copies`` goes out twice, as the lockstep plant re-sends a state; the states
    in ``lost`` are not in the bag (their /clock and command are). ``qos``: the offered QoS
    profiles every topic lists (rosbags Qos).
    """
    JointState = TS.types['sensor_msgs/msg/JointState']
    Header = TS.types['std_msgs/msg/Header']
    Clock = TS.types['rosgraph_msgs/msg/Clock']
    Cmd = TS.types['std_msgs/msg/Float64MultiArray']
    Layout = TS.types['std_msgs/msg/MultiArrayLayout']
    theta = traj.q @ LINK_TO_JOINT.T
    dtheta = traj.dq @ LINK_TO_JOINT.T
    wall0 = 1_700_000_000_000_000_000
    with Writer(path, version=9, storage_plugin=STORAGE[storage]) as w:
        conns = {}
        qos = {'typestore': TS, 'offered_qos_profiles': list(qos)}
        if joint_states:
            conns['js'] = w.add_connection('/joint_states', JointState.__msgtype__, **qos)
        conns['cmd'] = w.add_connection('/effort_controller/commands', Cmd.__msgtype__, **qos)
        conns['clock'] = w.add_connection('/clock', Clock.__msgtype__, **qos)
        conns['pe'] = w.add_connection('/parameter_events',
                                       'rcl_interfaces/msg/ParameterEvent', **qos)
        for k, (bag_offset, msg) in enumerate(extra):
            w.write(conns['pe'], wall0 + bag_offset,
                    TS.serialize_cdr(msg, 'rcl_interfaces/msg/ParameterEvent'))
        for k, t in enumerate(traj.t):
            ns = wall0 + 1_000_000 + k * 2_000_000  # 2 ms of wall time per step
            stamp = _time(t)
            # effort of sample k: the command held over the step that ended at k.
            eff = np.zeros(2) if k == 0 else traj.u[k - 1]
            for copy in range(2 if k in copies else 1):
                w.write(conns['clock'], ns + 3 * copy,
                        TS.serialize_cdr(Clock(clock=stamp), Clock.__msgtype__))
                if joint_states and k not in lost:
                    msg = JointState(header=Header(stamp=stamp, frame_id=''),
                                     name=['joint2', 'joint1'],  # by name, not by position
                                     position=theta[k, ::-1].copy(),
                                     velocity=dtheta[k, ::-1].copy(), effort=eff[::-1].copy())
                    w.write(conns['js'], ns + 3 * copy + 1,
                            TS.serialize_cdr(msg, JointState.__msgtype__))
            cmd = Cmd(layout=Layout(dim=[], data_offset=0), data=np.asarray(traj.u[k]))
            w.write(conns['cmd'], ns + 2, TS.serialize_cdr(cmd, Cmd.__msgtype__))


@pytest.fixture(scope='module')
def fig4_traj():
    case = load_case('fig4')
    plant = ArmModel()
    q_d = joint_to_link(np.array(case.q_desired_joint))
    law = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)), q_d,
                     plant)
    return simulate(plant, law, np.zeros(2), np.zeros(2), 0.5, case.dt), q_d


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_other_writers_bag_gives_the_offline_metrics(fig4_traj, tmp_path, storage, capsys,
                                                     monkeypatch):
    traj, q_d = fig4_traj
    bag = tmp_path / storage
    qd_joint = list(map(float, LINK_TO_JOINT @ q_d))
    # A declaration before the first step, stamped in wall time; a change stamped in sim time.
    events = [(0, _param_event('/planar_arm_controller', 1.7e9, 'q_desired', qd_joint,
                               new=True)),
              (500_000_000, _param_event('/planar_arm_controller', 0.25, 'kv',
                                         [-2.0, -1.0, -1.0, -6.0], new=False))]
    write_run_bag(bag, storage, traj, events)
    monkeypatch.setattr(analyze, 'PROGRESS_MIN_MESSAGES', 100)
    assert main(['analyze', str(bag), '--json']) == 0
    captured = capsys.readouterr()
    got = json.loads(captured.out)
    want = run_metrics(traj.t, traj.q, traj.dq, traj.u, q_d)
    for key in METRIC_KEYS:
        assert_close(got[key], want[key], key, tol=1e-12)
    assert got['qd_source'] == 'parameter_events' and got['storage'] == storage
    assert [(c['name'], c['time_s'], c['time_source']) for c in got['parameter_changes']] == [
        ('kv', 0.25, 'node_clock')]
    progress = [ln for ln in captured.err.splitlines() if ln.startswith('analyze:')]
    assert len(progress) == analyze.PROGRESS_STEPS and progress[-1].startswith('analyze: 100%')


def test_a_re_sent_state_is_one_sample(fig4_traj, tmp_path, capsys):
    """The lockstep plant's copy of a state (same stamp, same values) is not a second sample."""
    traj, q_d = fig4_traj
    bag = tmp_path / 'copies'
    write_run_bag(bag, 'mcap', traj, copies=(0, 37))
    assert main(['analyze', str(bag), '--json', '--qd-deg',
                 ','.join(map(str, np.degrees(LINK_TO_JOINT @ q_d)))]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got['topics']['/joint_states']['messages'] == len(traj.t) + 2
    assert got['samples'] == len(traj.t) and got['resent_samples'] == 2
    assert got['missing_samples'] == 0
    want = run_metrics(traj.t, traj.q, traj.dq, traj.u, q_d)
    for key in METRIC_KEYS:
        assert_close(got[key], want[key], key, tol=1e-12)


def _bag_t(traj, k: int) -> float:
    """Return sample k's time as the bag has it (its header stamp, in s)."""
    sec, nanosec = seconds_to_stamp(traj.t[k])
    return sec + nanosec * 1e-9


def test_gaps_in_the_states_are_listed_and_warned_about(fig4_traj, tmp_path, capsys):
    traj, _ = fig4_traj
    bag = tmp_path / 'gaps'
    # 37 states lost after t = 0.099 s, 1 after 0.2 s (next to a copy: a copy is no gap), 3 at
    # the end but for the last state
    lost = {*range(100, 137), 201, *range(len(traj.t) - 4, len(traj.t) - 1)}
    write_run_bag(bag, 'mcap', traj, copies=(200, 202), lost=lost)
    assert main(['analyze', str(bag), '--json']) == 0
    got = json.loads(capsys.readouterr().out)
    end = len(traj.t) - 1
    assert got['gaps'] == [
        {'after_t': _bag_t(traj, 99), 'before_t': _bag_t(traj, 137), 'missing': 37},
        {'after_t': _bag_t(traj, 200), 'before_t': _bag_t(traj, 202), 'missing': 1},
        {'after_t': _bag_t(traj, end - 4), 'before_t': _bag_t(traj, end), 'missing': 3}]
    assert got['missing_samples'] == 41 and got['resent_samples'] == 2
    assert got['samples'] == len(traj.t) - 41 and got['dt'] == 0.001
    assert main(['analyze', str(bag)]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if 'missing' in ln]
    assert lines == [
        '  warning: 37 states missing from the bag between t = 0.099 s and t = 0.137 s',
        '  warning: 1 state missing from the bag between t = 0.2 s and t = 0.202 s',
        '  warning: 3 states missing from the bag between t = 0.496 s and t = 0.5 s']


def test_many_gaps_are_five_lines_and_a_count(fig4_traj, tmp_path, capsys):
    traj, _ = fig4_traj
    bag = tmp_path / 'many'
    lost = {*range(10, 400, 20), 401, 402}  # 20 gaps of one state, one of two
    write_run_bag(bag, 'sqlite3', traj, lost=lost)
    out = analyze.analyze_run(analyze.read_bag(bag))
    assert [g['missing'] for g in out['gaps']] == [1] * 20 + [2]
    assert [g['after_t'] for g in out['gaps'][:2]] == [_bag_t(traj, 9), _bag_t(traj, 29)]
    assert out['missing_samples'] == 22
    assert main(['analyze', str(bag)]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if 'missing' in ln]
    assert len(lines) == 6 and lines[-1] == '  ... and 16 more (22 states missing in all)'
    assert lines[0] == ('  warning: 1 state missing from the bag between t = 0.009 s and '
                        't = 0.011 s')


# --- bad input ---------------------------------------------------------------------------------

def _error(capsys, path) -> str:
    assert main(['analyze', str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('planar_arm analyze: error: '), err
    assert 'Traceback' not in err[0]
    return err[0]


def test_missing_directory(capsys, tmp_path):
    assert 'no such bag' in _error(capsys, tmp_path / 'nothing')


def test_directory_that_is_not_a_bag(capsys, tmp_path):
    (tmp_path / 'notes.txt').write_text('not a bag')
    assert 'not a rosbag2 bag' in _error(capsys, tmp_path)
    assert 'not a rosbag2 bag' in _error(capsys, tmp_path / 'notes.txt')


def test_bag_without_joint_states(fig4_traj, capsys, tmp_path):
    write_run_bag(tmp_path / 'clock_only', 'mcap', fig4_traj[0], joint_states=False)
    err = _error(capsys, tmp_path / 'clock_only')
    assert 'no /joint_states' in err and '/clock' in err


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_truncated_file(fig4_traj, capsys, tmp_path, storage):
    bag = tmp_path / 'cut'
    write_run_bag(bag, storage, fig4_traj[0])
    data = next(p for p in bag.iterdir() if p.name != 'metadata.yaml')
    os.truncate(data, data.stat().st_size // 2)
    # an MCAP file is checked before it is read (test_damaged_bags.py)
    said = 'cannot read bag' if storage == 'sqlite3' else 'cut off at byte'
    assert said in _error(capsys, bag)


def test_corrupt_metadata(fig4_traj, capsys, tmp_path):
    bag = tmp_path / 'meta'
    write_run_bag(bag, 'mcap', fig4_traj[0])
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed\n')
    assert 'cannot read bag' in _error(capsys, bag)


# --- --compare-offline and the figure's set-point marks --------------------------------------

def _declare(node: str, name: str, value) -> object:
    """Return a ParameterEvent declaring one string or double-array parameter (wall stamp)."""
    P = TS.types['rcl_interfaces/msg/Parameter']
    V = TS.types['rcl_interfaces/msg/ParameterValue']
    is_text = isinstance(value, str)
    val = V(type=4 if is_text else 8, bool_value=False, integer_value=0, double_value=0.0,
            string_value=value if is_text else '',
            byte_array_value=np.array([], dtype=np.uint8),
            bool_array_value=np.array([], dtype=bool),
            integer_array_value=np.array([], dtype=np.int64),
            double_array_value=np.array([] if is_text else value, dtype=float),
            string_array_value=[])
    return TS.types['rcl_interfaces/msg/ParameterEvent'](
        stamp=_time(1.7e9), node=node, new_parameters=[P(name=name, value=val)],
        changed_parameters=[], deleted_parameters=[])


def _fig4_declarations(kp=None) -> list:
    case = load_case('fig4')
    values = {'control_law': case.law, 'kp': list(kp or case.kp), 'kv': list(case.kv),
              'q_desired': list(case.q_desired_joint)}
    return [(k, _declare('/planar_arm_controller', name, value))
            for k, (name, value) in enumerate(values.items())]


def test_compare_offline_reruns_the_bag_parameters(fig4_traj, tmp_path, capsys):
    traj, _ = fig4_traj
    bag = tmp_path / 'run'
    write_run_bag(bag, 'mcap', traj, _fig4_declarations())
    assert main(['analyze', str(bag), '--json', '--compare-offline']) == 0
    got = json.loads(capsys.readouterr().out)['offline']
    assert got['law'] == 'pd_desired_gravity' and got['compared_samples'] == len(traj.t)
    assert got['compared_until_s'] == pytest.approx(traj.t[-1])
    assert got['max_abs_error_link_deg'] < 1e-9  # the bag is that very run
    # the same bag claiming other gains: the offline run differs, and it is seen
    other = tmp_path / 'other'
    write_run_bag(other, 'mcap', traj, _fig4_declarations(kp=[-30.0, -2.0, -2.0, -25.0]))
    assert main(['analyze', str(other), '--json', '--compare-offline']) == 0
    assert json.loads(capsys.readouterr().out)['offline']['max_abs_error_link_deg'] > 0.1


def test_compare_offline_stops_at_the_first_gain_change(fig4_traj, tmp_path, capsys):
    traj, _ = fig4_traj
    bag = tmp_path / 'run'
    change = (10**9, _param_event('/planar_arm_controller', 0.25, 'kv',
                                  [-2.0, -1.0, -1.0, -6.0], new=False))
    write_run_bag(bag, 'sqlite3', traj, _fig4_declarations() + [change])
    assert main(['analyze', str(bag), '--compare-offline']) == 0
    out = capsys.readouterr().out
    assert 'offline run (simulate, the start parameters in the bag): max |q - q_offline| = ' \
        in out
    assert 'over 251 states up to t = 0.250 s' in out


def test_compare_offline_without_the_gains_is_one_line(fig4_traj, tmp_path, capsys):
    traj, _ = fig4_traj
    bag = tmp_path / 'run'
    write_run_bag(bag, 'mcap', traj)
    assert main(['analyze', str(bag), '--compare-offline']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["planar_arm analyze: error: --compare-offline needs the controller's "
                   'control_law, kp, kv in the bag (/parameter_events): start the recorder '
                   'before the controller']


def test_plot_marks_qd_the_settle_band_the_settle_time_and_offline(fig4_traj, tmp_path):
    from matplotlib.patches import Rectangle
    traj, _ = fig4_traj
    bag = tmp_path / 'run'
    write_run_bag(bag, 'mcap', traj, _fig4_declarations())
    run = analyze.read_bag(bag)
    result = analyze.analyze_run(run)
    offline = analyze.offline_run(run, result)
    fig = analyze.plot_run(run, result, tmp_path / 'run.png', offline)
    ax = fig.axes[0]
    q_d, band = result['q_desired_link_deg'], result['settle_band_deg']
    spans = [p for p in ax.patches if isinstance(p, Rectangle)]
    lows = sorted(ax.transData.inverted().transform(
        p.get_transform().transform((0, 0)))[1] for p in spans)
    np.testing.assert_allclose(lows, sorted(v - band for v in q_d), atol=1e-9)
    labels = {line.get_label(): line for line in ax.get_lines()}
    assert f'$q_{{d1}}$ = {q_d[0]:g}°' in labels
    offline_line = labels['offline (simulate)']
    np.testing.assert_allclose(offline_line.get_ydata(), np.degrees(traj.q[:, 0]), atol=1e-9)
    settle = result['settle_time_s']
    if settle is None:
        assert not any(k.startswith('settled at') for k in labels)
    else:
        assert labels[f'settled at {settle:.3f} s'].get_xdata()[0] == settle
    assert (tmp_path / 'run.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
