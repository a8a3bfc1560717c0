"""The nodes' parameters declared as data, and the one check of a value against its declaration.

Each node lists its parameters in one table (``PLANT_PARAMETERS`` in ``core/plant.py``,
``CONTROLLER_PARAMETERS`` in ``core/controller.py``, both with ``MODEL_PARAMETERS``): name, type,
default, description, read-only, size, bounds and allowed values, in the shape of
generate_parameter_library's YAML (``ros2_controllers``' forward_command_controller parameters).
``ros/ros_params.py`` builds the rclpy descriptors from a table; :func:`value_refusal` is the
only place a value is checked against it. What involves several parameters (the paper's gain
conditions, link-coordinate rates, the model as a whole) stays in the node cores.

No ROS here: the tools, the README test and the node cores read the tables without rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Iterable, Mapping

from planar_arm_sim.arm.model import ArmModel, ModelError, PARAMETER_DOC
from planar_arm_sim.controllers.numbers import parse_numbers
from planar_arm_sim.errors import ConfigError, exact
from planar_arm_sim.limits import MAX_ANGLE, MAX_MODEL_VALUE, MIN_POSITIVE

# The parameter types, named as rcl_interfaces/ParameterType (lower case, no PARAMETER_).
BOOL, INTEGER, DOUBLE, STRING, DOUBLE_ARRAY = 'bool', 'integer', 'double', 'string', 'double_array'
STRING_ARRAY = 'string_array'
NOT_SET = 'not_set'

MODEL_PREFIX = 'model.'


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: what ``ros2 param describe`` shows, and what a value must be."""

    name: str
    type: str                                 # BOOL, ..., DOUBLE_ARRAY, STRING_ARRAY
    default: Any
    description: str
    read_only: bool = False
    size: int | None = None                   # arrays: exactly this many elements
    bounds: tuple[float, float] | None = None  # [from, to]: the value, or each element
    choices: tuple[str, ...] = ()             # STRING: one of these
    unit: str = ''                            # of the bounds, in reasons: 'rad', 'N m'
    per: str = ''                             # arrays: 'joint' or 'entry' (how reasons say it)
    shape: str = ''                           # arrays: the elements' names, '[k11, k12, ...]'
    constraints: str = ''                     # what else holds (said, checked elsewhere)

    def additional_constraints(self) -> str:
        """Return the descriptor's additional_constraints: size, element bounds, choices, more."""
        if self.choices:
            text = ' | '.join(self.choices)
        elif self.type == DOUBLE_ARRAY:
            text = f'{self.size} doubles' + (f' {self.shape}' if self.shape else '')
            if self.bounds:
                low, high = self.bounds
                unit = f' {self.unit}' if self.unit else ''
                text += f', each within [{exact(low)}, {exact(high)}]{unit}'
        elif self.type == STRING_ARRAY:
            text = f'{self.size} distinct non-empty names' + (f' {self.shape}' if self.shape
                                                              else '')
        else:
            text = ''  # scalar bounds are the descriptor's floating_point_range
        return '; '.join(x for x in (text, self.constraints) if x)

    def scalar_range(self) -> tuple[float, float] | None:
        """Return the ``floating_point_range`` of a DOUBLE (arrays state theirs in text)."""
        return self.bounds if self.type == DOUBLE else None


def value_type(value: Any) -> str:
    """Return the ParameterType name rclpy's ``Parameter`` would give a Python value."""
    if value is None:
        return NOT_SET
    for kind, name in ((bool, BOOL), (int, INTEGER), (float, DOUBLE), (str, STRING)):
        if isinstance(value, kind):
            return name
    typecode = getattr(value, 'typecode', None)  # array.array: rclpy's array values
    if typecode is not None:
        return DOUBLE_ARRAY if typecode in 'fd' else 'integer_array'
    if isinstance(value, (list, tuple)) and value:
        for kind, name in ((bool, 'bool_array'), (int, 'integer_array'), (float, DOUBLE_ARRAY),
                           (str, 'string_array')):
            if all(isinstance(x, kind) and (kind is bool or not isinstance(x, bool))
                   for x in value):
                return name
    return type(value).__name__


def plain(value: Any) -> Any:
    """Return a parameter value as plain Python: rclpy's array('d', [...]) as a list."""
    return value.tolist() if hasattr(value, 'tolist') else value


