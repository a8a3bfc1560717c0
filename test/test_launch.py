"""launch/arm.launch.py without launch/launch_ros (not on PyPI): compiled, executed, run.

A stand-in for the small part of the launch API the file uses (the signatures of Jazzy's
launch and launch_ros: keyword-only arguments, ``perform(context)``) executes
``generate_launch_description()`` and the opaque function, so every argument, node, executable,
parameter and file it names is checked. The nodes it describes are then started the way
launch_ros starts them (``-r __node:=``, ``-r __ns:=``, a params file keyed by the node's fully
qualified name) from a ``colcon build`` install, and must run the paper's case sample by sample.
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import types
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from planar_arm_sim.core.launch_support import (
    DEMO_SPELLING, LaunchArgumentError, namespace as launch_namespace, node_parameters,
    pair_parameters, params_file_text, rviz_config, RVIZ_FIXED_FRAME, RVIZ_TF_PREFIX, RVIZ_TOPICS,
    SHARED_ARGUMENTS)
from planar_arm_sim.core.presets import NAMES, URDF_PRESETS, urdf_path
from planar_arm_sim.core.names import (
    CONTROLLER_NODE, namespace_arg, PLANT_NODE, RECORDER_NODE, resolve)
from test.samples import assert_equals_offline, DistinctCount, distinct_states, offline

REPO = Path(__file__).resolve().parent.parent
LAUNCH_FILE = REPO / 'launch' / 'arm.launch.py'
PACKAGE = 'planar_arm_sim'


# --- a stand-in for launch / launch_ros ------------------------------------------------------

class Context:
    def __init__(self, arguments: dict[str, str], share: Path) -> None:
        self.launch_configurations = dict(arguments)
        self.share = share
        self.performed: set[str] = set()


class LaunchConfiguration:
    def __init__(self, variable_name, *, default=None) -> None:
        self.name = variable_name

    def perform(self, context: Context) -> str:
        context.performed.add(self.name)
        if self.name not in context.launch_configurations:  # launch: SubstitutionFailure
            raise KeyError(f'launch configuration {self.name!r} does not exist')
        return context.launch_configurations[self.name]


class PathJoinSubstitution:
    def __init__(self, substitutions) -> None:
        self.parts = list(substitutions)

    def perform(self, context: Context) -> str:
        return os.path.join(*(p if isinstance(p, str) else p.perform(context)
                              for p in self.parts))


class FindPackageShare:
    def __init__(self, package) -> None:
        self.package = package

    def perform(self, context: Context) -> str:
        assert self.package == PACKAGE
        return str(context.share)


class DeclareLaunchArgument:
    def __init__(self, name, *, default_value=None, description=None, choices=None,
                 **kwargs) -> None:
        self.name, self.default_value = name, default_value
        self.description, self.choices = description, choices


class OpaqueFunction:
    def __init__(self, *, function, args=None, kwargs=None, **left_over_kwargs) -> None:
        self.function = function


class IfCondition:
    def __init__(self, predicate_expression) -> None:
        self.expression = predicate_expression


class LaunchDescription:
    def __init__(self, initial_entities=None, *, deprecated_reason=None) -> None:
        self.entities = list(initial_entities or [])


# ExecuteProcess/ExecuteLocal/Action keyword arguments (launch, Jazzy)
EXECUTE_KWARGS = {'prefix', 'cwd', 'env', 'additional_env', 'shell', 'sigterm_timeout',
                  'sigkill_timeout', 'emulate_tty', 'output', 'output_format', 'cached_output',
                  'log_cmd', 'on_exit', 'respawn', 'respawn_delay', 'respawn_max_retries',
                  'condition'}


class Node:
    def __init__(self, *, executable, package=None, name=None, namespace=None, exec_name=None,
                 parameters=None, remappings=None, ros_arguments=None, arguments=None,
                 **kwargs) -> None:
        unknown = set(kwargs) - EXECUTE_KWARGS
        assert not unknown, f'Node() got unexpected arguments {unknown}'
        self.executable, self.package, self.name = executable, package, name
        self.namespace, self.parameters = namespace, parameters
        self.arguments = list(arguments or [])
        self.kwargs = kwargs

    def final_namespace(self) -> str:
        ns = self.namespace or ''
        return '/' + ns.strip('/') if ns.strip('/') else ''


def stub_modules() -> dict[str, types.ModuleType]:
    def module(name: str, **attrs) -> types.ModuleType:
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        return m
    return {
        'launch': module('launch', LaunchDescription=LaunchDescription),
        'launch.actions': module('launch.actions', DeclareLaunchArgument=DeclareLaunchArgument,
                                 OpaqueFunction=OpaqueFunction),
        'launch.conditions': module('launch.conditions', IfCondition=IfCondition),
        'launch.substitutions': module('launch.substitutions',
                                       LaunchConfiguration=LaunchConfiguration,
                                       PathJoinSubstitution=PathJoinSubstitution),
        'launch_ros': module('launch_ros'),
        'launch_ros.actions': module('launch_ros.actions', Node=Node),
        'launch_ros.substitutions': module('launch_ros.substitutions',
                                           FindPackageShare=FindPackageShare),
    }


def load(path: Path, monkeypatch) -> types.ModuleType:
    for name, mod in stub_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location('arm_launch', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run_launch(path: Path, monkeypatch, share: Path, **arguments: str):
    """Return (declared arguments, actions, context) as ros2 launch would build them."""
    description = load(path, monkeypatch).generate_launch_description()
    declared = {e.name: e for e in description.entities if isinstance(e, DeclareLaunchArgument)}
    for name, value in arguments.items():
        assert name in declared, f'{name} is not a launch argument'
        choices = declared[name].choices
        assert choices is None or value in choices, f'{name}:={value} not in {choices}'
    values = {n: d.default_value for n, d in declared.items()}
    values.update(arguments)
    context = Context(values, share)
    actions = []
    for entity in description.entities:
        if isinstance(entity, OpaqueFunction):
            actions += entity.function(context)
    return declared, actions, context


def by_executable(actions) -> dict[str, Node]:
    nodes = {a.executable: a for a in actions}
    assert len(nodes) == len(actions), 'two nodes with the same executable'
    return nodes


def condition_is_rviz(node: Node) -> bool:
    cond = node.kwargs.get('condition')
    return (isinstance(cond, IfCondition) and isinstance(cond.expression, LaunchConfiguration)
            and cond.expression.name == 'rviz')


# --- the file itself --------------------------------------------------------------------------

def test_launch_file_compiles_and_uses_only_the_documented_api():
    source = LAUNCH_FILE.read_text(encoding='utf-8')
    tree = ast.parse(source, str(LAUNCH_FILE))
    compile(tree, str(LAUNCH_FILE), 'exec')
    imported = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for a in n.names if n.module.startswith('launch')}
    stubbed = {(m, a) for m, mod in stub_modules().items() for a in vars(mod)
               if not a.startswith('__')}
    assert imported <= stubbed, imported - stubbed
    assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description'
               for n in tree.body)


def test_every_argument_is_declared_documented_and_used(monkeypatch):
    declared, _, context = run_launch(LAUNCH_FILE, monkeypatch, REPO)
    assert set(declared) == set(SHARED_ARGUMENTS) | set(DEMO_SPELLING) | {'rviz'}
    for d in declared.values():
        assert d.description and len(d.description) > 30, d.name
        assert d.default_value is not None, d.name
    assert declared['preset'].choices == list(NAMES)
    assert declared['preset'].default_value == 'fig4'
    assert declared['rviz'].choices == ['true', 'false']
    assert declared['rviz'].default_value == 'false'
    # every configuration the file reads is declared, and every declared one is read
    assert context.performed <= set(declared)
    assert set(SHARED_ARGUMENTS) | set(DEMO_SPELLING) <= context.performed


def test_arguments_match_the_demo():
    from planar_arm_sim.tools.cli import build_parser
    demo = next(a for a in build_parser()._subparsers._group_actions[0].choices.items()
                if a[0] == 'demo')[1]
    options = {a.dest: a for a in demo._actions}
    for name in SHARED_ARGUMENTS:
        assert name in options, f'planar_arm demo has no --{name.replace("_", "-")}'
    assert options['preset'].default == 'fig4' and list(options['preset'].choices) == list(NAMES)
    assert tuple(options['mode'].choices) == ('lockstep', 'realtime')
    for spelt in DEMO_SPELLING.values():  # publish_clock:=false is --no-clock
        assert spelt in options, spelt
    # only the demo-specific ones beyond the shared set: the run's length, its domain and
    # --composed (launch users run `ros2 run planar_arm_sim arm`, or load the nodes into a
    # container of their own)
    assert set(options) - set(SHARED_ARGUMENTS) - set(DEMO_SPELLING.values()) == {
        'help', 'duration', 'domain_id', 'composed'}


def test_default_launch_is_the_fig4_pair(monkeypatch):
    _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO)
    nodes = by_executable(actions)
    assert set(nodes) == {'plant', 'controller', 'robot_state_publisher', 'rviz2'}
    doc = yaml.safe_load((REPO / 'config' / 'paper' / 'fig4.yaml').read_text())
    for exe, name in (('plant', PLANT_NODE), ('controller', CONTROLLER_NODE)):
        node = nodes[exe]
        assert node.package == PACKAGE and node.name == name and node.final_namespace() == ''
        assert node.parameters == [doc[f'/**/{name}']['ros__parameters']]  # any namespace
        assert 'condition' not in node.kwargs
    for exe in ('robot_state_publisher', 'rviz2'):
        assert condition_is_rviz(nodes[exe]), exe
    rsp = nodes['robot_state_publisher'].parameters[0]
    assert rsp['robot_description'] == (REPO / 'urdf' / 'planar_arm.urdf').read_text()
    assert rsp['frame_prefix'] == '' and rsp['use_sim_time'] is True
    config = Path(nodes['rviz2'].arguments[nodes['rviz2'].arguments.index('-d') + 1])
    assert config == REPO / 'rviz' / 'planar_arm.rviz'


@pytest.mark.parametrize('preset', NAMES)
def test_each_preset_gives_its_file(monkeypatch, preset):
    _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, preset=preset)
    folder = 'urdf' if preset in URDF_PRESETS else 'paper'
    doc = yaml.safe_load((REPO / 'config' / folder / f'{preset}.yaml').read_text())
    nodes = by_executable(actions)
    assert nodes['controller'].parameters == [doc[f'/**/{CONTROLLER_NODE}']['ros__parameters']]
    assert nodes['plant'].parameters == [doc[f'/**/{PLANT_NODE}']['ros__parameters']]
    # RViz shows the arm the plant simulates
    plant = doc[f'/**/{PLANT_NODE}']['ros__parameters']
    urdf = urdf_path(plant['urdf']) if 'urdf' in plant else REPO / 'urdf' / 'planar_arm.urdf'
    assert nodes['robot_state_publisher'].parameters[0]['robot_description'] == \
        urdf.read_text()


def test_namespace_mode_record_and_params_file(monkeypatch, tmp_path):
    custom = tmp_path / 'mine.yaml'
    custom.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'use_sim_time': True}},
        PLANT_NODE: {'ros__parameters': {'initial_positions': [0.1, 0.2], 'mode': 'lockstep'}},
        f'/**/{CONTROLLER_NODE}': {'ros__parameters': {
            'control_law': 'computed_torque', 'kp': [-4.0, 0.0, 0.0, -4.0]}},
        f'/arm1/{CONTROLLER_NODE}': {'ros__parameters': {'kv': [-4.0, 0.0, 0.0, -4.0]}},
        f'/arm2/{CONTROLLER_NODE}': {'ros__parameters': {'kv': [-9.0, 0.0, 0.0, -9.0]}},
    }))
    _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, namespace='arm1',
                               mode='realtime', record=str(tmp_path / 'bag'),
                               params_file=str(custom), preset='fig8', rviz='true')
    nodes = by_executable(actions)
    assert nodes['recorder'].arguments == ['-o', str(tmp_path / 'bag')]
    assert all(n.namespace == 'arm1' for n in actions)  # relative: PushRosNamespace composes
    # the plant waits for the recorder (the relative name resolves in the pair's namespace)
    assert nodes['plant'].parameters == [{'use_sim_time': True, 'initial_positions': [0.1, 0.2],
                                          'mode': 'realtime', 'frame_id': 'arm1/base_link',
                                          'recorders': RECORDER_NODE}]
    assert nodes['controller'].parameters == [{
        'use_sim_time': True, 'control_law': 'computed_torque', 'kp': [-4.0, 0.0, 0.0, -4.0],
        'kv': [-4.0, 0.0, 0.0, -4.0]}]
    assert nodes['robot_state_publisher'].parameters[0]['frame_prefix'] == 'arm1/'
    _, quiet, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, namespace='arm1')
    # without rviz, no rewritten config is left behind: the shipped one is named
    assert by_executable(quiet)['rviz2'].arguments[1] == str(REPO / 'rviz' / 'planar_arm.rviz')
    config = Path(nodes['rviz2'].arguments[1]).read_text()
    assert 'Fixed Frame: arm1/base_link' in config and 'TF Prefix: arm1' in config
    assert 'Value: /arm1/robot_description' in config and 'Value: /arm1/end_effector' in config
    os.unlink(nodes['rviz2'].arguments[1])


@pytest.mark.parametrize('arguments, message', [
    ({'params_file': '/nonexistent/x.yaml'}, "params_file '/nonexistent/x.yaml' is not a file"),
    ({'mode': 'fast'}, 'mode must be one of lockstep, realtime; got'),
    ({'namespace': 'arm 1'}, "namespace 'arm 1': each part must be"),
    ({'namespace': '1arm'}, 'not starting with a digit'),
    ({'publish_clock': 'no'}, "publish_clock must be true or false; got 'no'"),
    ({'publish_clock': 'True'}, "publish_clock must be true or false; got 'True'"),
])
def test_bad_arguments_are_one_clear_error(monkeypatch, arguments, message):
    with pytest.raises(LaunchArgumentError, match=message.replace('(', r'\(')):
        run_launch(LAUNCH_FILE, monkeypatch, REPO, **arguments)


def plant_publishes_clock(node: Node) -> bool:
    """Tell whether a launched plant publishes /clock (its parameter, else the table's default)."""
    from planar_arm_sim.core.plant import PLANT_TABLE
    return node.parameters[0].get('publish_clock', PLANT_TABLE['publish_clock'].default)


def recorded_topics(node: Node) -> set[str]:
    """Return the topics a launched recorder records (resolved in its namespace)."""
    from planar_arm_sim.ros.recorder import build_parser, DEFAULT_TOPICS
    args = build_parser().parse_args(node.arguments)
    return {resolve(node.final_namespace(), t) for t in args.topics or DEFAULT_TOPICS}


def test_publish_clock_false_leaves_the_clock_and_its_bag_to_another_arm(monkeypatch, tmp_path):
    for value, clock in (('true', True), ('false', False), ('', True)):
        _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, namespace='arm2',
                                   record=str(tmp_path / 'bag'), publish_clock=value)
        nodes = by_executable(actions)
        assert plant_publishes_clock(nodes['plant']) is clock, value
        # the pair's own topics always; /clock only from the arm that publishes it
        pair = {'/arm2/joint_states', '/arm2/effort_controller/commands', '/parameter_events'}
        assert recorded_topics(nodes['recorder']) == pair | ({'/clock'} if clock else set())
    custom = tmp_path / 'quiet.yaml'
    custom.write_text(params_file_text(PLANT_NODE, '/**', {'publish_clock': False}))
    _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, params_file=str(custom),
                               record=str(tmp_path / 'bag'))
    nodes = by_executable(actions)  # empty: as the params file says
    assert plant_publishes_clock(nodes['plant']) is False
    assert '/clock' not in recorded_topics(nodes['recorder'])


