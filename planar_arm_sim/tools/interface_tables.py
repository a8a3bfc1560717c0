"""``make interfaces``: the README's interface tables, generated from the code.

Parameters come from the nodes' tables (``PLANT_PARAMETERS`` in ``core/plant.py``,
``CONTROLLER_PARAMETERS`` in ``core/controller.py``, ``MODEL_PARAMETERS`` in ``core/params.py``,
with their types, defaults, ranges and read-only flags); topics, QoS and services from the nodes
themselves (a plant and a controller built on a ROS domain of their own, loopback only, as
``make node-graph`` does), the recorder's from its QoS profiles; exit codes from ``errors.py``.
Each table sits in README.md between ``<!-- BEGIN generated: NAME -->`` and
``<!-- END generated: NAME -->``; ``--check`` rewrites nothing and fails with a diff.
"""

from __future__ import annotations

import contextlib
import difflib
from pathlib import Path
import re
from typing import Any, Iterable, Iterator, Mapping, NamedTuple, Sequence

from planar_arm_sim import errors
from planar_arm_sim.core.controller import CONTROLLER_PARAMETERS
from planar_arm_sim.core.names import (
    ACK_TOPIC, CLOCK_TOPIC, COMMANDS_TOPIC, DIAGNOSTICS_TOPIC, END_EFFECTOR_TOPIC,
    JOINT_STATES_TOPIC, PARAMETER_EVENTS_TOPIC, resolve, TOPIC_TYPES)
from planar_arm_sim.core.params import (
    DOUBLE, DOUBLE_ARRAY, MODEL_PREFIX, ParameterSpec, ROBOT_DESCRIPTION, STRING_ARRAY, URDF)
from planar_arm_sim.core.plant import PLANT_PARAMETERS
from planar_arm_sim.errors import exact

REPO = Path(__file__).resolve().parents[2]
README = REPO / 'README.md'
COMMAND = 'make interfaces'
BEGIN = '<!-- BEGIN generated: {} -->'
END = '<!-- END generated: {} -->'

# What each topic carries: one line a user reads beside its type and QoS.
TOPIC_NOTES = {
    JOINT_STATES_TOPIC: 'joint1, joint2: angles, velocities and the effort applied over the '
                        'step; stamped with sim time, once per step',
    COMMANDS_TOPIC: "[u1, u2]: the joint torques of the controller's `joints` in that order "
                    '(joint1, joint2), N m; `layout.dim[0].label` names the state it answers; '
                    'all-NaN: no command',
    CLOCK_TOPIC: 'sim time, at `clock_publish_rate` (global: one plant per graph)',
    END_EFFECTOR_TOPIC: 'the tip by forward kinematics in `frame_id`, same stamp as the state',
    DIAGNOSTICS_TOPIC: 'counters, mode, timing, duplicates on the graph (global)',
    PARAMETER_EVENTS_TOPIC: "rclpy's parameter events (the controller stamps them in sim time)",
    ACK_TOPIC: '`frame_id` a states topic, `stamp` the newest state on it in the bag (for a '
               'commands topic: the newest state answered, -1 ns before the first); read by a '
               'plant with `recorders`',
}
# What each service does.
SERVICE_NOTES = {
    'reset': 'back to the initial state; sim time keeps increasing',
    'pause': 'stop stepping (both modes); no sim time passes',
    'unpause': 'resume stepping',
    'validate_gains': 'check a parameter set against the conditions without applying it '
                      '(the reason in the result)',
}
# rclpy's own services, on every node: left out of the tables and the node graph.
STANDARD_SERVICES = ('describe_parameters', 'get_parameter_types', 'get_parameters',
                     'get_type_description', 'list_parameters', 'set_parameters',
                     'set_parameters_atomically')