def changed_values(before: Mapping[str, Any], after: Mapping[str, Any]) -> dict[str, Any]:
    """Return the entries of ``after`` whose value differs from ``before``'s, as plain values.

    A set of parameters to the values they have (``ros2 param load`` of an unchanged dump)
    changes nothing: a node logs and applies only what this returns.
    """
    return {name: plain(value) for name, value in after.items()
            if name not in before or plain(before[name]) != plain(value)}


def value_refusal(spec: ParameterSpec, value: Any, type_name: str | None = None) -> str:
    """Why ``value`` is not a value of ``spec`` (type, size, finite, bounds, choices), or ''.

    ``type_name``: the ParameterType name the value came with (rclpy's ``Parameter.type_``);
    by default the one rclpy would give it. NOT_SET (a deletion) is left to rclpy.
    """
    type_name = type_name or value_type(value)
    value = plain(value)
    if type_name == NOT_SET:
        return ''
    if spec.type == STRING_ARRAY and isinstance(value, (list, tuple)) and not value:
        type_name = STRING_ARRAY  # an empty list has no element type: say its size instead
    allowed = '; '.join(x for x in (spec.description, spec.additional_constraints()) if x)
    allowed = f' ({allowed})' if allowed else ''
    low, high = spec.bounds or (-math.inf, math.inf)
    if spec.type == DOUBLE and spec.bounds and isinstance(value, float):
        if not low <= value <= high:  # nan too
            return f'{spec.name} must lie in [{exact(low)}, {exact(high)}]{allowed}; got {value!r}'
    if type_name != spec.type:
        hint = ''
        if type_name.startswith('integer') and spec.type.startswith('double'):
            hint = ': write the numbers with a decimal point (2.0, not 2)'
        return f'{spec.name} must be of type {spec.type}{allowed}; got {type_name} {value!r}{hint}'
    if spec.type == DOUBLE_ARRAY:
        return _array_refusal(spec, list(value))
    if spec.type == STRING_ARRAY:
        return _names_refusal(spec, list(value))
    if spec.choices and value not in spec.choices:
        return f'{spec.name} must be one of {", ".join(spec.choices)}; got {value!r}'
    return ''


def _array_refusal(spec: ParameterSpec, items: list) -> str:
    name = spec.name
    try:  # size, element type, finite: the one parser of numbers, in the nodes' words
        parse_numbers(items, name, len(items) if spec.size is None else spec.size, doubles=True,
                      error=ConfigError)
    except ConfigError as err:
        return str(err)
    if spec.bounds:
        low, high = spec.bounds
        if not all(low <= x <= high for x in items):
            subject = f'{name} entries' if spec.per == 'entry' else name
            where = (f'within +-{exact(high)}' if low == -high
                     else f'in [{exact(low)}, {exact(high)}]')
            unit = f' {spec.unit}' if spec.unit else ''
            per = f' per {spec.per}' if spec.per and spec.per != 'entry' else ''
            return f'{subject} must lie {where}{unit}{per}; got {[float(x) for x in items]}'
    return ''


def _names_refusal(spec: ParameterSpec, names: list) -> str:
    """Why a names array is not ``spec.size`` distinct non-empty names, or ''."""
    name = spec.name
    if spec.size is not None and len(names) != spec.size:
        return f'{name} must have {spec.size} names; got {len(names)}: {names}'
    for i, item in enumerate(names):
        if not item.strip():
            return f'{name}[{i}] must be a non-empty name; got {item!r}'
    if len(set(names)) != len(names):
        return f'{name} must hold {len(names)} different names; got {names}'
    return ''


def table_refusal(table: Mapping[str, ParameterSpec], values: Mapping[str, Any]) -> str:
    """Return the first reason a value in ``values`` is refused by its table entry, or ''.

    Names the table does not list (rclpy's own ``use_sim_time``) are not checked here.
    """
    for name, value in values.items():
        spec = table.get(name)
        reason = value_refusal(spec, value) if spec is not None else ''
        if reason:
            return reason
    return ''


def by_name(*tables: Iterable[ParameterSpec]) -> dict[str, ParameterSpec]:
    """Return one mapping name -> spec of the tables given, in order; a name twice is a bug."""
    out: dict[str, ParameterSpec] = {}
    for table in tables:
        for spec in table:
            assert spec.name not in out, f'parameter {spec.name} declared twice'
            out[spec.name] = spec
    return out