def readme_launches() -> list[dict[str, str]]:
    """Return the arguments of each `ros2 launch planar_arm_sim arm.launch.py` line of README."""
    launches = []
    for line in (REPO / 'README.md').read_text(encoding='utf-8').splitlines():
        words = line.partition('#')[0].split()
        if words[:3] == ['ros2', 'launch', PACKAGE] and words[3:4] == ['arm.launch.py']:
            launches.append(dict(w.split(':=', 1) for w in words[4:] if ':=' in w))
    return launches


def test_the_readme_two_arm_launch_has_one_clock_and_each_bag_its_own_arm(monkeypatch):
    """Two launches in one graph (README): one /clock publisher, no duplicate to report."""
    arms = [a for a in readme_launches() if a.get('namespace')]
    namespaces = {launch_namespace(a['namespace']) for a in arms}
    assert len(arms) >= 2 and len(namespaces) == len(arms), arms
    plants, recorders = [], []
    for arguments in arms:
        _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, **arguments)
        nodes = by_executable(actions)
        plants.append(nodes['plant'])
        recorders.append(nodes.get('recorder'))
    clocks = [plant_publishes_clock(p) for p in plants]
    assert clocks.count(True) == 1, clocks
    for plant, recorder, clock in zip(plants, recorders, clocks):
        if recorder is not None:  # a bag holds its arm's topics, and /clock only if its own
            ns = plant.final_namespace()
            assert resolve(ns, 'joint_states') in recorded_topics(recorder)
            assert ('/clock' in recorded_topics(recorder)) is clock


