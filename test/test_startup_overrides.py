"""Start-up overrides that reach no parameter and params-file sections that reach no node: WARN.

The pure part (``planar_arm_sim.core.overrides``) without ROS, its section matching against
rcl's own; the nodes' side in-process (a Context started with the arguments a process gets) for
every shipped params file and the launch file's command lines, which must warn of nothing; and
each executable (plant, controller, recorder, arm) as a process, whose WARN lines are counted.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

from planar_arm_sim.core.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE
from planar_arm_sim.core.overrides import (
    NodeOverrides, params_file_sections, process_sections, ros_arguments, section_matches,
    section_warning, unmatched_sections, unused_overrides)
from planar_arm_sim.core.params import MODEL_PARAMETERS
from planar_arm_sim.core.plant import PLANT_PARAMETERS
from planar_arm_sim.core.presets import load_case

REPO = Path(__file__).resolve().parent.parent
PACKAGE_NODES = (PLANT_NODE, CONTROLLER_NODE, RECORDER_NODE)
PLANT_NAMES = [s.name for s in PLANT_PARAMETERS] + ['use_sim_time']
# What a WARN of either kind says, to count them in a process's output.
UNUSED = 'is not a parameter of'
NO_NODE = 'names no node of this process'


# --- the ROS arguments -------------------------------------------------------------------------

def test_params_files_and_param_rules_are_read_from_every_ros_args_block():
    argv = ['plant', '--own', '--params-file', 'not-ros.yaml', '--ros-args', '-p', 'dt:=0.002',
            '--params-file', 'a.yaml', '-r', '__ns:=/x', '-p', 'x:=--params-file',
            '--enable-stdout-logs', '--log-level', 'debug', '--', '--params-file', 'own.yaml',
            '--ros-args', '--param', 'planar_arm_plant:mode:=realtime', '--params-file',
            'b.yaml', '-e', '/enclave']
    files, rules = ros_arguments(argv)
    assert files == ['a.yaml', 'b.yaml']
    assert rules == ['dt:=0.002', 'x:=--params-file', 'planar_arm_plant:mode:=realtime']


def test_sections_are_the_node_keys_rcl_reads():
    doc = {'/**': {'ros__parameters': {'model': {'m1': 2.0}}},
           'arm1': {'planar_arm_plant': {'ros__parameters': {'dt': 0.002}},
                    'planar_arm_controller': {'ros__parameters': {}}},
           '/**/planar_arm_plant': {'ros__parameters': {'mode': 'lockstep'}}}
    assert params_file_sections(doc) == ['/**', 'arm1/planar_arm_plant',
                                         'arm1/planar_arm_controller', '/**/planar_arm_plant']


# (section key, node, whether rcl gives the node that section)
MATCHES = [
    ('/**', '/planar_arm_plant', True), ('/**', '/a/b/n', True),
    ('/*', '/n', True), ('/*', '/a/n', False),
    ('/**/planar_arm_plant', '/planar_arm_plant', True),
    ('/**/planar_arm_plant', '/a/b/planar_arm_plant', True),
    ('/**/planar_arm_plant', '/a/planar_arm_plant2', False),
    ('planar_arm_plant', '/planar_arm_plant', True),
    ('planar_arm_plant', '/arm1/planar_arm_plant', False),
    ('/planar_arm_plant', '/planar_arm_plant', True),
    ('arm1/planar_arm_plant', '/arm1/planar_arm_plant', True),
    ('/arm1/planar_arm_plant', '/arm2/planar_arm_plant', False),
    ('/arm1/*', '/arm1/x', True), ('/arm1/*', '/arm1/a/x', False),
    ('/*/planar_arm_plant', '/arm1/planar_arm_plant', True),
    ('/*/planar_arm_plant', '/planar_arm_plant', False),
    ('/**/*', '/a/b', True),
]


@pytest.mark.parametrize('key, node, matches', MATCHES)
def test_a_section_matches_a_node_as_rclpy_matches_it(key, node, matches):
    assert section_matches(key, node) is matches


@pytest.mark.ros
def test_the_matching_rule_is_rcl_s(tmp_path):
    """Each case of MATCHES handed to rcl: a node gets the section's parameter iff it matches."""
    import rclpy
    from rclpy.node import Node
    from planar_arm_sim.ros.ros_params import received_overrides
    for k, (key, node, matches) in enumerate(MATCHES):
        path = tmp_path / f'{k}.yaml'
        path.write_text(yaml.safe_dump({key: {'ros__parameters': {'probe': k}}}))
        ns, _, name = node.rpartition('/')
        args = ['probe', '--ros-args', '--params-file', str(path), '-r', f'__node:={name}',
                '-r', f'__ns:={ns or "/"}']
        context = rclpy.Context()
        rclpy.init(args=args, context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        try:
            probe = Node('probe', context=context, start_parameter_services=False)
            assert probe.get_fully_qualified_name() == node
            assert ('probe' in received_overrides(probe)) is matches, (key, node)
            probe.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)


