"""The URDF's limits and ros2_control block, and config/controllers.yaml, against the code.

urdf_parser_py (ROS's Python URDF parser) reads the URDF, a second parser beside the urdfdom
that Pinocchio uses in test_pinocchio.py. No Python package reads a <ros2_control> block, so
it is read here with the elements and attributes of ros2_control's component parser
(hardware_interface/src/component_parser.cpp): ros2_control[name, type] > hardware > plugin,
joint[name] > command_interface[name], state_interface[name] > param[name]. Each check returns
what is wrong, so each is also shown failing on a changed copy of the files.
"""

from __future__ import annotations

import math
from typing import Any
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from urdf_parser_py import urdf as urdf_parser
from urdf_parser_py.xml_reflection import core as xml_reflection
import yaml

from planar_arm_sim.arm.integrate import DIVERGENCE_RATE
from planar_arm_sim.arm.model import ArmModel, JOINT_NAMES, LINK_TO_JOINT
from planar_arm_sim.arm.paper import Q0_JOINT
from planar_arm_sim.core.names import COMMANDS_TOPIC, JOINT_STATES_TOPIC, resolve
from planar_arm_sim.core.plant import PLANT_TABLE
from planar_arm_sim.core.presets import share_dir

URDF_FILE = share_dir() / 'urdf' / 'planar_arm.urdf'
CONTROLLERS_FILE = share_dir() / 'config' / 'controllers.yaml'

# The upstream names (ros2_control, ros2_controllers: their pluginlib class names).
MOCK_PLUGIN = 'mock_components/GenericSystem'
GZ_PLUGIN = 'gz_ros2_control/GazeboSimSystem'
JSB_TYPE = 'joint_state_broadcaster/JointStateBroadcaster'
EFFORT_TYPE = 'effort_controllers/JointGroupEffortController'
# What /joint_states carries (contract §5), so what the broadcaster must read of each joint.
STATE_INTERFACES = ['position', 'velocity', 'effort']
# The one tag of the file a plain URDF parser does not know (and skips).
ROS2_CONTROL_TAG = 'ros2_control'


def joint_rate_bounds() -> np.ndarray:
    """Return the largest |theta_i'| a plant run reaches: its divergence rule bounds link rates.

    A run stops once |q_j'| > DIVERGENCE_RATE; theta' = LINK_TO_JOINT q', so |theta_i'| reaches
    DIVERGENCE_RATE * sum_j |LINK_TO_JOINT_ij| (joint2: q2' - q1', twice the bound).
    """
    return np.abs(LINK_TO_JOINT).sum(axis=1) * DIVERGENCE_RATE


# --- the URDF as urdf_parser_py reads it -------------------------------------------------------

def parse_urdf(text: str) -> tuple[Any, list[str]]:
    """Return the robot and every complaint of the parser (unknown tags and attributes)."""
    complaints: list[str] = []
    saved = xml_reflection.on_error
    xml_reflection.on_error = complaints.append
    try:
        robot = urdf_parser.URDF.from_xml_string(text.encode('utf-8'))
    finally:
        xml_reflection.on_error = saved
    return robot, complaints


def moving_joints(robot: Any) -> list[Any]:
    return [j for j in robot.joints if j.type != 'fixed']


def parser_problems(text: str) -> list[str]:
    """Return what a plain URDF parser does not read, beyond the <ros2_control> block it skips."""
    robot, complaints = parse_urdf(text)
    problems = [c for c in complaints if not c.startswith(f'Unknown tag "{ROS2_CONTROL_TAG}" ')]
    # Gazebo's plugin block names the controllers file by an installed path: docs/urdf.md
    if robot.gazebos:
        problems.append(f'{len(robot.gazebos)} <gazebo> block(s): Gazebo only, in docs/urdf.md')
    return problems