# --- the pieces the launch file and the demo share ------------------------------------------

@pytest.mark.parametrize('text', ['arm1', '/arm1/', '', '/', 'a/_b2', 'a__b', '_1', 'a//b',
                                  '1arm', 'arm 1', 'a/2b', 'é', 'a-b', 'a.b'])
def test_one_namespace_rule_and_it_is_rcl_s(text):
    """The launch file's rule is --namespace's (demo, recorder, analyze), and rcl agrees."""
    from rclpy.validate_namespace import validate_namespace
    try:
        launched = launch_namespace(text)
    except LaunchArgumentError as err:
        with pytest.raises(argparse.ArgumentTypeError) as refused:
            namespace_arg(text)
        assert str(refused.value) == str(err) and f'namespace {text!r}:' in str(err)
        with pytest.raises(Exception, match='Invalid namespace'):
            validate_namespace('/' + text.strip('/'))
        return
    assert namespace_arg(text) == (launched or '/')
    assert validate_namespace(launched or '/')


def test_node_parameters_merge_order():
    doc = {'/**': {'ros__parameters': {'a': 1, 'b': 1, 'c': 1, 'd': 1}},
           '/**/n': {'ros__parameters': {'b': 2, 'c': 2, 'd': 2}},
           'n': {'ros__parameters': {'c': 3, 'd': 3}},
           '/ns/n': {'ros__parameters': {'d': 4}},
           'other': {'ros__parameters': {'a': 9}}}
    assert node_parameters(doc, 'n') == {'a': 1, 'b': 2, 'c': 3, 'd': 3}
    assert node_parameters(doc, 'n', '/ns') == {'a': 1, 'b': 2, 'c': 3, 'd': 4}
    assert node_parameters(doc, 'x') == {'a': 1, 'b': 1, 'c': 1, 'd': 1}
    with pytest.raises(LaunchArgumentError, match="'n' needs a ros__parameters mapping"):
        node_parameters({'n': {'kp': 1}}, 'n')


