"""``planar_arm analyze BAG``: a recorded run's metrics, parameter changes and figure.

Reads any rosbag2 bag (this package's recorder or ``ros2 bag record``; MCAP or sqlite3; also a
single ``.mcap`` / ``.db3`` file) with ``rosbags``, rebuilds the run from ``/joint_states`` and
prints the fields ``planar_arm simulate --json`` prints (computed by the same code), plus every
parameter change seen on ``/parameter_events`` with its sim time.

The arm of the run: a URDF's (``--urdf FILE``, else the plant's, else the controller's ``urdf``
or ``robot_description`` on ``/parameter_events``), whose joints are read by name and whose
metrics are in joint angles, as ``simulate --urdf`` prints them
(:func:`planar_arm_sim.arm.metrics.frame_metrics`); else, when the states name only the
paper's ``joint1`` and ``joint2``, the paper's arm in its link coordinates
(:func:`planar_arm_sim.arm.metrics.metrics_from_joint_states`); else joints no URDF names,
whose metrics (joint angles) need q_d from ``--qd-deg`` or the controller. The paper's
defaults never apply to another arm: what is missing is a one-line BagError.

A copy of a state (same stamp, same values: the lockstep plant sent it again) is one sample;
an increment of the stamps of more than 1.5 steps is a gap, listed with the states it lacks
(``gaps``; a warning line each).

Sim time of a parameter change: rclpy stamps a ParameterEvent with the changing node's clock. For
a node on sim time (the controller, whose clock follows the stamps of the states it answers) that
stamp IS the sim time of the last state it had answered when it applied the change
(``time_source: node_clock``). A node on wall-clock time (the plant, by default) stamps wall
time; its change is then placed at the newest sim time (``/joint_states`` or ``/clock``) the
recorder had received before it (``time_source: receive_order``). In lockstep the new value
first acts on the command for the next state after ``time_s``.

A bag is analysed whole only when every message its metadata.yaml and (MCAP) summaries count is
readable: an MCAP file is checked chunk by chunk first (:mod:`planar_arm_sim.tools.mcap_check`:
checksums, indexes, a file cut off), any bag's messages are counted as they are read. A
shortfall is a BagError naming it; with ``allow_partial`` the intact messages are analysed and
the result says which part of the bag that is (``partial``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import math
from pathlib import Path, PurePath
import sys
from typing import Any, Callable, Iterable, NamedTuple, Sequence

import numpy as np

from planar_arm_sim.arm.metrics import (
    frame_metrics, joint_summary_lines, metrics_from_joint_states, summary_lines)
from planar_arm_sim.arm.model import JOINT_NAMES, JOINT_TO_LINK
from planar_arm_sim.arm.paper import QD_JOINT_DEG
from planar_arm_sim.errors import BagError, ConfigError, UsageError
from planar_arm_sim.limits import DEFAULT_DT
from planar_arm_sim.core.names import (
    CLOCK_TOPIC, COMMANDS_TOPIC, CONTROLLER_NODE, JOINT_STATES_TOPIC, namespace_arg,
    PARAMETER_EVENTS_TOPIC, PLANT_NODE, resolve as _resolve, stamp_seconds as _stamp,
    TOPIC_TYPES as TYPES)
from planar_arm_sim.core.params import (
    arm_description, arm_source, MODEL_PREFIX, ROBOT_DESCRIPTION, URDF, urdf_arm_from)
from planar_arm_sim.tools import figures

# Parameters that change the closed loop: an offline run with the bag's start values is
# compared only up to the first change of one of them.
LOOP_PARAMETERS = ('control_law', 'kp', 'kv', 'q_desired', 'velocity_bound', 'effort_limit')
# Progress on stderr for bags at least this long, every tenth of the way.
PROGRESS_MIN_MESSAGES = 50_000
PROGRESS_STEPS = 10
# A ParameterEvent stamp later than the last sim sample by more than this is wall-clock time.
SIM_STAMP_SLACK_S = 1.0
MAX_GAP_LINES = 5  # the human output names this many gaps, then counts the rest


@dataclass
class ParameterRecord:
    """One parameter of one ParameterEvent (declared, changed or deleted)."""

    order: int  # position in the bag's message order
    bag_ns: int
    stamp_s: float
    node: str
    kind: str  # 'declared' | 'changed' | 'deleted'
    name: str
    value: Any


@dataclass
class BagRun:
    """What the bag holds of one run, in wire (joint) coordinates, SI units."""

    path: Path
    storage: str
    topics: dict[str, dict[str, Any]]
    t: np.ndarray  # /joint_states header stamps, s
    order: np.ndarray  # their positions in the bag's message order
    position: np.ndarray  # (samples, joints) joint angles, rad (joints: below)
    velocity: np.ndarray
    effort: np.ndarray
    last_command: np.ndarray | None  # the command that answers the last state, if recorded
    time_order: np.ndarray  # bag order of every sim-time sample (/clock and /joint_states)
    time_sim: np.ndarray  # their sim times, s
    parameters: list[ParameterRecord] = field(default_factory=list)
    skipped: int = 0
    resent: int = 0  # re-sent copies of a state (same stamp, same values), counted once
    runs_in_bag: int = 1
    namespace: str = '/'  # the pair analysed: <ns>/joint_states, <ns>/planar_arm_controller
    partial: dict[str, Any] | None = None  # what part of the bag was readable, if not all
    readable: dict[str, int] = field(default_factory=dict)  # messages read per topic
    problems: list[str] = field(default_factory=list)  # messages that did not deserialize
    # the arm: its joints in the order of position etc. (the paper's: joint1, joint2)
    joints: tuple[str, ...] = JOINT_NAMES
    arm: Any = None  # a URDF arm (UrdfArm, joint angles), None if no URDF names it
    arm_values: dict[str, str] | None = None  # {urdf or robot_description: value} of the arm
    arm_origin: str | None = None  # where the arm came from: '--urdf' or '<node> <parameter>'

    @property
    def paper(self) -> bool:
        """Whether this is the paper's arm: no URDF, and the states name joint1, joint2 only."""
        return self.arm is None and self.joints == JOINT_NAMES


