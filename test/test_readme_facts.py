"""README.md's tables against the code: QoS per topic, the nodes' parameters, the exit codes.

The QoS facts are read from the nodes themselves (every publisher and subscription a plant and
a controller create, with the profile they were created with), so a node that switches a
profile, or a README row edited by hand, fails here. Each check is also run on a mutated copy
of its table, which it must reject.
"""

from __future__ import annotations

import math
from pathlib import Path
import re

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from planar_arm_sim import errors
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.presets import load_case
from planar_arm_sim.nodes.controller_node import ControllerNode
from planar_arm_sim.nodes.plant_node import PlantNode
from planar_arm_sim.nodes.ros_common import RECORD_QOS

README = Path(__file__).resolve().parent.parent / 'README.md'
NODES = {'plant': PlantNode, 'controller': ControllerNode}
RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
               'best-effort': ReliabilityPolicy.BEST_EFFORT}
DURABILITY = {'transient-local': DurabilityPolicy.TRANSIENT_LOCAL,
              'volatile': DurabilityPolicy.VOLATILE}
QOS = re.compile(r'^(reliable|best-effort), (transient-local|volatile), keep-last (\d+)')


def table(text: str, header: str, after: str = '') -> list[list[str]]:
    """Return the rows (cells stripped) of the Markdown table whose header line is ``header``.

    The first such table after the line starting with ``after``.
    """
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(after)) if after else 0
    i = lines.index(header, start)
    rows = []
    for line in lines[i + 2:]:  # past the header and the |---| line
        if not line.startswith('|'):
            break
        rows.append([c.strip() for c in re.split(r'(?<!\\)\|', line.strip())[1:-1]])
    return rows


def name_of(cell: str) -> str:
    """Return the name first in backquotes in a cell: '`joint_states` (...)': joint_states."""
    return re.search(r'`([^`]+)`', cell).group(1)