def joint_problems(text: str) -> list[str]:
    """Check the joints: the model's, continuous, with the plant's limits and no friction."""
    robot, _ = parse_urdf(text)
    joints = moving_joints(robot)
    problems = []
    if [j.name for j in joints] != list(JOINT_NAMES):
        problems.append(f'moving joints {[j.name for j in joints]}, not {list(JOINT_NAMES)}')
    efforts = PLANT_TABLE['effort_limit'].default
    for joint, effort, velocity in zip(joints, efforts, joint_rate_bounds()):
        name = joint.name
        # the plant integrates the angles unwrapped and without a stop
        if joint.type != 'continuous':
            problems.append(f'{name} is {joint.type}, not continuous')
        if joint.limit is None:
            problems.append(f'{name} has no <limit>')
        else:
            if joint.limit.effort != effort:
                problems.append(f'{name} effort {joint.limit.effort}, not the plant '
                                f'effort_limit {effort}')
            if joint.limit.velocity != velocity:
                problems.append(f'{name} velocity {joint.limit.velocity}, not {velocity} (the '
                                f'plant divergence rule)')
        if joint.dynamics is None:
            problems.append(f'{name} has no <dynamics>')
        elif (joint.dynamics.damping, joint.dynamics.friction) != (0.0, 0.0):
            problems.append(f'{name} damping {joint.dynamics.damping} friction '
                            f'{joint.dynamics.friction}: the model is frictionless')
    return problems


def inertial_problems(text: str) -> list[str]:
    """Check masses, centres of mass, inertias about the axis and lengths: Table 1 exactly."""
    robot, _ = parse_urdf(text)
    arm = ArmModel()
    links = {link.name: link for link in robot.links}
    joints = {j.name: j for j in robot.joints}
    expected = [('link1', arm.m1, arm.a1, arm.I1), ('link2', arm.m2, arm.a2, arm.I2)]
    problems = []
    for name, mass, com, inertia in expected:
        inertial = links[name].inertial
        got = (inertial.mass, list(inertial.origin.xyz), inertial.inertia.iyy)
        if got != (mass, [com, 0.0, 0.0], inertia):
            problems.append(f'{name}: mass, CoM, iyy {got}, not {(mass, [com, 0, 0], inertia)}')
    for name, length in (('joint2', arm.l1), ('tip_joint', arm.l2)):
        if list(joints[name].origin.xyz) != [length, 0.0, 0.0]:
            problems.append(f'{name} at {joints[name].origin.xyz}, not [{length}, 0, 0]')
    return problems


# --- the <ros2_control> block, as the component parser reads it --------------------------------

def ros2_control_block(text: str) -> dict[str, Any]:
    """Return the block: its attributes, plugin, hardware elements and joints' interfaces."""
    blocks = ET.fromstring(text).findall(ROS2_CONTROL_TAG)
    assert len(blocks) == 1, f'{len(blocks)} <{ROS2_CONTROL_TAG}> blocks'
    block = blocks[0]
    hardware = block.find('hardware')
    joints = {}
    for joint in block.findall('joint'):
        states = {s.get('name'): {p.get('name'): (p.text or '').strip()
                                  for p in s.findall('param')}
                  for s in joint.findall('state_interface')}
        joints[joint.get('name')] = {
            'command': [c.get('name') for c in joint.findall('command_interface')],
            'state': states}
    return {'name': block.get('name'), 'type': block.get('type'),
            'plugins': [(p.text or '').strip() for p in hardware.findall('plugin')],
            'hardware': [e.tag for e in hardware], 'joints': joints}


def controllers(doc: dict) -> dict[str, str]:
    """Return the controller manager's controllers: name -> type."""
    manager = doc['controller_manager']['ros__parameters']
    return {name: value['type'] for name, value in manager.items()
            if isinstance(value, dict) and 'type' in value}


def named(doc: dict, kind: str) -> str:
    """Return the name of the one controller of type ``kind`` ('' unless exactly one)."""
    names = [name for name, type_ in controllers(doc).items() if type_ == kind]
    return names[0] if len(names) == 1 else ''


