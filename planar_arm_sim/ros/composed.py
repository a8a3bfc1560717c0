"""``ros2 run planar_arm_sim arm``: plant and controller composed in one process, one executor.

ROS 2's composition idea for Python: the same two nodes as ``plant`` and ``controller`` —
``planar_arm_plant`` and ``planar_arm_controller``, with their own parameters, services and
topics — created in one process and spun by one executor, so a step's messages never leave the
process (Fast DDS delivers them within the participant). ``--record DIR`` adds the recorder node
(``planar_arm_recorder``) to the same executor. Every ``ros2 param`` / ``ros2 service`` use of
the two-process set-up works unchanged; ``--ros-args`` apply to every node, as for a component
container: ``--params-file`` keys pick the node (``/**/planar_arm_plant``), ``-p name:=value``
sets ``name`` on each node that declares it (``dt`` is the plant's only; ``use_sim_time`` is
everyone's), ``-r __ns:=/arm2`` moves them all, ``-r planar_arm_plant:__node:=plant2`` renames
one. (rcl's node-scoped ``-p planar_arm_plant:dt:=...`` only matches in the root namespace:
with a namespace, use a params file.)

``--arms N`` composes N pairs in /arm1 ... /armN (the scaling benchmark). Remap rules that
give two of the process's nodes one name are refused before any node starts: with N > 1 an
``__ns`` remap (it moves every pair into one namespace), and for any N a node-name remap for
every node (``-r __node:=x``: the plant and the controller would both be ``/x``).

Exit codes as the single nodes: 0 after SIGINT/SIGTERM, 1 if a node cannot start (the same
one-line reason), 2 for bad ``arm`` arguments (``--record`` to a name no new bag can have, a
remap that collapses two node names).
"""

from __future__ import annotations

import argparse
import functools
import sys
from typing import Callable, Sequence

from rclpy.parameter import Parameter

from planar_arm_sim.controllers.numbers import parse_int
from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.errors import EXIT_BAD_INPUT, EXIT_REFUSED, OutputPathError, StartupError
from planar_arm_sim.ros.recorder import DEFAULT_TOPICS, open_writer, RecorderNode, STORAGES
from planar_arm_sim.core.names import (
    CLOCK_TOPIC, COMMANDS_TOPIC, CONTROLLER_NODE, JOINT_STATES_TOPIC, NAMESPACE_KEY,
    PARAMETER_EVENTS_TOPIC, PLANT_NODE, RECORDER_NODE, remap_rules, remapped_name, resolve)
from planar_arm_sim.core.paths import output_path
from planar_arm_sim.ros.run import non_ros_args, ProcessNode, run_nodes

MAX_ARMS = 16


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='arm', description='The plant and the controller as two nodes in one process and '
        'one executor (composed); ROS arguments after --ros-args, as for `plant`/`controller`.')
    p.add_argument('--record', metavar='DIR',
                   help="also record the arm's topics to this new rosbag2 directory (the "
                   'recorder node, in this process)')
    p.add_argument('--storage', choices=sorted(STORAGES), default='mcap',
                   help='storage plugin of --record (default mcap)')
    p.add_argument('--arms', type=arm_count, default=1, metavar='N',
                   help=f'N plant/controller pairs (1-{MAX_ARMS}), in namespaces /arm1 ... /armN '
                   'when N > 1; only the first pair publishes /clock')
    return p


def arm_count(text: str) -> int:
    try:
        n = parse_int(text, '--arms', ValueError)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_ARMS:
        raise argparse.ArgumentTypeError(f'must be an integer in [1, {MAX_ARMS}]; got {text!r}')
    return n


def pair_namespaces(arms: int) -> list[str]:
    """Return the namespace of each pair: one pair as given (''), or /arm1 ... /armN."""
    return [''] if arms == 1 else [f'/arm{k}' for k in range(1, arms + 1)]


