"""Start-up overrides that reach nothing: a name no node declares, a section for no node.

rcl hands each node every start-up override (``-p name:=value``, the keys of the params-file
sections that match the node) and rclpy applies those the node declares; the rest are dropped
without a word, and a section whose key matches no node of the process is never read. This
module says which, in one line each, naming the nearest declared name or node
(``difflib.get_close_matches``); the nodes only log them (``ros_params.warn_unused_overrides``)
as WARN, not as a refusal (docs/contract.md §5: shared params files are a ROS convention).

No ROS here: the section keys are read from the files as rcl reads them (with PyYAML: rclpy's
``parameter_dict_from_yaml_file`` returns a section's parameters, not the keys, and takes no
nested node namespaces), and matched to nodes by rclpy's rule
(``_populate_node_parameters_from_rcl_params``: a key gets a leading ``/``, ``/*`` is one
namespace token, ``/**`` any number of them).
"""

from __future__ import annotations

from dataclasses import dataclass
import difflib
import re
from typing import Any, Collection, Iterable, Sequence

import yaml

ROS_ARGS = '--ros-args'
ROS_ARGS_END = '--'
PARAMS_KEY = 'ros__parameters'
PARAMS_FILE_FLAG = '--params-file'
PARAM_FLAGS = ('-p', '--param')
# rcl's ROS flags that take a value (rcl/arguments.h); the others (--enable-stdout-logs, ...)
# stand alone.
VALUE_FLAGS = frozenset({PARAMS_FILE_FLAG, *PARAM_FLAGS, '-r', '--remap', '-e', '--enclave',
                         '--log-level', '--log-config-file', '--log-file-name'})
_TOKEN = '[A-Za-z0-9_]+'  # std::regex's \w, which rclpy's rule uses


@dataclass(frozen=True)
class NodeOverrides:
    """One node of a process: its fully qualified name, the overrides it got, its parameters."""

    name: str
    received: Sequence[str]
    declared: Collection[str]