@dataclass
class Coverage:
    """The messages per topic a bag counts, how many are readable, the damage found.

    ``expected``: the most its metadata.yaml or its MCAP summaries count; ``problems``: one
    line each.
    """

    expected: dict[str, int]
    readable: dict[str, int]
    problems: list[str] = field(default_factory=list)
    reindex: bool = False  # a file is cut off or has lost its summary: reindex rebuilds it

    def short(self) -> dict[str, tuple[int, int]]:
        """Return (readable, expected) of each topic with fewer messages than counted."""
        return {t: (self.readable.get(t, 0), n) for t, n in self.expected.items()
                if self.readable.get(t, 0) < n}

    @property
    def whole(self) -> bool:
        return not self.problems and not self.short()

    def error(self, path: Path, states_topic: str) -> BagError:
        """Return the one-line error for a bag that is not whole."""
        short = self.short()
        parts = []
        if short:
            first = states_topic if states_topic in short else next(iter(short))
            others = ', '.join(f'{t} {r} of {n}' for t, (r, n) in short.items() if t != first)
            r, n = short[first]
            parts.append(f'{first}: {r} of {n} messages readable'
                         + (f' ({others})' if others else ''))
        if self.problems:
            more = len(self.problems) - 1
            parts.append(self.problems[0] + (f' (and {more} more)' if more else ''))
        hint = '--allow-partial analyses the readable part'
        if self.reindex:  # it takes the bag's directory
            hint += f', or planar_arm reindex {path if path.is_dir() else path.parent} recovers it'
        return BagError(f'damaged bag {path}: {"; ".join(parts)}; {hint}')

    def partial(self, states_topic: str) -> dict[str, Any]:
        """Return ``partial`` of the analysis: the states read of those counted, per topic.

        ``expected`` and ``fraction`` are None when nothing counts the states (a lone .mcap
        file without its summary).
        """
        n = self.expected.get(states_topic)
        r = self.readable.get(states_topic, 0)
        return {'topic': states_topic, 'readable': r, 'expected': n,
                'fraction': r / n if n else None,
                'topics': {t: {'readable': self.readable.get(t, 0), 'expected': e}
                           for t, e in self.expected.items()},
                'problems': list(self.problems)}


def _typestore() -> Any:
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def parameter_value(msg: Any) -> Any:
    """rcl_interfaces/ParameterValue -> a plain Python value (None when not set)."""
    kind = int(msg.type)
    attr = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
            5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
            8: 'double_array_value', 9: 'string_array_value'}.get(kind)
    if attr is None:
        return None
    value = getattr(msg, attr)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, (np.generic,)):
        return value.item()
    return value


def _open_error(path: Path, err: Exception) -> BagError:
    # One line, whatever the library said (YAML errors come with a multi-line excerpt).
    text = ' '.join(str(err).split()) or type(err).__name__
    if len(text) > 240:
        text = text[:237] + '...'
    hint = ''
    if 'magic' in text.lower() or 'truncat' in text.lower() or 'eof' in text.lower():
        hint = (' (truncated or corrupt: a recorder killed before closing leaves the file '
                'without its index)')
    return BagError(f'cannot read bag {path}: {text}{hint}')


def read_bag(path: str | Path, progress: Callable[[int, int], None] | None = None,
             namespace: str = '/', allow_partial: bool = False,
             urdf: str | None = None) -> BagRun:
    """Read the run from a bag; BagError with a one-line reason if that is not possible.

    A bag that is not whole (see the module docstring) is a BagError too, unless
    ``allow_partial``: then its readable messages are read and ``partial`` says how many.
    ``urdf``: the arm's URDF file (``--urdf``), instead of the one the bag names.
    """
    from rosbags.highlevel import AnyReader

    path = Path(path)
    if not path.exists():
        raise BagError(f'no such bag: {path}')
    if path.is_dir() and not (path / 'metadata.yaml').is_file():
        hint = ''
        if any(path.glob('*.mcap')):
            hint = f'; a recording that was not closed is recovered by: planar_arm reindex {path}'
        raise BagError(f'not a rosbag2 bag: {path} is a directory without metadata.yaml{hint}')
    if path.is_file() and path.suffix not in ('.mcap', '.db3', '.bag'):
        raise BagError(f'not a rosbag2 bag: {path} is neither a bag directory nor a .mcap or '
                       '.db3 file')
    states_topic = _resolve(namespace, JOINT_STATES_TOPIC)
    urdf_arm = _option_arm(urdf)  # before the bag is read: a long read, then this error
    checked = _check_mcap(path)
    if checked is not None and not checked[0].whole:
        coverage, files = checked
        if not allow_partial:
            raise coverage.error(path, states_topic)
        source = _intact_source(files, coverage)
        run = _read(path, _storage(path), source, progress, namespace, urdf_arm)
        # a message the check passed may still not deserialize (no checksum to tell)
        coverage.readable.update(run.readable)
        coverage.problems += run.problems
        run.partial = coverage.partial(states_topic)
        return run
    try:
        reader = AnyReader([path], default_typestore=_typestore())
        reader.open()
    except Exception as err:  # rosbags raises several types (and OSError, yaml, sqlite3)
        raise _open_error(path, err) from None
    try:
        pairs: dict[tuple[str, str], int] = {}
        for c in reader.connections:
            pairs[c.topic, c.msgtype] = pairs.get((c.topic, c.msgtype), 0) + c.msgcount
        messages = ((c.topic, c.msgtype, bag_ns, raw) for c, bag_ns, raw in reader.messages())
        source = _Source(_topic_counts(reader), pairs, messages, reader.deserialize)
        run = _read(path, _storage(path), source, progress, namespace, urdf_arm)
    except BagError:
        raise
    except Exception as err:  # a corrupt chunk or message deep inside the file
        raise _open_error(path, err) from None
    finally:
        reader.close()
    # What was read against what the bag counts (for sqlite3 the only check)
    coverage = Coverage({t: v['messages'] for t, v in source.topics.items()}, run.readable,
                        run.problems)
    if not coverage.whole:
        if not allow_partial:
            raise coverage.error(path, states_topic)
        run.partial = coverage.partial(states_topic)
    return run


def _bag_files(path: Path) -> tuple[list[Path], dict[str, int] | None] | None:
    """Return an MCAP bag's files and the messages per topic its metadata.yaml counts.

    None for any other bag, and for a metadata.yaml rosbags would refuse (it says why).
    """
    if path.is_file():
        return ([path], None) if path.suffix == '.mcap' else None
    import yaml
    try:
        info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        if info['storage_identifier'] != 'mcap' or info.get('compression_mode') == 'file':
            return None
        files = [path / PurePath(p).name for p in info['relative_file_paths']]
        counts: dict[str, int] = {}
        for t in info['topics_with_message_count']:
            name = t['topic_metadata']['name']
            counts[name] = counts.get(name, 0) + int(t['message_count'])
    except Exception:  # a malformed metadata.yaml: rosbags' reader names what is wrong
        return None
    return (files, counts) if all(f.is_file() for f in files) else None


def mcap_tools() -> Any:
    """Return :mod:`planar_arm_sim.tools.mcap_check`; BagError if the mcap package is missing.

    rosdep has no key for mcap (PyPI only): an install by rosdep alone lacks it.
    """
    try:
        from planar_arm_sim.tools import mcap_check
    except ImportError as err:
        raise BagError(f'reading MCAP bags needs the mcap package ({err}): pip install '
                       'mcap') from None
    return mcap_check