def parameters(doc: dict, name: str) -> dict:
    return (doc.get(name) or {}).get('ros__parameters') or {}


def ros2_control_problems(text: str, doc: dict) -> list[str]:
    """Check the block against the URDF's joints and what the YAML's controllers claim."""
    block = ros2_control_block(text)
    robot, _ = parse_urdf(text)
    problems = []
    if (block['name'], block['type']) != ('planar_arm', 'system'):
        problems.append(f'block {block["name"]!r} of type {block["type"]!r}, not planar_arm, '
                        f'system')
    # A Gazebo user changes the one plugin name: nothing else in <hardware> is the mock's.
    if block['plugins'] != [MOCK_PLUGIN] or block['hardware'] != ['plugin']:
        problems.append(f'<hardware> holds {block["hardware"]} {block["plugins"]}, not the one '
                        f'plugin {MOCK_PLUGIN}')
    if GZ_PLUGIN not in text:
        problems.append(f'no comment names {GZ_PLUGIN}')
    joints = block['joints']
    urdf_joints = [j.name for j in moving_joints(robot)]
    if list(joints) != urdf_joints:
        problems.append(f'block joints {list(joints)}, not the URDF joints {urdf_joints}')
    for name, q0 in zip(urdf_joints, Q0_JOINT):
        interfaces = joints.get(name, {'command': [], 'state': {}})
        # effort only: the plant takes torques, and so a position controller finds nothing
        if interfaces['command'] != ['effort']:
            problems.append(f'{name} command interfaces {interfaces["command"]}, not [effort]')
        if list(interfaces['state']) != STATE_INTERFACES:
            problems.append(f'{name} state interfaces {list(interfaces["state"])}, not '
                            f'{STATE_INTERFACES}')
        initial = interfaces['state'].get('position', {}).get('initial_value')
        if initial is None or float(initial) != q0:
            problems.append(f'{name} position initial_value {initial}, not q0 = {q0}')
    effort_joints = parameters(doc, named(doc, EFFORT_TYPE)).get('joints')
    if effort_joints != urdf_joints:
        problems.append(f'effort controller joints {effort_joints}, not {urdf_joints} (the '
                        f'order of [u1, u2])')
    jsb = parameters(doc, named(doc, JSB_TYPE))
    if jsb.get('joints') != urdf_joints or jsb.get('interfaces') != STATE_INTERFACES:
        problems.append(f'joint_state_broadcaster reads {jsb.get("joints")} '
                        f'{jsb.get("interfaces")}, not {urdf_joints} {STATE_INTERFACES}')
    return problems


# --- config/controllers.yaml -------------------------------------------------------------------

def controllers_problems(doc: dict) -> list[str]:
    """Check the update rate, the upstream types, each controller's section, the topics."""
    problems = []
    rate = doc['controller_manager']['ros__parameters'].get('update_rate')
    step_rate = 1.0 / PLANT_TABLE['dt'].default
    if not isinstance(rate, int) or not math.isclose(rate, step_rate):
        problems.append(f'update_rate {rate!r}, not {round(step_rate)} Hz (one update a step)')
    types = controllers(doc)
    # exactly one of each: a second effort controller would claim the same interfaces
    if sorted(types.values()) != sorted([JSB_TYPE, EFFORT_TYPE]):
        problems.append(f'controller types {sorted(types.values())}, not {JSB_TYPE} and '
                        f'{EFFORT_TYPE}')
    sections = {name for name in doc if name != 'controller_manager'}
    if sections != set(types):
        problems.append(f'parameter sections {sorted(sections)}, controllers {sorted(types)}')
    if named(doc, EFFORT_TYPE):
        # ForwardCommandController subscribes ~/commands
        topic = f'/{named(doc, EFFORT_TYPE)}/commands'
        if resolve('/', COMMANDS_TOPIC) != topic:
            problems.append(f'the effort controller reads {topic}, the controller node '
                            f'publishes {resolve("/", COMMANDS_TOPIC)}')
    if named(doc, JSB_TYPE):
        # use_local_topics would move them to /<name>/joint_states
        local = parameters(doc, named(doc, JSB_TYPE)).get('use_local_topics', False)
        if local or resolve('/', JOINT_STATES_TOPIC) != '/joint_states':
            problems.append('the broadcaster does not publish the joint_states the nodes read')
    return problems