# Endpoints rclpy gives every node, not listed per node.
RCLPY_TOPICS = ('/rosout',)
# Each exit code: what it means, and which executables return it.
EXIT_NOTES = {
    'EXIT_OK': 'accepted / ok; the nodes also on SIGINT and SIGTERM',
    'EXIT_REFUSED': 'refused by the conditions; a node cannot start; `reproduce`: a case '
                    'disagrees with the paper; the recorder could not write its bag',
    'EXIT_MISMATCH': None, 'EXIT_FAILED': None,  # aliases of EXIT_REFUSED
    'EXIT_BAD_INPUT': 'bad input: one line naming the value and the limit, no traceback',
    'EXIT_DIVERGED': 'the simulation stopped (non-finite state or command)',
    'EXIT_SIGNAL_BASE': '`planar_arm` stopped by signal N: 128 + N (130 SIGINT, 143 SIGTERM)',
}
# The docs page of each planar_arm command.
COMMAND_PAGES = {'validate': 'docs/validator.md', 'simulate': 'docs/cli.md',
                 'reproduce': 'docs/paper.md', 'demo': 'docs/cli.md',
                 'analyze': 'docs/recording.md', 'reindex': 'docs/recording.md',
                 'bench': 'docs/performance.md', 'sweep': 'docs/performance.md'}


class Endpoint(NamedTuple):
    """One topic a node writes or reads, as the table shows it."""

    node: str
    direction: str  # 'pub' or 'sub'
    topic: str      # as names.py spells it: node-relative unless global
    type: str
    qos: str


# --- cells -------------------------------------------------------------------------------------

def _number(x: float) -> str:
    return exact(x)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return f'`{str(value).lower()}`'
    if isinstance(value, str):
        return f'`{value}`' if value else "`''`"
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(f'`{x}`' if isinstance(x, str) else f'{x:.6g}'
                               for x in value) + ']'
    return _number(value)


def _range(spec: ParameterSpec) -> str:
    parts = []
    if spec.choices:
        parts.append(' | '.join(f'`{c}`' for c in spec.choices))
    if spec.type == DOUBLE_ARRAY:
        parts.append(f'{spec.size} doubles')
    if spec.type == STRING_ARRAY:
        parts.append(f'{spec.size} distinct non-empty names')
    if spec.bounds:
        low, high = spec.bounds
        unit = f' {spec.unit}' if spec.unit else ''
        each = 'each ' if spec.type == DOUBLE_ARRAY else ''
        parts.append(f'{each}in [{_number(low)}, {_number(high)}]{unit}')
    if spec.constraints:
        parts.append(spec.constraints)
    return '; '.join(parts) or '—'


def _cell(text: str) -> str:
    """Escape what Markdown would read as a cell border or an HTML tag (<prefix>)."""
    return re.sub(r'<(?=[A-Za-z/])', '&lt;', text.replace('|', '\\|'))


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
    return lines


# --- the tables ----------------------------------------------------------------------------

def parameter_table(specs: Sequence[ParameterSpec]) -> list[str]:
    """Return a node's parameters as a Markdown table; its model.* collapse into one row."""
    arm = [s for s in specs if s.name in (URDF, ROBOT_DESCRIPTION)]
    rows = [_arm_row(arm)] if arm else []
    rows += [[f'`{s.name}`', s.type, _value(s.default), _cell(_range(s)),
              'yes' if s.read_only else 'no', _cell(s.description)]
             for s in specs if not s.name.startswith(MODEL_PREFIX) and s not in arm]
    model = [s for s in specs if s.name.startswith(MODEL_PREFIX)]
    if model:
        rows.append(_model_row(model))
    return _table(('parameter', 'type', 'default', 'range', 'read-only', 'description'), rows)


def _arm_row(arm: Sequence[ParameterSpec]) -> list[str]:
    """Return urdf and robot_description as one row: two spellings of the one arm."""
    urdf, text = arm
    assert urdf.read_only and text.read_only and urdf.default == text.default == ''
    return [f'`{urdf.name}`, `{text.name}`', urdf.type, _value(urdf.default),
            _cell(urdf.constraints), 'yes',
            _cell(f'{urdf.name}: {urdf.description}; {text.name}: {text.description}')]