def _check_mcap(path: Path) -> tuple[Coverage, list[Any]] | None:
    """Check each MCAP file of the bag; None if the bag is not MCAP."""
    found = _bag_files(path)
    if found is None:
        return None
    paths, counts = found
    files = [mcap_tools().check(f) for f in paths]
    readable: dict[str, int] = {}
    summarised: dict[str, int] = {}
    for f in files:
        for cid, channel in f.channels.items():
            readable[channel.topic] = readable.get(channel.topic, 0) + f.kept[cid]
            if f.summary_counts is not None:
                summarised[channel.topic] = (summarised.get(channel.topic, 0)
                                             + f.summary_counts.get(cid, 0))
    expected = dict(counts or {})
    for topic, n in summarised.items():
        expected[topic] = max(n, expected.get(topic, 0))
    coverage = Coverage(expected, readable, [p for f in files for p in f.problems],
                        reindex=any(not f.footer or (f.summary_counts is None and f.chunks)
                                    for f in files))
    return coverage, files


def _intact_source(files: list[Any], coverage: Coverage) -> _Source:
    """Return the intact messages of the files, in log-time order (rosbags' order)."""
    topics: dict[str, dict[str, Any]] = {}
    pairs: dict[tuple[str, str], int] = {}
    for f in files:
        for _, channel in sorted(f.channels.items()):
            msgtype = f.msgtype(channel)
            topics.setdefault(channel.topic, {'type': msgtype,
                                              'messages': coverage.expected.get(channel.topic, 0)})
            pairs[channel.topic, msgtype] = coverage.readable.get(channel.topic, 0)
    wanted = set(TYPES.values())
    messages = [(channel.topic, f.msgtype(channel), msg.log_time, msg.data)
                for f in files for channel, msg in f.messages() if f.msgtype(channel) in wanted]
    messages.sort(key=lambda m: m[2])
    return _Source(topics, pairs, messages, _typestore().deserialize_cdr)


def _topic_counts(reader: Any) -> dict[str, dict[str, Any]]:
    """Return each topic of the bag with its type and message count."""
    topics: dict[str, dict[str, Any]] = {}
    for c in reader.connections:
        entry = topics.setdefault(c.topic, {'type': c.msgtype, 'messages': 0})
        entry['messages'] += c.msgcount
    return topics


@dataclass
class _Source:
    """What :func:`_read` reads.

    The topics, their (topic, type) pairs with their counts, the messages (topic, type, bag
    time in ns, CDR bytes) in bag order, and their decoder.
    """

    topics: dict[str, dict[str, Any]]
    pairs: dict[tuple[str, str], int]
    messages: Iterable[tuple[str, str, int, bytes]]
    deserialize: Callable[[bytes, str], Any]


def _wanted(path: Path, source: _Source, states_topic: str, commands_topic: str,
            namespace: str) -> dict[str, str]:
    """Return the topics analyze reads, with their types; BagError without the states."""
    types = {states_topic: TYPES[JOINT_STATES_TOPIC], commands_topic: TYPES[COMMANDS_TOPIC],
             CLOCK_TOPIC: TYPES[CLOCK_TOPIC],
             PARAMETER_EVENTS_TOPIC: TYPES[PARAMETER_EVENTS_TOPIC]}
    topics = source.topics
    if states_topic not in topics:
        listed = ', '.join(sorted(topics)) or 'none'
        hint = '; pass --namespace for a namespaced pair' if namespace == '/' else ''
        raise BagError(f'{path}: no {states_topic} in this bag (topics: {listed}{hint})')
    if (states_topic, types[states_topic]) not in source.pairs:
        raise BagError(f'{path}: {states_topic} has type '
                       f'{topics[states_topic]["type"]}, expected '
                       f'{TYPES[JOINT_STATES_TOPIC]}')
    return types


def _parameter_records(msg: Any, index: int, bag_ns: int) -> list[ParameterRecord]:
    """Return one record per parameter a ParameterEvent declares, changes or deletes."""
    stamp = _stamp(msg.stamp)
    return [ParameterRecord(index, bag_ns, stamp, msg.node, kind, p.name,
                            None if kind == 'deleted' else parameter_value(p.value))
            for kind, plist in (('declared', msg.new_parameters),
                                ('changed', msg.changed_parameters),
                                ('deleted', msg.deleted_parameters))
            for p in plist]


def _read(path: Path, storage: str, source: _Source,
          progress: Callable[[int, int], None] | None, namespace: str = '/',
          urdf_arm: tuple[Any, dict[str, str]] | None = None) -> BagRun:
    """Read the pair's states, commands, sim time and parameter events from ``source``.

    Every message is counted (``readable``); one that does not deserialize is not, and a line
    in ``problems`` says how many of a topic did not. The states are taken by the names of the
    run's arm (:func:`_find_arm`, :func:`_run_joints`), known once every message is read.
    """
    states_topic = _resolve(namespace, JOINT_STATES_TOPIC)
    commands_topic = _resolve(namespace, COMMANDS_TOPIC)
    # In a namespace, /clock may be another pair's (only one plant publishes it): that pair's
    # own states are its sim time.
    clock_topic = CLOCK_TOPIC if not namespace.strip('/') else None
    types = _wanted(path, source, states_topic, commands_topic, namespace)
    total = sum(n for (topic, msgtype), n in source.pairs.items()
                if types.get(topic) == msgtype)
    every = max(1, math.ceil(total / PROGRESS_STEPS)) if total >= PROGRESS_MIN_MESSAGES else 0

    states: list[_RawState] = []
    clocks: list[tuple[int, float]] = []
    commands: list[tuple[int, np.ndarray]] = []
    params: list[ParameterRecord] = []
    names_seen: dict[tuple[str, ...], tuple[str, ...]] = {}  # each list of names, in order
    readable: dict[str, int] = {}
    broken: dict[tuple[str, str], int] = {}
    i = -1
    for topic, msgtype, bag_ns, raw in source.messages:
        if types.get(topic) != msgtype:
            readable[topic] = readable.get(topic, 0) + 1
            continue
        i += 1
        if every and progress and i and i % every == 0:
            progress(i, total)
        try:
            msg = source.deserialize(raw, msgtype)
        except Exception:  # rosbags raises several types on bytes that are not the type
            broken[topic, msgtype] = broken.get((topic, msgtype), 0) + 1
            continue
        readable[topic] = readable.get(topic, 0) + 1
        if topic == states_topic:
            names = names_seen.setdefault(tuple(msg.name), tuple(msg.name))  # one per list
            states.append(_RawState(i, _stamp(msg.header.stamp), names,
                                    *(_values(a) for a in (msg.position, msg.velocity,
                                                           msg.effort))))
        elif topic == commands_topic:
            commands.append((i, np.asarray(msg.data, dtype=float)))
        elif topic == CLOCK_TOPIC:
            if topic == clock_topic:
                clocks.append((i, _stamp(msg.clock)))
        else:
            params.extend(_parameter_records(msg, i, bag_ns))
    if progress and every:
        progress(total, total)

    arm, arm_values, origin = _find_arm(path, params, namespace, urdf_arm)
    joints = _run_joints(arm, list(names_seen))
    t, order, pos, vel, eff = [], [], [], [], []
    skipped = resent = 0
    for state in states:
        sample = _joint_sample(state, joints)
        if sample is None:
            skipped += 1
            continue
        if t and state.stamp == t[-1] and sample == (pos[-1], vel[-1], eff[-1]):
            resent += 1  # the lockstep plant sent this state again: one sample
            continue
        t.append(state.stamp)
        order.append(state.order)
        pos.append(sample[0])
        vel.append(sample[1])
        eff.append(sample[2])
    if not t:
        need = ', '.join(joints[:-1]) + ' and ' + joints[-1] if len(joints) > 1 else joints[0]
        named = ''
        if arm is not None:
            named = (f': the joints of {arm.name} from {_origin_text(arm_values, origin)}; the '
                     'states name ' + (', '.join(next(iter(names_seen))) if names_seen
                                       else 'no joints'))
        raise BagError(f'{path}: {states_topic} holds no usable sample (need {need} with '
                       f'position, velocity and effort; {skipped} skipped){named}')
    # every sim-time sample in bag order: the states taken and /clock
    timed = sorted([(k, stamp) for k, stamp in zip(order, t)] + clocks)

    t_arr = np.asarray(t)
    # The plant restarted (sim time went back to 0): analyse the last run, say so.
    restarts = np.flatnonzero(np.diff(t_arr) < 0)
    start = int(restarts[-1]) + 1 if restarts.size else 0
    order_arr = np.asarray(order)[start:]
    answers = [(k, data) for k, data in commands if data.shape == (len(joints),)]
    last_command = None
    if answers and answers[-1][0] > order_arr[-1]:
        last_command = answers[-1][1]  # received after the last state: its answer
        if arm is not None:
            last_command = _in_joint_order(last_command, joints, params, namespace)
    return BagRun(path=path, storage=storage, topics=source.topics, t=t_arr[start:],
                  order=order_arr,
                  position=np.asarray(pos)[start:], velocity=np.asarray(vel)[start:],
                  effort=np.asarray(eff)[start:], last_command=last_command,
                  time_order=np.asarray([k for k, _ in timed]),
                  time_sim=np.asarray([stamp for _, stamp in timed]),
                  parameters=params, skipped=skipped, resent=resent,
                  runs_in_bag=int(restarts.size) + 1, namespace=namespace,
                  readable=readable,
                  problems=[f'{n} {topic} message{"s" if n > 1 else ""} not a valid {msgtype}'
                            for (topic, msgtype), n in broken.items()],
                  joints=tuple(joints), arm=arm, arm_values=arm_values, arm_origin=origin)