# --- the pure checks ---------------------------------------------------------------------------

def test_an_override_no_node_declares_is_named_with_the_nearest_declared_name():
    plant = NodeOverrides('/planar_arm_plant', ['dtt', 'dt', 'use_sim_time'], PLANT_NAMES)
    assert unused_overrides([plant]) == [(0, "start-up parameter 'dtt' is not a parameter of "
                                             "this node (did you mean 'dt'?); ignored")]
    controller = NodeOverrides('/planar_arm_controller', ['kpp'], ['kp', 'kv', 'use_sim_time'])
    assert unused_overrides([controller]) == [
        (0, "start-up parameter 'kpp' is not a parameter of this node (did you mean 'kp'?); "
            'ignored')]


def test_an_override_far_from_every_name_lists_the_declared_ones():
    node = NodeOverrides('/planar_arm_recorder', ['xyzzy'], ['use_sim_time'])
    assert unused_overrides([node]) == [
        (0, "start-up parameter 'xyzzy' is not a parameter of this node (its parameters: "
            'use_sim_time); ignored')]


def test_in_one_process_an_override_is_used_if_one_node_it_reached_declares_it():
    names = {s.name for s in MODEL_PARAMETERS}
    plant = NodeOverrides('/planar_arm_plant', ['dt', 'dtt', 'model.m1'], PLANT_NAMES)
    controller = NodeOverrides('/planar_arm_controller', ['dt', 'dtt', 'model.m1', 'kpp'],
                               ['kp', 'use_sim_time', *names])
    assert unused_overrides([plant, controller]) == [
        (0, "start-up parameter 'dtt' is not a parameter of any node it reached "
            "(/planar_arm_plant, /planar_arm_controller; did you mean 'dt'?); ignored"),
        (1, "start-up parameter 'kpp' is not a parameter of this node (did you mean 'kp'?); "
            'ignored')]
    # a section for the controller alone: dt reached only the controller, which has none
    only = NodeOverrides('/planar_arm_controller', ['dt'], ['kp', 'use_sim_time'])
    assert unused_overrides([NodeOverrides('/planar_arm_plant', [], PLANT_NAMES), only]) == [
        (1, "start-up parameter 'dt' is not a parameter of this node (its parameters: kp, "
            'use_sim_time); ignored')]


def test_a_section_for_the_node_or_its_partners_is_used_any_other_is_named():
    keys = ['/**', '/**/planar_arm_plant', '/**/planar_arm_controller', 'planar_arm_recorder',
            'planar_arm_plant', 'planar_arm_contoller', '/x/planar_arm_plant',
            'robot_state_publisher']
    assert unmatched_sections(keys, ['/planar_arm_plant'], PACKAGE_NODES) == [
        ('planar_arm_contoller', "did you mean 'planar_arm_controller'?"),
        ('/x/planar_arm_plant', "did you mean '/planar_arm_plant'?"),
        ('robot_state_publisher', '')]


def test_a_section_for_the_root_does_not_reach_a_namespaced_node():
    keys = ['planar_arm_plant', 'arm1/planar_arm_controller', '/arm1/planar_arm_plant',
            '/arm2/planar_arm_controller', '/**/planar_arm_controller']
    assert unmatched_sections(keys, ['/arm1/planar_arm_plant'], PACKAGE_NODES) == [
        ('planar_arm_plant', "did you mean '/arm1/planar_arm_plant'?"),
        ('/arm2/planar_arm_controller', "did you mean '/arm1/planar_arm_controller'?")]


def test_the_warnings_name_the_section_where_it_is_and_the_process_s_nodes():
    assert section_warning('planar_arm_contoller', 'params file t.yaml', ['/planar_arm_plant'],
                           "did you mean 'planar_arm_controller'?") == (
        "section 'planar_arm_contoller' of params file t.yaml names no node of this process "
        "(its nodes: /planar_arm_plant; did you mean 'planar_arm_controller'?); ignored")
    assert section_warning('robot_state_publisher', 'params file t.yaml',
                           ['/planar_arm_plant', '/planar_arm_controller'], '') == (
        "section 'robot_state_publisher' of params file t.yaml names no node of this process "
        '(its nodes: /planar_arm_plant, /planar_arm_controller); ignored')