def resolved(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic  # the root namespace


def msg_type(cls) -> str:
    """Return a message class's ROS name: sensor_msgs/msg/JointState."""
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


def qos_of(profile) -> tuple:
    return profile.reliability, profile.durability, profile.depth


def words(qos: tuple) -> str:
    """Return (reliability, durability, depth) as the README writes it."""
    reliability = next(k for k, v in RELIABILITY.items() if v == qos[0])
    durability = next(k for k, v in DURABILITY.items() if v == qos[1])
    return f'{reliability}, {durability}, keep-last {qos[2]}'


def readme_qos(cell: str, rows_qos: dict[str, tuple]) -> tuple:
    """Return (reliability, durability, depth) a QoS cell states; 'as `/x`' is row x's."""
    m = QOS.match(cell)
    if m:
        return RELIABILITY[m[1]], DURABILITY[m[2]], int(m[3])
    like = re.match(r'as `([^`]+)`', cell)
    assert like, f'cannot read the QoS cell {cell!r}'
    return rows_qos[resolved(like[1])]


@pytest.fixture(scope='module')
def nodes():
    """Make a plant and a controller with their defaults, root namespace; never spun."""
    import os
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    made = {}
    try:
        for key, cls in NODES.items():
            made[key] = cls(context=context)
        yield made
    finally:
        for node in made.values():
            node.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.fixture(scope='module')
def endpoints(nodes):
    """Return what each node creates: {node: {'pub'|'sub': {topic: (type, QoS)}}}."""
    return {key: {'pub': {p.topic_name: (msg_type(p.msg_type), qos_of(p.qos_profile))
                          for p in node.publishers},
                  'sub': {s.topic_name: (msg_type(s.msg_type), qos_of(s.qos_profile))
                          for s in node.subscriptions}}
            for key, node in nodes.items()}


def undocumented(endpoints, kind: str, documented: dict[str, set[str]]) -> list[str]:
    """Return the topics a node publishes (``kind`` 'pub') or reads ('sub') no row names."""
    verb = {'pub': 'publishes', 'sub': 'reads'}[kind]
    return [f'{topic}: the {key} {verb} it, the README table does not list it'
            for key, found in endpoints.items()
            for topic in sorted(set(found[kind]) - documented[key])]


def writer_mismatches(rows: list[list[str]], endpoints) -> list[str]:
    """Compare the README's topic table (topic | type | from | QoS) with the nodes' writers."""
    bad, documented, rows_qos = [], {k: set() for k in NODES}, {}
    for topic_cell, type_cell, from_cell, qos_cell in rows:
        topic = resolved(name_of(topic_cell))
        want_qos = readme_qos(qos_cell, rows_qos)
        rows_qos[topic] = want_qos
        writers = list(NODES) if from_cell == 'every node' else [
            k for k in NODES if re.search(rf'\b{k}\b', from_cell)]
        if not writers:
            bad.append(f'{topic}: no node of {list(NODES)} in {from_cell!r}')
        for key in writers:
            documented[key].add(topic)
            got = endpoints[key]['pub'].get(topic)
            if got is None:
                bad.append(f'{topic}: the {key} publishes no such topic')
                continue
            if got[0] != type_cell:
                bad.append(f'{topic} ({key}): README type {type_cell}, code {got[0]}')
            if got[1] != want_qos:
                bad.append(f'{topic} ({key}): README {words(want_qos)}, code {words(got[1])}')
    return bad + undocumented(endpoints, 'pub', documented)


def reader_mismatches(rows: list[list[str]], endpoints) -> list[str]:
    """Compare the README's reader table (reader | topic | QoS) with the nodes' readers."""
    bad, documented = [], {k: set() for k in NODES}
    for reader, topic_cell, qos_cell in rows:
        if reader == 'recorder':  # its QoS is adapted to the writers', its depth fixed
            depth = re.search(r'keep-last (\d+)', qos_cell)
            if depth is None or int(depth[1]) != RECORD_QOS.depth:
                bad.append(f'recorder: README {qos_cell!r}, code keep-last {RECORD_QOS.depth}')
            continue
        topic = resolved(name_of(topic_cell))
        documented[reader].add(topic)
        want = readme_qos(qos_cell, {})
        got = endpoints[reader]['sub'].get(topic)
        if got is None:
            bad.append(f'{topic}: the {reader} has no reader of it')
        elif got[1] != want:
            bad.append(f'{topic} ({reader} reader): README {words(want)}, code {words(got[1])}')
    return bad + undocumented(endpoints, 'sub', documented)


def test_readme_topic_qos_table_is_what_the_nodes_publish_with(endpoints):
    rows = table(README.read_text(encoding='utf-8'), '| topic | type | from | QoS |')
    assert len(rows) >= 5
    assert writer_mismatches(rows, endpoints) == []


def test_readme_reader_qos_table_is_what_the_nodes_subscribe_with(endpoints):
    rows = table(README.read_text(encoding='utf-8'), '| reader | topic | QoS |')
    assert {r[0] for r in rows} == {'plant', 'controller', 'recorder'}
    assert reader_mismatches(rows, endpoints) == []


def test_the_qos_checks_reject_a_mutated_table(endpoints):
    text = README.read_text(encoding='utf-8')
    writers = table(text, '| topic | type | from | QoS |')
    mutated = [list(r) for r in writers]
    mutated[0][3] = mutated[0][3].replace('keep-last 5000', 'keep-last 100')  # the old README
    mutated[2][3] = mutated[2][3].replace('volatile', 'transient-local')      # /clock
    mutated[1][1] = 'std_msgs/msg/Float64'
    bad = writer_mismatches(mutated[:-1], endpoints)  # and /diagnostics left out
    # /joint_states and /end_effector ("as /joint_states"), /clock, the type, /diagnostics twice
    assert len(bad) == 6, bad
    assert '/joint_states (plant): README reliable, volatile, keep-last 100, code ' \
        'reliable, volatile, keep-last 5000' in bad, bad
    assert any(b.startswith('/end_effector (plant)') for b in bad), bad
    assert any(b.startswith('/clock (plant)') for b in bad), bad
    assert any('README type std_msgs/msg/Float64' in b for b in bad), bad
    assert sum(b.startswith('/diagnostics: the ') for b in bad) == 2, bad

    readers = [list(r) for r in table(text, '| reader | topic | QoS |')]
    row = next(r for r in readers if r[0] == 'controller' and 'joint_states' in r[1])
    row[2] = row[2].replace('keep-last 1', 'keep-last 5000')
    assert reader_mismatches(readers, endpoints) == [
        '/joint_states (controller reader): README reliable, volatile, keep-last 5000, code '
        'reliable, volatile, keep-last 1']


# --- exit codes ------------------------------------------------------------------------------

# What the README's "Exit codes:" sentence calls each code, and the constant in errors.py.
EXIT_MEANING = {'accepted/ok': 'EXIT_OK', 'refused by the conditions': 'EXIT_REFUSED',
                'bad input': 'EXIT_BAD_INPUT', 'the simulation stopped': 'EXIT_DIVERGED'}


def exit_mismatches(sentence: str) -> list[str]:
    """Compare 'Exit codes: 0 accepted/ok, 1 ..., 2 ... (...), 3 ...' with errors.py."""
    plain = re.sub(r'\([^)]*\)', '', sentence.split(':', 1)[1]).strip(' .')
    stated = {m[2].strip(): int(m[1]) for m in re.finditer(r'(\d+) ([^,]+)', plain)}
    bad = [f'README says {code} for {what!r}; errors.{EXIT_MEANING[what]} = '
           f'{getattr(errors, EXIT_MEANING[what])}'
           for what, code in stated.items()
           if what in EXIT_MEANING and getattr(errors, EXIT_MEANING[what]) != code]
    bad += [f'README names no exit code for {what!r}' for what in EXIT_MEANING
            if what not in stated]
    return bad


def exit_sentence(text: str) -> str:
    """Return the README's sentence 'Exit codes: ...' (up to its full stop), on one line."""
    start = text.index('\nExit codes: ') + 1
    return ' '.join(text[start:text.index('\n\n', start)].split()).split('. ')[0]


def test_readme_exit_codes_are_errors_py():
    assert exit_mismatches(exit_sentence(README.read_text(encoding='utf-8'))) == []


def test_the_exit_code_check_rejects_a_mutated_sentence():
    sentence = exit_sentence(README.read_text(encoding='utf-8'))
    assert exit_mismatches(sentence.replace('3 the simulation', '4 the simulation')) == [
        "README says 4 for 'the simulation stopped'; errors.EXIT_DIVERGED = 3"]
    assert exit_mismatches(sentence.replace('2 bad input', '2 wrong input')) == [
        "README names no exit code for 'bad input'"]


# --- the nodes' parameters ---------------------------------------------------------------------

def number(text: str) -> float:
    """Return a number as the README writes it: 0.001, 1000, π/2, −3π/4."""
    text = text.strip().replace('−', '-')
    m = re.fullmatch(r'(-?\d*)π(?:/(\d+))?', text)
    if m:
        factor = {'': 1.0, '-': -1.0}.get(m[1], None)
        return (float(m[1]) if factor is None else factor) * math.pi / float(m[2] or 1)
    return float(text)


def readme_default(cell: str, name: str):
    """Return the default a parameter row states, as the node would hold it."""
    text = cell.replace('*', '').replace('`', '').strip()
    if text == 'Table 1':
        return getattr(ArmModel(), name.split('.', 1)[1])
    if text.startswith('Fig. 4:'):  # the paper's Fig. 4 case (107a), (107b)
        return [float(x) for x in getattr(load_case('fig4'), name)]
    if text in ('true', 'false'):
        return text == 'true'
    if text == "''":
        return ''
    if text.startswith('['):
        return [number(x) for x in text.strip('[]').split(',')]
    try:
        return number(text)
    except ValueError:
        return text  # a string: lockstep, base_link, pd_desired_gravity


def parameter_rows(rows: list[list[str]], declared: set[str]) -> dict[str, tuple]:
    """{name: (default cell, description cell)}; `model.m1 … model.g` means every model.*."""
    out = {}
    for names, default, what in rows:
        listed = re.findall(r'`([^`]+)`', names)
        if '…' in names:  # a range of names: model.m1 … model.g
            prefix = listed[0].split('.')[0] + '.'
            listed = sorted(n for n in declared if n.startswith(prefix))
        for n in listed:
            out[n] = (default, what)
    return out


def parameter_mismatches(rows: list[list[str]], node) -> list[str]:
    own = {n for n in node._parameters if n not in ('use_sim_time',
                                                    'start_type_description_service')}
    documented = parameter_rows(rows, own)
    bad = [f'{n}: declared by {node.get_name()}, not in its README table'
           for n in sorted(own - set(documented))]
    for n, (default_cell, what) in documented.items():
        if not node.has_parameter(n):
            bad.append(f'{n}: in the README table, not declared by {node.get_name()}')
            continue
        want, got = readme_default(default_cell, n), node.get_parameter(n).value
        got = list(got) if hasattr(got, 'tolist') or isinstance(got, list) else got
        if want != got and not (isinstance(want, list) and len(want) == len(got) and all(
                math.isclose(a, b, rel_tol=1e-12) for a, b in zip(want, got))):
            bad.append(f'{n}: README default {default_cell!r}, code {got!r}')
        read_only = node.describe_parameter(n).read_only
        if ('(read-only' in what) != read_only:
            bad.append(f'{n}: README says {"" if "(read-only" in what else "not "}read-only, '
                       f'code read_only={read_only}')
    return bad


HEADINGS = {'plant': '### Plant', 'controller': '### Controller'}


@pytest.mark.parametrize('key', list(NODES))
def test_readme_parameter_tables_are_the_nodes_defaults_and_read_only_flags(nodes, key):
    rows = table(README.read_text(encoding='utf-8'), '| parameter | default | |', HEADINGS[key])
    assert parameter_mismatches(rows, nodes[key]) == []


def test_the_parameter_check_rejects_a_mutated_table(nodes):
    rows = [list(r) for r in table(README.read_text(encoding='utf-8'),
                                   '| parameter | default | |', HEADINGS['plant'])]
    for row in rows:
        if row[0] == '`dt`':
            row[1] = '0.01'
        if row[0] == '`publish_clock`':
            row[2] = row[2].replace('(read-only)', '')
    rows = [r for r in rows if r[0] != '`frame_id`']
    assert parameter_mismatches(rows, nodes['plant']) == [
        'frame_id: declared by planar_arm_plant, not in its README table',
        "dt: README default '0.01', code 0.001",
        'publish_clock: README says not read-only, code read_only=True']