def _model_row(model: Sequence[ParameterSpec]) -> list[str]:
    """Return the model.* parameters as one row: each name's default and the ranges."""
    read_only = {s.read_only for s in model}
    assert len(read_only) == 1, 'model.* parameters differ in read_only'
    short = [s.name[len(MODEL_PREFIX):] for s in model]
    defaults = ', '.join(f'{n} {_value(s.default)}' for n, s in zip(short, model))
    ranges: dict[tuple, list[str]] = {}
    for n, s in zip(short, model):
        ranges.setdefault(s.bounds, []).append(n)
    common = max(ranges, key=lambda b: len(ranges[b]))
    others = '; '.join(f'{", ".join(names)}: [{_number(b[0])}, {_number(b[1])}]'
                       for b, names in ranges.items() if b != common)
    text = f'each in [{_number(common[0])}, {_number(common[1])}]'
    return [f'`{MODEL_PREFIX}{short[0]}` … `{MODEL_PREFIX}{short[-1]}`', DOUBLE,
            f'Table 1: {defaults}', text + (f' ({others})' if others else ''),
            'yes' if read_only.pop() else 'no',
            _cell('the arm of eq. 101: ' + '; '.join(
                f'{n} {s.description.replace(" (Table 1 default)", "")}'
                for n, s in zip(short, model)))]


def qos_words(profile: Any) -> str:
    """Return an rclpy QoS profile as 'reliable, volatile, keep-last 5000'."""
    reliability = profile.reliability.name.lower().replace('_', '-')
    durability = profile.durability.name.lower().replace('_', '-')
    history = profile.history.name.lower().replace('_', '-')
    depth = f' {profile.depth}' if history == 'keep-last' else ''
    return f'{reliability}, {durability}, {history}{depth}'


def type_name(cls: Any) -> str:
    """``sensor_msgs.msg._joint_state.JointState`` -> ``sensor_msgs/msg/JointState``."""
    package, kind = cls.__module__.split('.')[:2]
    return f'{package}/{kind}/{cls.__name__}'


_KNOWN_TOPICS = (JOINT_STATES_TOPIC, COMMANDS_TOPIC, CLOCK_TOPIC, END_EFFECTOR_TOPIC,
                 DIAGNOSTICS_TOPIC, PARAMETER_EVENTS_TOPIC)


def _spelled(topic: str) -> str:
    """Return a resolved root-namespace topic as names.py spells it (node-relative or global)."""
    for name in _KNOWN_TOPICS:
        if resolve('', name) == topic:
            return name
    raise KeyError(f'{topic}: a topic not in planar_arm_sim/core/names.py; add it there and to '
                   f'TOPIC_NOTES in {__name__}')


def node_endpoints(key: str, node: Any) -> tuple[list[Endpoint], list[tuple[str, str]]]:
    """Return what a node (root namespace) writes and reads, and its own services."""
    found = []
    for kind, items in (('pub', node.publishers), ('sub', node.subscriptions)):
        for item in items:
            if item.topic_name in RCLPY_TOPICS:
                continue
            found.append(Endpoint(key, kind, _spelled(item.topic_name),
                                  type_name(item.msg_type), qos_words(item.qos_profile)))
    services = []
    for srv in node.services:
        short = srv.srv_name.rsplit('/', 1)[-1]
        if short not in STANDARD_SERVICES:
            services.append((f'~/{short}', type_name(srv.srv_type)))
    return found, services