class _RawState(NamedTuple):
    """One /joint_states message as read: its place in the bag, stamp, names and arrays."""

    order: int
    stamp: float
    names: tuple[str, ...]
    position: list[float]
    velocity: list[float]
    effort: list[float]


def _values(array: Any) -> list[float]:
    return array.tolist() if hasattr(array, 'tolist') else [float(v) for v in array]


def _storage(path: Path) -> str:
    if path.is_dir():
        import yaml
        meta = yaml.safe_load((path / 'metadata.yaml').read_text())
        return str(meta['rosbag2_bagfile_information']['storage_identifier'])
    return {'.mcap': 'mcap', '.db3': 'sqlite3'}.get(path.suffix, path.suffix.lstrip('.'))


def _joint_sample(state: _RawState, joints: Sequence[str]
                  ) -> tuple[list[float], list[float], list[float]] | None:
    """Return (positions, velocities, efforts) of ``joints``, by name; None if not all there."""
    names = list(state.names)
    try:
        idx = [names.index(j) for j in joints]
    except ValueError:
        return None
    arrays = (state.position, state.velocity, state.effort)
    if any(len(a) != len(names) for a in arrays):
        return None
    sample = tuple([float(a[k]) for k in idx] for a in arrays)
    if not all(math.isfinite(v) for a in sample for v in a):
        return None
    return sample


# --- the arm of the run ------------------------------------------------------------------------

def _first_values(params: list[ParameterRecord], namespace: str, node: str) -> dict[str, Any]:
    """Each parameter's first value in the bag (its declaration, if the recorder saw it)."""
    values: dict[str, Any] = {}
    for p in params:
        if (_node_name(p.node) == _resolve(namespace, node) and p.kind != 'deleted'
                and p.name not in values):
            values[p.name] = p.value
    return values


def _option_arm(urdf: str | None) -> tuple[Any, dict[str, str]] | None:
    """Return (the arm of ``--urdf FILE``, {'urdf': FILE}), None without it; UsageError."""
    if urdf is None:
        return None
    from planar_arm_sim.core.presets import urdf_path
    from planar_arm_sim.tools.arguments import load_urdf_arm
    try:
        where = str(urdf_path(urdf))
    except ValueError as err:
        raise UsageError(f'--urdf {urdf}: {err}') from None
    return load_urdf_arm(where), {URDF: urdf}


def _find_arm(path: Path, params: list[ParameterRecord], namespace: str,
              urdf_arm: tuple[Any, dict[str, str]] | None
              ) -> tuple[Any, dict[str, str] | None, str | None]:
    """Return (the run's URDF arm, {parameter: value} naming it, where it came from).

    ``urdf_arm`` (the option ``--urdf``) first, else the plant's ``urdf`` /
    ``robot_description``, else the controller's; (None, None, None) when none names one.
    """
    if urdf_arm is not None:
        return urdf_arm[0], urdf_arm[1], '--urdf'
    for node in (PLANT_NODE, CONTROLLER_NODE):
        name = _resolve(namespace, node)
        values = _first_values(params, namespace, node)
        try:
            source = arm_source(values)
            if source is None:
                continue
            values = {source[0]: source[1]}
            return urdf_arm_from(values), values, f'{name} {source[0]}'
        except ConfigError as err:
            raise BagError(f'{path}: the arm {name} names on /parameter_events: {err} (pass '
                           '--urdf FILE for it)') from None
    return None, None, None


def _run_joints(arm: Any, names_seen: list[tuple[str, ...]]) -> list[str]:
    """Return the joints of the run: the URDF's, else the paper's, else those the states name.

    The paper's when no state names another joint; else the first list of names with another
    (an arm no URDF names).
    """
    if arm is not None:
        return list(arm.joint_names)
    other = [n for n in names_seen if not set(n) <= set(JOINT_NAMES)]
    if not other:
        return list(JOINT_NAMES)
    return list(dict.fromkeys(other[0]))


def _in_joint_order(data: np.ndarray, joints: Sequence[str], params: list[ParameterRecord],
                    namespace: str) -> np.ndarray:
    """Return a command's efforts in ``joints`` order: data[i] is the controller's joints[i]."""
    ctrl_joints = list(_first_values(params, namespace, CONTROLLER_NODE).get('joints') or [])
    if sorted(ctrl_joints) != sorted(joints):
        return data  # the controller's default: the URDF's order
    return np.array([data[ctrl_joints.index(j)] for j in joints])


# --- analysis ----------------------------------------------------------------------------------

def _node_name(node: str) -> str:
    """Return a ParameterEvent's node, fully qualified ('/arm2/planar_arm_controller')."""
    return '/' + node.strip('/')