def pair_factories(arms: int, record: bool = False) -> list[Callable[[], ProcessNode]]:
    """Return the nodes of ``arms`` pairs: one pair as given, or /arm1 ... /armN (one /clock).

    ``record``: the process's recorder writes the pairs' messages as they are published, so no
    plant waits for a recorder's acknowledgements (``recorders`` is cleared).
    """
    in_process = [Parameter('recorders', value='')] if record else []
    if arms == 1:
        return [functools.partial(PlantNode, parameter_overrides=in_process), ControllerNode]
    factories: list[Callable[[], ProcessNode]] = []
    for k, ns in enumerate(pair_namespaces(arms), start=1):
        factories.append(functools.partial(PlantNode, namespace=ns, parameter_overrides=(
            [] if k == 1 else [Parameter('publish_clock', value=False)]) + in_process))
        factories.append(functools.partial(ControllerNode, namespace=ns))
    return factories


def name_collision(argv: Sequence[str], arms: int, record: bool = False) -> str:
    """Return why the remap rules of ``argv`` give two of the process's nodes one name, or ''.

    The nodes are ``arms`` pairs (as ``pair_factories`` makes them) and, with ``record``, the
    recorder; their names are the ones rcl gives them (``names.remapped_name``).
    """
    rules = remap_rules(argv)
    nodes = [(ns, name) for ns in pair_namespaces(arms) for name in (PLANT_NODE, CONTROLLER_NODE)]
    nodes += [('', RECORDER_NODE)] if record else []
    named: dict[str, list] = {}
    for ns, name in nodes:
        full, used = remapped_name(ns, name, rules)
        named.setdefault(full, []).append((resolve(ns, name), used))
    for full, owners in named.items():
        if len(owners) > 1:
            used = list(dict.fromkeys(rule for _, rules_used in owners for rule in rules_used))
            hint = ('; with --arms > 1 each pair has its own namespace, /arm1 ... /armN: leave '
                    'out the __ns remap') if arms > 1 and any(
                        r.key == NAMESPACE_KEY for r in used) else ''
            return (f'{" and ".join(map(str, used))} gives {len(owners)} nodes the name {full} '
                    f'(--arms {arms}: {", ".join(o for o, _ in owners)}); node names must be '
                    f'unique in a process{hint}')
    return ''


def recorded_topics(arms: int) -> list[str]:
    if arms == 1:
        return list(DEFAULT_TOPICS)
    pairs = [resolve(ns, t) for ns in pair_namespaces(arms)
             for t in (JOINT_STATES_TOPIC, COMMANDS_TOPIC)]
    return pairs + [CLOCK_TOPIC, PARAMETER_EVENTS_TOPIC]


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else ['arm', *argv])
    own = non_ros_args(argv)
    if own is None:
        return EXIT_REFUSED
    args = build_parser().parse_args(own)
    # before any node starts: nothing to undo
    collision = name_collision(argv, args.arms, args.record is not None)
    if collision:
        print(f'arm: error: {collision}', file=sys.stderr)
        return EXIT_BAD_INPUT
    extra = None
    if args.record is not None:
        try:
            record = output_path(args.record, '--record', directory=True, new=True)
        except OutputPathError as err:
            print(f'arm: error: {err}', file=sys.stderr)
            return EXIT_BAD_INPUT

        def start_recorder(nodes: list[ProcessNode]) -> list[RecorderNode]:  # once they are up
            writer = open_writer(record, args.storage, '--record')
            if isinstance(writer, str):
                raise StartupError(writer)
            # the pairs' own writers are recorded as they publish, in this process
            taps = [pub for node in nodes for pub in node.flushed_on_exit()]
            try:
                return [RecorderNode(writer, recorded_topics(args.arms), taps=taps,
                                     path=record, storage=args.storage, in_process=True)]
            except BaseException:
                writer.close()
                raise
        extra = start_recorder
    return run_nodes(pair_factories(args.arms, args.record is not None), argv, extra)


if __name__ == '__main__':
    raise SystemExit(main())