def all_problems(urdf_text: str, controllers_text: str) -> list[str]:
    doc = yaml.safe_load(controllers_text)
    return (parser_problems(urdf_text) + joint_problems(urdf_text)
            + inertial_problems(urdf_text) + ros2_control_problems(urdf_text, doc)
            + controllers_problems(doc))


# --- the shipped files -------------------------------------------------------------------------

@pytest.fixture(scope='module')
def urdf_text() -> str:
    return URDF_FILE.read_text(encoding='utf-8')


@pytest.fixture(scope='module')
def controllers_text() -> str:
    return CONTROLLERS_FILE.read_text(encoding='utf-8')


def test_a_plain_urdf_parser_reads_all_but_the_ros2_control_block(urdf_text):
    robot, complaints = parse_urdf(urdf_text)
    assert robot.name == 'planar_arm'
    assert [c.split(' in ')[0] for c in complaints] == [f'Unknown tag "{ROS2_CONTROL_TAG}"']
    assert parser_problems(urdf_text) == []


def test_the_joint_limits_are_the_plants(urdf_text):
    assert joint_problems(urdf_text) == []
    robot, _ = parse_urdf(urdf_text)
    velocities = [j.limit.velocity for j in moving_joints(robot)]
    assert velocities == [DIVERGENCE_RATE, 2 * DIVERGENCE_RATE]


def test_the_inertials_are_table_1(urdf_text):
    assert inertial_problems(urdf_text) == []


def test_the_ros2_control_block_has_what_the_controllers_claim(urdf_text, controllers_text):
    assert ros2_control_problems(urdf_text, yaml.safe_load(controllers_text)) == []


def test_the_controllers_are_upstreams_on_the_nodes_topics(controllers_text):
    doc = yaml.safe_load(controllers_text)
    assert controllers_problems(doc) == []
    assert resolve('/', COMMANDS_TOPIC) == f'/{named(doc, EFFORT_TYPE)}/commands'


# --- each check fails on a changed file --------------------------------------------------------