def test_rviz_config_rewrites_exactly_the_frame_and_topic_lines():
    text = (REPO / 'rviz' / 'planar_arm.rviz').read_text()
    lines = text.splitlines()
    assert lines.count(RVIZ_FIXED_FRAME) == 1 and lines.count(RVIZ_TF_PREFIX) == 1
    for topic in RVIZ_TOPICS:
        assert sum(line.strip() == f'Value: {topic}' for line in lines) == 1, topic
    assert rviz_config(text, '') == text
    changed = [(a, b) for a, b in zip(lines, rviz_config(text, '/arm1').splitlines()) if a != b]
    assert len(changed) == 2 + len(RVIZ_TOPICS)
    yaml.safe_load(rviz_config(text, '/arm1'))  # still a valid RViz (YAML) file


def test_rviz_config_shows_what_the_package_publishes():
    doc = yaml.safe_load((REPO / 'rviz' / 'planar_arm.rviz').read_text())
    displays = {d['Class']: d for d in doc['Visualization Manager']['Displays']}
    assert doc['Visualization Manager']['Global Options']['Fixed Frame'] == 'base_link'
    model = displays['rviz_default_plugins/RobotModel']
    # robot_state_publisher publishes robot_description transient-local
    assert model['Description Topic']['Durability Policy'] == 'Transient Local'
    assert 'rviz_default_plugins/TF' in displays
    from planar_arm_sim.core.names import END_EFFECTOR_TOPIC
    point = displays['rviz_default_plugins/PointStamped']
    assert point['Topic']['Value'] == resolve('', END_EFFECTOR_TOPIC)
    urdf_links = {link.get('name') for link in
                  ET.parse(REPO / 'urdf' / 'planar_arm.urdf').getroot().iter('link')}
    assert 'base_link' in urdf_links