def recorder_endpoints() -> list[Endpoint]:
    """Return the recorder's endpoints: its acknowledgements, and its readers' rule."""
    from planar_arm_sim.ros.qos import ACK_QOS, RECORD_QOS
    topics = ', '.join(f'`{t}`' for t in TOPIC_TYPES)
    return [Endpoint('recorder', 'pub', ACK_TOPIC, 'std_msgs/msg/Header', qos_words(ACK_QOS)),
            Endpoint('recorder', 'sub', f'each recorded topic (default {topics})',
                     'as published',
                     'reliable if every publisher is (else best-effort), transient-local if '
                     f'every publisher is (else volatile), keep-last {RECORD_QOS.depth}')]


def topic_table(endpoints: Sequence[Endpoint]) -> list[str]:
    """Return every node's topics: one row per topic, direction and QoS, the nodes merged."""
    merged: dict[tuple, list[str]] = {}
    for e in endpoints:
        merged.setdefault((e.topic, e.direction, e.type, e.qos), []).append(e.node)
    order = list(TOPIC_NOTES)
    keys = sorted(merged, key=lambda k: (order.index(k[0]) if k[0] in order else len(order),
                                         k[1]))
    rows, noted = [], set()
    for topic, direction, type_, qos in keys:
        known = topic in TOPIC_NOTES
        note = TOPIC_NOTES[topic] if known and topic not in noted else ''
        noted.add(topic)
        rows.append([f'`{topic}`' if known else topic, type_, ', '.join(merged[topic, direction,
                                                                               type_, qos]),
                     {'pub': 'publishes', 'sub': 'subscribes'}[direction], _cell(qos),
                     note if known else "the recorder's readers"])
    return _table(('topic', 'type', 'node', 'direction', 'QoS', 'what'), rows)


def service_table(services: Mapping[str, Sequence[tuple[str, str]]]) -> list[str]:
    """Return the nodes' own services (private names), with what each does."""
    rows = []
    for key, items in services.items():
        for name, type_ in sorted(items):
            short = name.rsplit('/', 1)[-1]
            if short not in SERVICE_NOTES:
                raise KeyError(f'service {name} of the {key}: describe it in SERVICE_NOTES in '
                               f'{__name__}')
            rows.append([f'`{name}`', key, type_, SERVICE_NOTES[short]])
    return _table(('service', 'node', 'type', 'what'), rows)


def cli_table() -> list[str]:
    """Return the ``planar_arm`` commands: each one's help line and the page that says more."""
    from planar_arm_sim.tools.cli import COMMANDS
    missing = sorted(set(COMMANDS) - set(COMMAND_PAGES))
    if missing:
        raise KeyError(f'{missing}: planar_arm commands without a page in COMMAND_PAGES')
    return _table(('command', 'what it does', 'more'),
                  [[f'`planar_arm {name}`', _cell(module.HELP),
                    f'[{COMMAND_PAGES[name]}]({COMMAND_PAGES[name]})']
                   for name, module in COMMANDS.items()])


def exit_table() -> list[str]:
    """Return every exit code of errors.py (aliases beside their code) with its meaning."""
    constants = {n: getattr(errors, n) for n in dir(errors) if n.startswith('EXIT_')}
    missing = sorted(set(constants) - set(EXIT_NOTES))
    if missing:
        raise KeyError(f'{missing}: exit codes of errors.py without a line in EXIT_NOTES')
    rows = []
    for name, note in EXIT_NOTES.items():
        if note is None:
            continue
        value = constants[name]
        aliases = sorted(n for n, v in constants.items() if v == value and n != name
                         and EXIT_NOTES[n] is None)
        code = '128 + N' if name == 'EXIT_SIGNAL_BASE' else str(value)
        rows.append([code, ', '.join(f'`{n}`' for n in (name, *aliases)), note])
    return _table(('code', 'errors.py', 'meaning'), rows)


# --- facts from the nodes ----------------------------------------------------------------------

def nodes_facts(plant: Any, controller: Any) -> tuple[list[Endpoint], dict]:
    """Return the endpoints and services of a plant and a controller (root namespace)."""
    endpoints, services = [], {}
    for key, node in (('plant', plant), ('controller', controller)):
        found, services[key] = node_endpoints(key, node)
        endpoints += found
    return endpoints + recorder_endpoints(), services