def change_time(run: BagRun, rec: ParameterRecord) -> tuple[float, str]:
    """(sim time, how it was found) of one parameter record: see the module docstring."""
    if rec.stamp_s <= run.t[-1] + SIM_STAMP_SLACK_S:
        return rec.stamp_s, 'node_clock'
    k = int(np.searchsorted(run.time_order, rec.order, side='right'))
    if k == 0:
        return float(run.t[0]), 'before_first_sample'
    return float(np.max(run.time_sim[:k])), 'receive_order'


def _timeline(run: BagRun, node: str, name: str) -> list[tuple[float, Any]]:
    return [(change_time(run, p)[0], p.value) for p in run.parameters
            if _node_name(p.node) == _resolve(run.namespace, node) and p.name == name
            and p.kind != 'deleted']


def state_gaps(t: np.ndarray) -> tuple[float | None, list[dict[str, Any]]]:
    """Return the step (the median increment of the distinct stamps) and the gaps in them.

    An increment of more than 1.5 steps is a gap of round(increment / step) - 1 states, given
    as {'after_t': s, 'before_t': s, 'missing': n}: the states either side of it.
    """
    steps = np.diff(t)
    dt = float(np.round(np.median(steps), 9)) if steps.size else None
    if not dt:
        return dt, []
    where = np.flatnonzero(steps > 1.5 * dt)
    return dt, [{'after_t': float(t[i]), 'before_t': float(t[i + 1]),
                 'missing': int(np.round(steps[i] / dt)) - 1} for i in where]


def analyze_run(run: BagRun, qd_joint_deg: np.ndarray | None = None,
                controller_node: str = CONTROLLER_NODE) -> dict[str, Any]:
    """Return the simulate --json fields for the run, plus its parameter changes.

    The paper's arm: in its link coordinates, q_d by default the paper's. Any other arm: in
    its joint angles (simulate --urdf's fields), q_d from ``qd_joint_deg`` or the controller's
    ``q_desired`` in the bag, else a BagError saying what to pass.
    """
    qd_times = _timeline(run, controller_node, 'q_desired')
    arm: dict[str, Any] = {}
    if run.paper:
        if qd_joint_deg is not None:
            qd_joint = np.radians(np.asarray(qd_joint_deg, dtype=float))
            qd_source = '--qd-deg'
        elif qd_times:
            # q_desired may change mid-run: the metrics are against the final set-point.
            qd_joint, qd_source = np.asarray(qd_times[-1][1], dtype=float), 'parameter_events'
        else:
            qd_joint, qd_source = np.radians(QD_JOINT_DEG), 'default'
        metrics = metrics_from_joint_states(run.t, run.position, run.velocity, run.effort,
                                            qd_joint, run.last_command)
    else:
        from planar_arm_sim.core.controller import GAIN_COORDINATES
        qd_joint, qd_source = _joint_setpoint(run, qd_joint_deg, qd_times, controller_node)
        metrics = frame_metrics(run.t, run.position, run.velocity, _commands(run), qd_joint,
                                'joint')
        ctrl = _first_values(run.parameters, run.namespace, controller_node)
        arm = {'urdf': (run.arm_values or {}).get(URDF),
               'arm': None if run.arm is None else run.arm.name, 'arm_from': run.arm_origin,
               'joint_names': list(run.joints),
               'gain_coordinates': ctrl.get(GAIN_COORDINATES)}
    dt, gaps = state_gaps(run.t)
    missing = sum(g['missing'] for g in gaps)

    def last(name: str) -> Any:
        values = _timeline(run, controller_node, name)
        return values[-1][1] if values else None

    changes = []
    for p in run.parameters:
        if p.kind == 'declared':
            continue
        time_s, source = change_time(run, p)
        changes.append({'time_s': time_s, 'time_source': source, 'node': p.node,
                        'name': p.name, 'value': p.value, 'deleted': p.kind == 'deleted'})
    parameters: dict[str, dict[str, Any]] = {}
    for p in run.parameters:
        node = parameters.setdefault(p.node, {})
        if p.kind == 'deleted':
            node.pop(p.name, None)
        else:
            node[p.name] = p.value
    return {
        'bag': str(run.path), 'storage': run.storage,
        'law': last('control_law'), **arm, 'kp': last('kp'), 'kv': last('kv'), 'dt': dt,
        'duration': float(run.t[-1] - run.t[0]),
        'q0_joint_deg': np.degrees(run.position[0]).tolist(),
        'qd_joint_deg': np.degrees(qd_joint).tolist(), 'qd_source': qd_source,
        **metrics,
        't_start': float(run.t[0]), 'missing_samples': missing, 'gaps': gaps,
        'skipped_samples': run.skipped, 'resent_samples': run.resent,
        'runs_in_bag': run.runs_in_bag,
        'last_command_recorded': run.last_command is not None,
        'parameter_changes': changes,
        'parameters': parameters,
        'topics': run.topics,
        'partial': run.partial,
    }


def _commands(run: BagRun) -> np.ndarray:
    """Return the command of each state: the next one's effort (metrics_from_joint_states)."""
    tail = run.effort[-1:] if run.last_command is None else run.last_command[None, :]
    return np.vstack([run.effort[1:], tail])


def arm_text(run: BagRun) -> str:
    """Return the arm of a run that is not the paper's, in a few words."""
    joints = f'{len(run.joints)} joints: {", ".join(run.joints)}'
    if run.arm is None:
        return f'arm unknown ({joints}): no URDF in the bag (--urdf FILE names it)'
    return f'arm {run.arm.name} ({joints}) from {_origin_text(run.arm_values, run.arm_origin)}'


def _origin_text(values: dict[str, str] | None, origin: str | None) -> str:
    """Where the arm came from: '--urdf FILE', 'urdf FILE (NODE)' or NODE's robot_description."""
    values = values or {}
    if origin == '--urdf':
        return f'--urdf {values[URDF]}'
    node = str(origin).split()[0]
    if URDF in values:
        return f'urdf {values[URDF]} ({node})'
    return f'the robot_description of {node}'


def _joint_setpoint(run: BagRun, qd_joint_deg: np.ndarray | None,
                    qd_times: list[tuple[float, Any]], controller_node: str
                    ) -> tuple[np.ndarray, str]:
    """(q_d in joint angles, rad; its source) of an arm that is not the paper's; or BagError."""
    n = len(run.joints)
    if qd_joint_deg is not None:
        return np.radians(np.asarray(qd_joint_deg, dtype=float)), '--qd-deg'
    sized = [v for _, v in qd_times if len(v) == n]
    if sized:
        return np.asarray(sized[-1], dtype=float), 'parameter_events'
    joints = f'{n} joints ({", ".join(run.joints)})'
    topic = _resolve(run.namespace, JOINT_STATES_TOPIC)
    if run.arm is None:
        raise BagError(f"{run.path}: {topic} names {joints}, not the paper's "
                       f'{", ".join(JOINT_NAMES)}, and nothing names their arm (no {URDF} or '
                       f'{ROBOT_DESCRIPTION} on /parameter_events): pass --qd-deg with {n} '
                       'joint angles (deg) for their metrics in joint angles, and --urdf FILE '
                       'for the arm')
    sizes = sorted({len(v) for _, v in qd_times})
    found = f' (its q_desired has {" or ".join(map(str, sizes))} values)' if sizes else ''
    raise BagError(f'{run.path}: q_d of the {arm_text(run)} is not in the bag: no q_desired of '
                   f'{_resolve(run.namespace, controller_node)} on /parameter_events{found}; '
                   f'pass --qd-deg with {n} joint angles (deg)')