def test_package_xml_declares_what_the_launch_file_runs(monkeypatch):
    _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, rviz='true', record='x')
    root = ET.parse(REPO / 'package.xml').getroot()
    exec_deps = {e.text for e in root.iter('exec_depend')}
    assert {'launch', 'launch_ros'} <= exec_deps
    for node in actions:
        assert node.package == PACKAGE or node.package in exec_deps, node.package


# --- the install tree, and the pair started as launch_ros starts it -------------------------

def test_installed_launch_file_names_only_installed_files(monkeypatch, colcon_install,
                                                          tmp_path):
    share = colcon_install.prefix / 'share' / PACKAGE
    installed = share / 'launch' / 'arm.launch.py'
    assert installed.is_file() and (share / 'rviz' / 'planar_arm.rviz').is_file()
    for preset in NAMES:
        _, actions, _ = run_launch(installed, monkeypatch, share, preset=preset, rviz='true',
                                   record=str(tmp_path / 'bag'))
        for node in actions:
            if node.package == PACKAGE:
                exe = colcon_install.executable(node.executable)
                assert exe.is_file() and os.access(exe, os.X_OK), exe
        rviz = by_executable(actions)['rviz2']
        assert Path(rviz.arguments[1]).is_relative_to(share)


def command_line(colcon_install, node: Node, tmp: Path, **extra) -> list[str]:
    """Return what launch_ros runs for ``node`` (Jazzy: -r __node:=, -r __ns:=, params).

    ``extra``: more parameters for the node's params file.
    """
    ns = node.final_namespace()
    params = tmp / f'{node.name}.yaml'
    params.write_text(yaml.dump({f'{ns}/{node.name}': {'ros__parameters':
                                                       {**node.parameters[0], **extra}}},
                                default_flow_style=False))
    return ([str(colcon_install.executable(node.executable)), *node.arguments, '--ros-args',
             '-r', f'__node:={node.name}'] + (['-r', f'__ns:={ns}'] if ns else [])
            + ['--params-file', str(params)])