def ros_arguments(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """Return the params files and the ``-p`` rules of ``argv``'s ``--ros-args`` blocks."""
    files: list[str] = []
    rules: list[str] = []
    inside = False
    args = iter(argv)
    for arg in args:
        if arg == ROS_ARGS:
            inside = True
        elif not inside:
            continue
        elif arg == ROS_ARGS_END:
            inside = False
        elif arg in VALUE_FLAGS:
            value = next(args, None)
            if value is None:
                break
            if arg == PARAMS_FILE_FLAG:
                files.append(value)
            elif arg in PARAM_FLAGS:
                rules.append(value)
    return files, rules


def node_prefix(rule: str) -> str | None:
    """Return the node a ``-p node:name:=value`` rule is for, or None (``-p name:=value``)."""
    name, sep, _ = rule.partition(':=')
    node, colon, _ = name.partition(':')
    return node if sep and colon else None


def params_file_sections(doc: Any) -> list[str]:
    """Return the node keys of a loaded params file, as rcl reads them.

    Keys above ``ros__parameters`` are joined with ``/`` (``arm1: {planar_arm_plant:
    {ros__parameters: ...}}`` is the section ``arm1/planar_arm_plant``), as rcl_yaml_param_parser
    builds a node name.
    """
    keys: list[str] = []

    def walk(mapping: dict, path: list[str]) -> None:
        for key, value in mapping.items():
            key = str(key)
            if key.startswith(PARAMS_KEY):  # rcl compares the prefix only
                if path:
                    keys.append('/'.join(path))
            elif isinstance(value, dict):
                walk(value, path + [key])
    if isinstance(doc, dict):
        walk(doc, [])
    return list(dict.fromkeys(keys))


def process_sections(argv: Sequence[str]) -> list[tuple[str, str]]:
    """Return ``(key, where)`` for every section of ``argv``: params files, ``-p node:`` rules.

    A file that cannot be read here is skipped: rcl read it first, and said so if it could not.
    """
    files, rules = ros_arguments(argv)
    out = []
    for path in files:
        try:
            with open(path, encoding='utf-8') as f:
                doc = yaml.safe_load(f)
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            continue
        out += [(key, f'params file {path}') for key in params_file_sections(doc)]
    for rule in rules:
        node = node_prefix(rule)
        if node is not None:
            out.append((node, f'-p {rule}'))
    return out


def _pattern(key: str) -> re.Pattern:
    tokens = ('/' + key.lstrip('/')).split('/')[1:]
    parts = [f'(/{_TOKEN})*' if t == '**' else f'(/{_TOKEN})' if t == '*' else '/' + re.escape(t)
             for t in tokens]
    return re.compile(''.join(parts))


def section_matches(key: str, node: str) -> bool:
    """Return whether rcl gives the node ``node`` (fully qualified) the section ``key``."""
    return _pattern(key).fullmatch(node) is not None


def _namespace(node: str) -> str:
    return node.rpartition('/')[0]


def unmatched_sections(keys: Iterable[str], nodes: Sequence[str],
                       partners: Sequence[str] = ()) -> list[tuple[str, str]]:
    """Return ``(key, hint)`` for each section key that reaches no node of ``nodes``.

    ``partners``: node names that run beside these in other processes (the package's plant,
    controller, recorder): a section for one of them in a namespace of ``nodes`` is a shared
    file's, not a typo. ``hint`` names the nearest node or partner ('' if none is near).
    """
    partner_nodes = [f'{ns}/{p}' for ns in dict.fromkeys(map(_namespace, nodes))
                     for p in partners]
    reachable = list(dict.fromkeys([*nodes, *partner_nodes]))
    out = []
    for key in keys:
        if not any(section_matches(key, n) for n in reachable):
            out.append((key, _nearest_node(key, reachable)))
    return out


def _nearest_node(key: str, reachable: Sequence[str]) -> str:
    prefix, slash, last = key.rpartition('/')
    names = list(dict.fromkeys(n.rpartition('/')[2] for n in reachable))
    # a misspelt node name: the key with the name spelt right, if that reaches a node
    for name in difflib.get_close_matches(last, names, n=3):
        fixed = f'{prefix}{slash}{name}'
        if fixed != key and any(section_matches(fixed, n) for n in reachable):
            return f'did you mean {fixed!r}?'
    near = difflib.get_close_matches('/' + key.lstrip('/'), reachable, n=1)
    return f'did you mean {near[0]!r}?' if near else ''


def section_warning(key: str, where: str, nodes: Sequence[str], hint: str) -> str:
    """Return the WARN of a section that reaches no node of the process."""
    tail = f'; {hint}' if hint else ''
    return (f'section {key!r} of {where} names no node of this process (its nodes: '
            f'{", ".join(nodes)}{tail}); ignored')


def unused_overrides(nodes: Sequence[NodeOverrides]) -> list[tuple[int, str]]:
    """Return ``(index of the node to log it, WARN)`` for each override no node it reached has.

    In one process an override reaches every node its section matches (``-p name:=value`` and
    ``/**`` reach all): it is used if one of those declares it.
    """
    reached: dict[str, list[int]] = {}
    for i, node in enumerate(nodes):
        for name in sorted(node.received):
            reached.setdefault(name, []).append(i)
    out = []
    for name, indices in reached.items():
        if any(name in nodes[i].declared for i in indices):
            continue
        declared = list(dict.fromkeys(p for i in indices for p in sorted(nodes[i].declared)))
        near = difflib.get_close_matches(name, declared, n=1)
        whose = 'its' if len(indices) == 1 else 'their'
        hint = (f'did you mean {near[0]!r}?' if near else
                f'{whose} parameters: {", ".join(declared)}')
        whom = (f'this node ({hint})' if len(indices) == 1 else
                f'any node it reached ({", ".join(nodes[i].name for i in indices)}; {hint})')
        out.append((indices[0], f'start-up parameter {name!r} is not a parameter of {whom}; '
                                'ignored'))
    return out