def parse_setpoint(text: str | None, run: BagRun) -> np.ndarray | None:
    """``--qd-deg`` for the run's joints (the paper's: 2 numbers), deg; None if not given."""
    from planar_arm_sim.controllers.numbers import parse_numbers, parse_vector
    if text is None:
        return None
    if run.paper:
        return parse_vector(text, '--qd-deg')
    n = len(run.joints)
    return parse_numbers(text, '--qd-deg', n,
                         what=f'{n} numbers (one angle per joint: {", ".join(run.joints)})')


# --- the same run offline ----------------------------------------------------------------------

def _start_values(run: BagRun, node: str) -> dict[str, Any]:
    """Each parameter's first value in the bag (its declaration, if the recorder saw it)."""
    return _first_values(run.parameters, run.namespace, node)


def _model(values: dict[str, Any]) -> Any:
    from planar_arm_sim.arm.model import ArmModel, ModelError
    mapping = {k[len(MODEL_PREFIX):]: v for k, v in values.items() if k.startswith(MODEL_PREFIX)}
    try:
        return ArmModel.from_mapping(mapping)
    except (ModelError, TypeError, ValueError) as err:
        raise BagError(f'--compare-offline: the model in the bag is not usable: {err}') from None


def offline_run(run: BagRun, result: dict[str, Any]) -> dict[str, Any]:
    """``planar_arm simulate`` with the parameters found in the bag, from its first state.

    The law, gains, set-point and both models are the values at the start of the bag; the run
    is compared with the bag up to the first change of one of LOOP_PARAMETERS or the model.
    """
    if not run.paper:
        return _offline_joints(run, result)
    from planar_arm_sim.closed_loop.run import run_case
    ctrl = _start_values(run, CONTROLLER_NODE)
    plant = _start_values(run, PLANT_NODE)
    missing = [n for n in ('control_law', 'kp', 'kv') if n not in ctrl]
    if missing:
        raise BagError(f'--compare-offline needs the controller\'s {", ".join(missing)} in the '
                       'bag (/parameter_events): start the recorder before the controller')
    qd_joint = np.asarray(ctrl.get('q_desired', np.radians(QD_JOINT_DEG)), dtype=float)
    dt = result['dt'] or float(plant.get('dt', DEFAULT_DT))
    duration = float(run.t[-1] - run.t[0])
    from planar_arm_sim.arm.integrate import SimulationError
    try:
        traj, _ = run_case(ctrl['control_law'], np.asarray(ctrl['kp'], dtype=float),
                           np.asarray(ctrl['kv'], dtype=float), run.position[0], qd_joint,
                           duration, dt, plant=_model(plant), controller_model=_model(ctrl),
                           dq0_joint=run.velocity[0])
    except (SimulationError, ValueError) as err:
        raise BagError(f'--compare-offline: the offline run stopped: {err}') from None
    t = traj.t + run.t[0]
    until, k, use = _compared(run, result, dt, len(traj.t))
    q_bag = run.position[use] @ JOINT_TO_LINK.T
    err = np.degrees(np.abs(q_bag - traj.q[k[use]]))
    return {
        't': t, 'q_link_deg': np.degrees(traj.q), 'dq_link_deg': np.degrees(traj.dq),
        'u': traj.u,
        'summary': {'law': ctrl['control_law'], 'kp': list(ctrl['kp']), 'kv': list(ctrl['kv']),
                    'qd_joint_deg': np.degrees(qd_joint).tolist(), 'dt': dt,
                    'compared_samples': int(use.sum()), 'compared_until_s': until,
                    'max_abs_error_link_deg': float(err.max()) if err.size else None},
    }


def _compared(run: BagRun, result: dict[str, Any], dt: float, steps: int
              ) -> tuple[float, np.ndarray, np.ndarray]:
    """(until, k, use): the offline sample k of each state, which are compared, up to when.

    Up to the first change of a loop parameter (or the model) of the pair.
    """
    pair = {_resolve(run.namespace, CONTROLLER_NODE), _resolve(run.namespace, PLANT_NODE)}
    changes = [c['time_s'] for c in result['parameter_changes']
               if _node_name(c['node']) in pair
               and (c['name'] in LOOP_PARAMETERS or c['name'].startswith(MODEL_PREFIX))
               and c['time_s'] > run.t[0]]
    until = min(changes) if changes else float(run.t[-1])
    k = np.rint((run.t - run.t[0]) / dt).astype(int)
    use = (run.t <= until + 1e-12) & (k < steps)
    return until, k, use


