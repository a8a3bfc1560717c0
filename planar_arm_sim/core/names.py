"""The names the nodes, the tools and the bags share, without ROS: nodes, topics, frames, labels.

One place for each: the nodes declare them, the recorder records them, ``analyze`` reads a bag by
them and the launch file starts the nodes by them, so none of those needs rclpy to know them.
"""

from __future__ import annotations

import argparse
import re
import struct
from typing import Any, NamedTuple, Sequence

# --- nodes -------------------------------------------------------------------------------------

PLANT_NODE = 'planar_arm_plant'
CONTROLLER_NODE = 'planar_arm_controller'
RECORDER_NODE = 'planar_arm_recorder'

# --- topics ------------------------------------------------------------------------------------

# Node-relative names (ROS convention), so `-r __ns:=/arm2` and remapping give each arm its own
# pair of topics; /clock and /diagnostics are global by convention (one sim clock, one
# aggregator). Services are private (~/reset, ~/validate_gains).
JOINT_STATES_TOPIC = 'joint_states'
COMMANDS_TOPIC = 'effort_controller/commands'
CLOCK_TOPIC = '/clock'
DIAGNOSTICS_TOPIC = '/diagnostics'
# geometry_msgs/PointStamped: the tip by forward kinematics, node-relative (as ROS expects)
END_EFFECTOR_TOPIC = 'end_effector'
PARAMETER_EVENTS_TOPIC = '/parameter_events'
# std_msgs/Header on the recorder node (private): ``frame_id`` names a joint-states topic
# (resolved), ``stamp`` the newest state on it the recorder has written to the bag (0 before the
# first); or a commands topic, ``stamp`` the newest state answered by a command written (-1 ns
# before the first). A plant told about the recorder (parameter ``recorders``) starts on its
# first one and in lockstep never runs more than RECORD_WINDOW steps past the newest, nor steps
# on an answer before the recorder has written one.
ACK_TOPIC = '~/acknowledged'
ACK_EVERY = 100  # states written on a topic between two acknowledgements
RECORD_WINDOW = 500  # steps a lockstep plant may run past a recorder's acknowledgement
# The message type of each recorded topic (rosbag2's type names).
TOPIC_TYPES = {
    JOINT_STATES_TOPIC: 'sensor_msgs/msg/JointState',
    COMMANDS_TOPIC: 'std_msgs/msg/Float64MultiArray',
    CLOCK_TOPIC: 'rosgraph_msgs/msg/Clock',
    PARAMETER_EVENTS_TOPIC: 'rcl_interfaces/msg/ParameterEvent',
}

# --- frames ------------------------------------------------------------------------------------

# The URDF's root link: the end-effector point's frame (with a TF prefix, <prefix>base_link).
BASE_FRAME = 'base_link'

HARDWARE = 'planar_arm'  # /diagnostics hardware_id of the arm in the root namespace


def hardware_id(namespace: str) -> str:
    """Return the /diagnostics hardware_id of the arm whose nodes run in ``namespace``."""
    return HARDWARE + ('' if namespace in ('', '/') else namespace)


# A part of a namespace, as ROS 2 names allow (rmw_validate_namespace): ASCII letters, digits
# and underscores, not starting with a digit.
_NAME_PART = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def namespace_parts(text: str) -> list[str]:
    """Return the parts of a namespace ('arm1', '/arm1/' -> ['arm1']; '' or '/' -> []).

    The one namespace rule of the launch file, the demo, the recorder and ``analyze``; a
    ValueError names the part that breaks it.
    """
    parts = [p for p in text.strip().split('/') if p]
    for p in parts:
        if not _NAME_PART.fullmatch(p):
            raise ValueError(f'namespace {text!r}: each part must be letters, digits and '
                             f'underscores, not starting with a digit; got {p!r}')
    return parts


def namespace_arg(text: str) -> str:
    """Return a ``--namespace`` value as an absolute namespace ('/' is the root); a type=."""
    try:
        return '/' + '/'.join(namespace_parts(text))
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def resolve(namespace: str, name: str) -> str:
    """``name`` as a node in ``namespace`` resolves it: /arm2 + joint_states; /clock stays."""
    if name.startswith('/'):
        return name
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{name}'


# --- the names rcl gives a process's nodes under its remap rules -------------------------------

NODE_NAME_KEYS = ('__node', '__name')  # rcl's two spellings of the node-name rule
NAMESPACE_KEY = '__ns'
_REMAP_FLAGS = ('-r', '--remap')
# the other ROS arguments that take a value (skipped, so a value is never read as a flag)
_VALUE_FLAGS = ('-p', '--param', '--params-file', '-e', '--enclave', '--log-level',
                '--log-config-file', '--log-file-name')


class RemapRule(NamedTuple):
    """``-r [node:]key:=value`` of a command line: ``node`` '' when the rule is for every node."""

    node: str
    key: str
    value: str

    def __str__(self) -> str:
        return f'-r {self.node + ":" if self.node else ""}{self.key}:={self.value}'


def remap_rules(argv: Sequence[str]) -> list[RemapRule]:
    """Return the remap rules in the ``--ros-args`` sections of ``argv``, in their order."""
    rules: list[RemapRule] = []
    ros, i = False, 0
    while i < len(argv):
        arg = argv[i]
        if arg == '--ros-args':
            ros = True
        elif arg == '--':
            ros = False
        elif ros and arg in _REMAP_FLAGS + _VALUE_FLAGS and i + 1 < len(argv):
            i += 1
            lhs, sep, value = argv[i].partition(':=')
            if arg in _REMAP_FLAGS and sep:
                node, _, key = lhs.rpartition(':')
                rules.append(RemapRule(node, key, value))
        i += 1
    return rules