@pytest.mark.parametrize('namespace', ['', 'arm1'])
def test_launched_pair_runs_the_paper_case(monkeypatch, colcon_install, ros, procs, tmp_path,
                                           namespace):
    """fig6 as the launch file starts it: the states equal simulate's; the tip is FK of q."""
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState
    from planar_arm_sim.arm.model import ArmModel, joint_to_link
    from planar_arm_sim.core.presets import load_case
    from planar_arm_sim.core.names import END_EFFECTOR_TOPIC, JOINT_STATES_TOPIC, stamp_ns
    from planar_arm_sim.ros.qos import RECORD_QOS

    _, actions, _ = run_launch(LAUNCH_FILE, monkeypatch, REPO, preset='fig6',
                               namespace=namespace)
    nodes = by_executable(actions)
    ns = nodes['plant'].final_namespace()
    probe = ros.node('launch_probe')
    states, tips = [], []
    probe.create_subscription(JointState, resolve(ns, JOINT_STATES_TOPIC),
                              lambda m: states.append(m), RECORD_QOS)
    probe.create_subscription(PointStamped, resolve(ns, END_EFFECTOR_TOPIC),
                              lambda m: tips.append(m), RECORD_QOS)
    # the plant starts once the probe's state reader is matched; the tip reader was made
    # before it, so it is in the graph first
    extra = {'plant': {'wait_for_readers': '/launch_probe'}, 'controller': {}}
    for exe in ('plant', 'controller'):
        procs.spawn(command_line(colcon_install, nodes[exe], tmp_path, **extra[exe]), name=exe,
                    env=colcon_install.env())
    n = 300  # distinct samples: the plant may re-send a state (README), a copy is one sample
    n_states, n_tips = DistinctCount(states), DistinctCount(tips)
    assert ros.spin_until(lambda: procs.running() and n_states() >= n and n_tips() >= n, 180), (
        n_states(), n_tips())
    for p in procs.started:  # as launch does on Ctrl-C: SIGINT to all, then wait
        p.send_signal(signal.SIGINT)
    for p in procs.started:
        p.wait().assert_clean()
    case = load_case('fig6')
    assert_equals_offline(states, offline('fig6', n - 1, case.dt), n - 1, case.dt, 'launched')
    by_stamp = {stamp_ns(m): m for m in distinct_states(states)}
    tip_at = {}
    for t in tips:
        tip_at.setdefault(stamp_ns(t.header.stamp), t)
    stamps = sorted(by_stamp)[:n]
    arm = ArmModel()
    frame = f'{ns.strip("/")}/base_link' if ns else 'base_link'
    assert all(k in tip_at for k in stamps), 'a state without its end_effector point'
    for m, t in ((by_stamp[k], tip_at[k]) for k in stamps):
        assert t.header.stamp == m.header.stamp and t.header.frame_id == frame
        x, z = arm.tip(joint_to_link(np.array(m.position)))
        assert (t.point.x, t.point.y, t.point.z) == pytest.approx((x, 0.0, z), abs=1e-12)