@contextlib.contextmanager
def private_pair() -> Iterator[tuple[Any, Any]]:
    """Yield a plant and a controller (never spun) on a private context and ROS domain."""
    import os

    import rclpy

    from planar_arm_sim.ros.controller_node import ControllerNode
    from planar_arm_sim.ros.plant_node import PlantNode
    from planar_arm_sim.tools.localhost import claim_domain_id, local_ros_env
    domain, lock = claim_domain_id()
    os.environ.update(local_ros_env(domain))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        plant, controller = PlantNode(context=context), ControllerNode(context=context)
        try:
            yield plant, controller
        finally:
            controller.destroy_node()
            plant.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        lock.close()


def collect() -> tuple[list[Endpoint], dict]:
    """Build a plant and a controller on a private domain and read their endpoints."""
    with private_pair() as (plant, controller):
        return nodes_facts(plant, controller)


def sections(endpoints: Sequence[Endpoint], services: Mapping) -> dict[str, list[str]]:
    """Return every generated section: name -> its lines."""
    return {
        'plant-parameters': parameter_table(PLANT_PARAMETERS),
        'controller-parameters': parameter_table(CONTROLLER_PARAMETERS),
        'topics': topic_table(endpoints),
        'services': service_table(services),
        'exit-codes': exit_table(),
        'cli': cli_table(),
    }


# --- the README between its markers --------------------------------------------------------

# The sections that live on another page than the README.
ELSEWHERE = {'exit-codes': REPO / 'docs' / 'cli.md'}


def for_page(generated: Mapping[str, list[str]], page: Path = README) -> dict[str, list[str]]:
    """Return the generated sections whose markers are on ``page``."""
    return {k: v for k, v in generated.items() if ELSEWHERE.get(k, README) == page}


def rewrite(text: str, generated: Mapping[str, list[str]]) -> str:
    """Return ``text`` with each marked section replaced by its generated lines."""
    for name, lines in generated.items():
        begin, end = BEGIN.format(name), END.format(name)
        pattern = re.compile(re.escape(begin) + r'\n.*?' + re.escape(end), re.S)
        if len(pattern.findall(text)) != 1:
            raise KeyError(f'README.md needs exactly one pair of markers {begin} ... {end}')
        body = '\n'.join([begin, *lines, end])
        text = pattern.sub(lambda _m, body=body: body, text)
    return text


def stale(text: str, generated: Mapping[str, list[str]], name: str = 'README.md') -> str:
    """Return the diff from ``text`` to its regenerated form ('' when current)."""
    new = rewrite(text, generated)
    return ''.join(difflib.unified_diff(text.splitlines(True), new.splitlines(True),
                                        name, f'{name} ({COMMAND})'))


def main(argv: list[str] | None = None) -> int:
    import argparse
    p = argparse.ArgumentParser(prog='python -m planar_arm_sim.tools.interface_tables',
                                description=__doc__)
    p.add_argument('--readme', default=str(README), help='the file to rewrite (README.md)')
    p.add_argument('--check', action='store_true',
                   help='rewrite nothing; exit 1 with a diff if the tables are not current')
    args = p.parse_args(argv)
    generated = sections(*collect())
    pages = {Path(args.readme): for_page(generated)}
    pages.update({page: for_page(generated, page) for page in set(ELSEWHERE.values())})
    code = 0
    for path, part in pages.items():
        text = path.read_text(encoding='utf-8')
        if args.check:
            diff = stale(text, part, path.name)
            print(diff or f'{path}: the interface tables are current',
                  end='\n' if not diff else '')
            code = code or (1 if diff else 0)
            continue
        path.write_text(rewrite(text, part), encoding='utf-8')
        print(f'wrote the interface tables of {path}')
    return code


if __name__ == '__main__':
    raise SystemExit(main())