def test_a_node_prefix_of_a_param_rule_is_a_section_too():
    argv = ['arm', '--ros-args', '-r', '__ns:=/arm2', '-p', 'planar_arm_plant:dt:=0.002',
            '-p', 'planar_arm_controller:kp:=[-1.0, 0.0, 0.0, -1.0]', '-p', 'mode:=realtime']
    assert process_sections(argv) == [
        ('planar_arm_plant', '-p planar_arm_plant:dt:=0.002'),
        ('planar_arm_controller', '-p planar_arm_controller:kp:=[-1.0, 0.0, 0.0, -1.0]')]


# --- the nodes' side, in-process: what a process with these arguments logs ---------------------

def startup_warnings(argv: list[str], *factories) -> list[str]:
    """Return the warnings of a process started with ``argv`` making these nodes."""
    import rclpy
    from planar_arm_sim.ros.ros_params import warn_unused_overrides
    context = rclpy.Context()
    rclpy.init(args=argv, context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    nodes = []
    try:
        for factory in factories:
            nodes.append(factory(context=context))
        return warn_unused_overrides(nodes, argv)
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def plant(**kwargs):
    from planar_arm_sim.ros.plant_node import PlantNode
    return PlantNode(**kwargs)


def controller(**kwargs):
    from planar_arm_sim.ros.controller_node import ControllerNode
    return ControllerNode(**kwargs)


# Each process a shipped params file is meant for, by its nodes: `plant`, `controller`, `arm`.
PROCESSES = {'plant': (plant,), 'controller': (controller,), 'arm': (plant, controller)}
PARAMS_FILES = [REPO / 'config' / 'arm.yaml', *sorted((REPO / 'config' / 'paper').glob('*.yaml'))]


def test_every_shipped_params_file_is_listed():
    # not the nodes' params files: ros2 bag's QoS overrides, the ros2_control controllers'
    assert set((REPO / 'config').glob('*.yaml')) - set(PARAMS_FILES) == {
        REPO / 'config' / 'rosbag2_qos.yaml', REPO / 'config' / 'controllers.yaml'}
    assert len(PARAMS_FILES) == 8


@pytest.mark.ros
@pytest.mark.parametrize('path', PARAMS_FILES, ids=lambda p: p.name)
def test_a_shipped_params_file_warns_of_nothing(path):
    for name, factories in PROCESSES.items():
        argv = [name, '--ros-args', '--params-file', str(path)]
        assert startup_warnings(argv, *factories) == [], (name, path.name)
    # the same file with a typo in it warns: the check is live
    argv = ['plant', '--ros-args', '--params-file', str(path), '-p', 'modle.m1:=2.0']
    assert startup_warnings(argv, plant) == [
        "start-up parameter 'modle.m1' is not a parameter of this node (did you mean "
        "'model.m1'?); ignored"]


@pytest.mark.parametrize('arguments', [{}, {'namespace': 'arm1'},
                                       {'namespace': '/arm2', 'mode': 'realtime',
                                        'record': 'bag'}, {'preset': 'fig7'}],
                         ids=['default', 'arm1', 'arm2-record', 'fig7'])
@pytest.mark.ros
def test_the_launch_file_s_nodes_warn_of_nothing(monkeypatch, tmp_path, arguments):
    from test.test_launch import by_executable, command_line, LAUNCH_FILE, run_launch

    class Install:  # command_line needs only the executable's path
        def executable(self, name: str) -> str:
            return name

    _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, **arguments)
    nodes = by_executable(actions)
    for exe, factory in (('plant', plant), ('controller', controller)):
        argv = command_line(Install(), nodes[exe], tmp_path)
        assert '--params-file' in argv
        assert startup_warnings(argv, factory) == [], (exe, argv)


@pytest.mark.ros
def test_a_namespaced_composed_pair_warns_of_a_root_node_prefix():
    """The composed process's documented trap: rcl's node-scoped -p only reaches the root."""
    argv = ['arm', '--ros-args', '-r', '__ns:=/arm2', '-p', 'planar_arm_plant:dt:=0.002']
    assert startup_warnings(argv, plant, controller) == [
        "section 'planar_arm_plant' of -p planar_arm_plant:dt:=0.002 names no node of this "
        'process (its nodes: /arm2/planar_arm_plant, /arm2/planar_arm_controller; did you '
        "mean '/arm2/planar_arm_plant'?); ignored"]


