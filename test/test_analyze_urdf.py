"""``planar_arm analyze`` on bags of an arm that is not the paper's: a URDF arm, or none named.

Real bags of the 3-link arm (the nodes in this process, the recorder on the same executor):
the metrics are the run's own states in joint angles, ``--compare-offline`` equals the bag.
A bag of joints no URDF names gets its metrics only with ``--qd-deg``; what analyze cannot do
is one line naming what is missing.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Writer
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from planar_arm_sim.arm.metrics import frame_metrics
from planar_arm_sim.closed_loop.run import run_urdf_case
from planar_arm_sim.core.names import stamp_ns
from planar_arm_sim.core.params import urdf_arm_from
from planar_arm_sim.core.presets import urdf_path
from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.ros.qos import RECORD_QOS
from planar_arm_sim.tools import analyze
from planar_arm_sim.tools.cli import main
from test.samples import DistinctCount, distinct_states
from test.test_analyze import _time, InProcessRecording, RECORDED, STORAGE, TS

URDF_3 = 'package://planar_arm_sim/urdf/planar_3link.urdf'
JOINTS_3 = ['joint1', 'joint2', 'joint3']
PLANT = {'urdf': URDF_3, 'initial_positions': [0.0, 0.0, 0.0], 'dt': 0.001}
CTRL = {'urdf': URDF_3, 'control_law': 'computed_torque',
        'kp': [-60.0, 0.0, 0.0, 0.0, -40.0, 0.0, 0.0, 0.0, -20.0],
        'kv': [-14.0, 0.0, 0.0, 0.0, -12.0, 0.0, 0.0, 0.0, -8.0],
        'q_desired': [0.5, -0.3, 0.2]}
STEPS = 300
RAD_1E9_DEG = float(np.degrees(1e-9))  # 1e-9 rad, in the deg of analyze's output
METRIC_KEYS = ('t_final', 'samples', 'q_final_joint_deg', 'q_desired_joint_deg',
               'final_error_joint_deg', 'dq_final_joint_deg_s', 'u_final', 'dq_max_joint_deg_s',
               'dq_min_joint_deg_s', 'u_max', 'u_min', 'settle_time_s', 'settle_band_deg')


def overrides(values: dict) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Probe:
    """Every state and command of the live run, beside the recorder."""

    def __init__(self, ros) -> None:
        self.node = ros.node('analyze_probe')
        self.states: list[JointState] = []
        self.commands: list[tuple[int, list[float]]] = []
        self.node.create_subscription(JointState, '/joint_states', self.states.append,
                                      RECORD_QOS)
        self.node.create_subscription(
            Float64MultiArray, '/effort_controller/commands',
            lambda m: self.commands.append((len(self.states), list(m.data))), RECORD_QOS)


def record_3link(ros, bag: Path, ctrl: dict, storage: str = 'mcap') -> Probe:
    """Run the 3-link arm for STEPS lockstep steps, recorded to ``bag``; return the probe."""
    rec = InProcessRecording(ros, bag, storage)
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=overrides(PLANT) + [RECORDED])
    controller = ros.add(ControllerNode, parameter_overrides=overrides(ctrl))
    distinct = DistinctCount(probe.states)
    assert ros.spin_until(lambda: plant.core.k >= STEPS and distinct() > STEPS, timeout=300)
    ros.executor.remove_node(plant)
    ros.quiesce([plant, controller, rec.node, probe.node])
    rec.close()
    ros.executor.add_node(plant)
    # the recorder, on this process's participant, took the nodes' declarations
    declared = analyze._start_values(analyze.read_bag(bag), 'planar_arm_controller')
    assert declared.get('urdf') == URDF_3, "the bag lacks the controller's declarations"
    return probe


def probe_metrics(probe: Probe, q_d: list[float]) -> dict:
    """Return the metrics of the probed run (joint angles), as simulate --urdf has them."""
    states = distinct_states(probe.states)
    t = np.array([stamp_ns(m) * 1e-9 for m in states])
    q = np.array([m.position for m in states])
    dq = np.array([m.velocity for m in states])
    eff = np.array([m.effort for m in states])
    # the command of the last state: the controller's answer to it
    last = [c for k, c in probe.commands if k == len(probe.states)][-1]
    u = np.vstack([eff[1:], np.array(last)[None, :]])
    return frame_metrics(t, q, dq, u, np.array(q_d), 'joint')


def analyze_json(argv: list[str], capsys) -> dict:
    assert main(['analyze', *argv, '--json']) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def one_line_error(argv: list[str], capsys) -> str:
    assert main(['analyze', *argv]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith('planar_arm analyze: error: ')
    return lines[0]


def assert_metrics(got: dict, want: dict, tol: float = 1e-12) -> None:
    for key in METRIC_KEYS:
        a, b = got[key], want[key]
        if a is None or b is None:
            assert a == b, key
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=tol, err_msg=key)


# --- real bags of the 3-link arm ---------------------------------------------------------------

@pytest.mark.parametrize('coordinates', ['', 'link'])
def test_a_3link_bag_is_analysed_in_its_joint_angles(ros, tmp_path, capsys, coordinates):
    bag = tmp_path / 'arm3'
    ctrl = {**CTRL, 'gain_coordinates': coordinates} if coordinates else CTRL
    probe = record_3link(ros, bag, ctrl)
    png = tmp_path / 'arm3.png'
    got = analyze_json([str(bag), '--compare-offline', '--plot', str(png)], capsys)

    assert got['joint_names'] == JOINTS_3 and got['arm'] == 'planar_3link'
    assert got['urdf'] == URDF_3
    assert got['gain_coordinates'] == coordinates
    assert got['qd_source'] == 'parameter_events'
    np.testing.assert_allclose(got['qd_joint_deg'], np.degrees(CTRL['q_desired']), atol=1e-12)
    assert (got['law'], got['kp'], got['kv']) == (CTRL['control_law'], CTRL['kp'], CTRL['kv'])
    assert got['samples'] == STEPS + 1 and got['missing_samples'] == 0
    assert not any(k.endswith('_link_deg') for k in got)  # nothing of the paper's frame
    assert_metrics(got, probe_metrics(probe, CTRL['q_desired']))
    assert np.abs(got['q_final_joint_deg']).max() > 1.0  # the arm moved

    offline = got['offline']
    assert offline['compared_samples'] == STEPS + 1
    assert offline['max_abs_error_joint_deg'] <= RAD_1E9_DEG
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

    # the same offline run, independently: run_urdf_case on the arm in the gain coordinates
    n = 3
    arm = urdf_arm_from({'urdf': URDF_3})
    if coordinates == 'link':
        from planar_arm_sim.arm.urdf_model import link_angles_map
        arm = urdf_arm_from({'urdf': URDF_3}, link_angles_map(n))
    traj, _ = run_urdf_case(CTRL['control_law'], np.reshape(CTRL['kp'], (n, n)),
                            np.reshape(CTRL['kv'], (n, n)), np.zeros(n),
                            arm.from_joint(CTRL['q_desired']), STEPS * PLANT['dt'],
                            PLANT['dt'], arm)
    states = distinct_states(probe.states)
    q = np.array([m.position for m in states])
    theta = traj.q @ arm.coordinates_to_joint.T
    assert np.abs(q - theta[:len(q)]).max() <= 1e-9

    # the human output: every joint, in joint angles
    assert main(['analyze', str(bag), '--compare-offline']) == 0
    out = capsys.readouterr().out
    assert 'arm planar_3link (3 joints: joint1, joint2, joint3) from urdf ' + URDF_3 in out
    assert '(joint)' in out and '(link)' not in out
    assert 'offline run (simulate --urdf, the start parameters in the bag)' in out


def test_qd_deg_overrides_the_bag_and_the_plot_has_every_joint(ros, tmp_path, capsys):
    bag = tmp_path / 'arm3'
    probe = record_3link(ros, bag, CTRL, storage='sqlite3')
    qd_deg = [20.0, -10.0, 5.0]
    got = analyze_json([str(bag), '--qd-deg', ','.join(map(str, qd_deg))], capsys)
    assert got['qd_source'] == '--qd-deg' and got['qd_joint_deg'] == qd_deg
    assert_metrics(got, probe_metrics(probe, np.radians(qd_deg).tolist()))
    assert '--qd-deg must have exactly 3 numbers' in one_line_error(
        [str(bag), '--qd-deg', '1,2'], capsys)

    run = analyze.read_bag(bag)
    result = analyze.analyze_run(run)
    fig = analyze.plot_run(run, result, tmp_path / 'arm3.png', analyze.offline_run(run, result))
    for ax, name in zip(fig.axes, ('q', 'dq', 'u')):
        labels = [ln.get_label() for ln in ax.get_lines()]
        assert all(any(j in label for label in labels) for j in JOINTS_3), (name, labels)
    bands = [p for p in fig.axes[0].patches]
    assert len(bands) == 3  # a settle band per joint


def test_the_urdf_option_names_the_arm_of_a_bag_without_it(ros, tmp_path, capsys):
    """A bag whose parameter events were not recorded: the arm and q_d come from the options."""
    bag = tmp_path / 'arm3'
    probe = record_3link(ros, bag, CTRL)
    stripped = tmp_path / 'states_only'
    copy_topics(bag, stripped, ('/joint_states', '/effort_controller/commands', '/clock'))
    err = one_line_error([str(stripped)], capsys)
    assert "joint_states names 3 joints (joint1, joint2, joint3), not the paper's" in err
    assert '--qd-deg' in err and '--urdf' in err
    qd = ','.join(str(v) for v in np.degrees(CTRL['q_desired']))
    got = analyze_json([str(stripped), '--qd-deg', qd], capsys)
    assert got['arm'] is None and got['urdf'] is None and got['joint_names'] == JOINTS_3
    assert_metrics(got, probe_metrics(probe, CTRL['q_desired']), tol=1e-9)
    err = one_line_error([str(stripped), '--qd-deg', qd, '--compare-offline'], capsys)
    assert 'needs the arm' in err and '--urdf FILE' in err
    urdf = str(urdf_path(URDF_3))
    got = analyze_json([str(stripped), '--urdf', urdf, '--qd-deg', qd], capsys)
    assert got['arm'] == 'planar_3link' and got['urdf'] == urdf
    err = one_line_error([str(stripped), '--urdf', urdf, '--qd-deg', qd, '--compare-offline'],
                         capsys)
    assert "needs the controller's control_law, kp, kv, gain_coordinates" in err


def copy_topics(src: Path, dst: Path, topics: tuple[str, ...]) -> None:
    """Write the messages of ``topics`` from bag ``src`` into a new bag ``dst``."""
    from rosbags.highlevel import AnyReader
    with AnyReader([src], default_typestore=TS) as reader, \
            Writer(dst, version=9, storage_plugin=STORAGE['mcap']) as writer:
        conns = {}
        for c in reader.connections:
            if c.topic in topics:
                conns[c.id] = writer.add_connection(c.topic, c.msgtype, typestore=TS)
        for c, ns, raw in reader.messages([c for c in reader.connections if c.id in conns]):
            writer.write(conns[c.id], ns, raw)


# --- bags written without the nodes --------------------------------------------------------------

def write_states_bag(path: Path, names: list[str], q: np.ndarray, dt: float = 0.001) -> None:
    """Write /joint_states of ``names`` at the positions ``q`` (rows), zero velocity and effort."""
    JS = TS.types['sensor_msgs/msg/JointState']
    Header = TS.types['std_msgs/msg/Header']
    with Writer(path, version=9, storage_plugin=STORAGE['mcap']) as w:
        conn = w.add_connection('/joint_states', JS.__msgtype__, typestore=TS)
        zero = np.zeros(len(names))
        for k, row in enumerate(q):
            msg = JS(header=Header(stamp=_time(k * dt), frame_id=''), name=list(names),
                     position=np.asarray(row, dtype=float), velocity=zero.copy(),
                     effort=zero.copy())
            w.write(conn, 1_700_000_000_000_000_000 + k * 1_000_000,
                    TS.serialize_cdr(msg, JS.__msgtype__))


def test_joints_no_urdf_names_get_metrics_only_with_qd(tmp_path, capsys):
    bag = tmp_path / 'four'
    names = ['shoulder', 'elbow', 'wrist', 'joint1']
    q = np.linspace(0.0, 0.4, 50)[:, None] * np.array([1.0, -1.0, 0.5, 2.0])
    write_states_bag(bag, names, q)
    err = one_line_error([str(bag)], capsys)
    assert err == (f'planar_arm analyze: error: {bag}: /joint_states names 4 joints (shoulder, '
                   "elbow, wrist, joint1), not the paper's joint1, joint2, and nothing names "
                   'their arm (no urdf or robot_description on /parameter_events): pass --qd-deg '
                   'with 4 joint angles (deg) for their metrics in joint angles, and --urdf '
                   'FILE for the arm')
    got = analyze_json([str(bag), '--qd-deg', '20,-20,10,40'], capsys)
    want = frame_metrics(np.arange(50) * 0.001, q, np.zeros_like(q), np.zeros_like(q),
                         np.radians([20.0, -20.0, 10.0, 40.0]), 'joint')
    assert_metrics(got, want)
    assert got['joint_names'] == names and got['qd_source'] == '--qd-deg'
    assert main(['analyze', str(bag), '--qd-deg', '20,-20,10,40']) == 0
    out = capsys.readouterr().out
    assert 'arm unknown (4 joints: shoulder, elbow, wrist, joint1)' in out


def test_a_urdf_whose_joints_are_not_in_the_bag_is_one_line(tmp_path, capsys):
    bag = tmp_path / 'four'
    write_states_bag(bag, ['shoulder', 'elbow', 'wrist'], np.zeros((5, 3)))
    err = one_line_error([str(bag), '--urdf', str(urdf_path(URDF_3)), '--qd-deg', '0,0,0'],
                         capsys)
    assert 'need joint1, joint2 and joint3 with position' in err
    assert err.endswith(f'the joints of planar_3link from --urdf {urdf_path(URDF_3)}; the states '
                        'name shoulder, elbow, wrist')
    err = one_line_error([str(bag), '--urdf', str(tmp_path / 'none.urdf')], capsys)
    assert '--urdf' in err and 'none.urdf' in err


def test_the_paper_joints_with_a_urdf_are_that_arm_in_joint_angles(tmp_path, capsys):
    """joint1, joint2 and --urdf planar_arm.urdf: the URDF's arm, not the paper's frame."""
    bag = tmp_path / 'two'
    q = np.linspace(0.0, 0.3, 20)[:, None] * np.array([1.0, -2.0])
    write_states_bag(bag, ['joint1', 'joint2'], q)
    urdf = str(urdf_path('package://planar_arm_sim/urdf/planar_arm.urdf'))
    got = analyze_json([str(bag), '--urdf', urdf, '--qd-deg', '10,20'], capsys)
    assert got['joint_names'] == ['joint1', 'joint2'] and 'q_final_link_deg' not in got
    want = frame_metrics(np.arange(20) * 0.001, q, np.zeros_like(q), np.zeros_like(q),
                         np.radians([10.0, 20.0]), 'joint')
    assert_metrics(got, want)
    # without --urdf: the paper's arm, as always
    got = analyze_json([str(bag), '--qd-deg', '10,20'], capsys)
    assert 'q_final_link_deg' in got and 'joint_names' not in got