def _offline_joints(run: BagRun, result: dict[str, Any]) -> dict[str, Any]:
    """:func:`offline_run` for a URDF arm: ``run_urdf_case`` (``simulate --urdf``'s loop).

    The arm in the controller's gain coordinates (``link``: ``link_angles_map``), its law,
    gains and q_d at the start of the bag (q_d: else ``--qd-deg``), the plant's effort limits;
    from the bag's first state. A one-line BagError names what the bag lacks.
    """
    from planar_arm_sim.arm.integrate import SimulationError
    from planar_arm_sim.arm.urdf_model import link_angles_map
    from planar_arm_sim.closed_loop.run import run_urdf_case
    from planar_arm_sim.core.controller import GAIN_COORDINATES
    if run.arm is None:
        raise BagError(f'--compare-offline needs the arm of the run: nothing names the URDF of '
                       f'its joints {", ".join(run.joints)} (no {URDF} or {ROBOT_DESCRIPTION} of '
                       'the plant or the controller on /parameter_events); pass --urdf FILE')
    ctrl = _start_values(run, CONTROLLER_NODE)
    plant = _start_values(run, PLANT_NODE)
    n, name = run.arm.n, run.arm.name
    missing = [p for p in ('control_law', 'kp', 'kv', GAIN_COORDINATES) if p not in ctrl]
    if missing:
        raise BagError(f'--compare-offline needs the controller\'s {", ".join(missing)} in the '
                       'bag (/parameter_events): start the recorder before the controller')
    if 'q_desired' in ctrl:
        qd_joint = np.asarray(ctrl['q_desired'], dtype=float)
    elif result['qd_source'] == '--qd-deg':
        qd_joint = np.radians(result['qd_joint_deg'])
    else:
        raise BagError("--compare-offline needs the controller's q_desired in the bag "
                       f'(/parameter_events), or --qd-deg with {n} joint angles')
    for p, value, size in (('kp', ctrl['kp'], n * n), ('kv', ctrl['kv'], n * n),
                           ('q_desired', qd_joint, n)):
        if len(value) != size:
            raise BagError(f"--compare-offline: the controller's {p} in the bag has "
                           f'{len(value)} values, not the {size} of the {n} joints of {name}')
    if ctrl.get(URDF) or ctrl.get(ROBOT_DESCRIPTION):
        try:
            same = arm_description(ctrl) == arm_description(run.arm_values)
        except ConfigError as err:
            raise BagError(f"--compare-offline: the controller's {err}") from None
        if not same:
            raise BagError(f"--compare-offline: the controller's URDF is not the arm's "
                           f'({arm_text(run)}): the offline loop runs one arm as plant and '
                           'model')
    coordinates = ctrl[GAIN_COORDINATES] or 'joint'
    arm = run.arm if coordinates == 'joint' else urdf_arm_from(run.arm_values,
                                                               link_angles_map(n))
    limits = plant.get('effort_limit')
    limits = None if limits is None or len(limits) != n else np.asarray(limits, dtype=float)
    dt = result['dt'] or float(plant.get('dt', DEFAULT_DT))
    duration = float(run.t[-1] - run.t[0])
    try:
        traj, _ = run_urdf_case(ctrl['control_law'], np.reshape(ctrl['kp'], (n, n)),
                                np.reshape(ctrl['kv'], (n, n)), arm.from_joint(run.position[0]),
                                arm.from_joint(qd_joint, 'q_desired'), duration, dt, arm,
                                dq0=arm.from_joint(run.velocity[0]), effort_limit=limits)
    except (SimulationError, ValueError) as err:  # LawError, ModelError are ValueErrors
        raise BagError(f'--compare-offline: the offline run stopped: {err}') from None
    to_joint = arm.coordinates_to_joint.T  # rows: theta = T^-1 q
    theta, dtheta = traj.q @ to_joint, traj.dq @ to_joint
    until, k, use = _compared(run, result, dt, len(traj.t))
    err = np.degrees(np.abs(run.position[use] - theta[k[use]]))
    return {
        't': traj.t + run.t[0], 'q_joint_deg': np.degrees(theta),
        'dq_joint_deg': np.degrees(dtheta), 'u': traj.u,
        'summary': {'law': ctrl['control_law'], 'kp': list(ctrl['kp']), 'kv': list(ctrl['kv']),
                    'gain_coordinates': ctrl[GAIN_COORDINATES],
                    'qd_joint_deg': np.degrees(qd_joint).tolist(), 'dt': dt,
                    'compared_samples': int(use.sum()), 'compared_until_s': until,
                    'max_abs_error_joint_deg': float(err.max()) if err.size else None},
    }


# --- figure ------------------------------------------------------------------------------------

def plot_run(run: BagRun, result: dict[str, Any], path: str | Path,
             offline: dict[str, Any] | None = None) -> Any:
    """q, q' (deg, deg/s) and U (N m) against t as in the paper's Figs. 2-8.

    q_d (dashed), the settle band around it and the settle time, the parameter changes
    (dash-dot), and the offline run with the bag's parameters (dotted) when given. The paper's
    arm in its link angles, any other arm in its joint angles (every joint, named).
    """
    if run.paper:
        q = np.degrees(run.position @ JOINT_TO_LINK.T)
        dq = np.degrees(run.velocity @ JOINT_TO_LINK.T)
        names, frame = None, 'link'
    else:
        q, dq = np.degrees(run.position), np.degrees(run.velocity)
        names, frame = list(run.joints), 'joint'
    # Command of sample k = effort of sample k + 1 (see metrics_from_joint_states).
    u = _commands(run)
    fig, axes = figures.three_panels()
    figures.plot_states(axes, run.t, q, dq, u, names=names)
    _plot_setpoint(axes[0], run, result, _timeline(run, CONTROLLER_NODE, 'q_desired'))
    if offline is not None:
        series = (offline[f'q_{frame}_deg'], offline[f'dq_{frame}_deg'], offline['u'])
        for ax, values in zip(axes, series):
            for i in range(values.shape[1]):
                ax.plot(offline['t'], values[:, i], color='black', ls=':', lw=1.3,
                        label='offline (simulate)' if i == 0 else None)
    changes = [c for c in result['parameter_changes']
               if run.t[0] <= c['time_s'] <= run.t[-1] and c['name'] != 'use_sim_time']
    for k, c in enumerate(changes):
        for ax in axes:
            ax.axvline(c['time_s'], color='black', ls='-.', lw=0.9, alpha=0.7)
        if k < 8:
            axes[0].annotate(c['name'], (c['time_s'], 1.0),
                             xycoords=('data', 'axes fraction'), xytext=(2, -2 - 10 * (k % 4)),
                             textcoords='offset points', fontsize='x-small', va='top')
    figures.finish(axes, run.t, 'sim time [s]')
    law = result['law'] or 'law unknown (no /parameter_events)'
    if not run.paper:
        law += f' on {run.arm.name if run.arm is not None else "an arm no URDF names"}'
    gains = '' if result['kp'] is None else f'\n$K_p$ {result["kp"]}, $K_v$ {result["kv"]}'
    if result['kp'] is not None and not run.paper:  # n x n each: a line each
        gains = f'\n$K_p$ {result["kp"]}\n$K_v$ {result["kv"]}'
    offline_text = ''
    if offline is not None:
        worst = offline['summary'][f'max_abs_error_{frame}_deg']
        offline_text = '\noffline run: dotted'
        if worst is not None:
            offline_text += f', max |q - q_offline| = {worst:.2g}°'
    fig.suptitle(f'{run.path.name}: {law}{gains}'
                 + (f'\n{len(changes)} parameter change(s), dash-dot lines' if changes else '')
                 + offline_text)
    figures.save(fig, path)
    return fig


def _plot_setpoint(ax: Any, run: BagRun, result: dict[str, Any],
                   qd_times: list[tuple[float, Any]]) -> None:
    """q_d (dashed), the settle band around it (shaded) and the settle time."""
    band = result['settle_band_deg']
    n = len(run.joints)
    frame = 'link' if run.paper else 'joint'
    names = [None] * n if run.paper else list(run.joints)
    qd_times = [(tq, v) for tq, v in qd_times if len(v) == n]
    if result['qd_source'] == 'parameter_events' and len(qd_times) > 1:
        times = [max(run.t[0], tq) for tq, _ in qd_times] + [run.t[-1]]
        to_frame = JOINT_TO_LINK if run.paper else np.eye(n)
        values_deg = [np.degrees(to_frame @ np.asarray(v, dtype=float)) for _, v in qd_times]
        for i in range(n):
            values = np.array([v[i] for v in values_deg] + [values_deg[-1][i]])
            label = f'$q_{{d{i + 1}}}$' if names[i] is None else f'{names[i]} $q_d$'
            ax.step(times, values, where='post', color=figures.color(i), ls='--', lw=1.0,
                    label=label)
            ax.fill_between(times, values - band, values + band, step='post',
                            color=figures.color(i), alpha=0.12, lw=0,
                            label=f'±{band:g}° settle band' if i == n - 1 else None)
    else:
        q_d = result[f'q_desired_{frame}_deg']
        for i in range(n):
            figures.setpoint_line(ax, i, q_d[i], names[i])
            ax.axhspan(q_d[i] - band, q_d[i] + band, color=figures.color(i), alpha=0.12, lw=0,
                       label=f'±{band:g}° settle band' if i == n - 1 else None)
    settle = result['settle_time_s']
    if settle is not None:
        ax.axvline(settle, color='tab:green', ls='--', lw=1.0,
                   label=f'settled at {settle:.3f} s')