@pytest.mark.process
def test_demo_runs_a_namespaced_params_file_pair(tmp_path, ros_env):
    """planar_arm demo --params-file --namespace --mode: the PyPI-only launch equivalent."""
    custom = tmp_path / 'pair.yaml'
    custom.write_text(params_file_text(PLANT_NODE, '/**', {'mode': 'realtime'})
                      + params_file_text(CONTROLLER_NODE, '/**', pair_parameters('fig2')[
                          CONTROLLER_NODE]))
    proc = subprocess.run(
        [str(Path(sys.executable).parent / 'planar_arm'), 'demo', '--params-file', str(custom),
         '--namespace', 'arm7', '--mode', 'lockstep', '--duration', '0.5'],
        env=ros_env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f'demo: {custom} (pd_gravity), 0.5 s of sim time, lockstep, namespace /arm7' \
        in proc.stdout
    steps = re.search(r'demo: (\d+) lockstep steps', proc.stdout)
    assert steps and int(steps.group(1)) >= 500, proc.stdout
    assert "exit codes: {'plant': 0, 'controller': 0}" in proc.stdout


@pytest.mark.process
def test_demo_refuses_bad_arguments_in_one_line(ros_env):
    proc = subprocess.run(
        [str(Path(sys.executable).parent / 'planar_arm'), 'demo', '--namespace', 'a b'],
        env=ros_env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "demo: error: namespace 'a b': each part must be letters, digits and underscores, not "
        "starting with a digit; got 'a b'"]