URDF_CHANGES = [
    # (old, new, a fragment of the problem reported)
    ('<limit effort="1000" velocity="1e6"/>', '<limit effort="100" velocity="1e6"/>',
     'joint1 effort 100.0'),
    ('velocity="2e6"', 'velocity="1e6"', 'joint2 velocity 1000000.0'),
    ('velocity="1e6"', 'velocity="1.0"', 'joint1 velocity 1.0'),
    ('<limit effort="1000" velocity="2e6"/>\n', '', 'joint2 has no <limit>'),
    ('damping="0" friction="0"/>', 'damping="0.1" friction="0"/>', 'joint1 damping 0.1'),
    ('damping="0" friction="0"/>\n  </joint>\n\n  <link name="link2">',
     'damping="0" friction="0.01"/>\n  </joint>\n\n  <link name="link2">',
     'joint2 damping 0.0 friction 0.01'),
    ('    <dynamics damping="0" friction="0"/>\n', '', 'joint1 has no <dynamics>'),
    ('friction="0"', 'fricton="0"', 'Unknown attribute "fricton"'),
    ('<joint name="joint1" type="continuous">', '<joint name="joint1" type="revolute">',
     'joint1 is revolute'),
    ('<mass value="1.0"/>', '<mass value="1.1"/>', 'link2: mass'),
    ('<origin xyz="0.375 0 0" rpy="0 0 0"/>', '<origin xyz="0.38 0 0" rpy="0 0 0"/>',
     'link1: mass'),
    ('<origin xyz="0.4 0 0" rpy="0 0 0"/>', '<origin xyz="0.45 0 0" rpy="0 0 0"/>',
     'tip_joint at'),
    ('</robot>', '<gazebo><plugin filename="gz_ros2_control-system"/></gazebo>\n</robot>',
     '<gazebo> block'),
    ('<command_interface name="effort"/>', '<command_interface name="position"/>',
     'joint1 command interfaces'),
    ('<command_interface name="effort"/>',
     '<command_interface name="effort"/>\n      <command_interface name="position"/>',
     'joint1 command interfaces'),
    ('<state_interface name="velocity"/>\n      <state_interface name="effort"/>\n    </joint>\n'
     '  </ros2_control>',
     '<state_interface name="effort"/>\n    </joint>\n  </ros2_control>',
     'joint2 state interfaces'),
    ('<joint name="joint2">', '<joint name="joint3">', 'block joints'),
    ('<param name="initial_value">0.0</param>', '<param name="initial_value">0.5</param>',
     'joint1 position initial_value 0.5'),
    ('<plugin>mock_components/GenericSystem</plugin>',
     '<plugin>mock_components/GenericSystem</plugin>\n'
     '      <param name="calculate_dynamics">true</param>',
     '<hardware> holds'),
    ('<plugin>mock_components/GenericSystem</plugin>', '<plugin>mock_components/Generic</plugin>',
     '<hardware> holds'),
    ('gz_ros2_control/GazeboSimSystem', 'gz_ros2_control', 'no comment names'),
    ('type="system"', 'type="actuator"', "of type 'actuator'"),
]

CONTROLLERS_CHANGES = [
    ('update_rate: 1000', 'update_rate: 100', 'update_rate 100'),
    ('update_rate: 1000', 'update_rate: 1000.0', 'update_rate 1000.0'),
    ('effort_controllers/JointGroupEffortController', 'effort_controllers/JointGroupEffort',
     'controller types'),
    ('joint_state_broadcaster/JointStateBroadcaster', 'joint_state_broadcaster/Broadcaster',
     'controller types'),
    ('effort_controller:\n  ros__parameters:\n    joints: [joint1, joint2]',
     'effort_controller:\n  ros__parameters:\n    joints: [joint2, joint1]',
     'effort controller joints'),
    ('interfaces: [position, velocity, effort]', 'interfaces: [position, velocity]',
     'joint_state_broadcaster reads'),
    ('interfaces: [position, velocity, effort]',
     'interfaces: [position, velocity, effort]\n    use_local_topics: true',
     'does not publish the joint_states'),
    ('effort_controller:', 'arm_effort_controller:',
     'reads /arm_effort_controller/commands'),
    ('\njoint_state_broadcaster:\n', '\nbroadcaster:\n', 'parameter sections'),
]


@pytest.mark.parametrize('old, new, fragment', URDF_CHANGES)
def test_a_changed_urdf_is_caught(urdf_text, controllers_text, old, new, fragment):
    assert old in urdf_text, old  # the change applies to the shipped file
    problems = all_problems(urdf_text.replace(old, new, 1), controllers_text)
    assert any(fragment in p for p in problems), problems


@pytest.mark.parametrize('old, new, fragment', CONTROLLERS_CHANGES)
def test_a_changed_controllers_yaml_is_caught(urdf_text, controllers_text, old, new, fragment):
    assert old in controllers_text, old
    problems = all_problems(urdf_text, controllers_text.replace(old, new))
    assert any(fragment in p for p in problems), problems


def test_the_shipped_files_have_no_problem(urdf_text, controllers_text):
    assert all_problems(urdf_text, controllers_text) == []