# --- each executable as a process --------------------------------------------------------------

TYPOS = {
    'planar_arm_plant': {'ros__parameters': {'dt': 0.002}},
    'planar_arm_controller': {'ros__parameters': {'kpp': list(load_case('fig4').kp)}},
    'planar_arm_contoller': {'ros__parameters': {'kp': list(load_case('fig4').kp)}},
    '/x/planar_arm_plant': {'ros__parameters': {'dt': 0.004}},
    '/**/planar_arm_recorder': {'ros__parameters': {}},
}


def typos_file(tmp_path: Path) -> str:
    path = tmp_path / 'typos.yaml'
    path.write_text(yaml.safe_dump(TYPOS, sort_keys=False), encoding='utf-8')
    return str(path)


def section_line(key: str, path: str, nodes: str, hint: str) -> str:
    return (f"section '{key}' of params file {path} names no node of this process "
            f'(its nodes: {nodes}; {hint}); ignored')


def warnings_in(text: str) -> list[str]:
    """Return the WARN lines of both kinds in a process's output, without their prefix."""
    return [line.partition(']: ')[2] for line in text.splitlines()
            if line.startswith('[WARN]') and (UNUSED in line or NO_NODE in line)]


def test_typos_at_start_are_warned_by_the_plant_and_the_controller(procs, tmp_path):
    path = typos_file(tmp_path)
    plant_proc = procs.start('plant', ros_args=['-p', 'dtt:=0.002', '--params-file', path])
    ctrl_proc = procs.start('controller', ros_args=['--params-file', path])
    expected = {
        plant_proc: [
            "start-up parameter 'dtt' is not a parameter of this node (did you mean 'dt'?); "
            'ignored',
            section_line('planar_arm_contoller', path, '/planar_arm_plant',
                         "did you mean 'planar_arm_controller'?"),
            section_line('/x/planar_arm_plant', path, '/planar_arm_plant',
                         "did you mean '/planar_arm_plant'?")],
        ctrl_proc: [
            "start-up parameter 'kpp' is not a parameter of this node (did you mean 'kp'?); "
            'ignored',
            section_line('planar_arm_contoller', path, '/planar_arm_controller',
                         "did you mean 'planar_arm_controller'?"),
            section_line('/x/planar_arm_plant', path, '/planar_arm_controller',
                         "did you mean '/planar_arm_plant'?")]}
    for proc, lines in expected.items():
        for line in lines:
            proc.wait_printed(line)
    for proc, lines in expected.items():
        result = proc.stop()
        result.assert_clean()
        assert warnings_in(result.err) == lines, result.err[-3000:]
    assert 'dt 0.002 s' in plant_proc.result.err  # its own section is read


def test_the_composed_process_warns_once_of_a_name_no_node_has(procs, tmp_path):
    path = typos_file(tmp_path)
    proc = procs.start('arm', ros_args=['-p', 'dt:=0.002', '-p', 'dtt:=1.0',
                                        '--params-file', path])
    nodes = '/planar_arm_plant, /planar_arm_controller'
    lines = [
        "start-up parameter 'dtt' is not a parameter of any node it reached "
        f"({nodes}; did you mean 'dt'?); ignored",
        "start-up parameter 'kpp' is not a parameter of this node (did you mean 'kp'?); "
        'ignored',
        section_line('planar_arm_contoller', path, nodes,
                     "did you mean 'planar_arm_controller'?"),
        section_line('/x/planar_arm_plant', path, nodes, "did you mean '/planar_arm_plant'?")]
    for line in lines:
        proc.wait_printed(line)
    result = proc.stop()
    result.assert_clean()
    assert warnings_in(result.err) == lines, result.err[-3000:]


def test_the_recorder_warns_of_a_typo(procs, tmp_path):
    proc = procs.start('recorder', '-o', str(tmp_path / 'bag'),
                       ros_args=['-p', 'use_sim_tme:=true'])
    line = ("start-up parameter 'use_sim_tme' is not a parameter of this node (did you mean "
            "'use_sim_time'?); ignored")
    proc.wait_printed(line)
    result = proc.stop()
    result.assert_clean()
    assert warnings_in(result.err) == [line], result.err[-3000:]
