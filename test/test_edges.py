"""The edges of the command lines: each one line on stderr, exit 2, before anything is made.

Output names (empty, a component longer than the file system's NAME_MAX, a path longer than
PATH_MAX, a parent that is a file) for every option that names an output; ``arm --arms N``
with a remap that gives two nodes one name; the cap on the steps of an offline run (duration /
dt); numbers in ASCII digits only; limit messages that print a value exactly enough that it
visibly breaks the bound. The executables run as installed in the venv; a refusal must come
before the process does anything, so the guards below only catch one that went on running.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from planar_arm_sim.arm import integrate
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.closed_loop.batch import GainBatch, simulate_batch
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.controllers.uncertainty import parse_model_ranges
from planar_arm_sim.errors import RangeError
from planar_arm_sim.ros import composed
from planar_arm_sim.core.names import COMMANDS_TOPIC, JOINT_STATES_TOPIC, stamp_from_label
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.ros.qos import RECORD_QOS
from planar_arm_sim.tools import cli

VENV_BIN = Path(sys.executable).parent
# A deadlock guard, never a bound: an executable that refuses its arguments exits within
# seconds; one that accepted them runs until it is signalled, and is killed here.
GUARD_S = 120.0
NAME_MAX = os.pathconf('/tmp', 'PC_NAME_MAX')
PATH_MAX = os.pathconf('/tmp', 'PC_PATH_MAX')


def refused(argv: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    """Run an executable that must refuse its arguments: exit 2, one line; return that line."""
    try:
        proc = subprocess.run([str(a) for a in argv], cwd=cwd, env=env, capture_output=True,
                              text=True, timeout=GUARD_S)
    except subprocess.TimeoutExpired as err:
        pytest.fail(f'{argv[0]} accepted {argv[1:]} and was still running after '
                    f'{GUARD_S:g} s:\n{err.stdout}\n{err.stderr}')
    assert proc.returncode == 2, f'exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}'
    assert 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def cli_refused(argv: list[str], capsys) -> str:
    code, out, err = run_cli(argv, capsys)
    assert code == 2, f'exit {code}\n{out}\n{err}'
    assert 'Traceback' not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'planar_arm {argv[0]}: error: '), lines[0]
    return lines[0]


def parse_refused(argv: list[str], capsys, parser=None) -> str:
    """Only the parser (nothing runs): argparse's exit 2 and its one error line."""
    with pytest.raises(SystemExit) as exc:
        (parser or cli.build_parser()).parse_args(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if ': error: ' in line]
    assert len(errors) == 1, err
    return errors[0]


# --- output names ------------------------------------------------------------------------------