# --- command line ------------------------------------------------------------------------------

def _progress(done: int, total: int) -> None:
    print(f'analyze: {100 * done // total:3d}% ({done}/{total} messages)', file=sys.stderr,
          flush=True)


def _seconds(t: float) -> str:
    """Return a time in s to the nanosecond, without trailing zeros ('1.234')."""
    return f'{t:.9f}'.rstrip('0').rstrip('.')


def partial_lines(partial: dict[str, Any]) -> list[str]:
    """Say which part of a damaged bag the analysis covers: the first line, then the rest."""
    if partial['fraction'] is None:
        lines = [f'partial bag: {partial["readable"]} {partial["topic"]} messages readable, of '
                 'a number nothing in the bag counts']
    else:
        lines = [f'partial bag: {partial["readable"]} of {partial["expected"]} '
                 f'{partial["topic"]} messages ({100 * partial["fraction"]:.1f} %) readable']
    others = [f'{t} {c["readable"]} of {c["expected"]}' for t, c in partial['topics'].items()
              if t != partial['topic'] and c['readable'] < c['expected']]
    if others:
        lines.append(f'  also short: {", ".join(others)}')
    lines += [f'  damage: {p}' for p in partial['problems']]
    return lines


def print_summary(out: dict[str, Any], arm: str | None = None) -> None:
    """Print the analysis; ``arm``: the arm in a few words (an arm that is not the paper's)."""
    r = lambda v: np.round(v, 4).tolist()  # noqa: E731
    if out['partial'] is not None:
        print('\n'.join(partial_lines(out['partial'])))
    print(f'{out["bag"]} ({out["storage"]}): {out["samples"]} states, t = {out["t_start"]:.3f} '
          f'.. {out["t_final"]:.3f} s, dt = {out["dt"]} s, law {out["law"] or "unknown"}')
    if arm is not None:
        print(f'  {arm}')
    if out['kp'] is not None:
        print(f'  Kp {out["kp"]}, Kv {out["kv"]}')
    print(f'  q_d = {r(out["qd_joint_deg"])} deg (joint) from {out["qd_source"]}')
    print('\n'.join(summary_lines(out) if arm is None else joint_summary_lines(out)))
    for g in out['gaps'][:MAX_GAP_LINES]:
        states = 'states' if g['missing'] > 1 else 'state'
        print(f'  warning: {g["missing"]} {states} missing from the bag between '
              f't = {_seconds(g["after_t"])} s and t = {_seconds(g["before_t"])} s')
    if len(out['gaps']) > MAX_GAP_LINES:
        print(f'  ... and {len(out["gaps"]) - MAX_GAP_LINES} more '
              f'({out["missing_samples"]} states missing in all)')
    print(f'  parameter changes: {len(out["parameter_changes"])}')
    for c in out['parameter_changes']:
        print(f'    t = {c["time_s"]:.6f} s ({c["time_source"]}): {c["node"]} {c["name"]} = '
              f'{"(deleted)" if c["deleted"] else c["value"]}')


HELP = 'metrics, parameter changes and figure of a rosbag2 bag'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='BAG_DIR', help='rosbag2 directory (MCAP or sqlite3)')
    parser.add_argument('--json', action='store_true',
                        help='the simulate --json fields, and more')
    parser.add_argument('--plot', metavar='FILE.png', help="draw q, q' and U against sim time, "
                        'with q_d, the settle band and the settle time')
    parser.add_argument('--compare-offline', action='store_true',
                        help='also run simulate with the parameters found in the bag, from its '
                        'first state: the largest difference (and a dotted overlay with --plot)')
    parser.add_argument('--qd-deg', help='set-point, joint deg, one per joint (default: the '
                        "controller's q_desired from /parameter_events, else for the paper's "
                        f'arm {QD_JOINT_DEG[0]:g},{QD_JOINT_DEG[1]:g})')
    parser.add_argument('--urdf', metavar='FILE', help="the arm's URDF (a path or package://; "
                        "default: the plant's or the controller's urdf or robot_description "
                        'from /parameter_events): its joints, in joint angles')
    parser.add_argument('--namespace', type=namespace_arg, default='/',
                        help='the pair to analyse: <ns>/joint_states, <ns>/effort_controller/'
                        'commands and the parameters of <ns>/planar_arm_controller (default /)')
    parser.add_argument('--allow-partial', action='store_true',
                        help='analyse a damaged bag (fewer messages readable than it counts): '
                        'its intact messages, the first line saying how many (default: an '
                        'error naming what is missing)')


def main(args: argparse.Namespace) -> int:
    """``planar_arm analyze``; BagError / ValueError reach cli.main as exit code 2."""
    from planar_arm_sim.errors import EXIT_OK
    from planar_arm_sim.tools.output import dump_json
    from planar_arm_sim.core.paths import output_path

    if args.plot is not None:  # before the bag is read: a long read, then no figure
        output_path(args.plot, '--plot')
    run = read_bag(args.bag, progress=_progress, namespace=getattr(args, 'namespace', '/'),
                   allow_partial=getattr(args, 'allow_partial', False),
                   urdf=getattr(args, 'urdf', None))
    if run.runs_in_bag > 1:
        print(f'analyze: warning: sim time restarts {run.runs_in_bag - 1} time(s) in this bag; '
              'analysing the last run', file=sys.stderr)
    out = analyze_run(run, parse_setpoint(args.qd_deg, run))
    offline = offline_run(run, out) if args.compare_offline else None
    if offline is not None:
        out['offline'] = offline['summary']
    if args.plot is not None:
        plot_run(run, out, args.plot, offline)
    if args.json:
        print(dump_json(out))
    else:
        print_summary(out, None if run.paper else arm_text(run))
        if offline is not None:
            o = offline['summary']
            if run.paper:
                worst, what = o['max_abs_error_link_deg'], 'simulate'
            else:
                worst, what = o['max_abs_error_joint_deg'], 'simulate --urdf'
            print(f'  offline run ({what}, the start parameters in the bag): max |q - '
                  f'q_offline| = {"n/a" if worst is None else f"{worst:.3g}"} deg over '
                  f'{o["compared_samples"]} states up to t = {o["compared_until_s"]:.3f} s')
        if args.plot is not None:
            print(f'  figure: {args.plot}')
    return EXIT_OK
