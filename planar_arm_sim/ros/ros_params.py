"""A node's parameter table in rclpy: its descriptors, and the one set_parameters path.

``core/params.py`` holds the tables and the pure check; this module only converts them to
rclpy's ParameterDescriptor and routes every change (``set_parameters``, the /set_parameters
services, a dry run) through that check first. At start, the overrides no node took are
logged (``warn_unused_overrides``; the rule is ``core/overrides.py``'s).
"""

from __future__ import annotations

import sys
from typing import Any, Iterable, Sequence

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from planar_arm_sim.core.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE
from planar_arm_sim.core.overrides import (
    NodeOverrides, process_sections, section_warning, unmatched_sections, unused_overrides)
from planar_arm_sim.core.params import changed_values, ParameterSpec, plain, value_refusal
from planar_arm_sim.ros.rclpy_internals import CheckedParameterChanges, received_overrides

TYPES = {'bool': ParameterType.PARAMETER_BOOL, 'integer': ParameterType.PARAMETER_INTEGER,
         'double': ParameterType.PARAMETER_DOUBLE, 'string': ParameterType.PARAMETER_STRING,
         'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
         'string_array': ParameterType.PARAMETER_STRING_ARRAY}
TYPE_NAMES = {v: k for k, v in TYPES.items()}


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """Return the ParameterDescriptor of a table entry (what ``ros2 param describe`` shows)."""
    desc = ParameterDescriptor(name=spec.name, type=TYPES[spec.type],
                               description=spec.description, read_only=spec.read_only,
                               additional_constraints=spec.additional_constraints())
    scalar = spec.scalar_range()
    if scalar is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=scalar[0],
                                                        to_value=scalar[1], step=0.0)]
    return desc


def declare_table(node: Node, table: Iterable[ParameterSpec]) -> None:
    """Declare every parameter of ``table`` on ``node``: default, descriptor (rclpy order)."""
    for spec in table:
        node.declare_parameter(spec.name, spec.default, descriptor(spec))


def warn_unused_overrides(nodes: Sequence[Node], argv: Sequence[str] | None = None) -> list[str]:
    """Log a WARN for each start-up override and section no node of the process took.

    ``nodes``: every node of the process, once made; ``argv``: what rclpy.init was given
    (None: ``sys.argv``). Returns the warnings.
    """
    argv = sys.argv if argv is None else argv
    names = [n.get_fully_qualified_name() for n in nodes]
    found = unused_overrides([NodeOverrides(name, received_overrides(n),
                                            n.list_parameters([], 0).names)
                              for name, n in zip(names, nodes)])
    sections = process_sections(argv)
    unmatched = dict(unmatched_sections([k for k, _ in sections], names,
                                        (PLANT_NODE, CONTROLLER_NODE, RECORDER_NODE)))
    found += [(0, section_warning(key, where, names, unmatched[key]))
              for key, where in sections if key in unmatched]
    for index, text in found:
        nodes[index].get_logger().warning(text)
    return [text for _, text in found]


class TableParameters(CheckedParameterChanges):
    """Mixin for a Node whose parameters are declared from a table.

    Every change (``set_parameters``, ``set_parameters_atomically``, which the /set_parameters
    services call: ``CheckedParameterChanges``, the one override of rclpy's parameter path, in
    ``rclpy_internals``) is checked against the table first, with a reason naming the
    parameter, the value and the bound: rclpy's own reasons name neither ("Wrong parameter
    type, expected 'Type.DOUBLE_ARRAY' got 'Type.INTEGER_ARRAY'"), and it lets the empty name
    '' through. A
    read-only parameter set to the value it has (``ros2 param load`` of a dump) is no change:
    it succeeds. What passes goes to rclpy, then to the node's on-set callback (the rules that
    involve several parameters), then to its post-set callback (apply).
    """

    def declare_parameter_table(self: Any, table: Sequence[ParameterSpec]) -> None:
        """Declare ``table``; remember it (rclpy's own parameters: by their descriptors).

        A second call declares the rest of the node's table: the entries already declared (the
        arm's source, read first: it sizes the others) are skipped.
        """
        known = getattr(self, 'parameter_table', {})
        table = [s for s in table if s.name not in known]
        declare_table(self, table)
        self.parameter_table = {**known, **{s.name: s for s in table}}
        self.parameter_names = list(self.parameter_table)
        self._applied = self.parameter_values()

    def applied_changes(self: Any) -> dict[str, Any]:
        """Return the table's values that changed since the last call (or the declaration).

        For a post-set callback: it applies and logs these alone, so a set to the values the
        node has (``ros2 param load`` of an unchanged dump, one call per parameter) is silent.
        """
        now = self.parameter_values()
        changed, self._applied = changed_values(self._applied, now), now
        return changed

    def parameter_values(self: Any, changes: Sequence[Parameter] = ()) -> dict[str, Any]:
        """Return the table's parameter values with ``changes`` applied (to check them)."""
        values = {n: self.get_parameter(n).value for n in self.parameter_names}
        values.update({p.name: p.value for p in changes if p.name in values})
        return values

    def _spec(self: Any, name: str) -> ParameterSpec:
        spec = self.parameter_table.get(name)
        if spec is None:  # rclpy's own (use_sim_time): as its descriptor says
            d = self.describe_parameter(name)
            kind = 'not_set' if d.dynamic_typing else TYPE_NAMES.get(d.type, 'not_set')
            spec = ParameterSpec(name, kind, None, d.description,
                                 read_only=d.read_only,
                                 constraints=d.additional_constraints)
        return spec

    def changes_and_refusal(self: Any, params: Sequence[Parameter]
                            ) -> tuple[list[Parameter], str]:
        """Return ``params`` less no-op read-only ones, and why the table refuses them (or '')."""
        changes = []
        for p in params:
            value = plain(p.value)
            if not p.name or not self.has_parameter(p.name):
                return [], (f'parameter {p.name!r} is not declared by this node (undeclared '
                            f'parameters are refused); refused {value!r}')
            spec = self._spec(p.name)
            if spec.read_only:
                now = self.get_parameter(p.name)
                if now.type_ == p.type_ and plain(now.value) == value:
                    continue  # a loaded dump: the value it has, no change
                return [], (f'{p.name} is read-only: set it at start (-p {p.name}:=... or '
                            f'--params-file); refused {value!r}')
            if spec.type != 'not_set':
                reason = value_refusal(spec, p.value, p.type_.name.lower())
                if reason:
                    return [], reason
            changes.append(p)
        return changes, ''

    def parameters_refused(self) -> None:
        """Count a refused change (the controller reports them on /diagnostics)."""