def bad_names(tmp_path: Path) -> dict[str, tuple[str, str]]:
    """Each kind of bad output name -> (the name, what the refusal must say)."""
    (tmp_path / 'a_file').write_text('mine')
    deep = tmp_path / '/'.join(['d' * 200] * (PATH_MAX // 200 + 1))
    return {
        'empty': ('', 'empty'),
        'long name': (str(tmp_path / ('a' * 300)), f'300 bytes, more than {NAME_MAX}'),
        'long path': (str(deep), f'more than {PATH_MAX - 1}'),
        'under a file': (str(tmp_path / 'a_file' / 'out'), 'not a directory'),
    }


KINDS = ['empty', 'long name', 'long path', 'under a file']


def nothing_made(tmp_path: Path) -> None:
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a_file']
    assert (tmp_path / 'a_file').read_text() == 'mine'


@pytest.mark.process
@pytest.mark.parametrize('kind', KINDS)
def test_recorder_refuses_a_bad_output_name(ros_env, tmp_path, kind):
    name, says = bad_names(tmp_path)[kind]
    line = refused([VENV_BIN / 'recorder', '-o', name], tmp_path, ros_env)
    assert line.startswith('recorder: error: -o') and says in line, line
    nothing_made(tmp_path)


@pytest.mark.process
@pytest.mark.parametrize('kind', KINDS)
def test_arm_refuses_a_bad_record_name(ros_env, tmp_path, kind):
    name, says = bad_names(tmp_path)[kind]
    line = refused([VENV_BIN / 'arm', '--record', name], tmp_path, ros_env)
    assert line.startswith('arm: error: --record') and says in line, line
    nothing_made(tmp_path)


@pytest.mark.process
@pytest.mark.parametrize('kind', ['empty', 'long name'])
def test_demo_refuses_a_bad_record_name(ros_env, tmp_path, kind):
    name, says = bad_names(tmp_path)[kind]
    line = refused([VENV_BIN / 'planar_arm', 'demo', '--duration', '0.2', '--domain-id',
                    ros_env['ROS_DOMAIN_ID'], '--record', name], tmp_path, ros_env)
    assert line.startswith('demo: error: --record') and says in line, line
    nothing_made(tmp_path)


def offline_commands(name: str) -> dict[str, list[str]]:
    return {
        'simulate --csv': ['simulate', '--preset', 'fig4', '--duration', '0.01', '--csv', name],
        'analyze --plot': ['analyze', '/nonexistent/bag', '--plot', name],
        'sweep --out': ['sweep', '--law', 'pd_gravity', '--kp-grid=-30:-2:2', '--duration',
                        '0.01', '--no-plot', '--quiet', '--out', name],
        'reproduce --out': ['reproduce', '--no-figures', '--out', name],
    }


@pytest.mark.parametrize('kind', ['long name', 'under a file'])
def test_the_launch_file_refuses_a_bad_record_name(monkeypatch, tmp_path, kind):
    from planar_arm_sim.errors import LaunchArgumentError
    from test.test_launch import LAUNCH_FILE, REPO, run_launch
    name, says = bad_names(tmp_path)[kind]
    with pytest.raises(LaunchArgumentError, match=f'^record: .*{says}'):
        run_launch(LAUNCH_FILE, monkeypatch, REPO, record=name)
    nothing_made(tmp_path)


@pytest.mark.parametrize('command', list(offline_commands('')))
@pytest.mark.parametrize('kind', KINDS)
def test_offline_commands_refuse_a_bad_output_name(capsys, tmp_path, monkeypatch, command,
                                                   kind):
    monkeypatch.chdir(tmp_path)  # a refused name must not fall back to a default here
    name, says = bad_names(tmp_path)[kind]
    line = cli_refused(offline_commands(name)[command], capsys)
    assert f': error: {command.split()[1]}' in line and says in line, line
    nothing_made(tmp_path)


@pytest.mark.parametrize('option', ['--write', '--logs'])
@pytest.mark.parametrize('kind', KINDS)
def test_bench_refuses_a_bad_output_name_before_it_measures(capsys, tmp_path, monkeypatch,
                                                            option, kind):
    from planar_arm_sim.tools import bench

    def measure(*_args, **_kwargs):
        pytest.fail('the bench ran before it checked where its output goes')
    monkeypatch.setattr(bench, 'run', measure)
    monkeypatch.chdir(tmp_path)
    name, says = bad_names(tmp_path)[kind]
    line = cli_refused(['bench', '--quick', option, name], capsys)
    assert f': error: {option}' in line and says in line, line
    nothing_made(tmp_path)


@pytest.mark.parametrize('command, option', [
    (['sweep', '--law', 'pd_gravity', '--kp-grid=-30:-2:2', '--duration', '0.01', '--no-plot',
      '--quiet'], '--out'),
    (['reproduce', '--no-figures'], '--out'),
])
def test_a_directory_output_that_is_a_file_is_refused(capsys, tmp_path, command, option):
    target = tmp_path / 'taken'
    target.write_text('mine')
    line = cli_refused(command + [option, str(target)], capsys)
    assert f'{option}: {target} exists and is not a directory' in line, line
    assert target.read_text() == 'mine'


@pytest.mark.parametrize('command', [
    ['simulate', '--preset', 'fig4', '--duration', '0.01', '--csv'],
    ['analyze', '/nonexistent/bag', '--plot'],
])
def test_a_file_output_that_is_a_directory_is_refused(capsys, tmp_path, command):
    line = cli_refused(command + [str(tmp_path)], capsys)
    assert f'{command[-1]}: {tmp_path} is a directory' in line, line


# --- arm --arms N and the remaps that give two nodes one name ---------------------------------

@pytest.mark.parametrize('args, says', [
    (['--arms', '2', '--ros-args', '-r', '__ns:=/x'],
     '-r __ns:=/x gives 2 nodes the name /x/planar_arm_plant (--arms 2'),
    (['--arms', '3', '--ros-args', '-r', 'planar_arm_controller:__ns:=/x'],
     '-r planar_arm_controller:__ns:=/x gives 3 nodes the name /x/planar_arm_controller '
     '(--arms 3'),
    (['--ros-args', '-r', '__node:=one'],
     '-r __node:=one gives 2 nodes the name /one (--arms 1'),
])
@pytest.mark.process
def test_arm_refuses_remaps_that_collapse_node_names(ros_env, tmp_path, args, says):
    line = refused([VENV_BIN / 'arm', *args], tmp_path, ros_env)
    assert line.startswith('arm: error: ') and says in line, line
    assert 'node names must be unique' in line


def test_node_scoped_renames_that_keep_names_apart_are_allowed():
    argv = ['arm', '--arms', '2', '--ros-args', '-r', 'planar_arm_plant:__node:=plant2']
    assert composed.name_collision(argv, 2, record=True) == ''
    assert composed.name_collision(['arm', '--ros-args', '-r', '__ns:=/arm2'], 1) == ''


# --- the cap on the steps of an offline run ----------------------------------------------------

def test_simulate_refuses_more_steps_than_the_cap_before_it_allocates(capsys):
    # 3.6e8 steps (36 GB of samples): an unchecked run would die allocating them
    line = cli_refused(['simulate', '--preset', 'fig6', '--json', '--dt=1e-5',
                        '--duration=3600'], capsys)
    assert ('--duration 3600 s / --dt 1e-05 s = 360000000 steps, more than the cap of '
            f'{integrate.MAX_STEPS} steps') in line, line


def test_the_cap_is_exact_at_its_boundary(capsys, monkeypatch):
    monkeypatch.setattr(integrate, 'MAX_STEPS', 1000)
    line = cli_refused(['simulate', '--preset', 'fig4', '--dt=0.001', '--duration=1.001'],
                       capsys)
    assert '= 1001 steps, more than the cap of 1000 steps' in line, line
    code, out, err = run_cli(['simulate', '--preset', 'fig4', '--dt=0.001', '--duration=1',
                              '--json'], capsys)
    assert code == 0, err
    assert '"samples": 1001' in out


@pytest.mark.parametrize('argv', [
    ['reproduce', '--no-figures', '--dt=0.001'],
    ['validate', '--preset', 'fig4', '--dt=0.001', '--model-range=m2=1:1.5'],
])
def test_reproduce_and_validate_refuse_more_steps_than_the_cap(capsys, tmp_path, monkeypatch,
                                                               argv):
    # every step within the plant's range keeps the paper's 20 s under the cap: a lower cap
    monkeypatch.setattr(integrate, 'MAX_STEPS', 1000)
    monkeypatch.chdir(tmp_path)
    line = cli_refused(argv + (['--out', 'r'] if argv[0] == 'reproduce' else []), capsys)
    assert 'steps, more than the cap of 1000 steps' in line and '0.001' in line, line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('argv', [
    ['reproduce', '--no-figures', '--dt=1e-6', '--out', 'r'],
    ['sweep', '--law', 'pd_gravity', '--kp-grid=-30:-2:1', '--dt', '0.2', '--no-plot',
     '--out', 'r'],
])
def test_reproduce_and_sweep_apply_the_plants_dt_range(capsys, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    line = cli_refused(argv, capsys)
    assert "--dt must lie in [1e-05, 0.1] s (the plant node's range); got " in line, line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.process
def test_sweep_refuses_more_steps_than_the_cap(tmp_path):
    out = tmp_path / 'sweep'
    line = refused([VENV_BIN / 'planar_arm', 'sweep', '--law', 'pd_gravity',
                    '--kp-grid=-30:-2:1', '--duration', '3600', '--dt', '1e-5', '--no-plot',
                    '--quiet', '--out', out], tmp_path)
    assert line.startswith('planar_arm sweep: error: --duration 3600 s / --dt 1e-05 s = '
                           '360000000 steps, more than the cap of'), line
    assert not out.exists()


def test_the_integrators_refuse_more_steps_than_the_cap(monkeypatch):
    model = ArmModel()
    law = ControlLaw('pd_gravity', -np.eye(2), -np.eye(2), np.zeros(2), model)
    with pytest.raises(ValueError, match='more than the cap of'):
        integrate.simulate(model, law, np.zeros(2), np.zeros(2), 1.0, 1e-15)
    monkeypatch.setattr(integrate, 'MAX_STEPS', 1000)
    gains = GainBatch.build('pd_gravity', -np.eye(2)[None], -np.eye(2)[None], np.zeros(2),
                            model)
    with pytest.raises(ValueError, match='= 1001 steps, more than the cap of 1000'):
        simulate_batch(model, gains, np.zeros(2), np.zeros(2), 1.001, 0.001)


@pytest.mark.parametrize('duration, says', [
    ('1.001', '= 1001 steps, more than the cap of 1000'), ('nan', 'got nan'),
    ('0', 'got 0.0'), ('-1', 'got -1.0')])
def test_demo_refuses_a_duration_beyond_the_cap_before_it_starts(capsys, monkeypatch, duration,
                                                                 says):
    monkeypatch.setattr(integrate, 'MAX_STEPS', 1000)
    code, out, err = run_cli(['demo', '--preset', 'fig4', '--domain-id', '0', '--duration',
                              duration], capsys)
    assert code == 2 and out == '', out + err
    assert err.strip().startswith('demo: error: --duration') and says in err, err
    assert len(err.strip().splitlines()) == 1


# --- numbers in ASCII digits only --------------------------------------------------------------

@pytest.mark.parametrize('argv, value', [
    (['validate', '--preset', 'fig4', '--qd-deg=\u0669\u0660,-135'], '\u0669\u0660'),
    (['simulate', '--preset', 'fig4', '--qd-deg=\u0663,\u0661'], '\u0663'),
    (['validate', '--law', 'pd_gravity', '--kp=\uff11,0,0,-10', '--kv=-10,5,5,-20'], '\uff11'),
    (['validate', '--law', 'pd_gravity', '--kp=["-\uff12\uff10", 5, 5, -10]',
      '--kv=-10,5,5,-20'], '-\uff12\uff10'),
    (['validate', '--law', 'pd_gravity', '--kp=-2_0,5,5,-10', '--kv=-10,5,5,-20'], '-2_0'),
    (['validate', '--preset', 'fig4', '--model-range=m2=\u0661:1.5'], '\u0661'),
    (['sweep', '--law', 'pd_gravity', '--kp-grid=-\u0663\u0660:-2:3'], '-\u0663\u0660'),
    (['sweep', '--law', 'pd_gravity', '--kp-grid=-30:-2:\u0663'], '\u0663'),
])
def test_numbers_in_other_digits_are_refused(capsys, tmp_path, monkeypatch, argv, value):
    monkeypatch.chdir(tmp_path)
    line = cli_refused(argv, capsys)
    assert repr(value) in line and 'ASCII' in line, line


@pytest.mark.parametrize('argv', [
    ['simulate', '--preset', 'fig4', '--dt=\u0660.\u0660\u0660\u0661'],
    ['simulate', '--preset', 'fig4', '--duration=\uff11'],
    ['validate', '--preset', 'fig4', '--velocity-bound=\u0661'],
    ['validate', '--preset', 'fig4', '--margin=\u0660.\u0661'],
    ['validate', '--preset', 'fig4', '--sim-duration=\u0662'],
    ['reproduce', '--dt=\u0660.\u0660\u0660\u0661'],
    ['sweep', '--law', 'pd_gravity', '--kp-grid=-30:-2:3', '--workers=\uff12'],
    ['sweep', '--law', 'pd_gravity', '--kp-grid=-30:-2:3', '--tol-deg=\u0661'],
    ['demo', '--domain-id=\u0667'],
    ['demo', '--duration=1_0'],
])
def test_option_numbers_in_other_digits_are_refused_by_the_parser(capsys, argv):
    value = argv[-1].split('=', 1)[1]
    line = parse_refused(argv, capsys)
    assert f'argument {argv[-1].split("=")[0]}: invalid' in line and repr(value) in line, line
    assert 'ASCII' in line


def test_arm_count_in_other_digits_is_refused(capsys):
    line = parse_refused(['--arms', '\u0662'], capsys, composed.build_parser())
    assert "argument --arms: must be an integer in [1, 16]; got '\u0662'" in line


def test_the_controllers_model_ranges_take_ascii_digits_only():
    with pytest.raises(RangeError, match="the bounds must be numbers; got '\u0661' .*ASCII"):
        parse_model_ranges('m2=\u0661:1.5')
    assert parse_model_ranges('m2=1:1.5') == {'m2': (1.0, 1.5)}


@pytest.mark.parametrize('label', ['stamp=\u0663.000000000', 'stamp=\u00b2.000000000',
                                   'stamp=1.00000000\u0663', 'stamp=\u00b2.000000000;state='
                                   + '0' * 64])
def test_a_label_in_other_digits_names_no_stamp(label):
    assert stamp_from_label(label) is None


def test_the_plant_takes_a_command_labelled_in_other_digits_as_unlabelled(ros):
    """A label stamp=².000000000 (str.isdigit says yes, int() says no) is no crash."""
    states: list[JointState] = []
    node = ros.node('edges_commander')
    node.create_subscription(JointState, JOINT_STATES_TOPIC, states.append, RECORD_QOS)
    pub = node.create_publisher(Float64MultiArray, COMMANDS_TOPIC, RECORD_QOS)
    ros.add(PlantNode, parameter_overrides=[Parameter('dt', value=0.002),
                                            Parameter('lockstep_timeout', value=60.0)])
    assert ros.spin_until(lambda: len(states) >= 1, timeout=60), 'plant never started'
    for k, label in enumerate(['stamp=\u00b2.000000000', 'stamp=\u0663.000000000']):
        n = len(states)
        layout = MultiArrayLayout(dim=[MultiArrayDimension(label=label, size=2, stride=2)])
        pub.publish(Float64MultiArray(layout=layout, data=[0.5 + k, -0.25]))
        assert ros.spin_until(lambda: len(states) > n, timeout=60), label
        assert list(states[n].effort) == [0.5 + k, -0.25]


# --- limit messages print the value exactly enough ---------------------------------------------

@pytest.mark.parametrize('argv, says', [
    (['validate', '--preset', 'fig4', '--model-range=m2=1:1000001'],
     'm2 must be <= 1e+06; got 1000001'),
    (['validate', '--preset', 'fig4', '--model-range=m2=1:1000000.5'],
     'm2 must be <= 1e+06; got 1000000.5'),
    (['validate', '--preset', 'fig4', '--model-range=m2=1.0000001:1'],
     'LOW must be <= HIGH; got 1.0000001 > 1'),
    (['validate', '--preset', 'fig4', '--model-range=a1=-0.0000001:1'],
     'a1 must be >= 0; got -1e-07'),
])
def test_limit_messages_show_the_value_that_breaks_the_bound(capsys, argv, says):
    assert says in cli_refused(argv, capsys)


def test_the_symmetry_refusal_shows_the_asymmetry_beyond_the_tolerance(capsys):
    code, out, err = run_cli(['validate', '--law', 'pd_gravity',
                              '--kp=-20,5,5.0000000011,-10', '--kv=-10,5,5,-20'], capsys)
    assert code == 1
    assert '|Kp - Kp^T|max = 1.100000091014408e-09 > tolerance 1e-09' in out, out


def test_the_exact_helper_reads_back_as_the_value():
    from planar_arm_sim.errors import exact
    for x in (1e6, 1000001.0, 1000000.5, 0.1, 1e-9, 1.100000091014408e-09, 12.2625, -3.0, 2 ** 0.5,
              5e-324, 1.7976931348623157e308):
        assert float(exact(x)) == x
    assert [exact(x) for x in (1e6, 1000001.0, 0.1, -3.0, float('inf'), float('nan'))] == [
        '1e+06', '1000001', '0.1', '-3', 'inf', 'nan']