def model_parameters(read_only: bool = False) -> tuple[ParameterSpec, ...]:
    """model.m1 ... model.g: defaults Table 1, positive ranges (a1, a2, g may be zero)."""
    defaults = ArmModel()
    return tuple(
        ParameterSpec(MODEL_PREFIX + name, DOUBLE, getattr(defaults, name),
                      f'{doc} (Table 1 default)', read_only=read_only,
                      bounds=(0.0 if may_be_zero else MIN_POSITIVE, MAX_MODEL_VALUE),
                      constraints=f'{">=" if may_be_zero else ">"} 0')
        for name, (doc, may_be_zero) in PARAMETER_DOC.items())


MODEL_PARAMETERS = model_parameters()


def model_from(values: Mapping[str, Any]) -> ArmModel:
    """Build an ArmModel from ``{'model.m1': 2.0, ...}``; raise ModelError with a reason."""
    return ArmModel.from_mapping({k[len(MODEL_PREFIX):]: v for k, v in values.items()
                                  if k.startswith(MODEL_PREFIX)})


def angles_parameter(name: str, default: list[float], description: str,
                     read_only: bool = False, size: int = 2) -> ParameterSpec:
    """``size`` joint angles [theta1, theta2, ...], each within +-MAX_ANGLE rad."""
    return ParameterSpec(name, DOUBLE_ARRAY, default, description, read_only=read_only,
                         size=size, bounds=(-MAX_ANGLE, MAX_ANGLE), unit='rad', per='joint')


# --- the arm: the paper's (closed form), or any serial arm from a URDF ---------------------------

URDF = 'urdf'
ROBOT_DESCRIPTION = 'robot_description'

# Declared first: the other parameters' sizes and defaults follow the arm they describe.
ARM_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(URDF, STRING, '',
                  "the arm's URDF file: a path, file://PATH or package://PACKAGE/PATH; '' and no "
                  "robot_description: the paper's two-link arm (closed form, model.*)",
                  read_only=True, constraints='one of them; revolute and continuous joints, one '
                  'chain (docs/urdf_arms.md)'),
    ParameterSpec(ROBOT_DESCRIPTION, STRING, '',
                  "the arm's URDF as XML text, as robot_state_publisher takes it",
                  read_only=True, constraints='one of urdf and robot_description'),
)


def arm_source(values: Mapping[str, Any]) -> tuple[str, str] | None:
    """Return (parameter, its value) of the arm's URDF, or None for the paper's arm.

    ConfigError when both are set: one arm per node.
    """
    given = [(name, str(values.get(name, ''))) for name in (URDF, ROBOT_DESCRIPTION)
             if str(values.get(name, '')).strip()]
    if len(given) > 1:
        raise ConfigError(f'set one of {URDF} and {ROBOT_DESCRIPTION}, not both (one arm per '
                          f'node); got {URDF} = {given[0][1]!r} and a {ROBOT_DESCRIPTION} of '
                          f'{len(given[1][1])} characters')
    return given[0] if given else None


def arm_description(values: Mapping[str, Any]) -> str | None:
    """Return the URDF text of the arm the values name (for robot_state_publisher), or None.

    None: the paper's arm (urdf/planar_arm.urdf describes it). ConfigError as ``arm_source``,
    or naming the file that cannot be read.
    """
    source = arm_source(values)
    if source is None:
        return None
    name, text = source
    if name == ROBOT_DESCRIPTION:
        return text
    from planar_arm_sim.core.presets import urdf_path
    try:
        return urdf_path(text).read_text(encoding='utf-8')
    except (ValueError, OSError, UnicodeDecodeError) as err:
        raise ConfigError(f'{URDF}: cannot read {text!r}: {err}') from None


def urdf_arm_from(values: Mapping[str, Any], coordinates: Any = None) -> Any:
    """Build the URDF arm the values name (``UrdfArm``), or None for the paper's arm.

    ``coordinates``: the constant T of q = T theta (default: the joint angles). ConfigError
    names the parameter and what is wrong with it (a file not found, a joint type, ...).
    """
    source = arm_source(values)
    if source is None:
        return None
    from planar_arm_sim.arm.urdf_model import UrdfArm
    from planar_arm_sim.core.presets import urdf_path
    name, text = source
    try:
        where = text if name == ROBOT_DESCRIPTION else str(urdf_path(text))
        return UrdfArm(where, coordinates)
    except (ValueError, ModelError) as err:
        raise ConfigError(f'{name}: {err}') from None


def arm_summary(arm: Any) -> str:
    """Return the arm in a few words, for a node's start-up line."""
    if arm is None:
        return "the paper's two-link arm (closed form, model.*)"
    return f'URDF arm {arm.name} ({arm.n} joints: {", ".join(arm.joint_names)})'