def _first(rules: Sequence[RemapRule], keys: Sequence[str], name: str) -> RemapRule | None:
    return next((r for r in rules if r.key in keys and r.node in ('', name)), None)


def remapped_name(namespace: str, name: str, rules: Sequence[RemapRule]
                  ) -> tuple[str, list[RemapRule]]:
    """Return the fully qualified name of node ``name`` in ``namespace``, and the rules used.

    As rcl does: the first node-name rule for every node or for ``name`` renames it, then the
    first namespace rule for every node or for the new name moves it.
    """
    used = []
    rename = _first(rules, NODE_NAME_KEYS, name)
    if rename is not None:
        name = rename.value
        used.append(rename)
    move = _first(rules, (NAMESPACE_KEY,), name)
    if move is not None:
        namespace = move.value
        used.append(move)
    return resolve(namespace, name), used


# --- stamps ------------------------------------------------------------------------------------

NS_PER_S = 1_000_000_000


def _time(stamp: Any) -> Any:
    header = getattr(stamp, 'header', None)  # a stamped message: its header's stamp
    return header.stamp if header is not None else stamp


def stamp_ns(stamp: Any) -> int:
    """Return a builtin_interfaces/Time (or a message's header stamp) as integer nanoseconds."""
    stamp = _time(stamp)
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_seconds(stamp: Any) -> float:
    """Return a builtin_interfaces/Time (or a message's header stamp) as float seconds.

    For plots and logs; compare stamps as :func:`stamp_ns`.
    """
    stamp = _time(stamp)
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_to_stamp(seconds: float) -> tuple[int, int]:
    """Return ``(sec, nanosec)`` of a time in seconds, rounded to the nanosecond."""
    return divmod(int(round(seconds * 1e9)), NS_PER_S)


# --- the lockstep label ------------------------------------------------------------------------

# The controller names the state it answers in the command's layout.dim[0].label, so that in
# lockstep an answer to a state the plant has left is dropped instead of being
# applied to the next state (which would leave the loop a step behind for good), and in realtime
# a command is as old as the state it answers.
# Several plants can publish the same stamps (each starts at t = 0), so the answer also names
# the state itself: ``stamp=<sec>.<nanosec>;state=<hex>``, the hex the positions and velocities
# as float64 exactly as received (float64 survives the wire bit for bit): an identity, not a
# hash, so two different states never share a name. rclpy's MessageInfo (7.1) has timestamps
# and sequence numbers but no publisher gid, and JointState has no field for a plant id that is
# not meaningful already (frame_id), so the state's own bits are its identity: a plant applies
# an answer only if it published that state. The plant builds the label a right answer must
# carry when it publishes the state, so checking an answer is one string comparison.
STAMP_PREFIX = 'stamp='
STATE_PREFIX = 'state='
LABEL_SEPARATOR = ';'
_HEX = frozenset('0123456789abcdef')
_DIGITS = re.compile(r'[0-9]+')


def state_id(position: Sequence[float], velocity: Sequence[float]) -> str:
    """Return the name of a state: its positions then velocities as little-endian float64, hex."""
    values = [*position, *velocity]
    return struct.pack(f'<{len(values)}d', *values).hex()


def answer_label(sec: int, nanosec: int, position: Sequence[float],
                 velocity: Sequence[float]) -> str:
    """Return the label of an answer to the state stamped ``sec.nanosec`` with these values."""
    return (f'{STAMP_PREFIX}{sec}.{nanosec:09d}{LABEL_SEPARATOR}{STATE_PREFIX}'
            f'{state_id(position, velocity)}')


def stamp_label(sec: int, nanosec: int, state: str | None = None) -> str:
    """Label an answer to the state stamped ``sec.nanosec`` (with its ``state_id``, if given)."""
    label = f'{STAMP_PREFIX}{sec}.{nanosec:09d}'
    return f'{label}{LABEL_SEPARATOR}{STATE_PREFIX}{state}' if state else label


def state_from_label(label: str) -> str | None:
    """Return the state a label names (``...;state=<hex>``, 16 hex digits a value); else None."""
    _, sep, rest = label.partition(LABEL_SEPARATOR)
    if not sep or not rest.startswith(STATE_PREFIX):
        return None
    state = rest[len(STATE_PREFIX):]
    if not state or len(state) % 16 or not _HEX.issuperset(state):
        return None
    return state


def stamp_from_label(label: str) -> int | None:
    """Return the sim time (ns) a ``stamp_label`` names (with or without a state part).

    None for any other label.
    """
    if not label.startswith(STAMP_PREFIX):
        return None
    label = label.partition(LABEL_SEPARATOR)[0]
    sec, _, nanosec = label[len(STAMP_PREFIX):].partition('.')
    # ASCII digits only: str.isdigit() is also true of '\u0663' (int() reads 3) and of '\u00b2'
    # (int() raises), text no controller writes
    if not (_DIGITS.fullmatch(sec) and _DIGITS.fullmatch(nanosec) and len(nanosec) == 9):
        return None
    return int(sec) * NS_PER_S + int(nanosec)
