"""The controller node's logic without ROS: parameter sets -> a checked law, joint states -> U.

Parameters use the wire's conventions (joint coordinates, rad); gains act on the paper's
absolute-angle error (contract §5), so the law runs in link coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from planar_arm_sim.controllers.conditions import validate, ValidationResult
from planar_arm_sim.controllers.suggest import nearest_passing
from planar_arm_sim.controllers.uncertainty import parse_model_ranges, RangeError, \
    robust_validation
from planar_arm_sim.controllers.laws import check_law_name, ControlLaw, LawError
from planar_arm_sim.controllers.numbers import parse_numbers
from planar_arm_sim.arm.model import (ArmModel, JOINT_NAMES, joint_to_link, joint_to_link2,
                                      ModelError)
from planar_arm_sim.errors import ConfigError

MODEL_PREFIX = 'model.'
# Beyond this the validator's eigenvalues overflow to nan and the law's torques to inf; no real
# gain for this arm comes near it (Table 1 torques are tens of N m).
MAX_GAIN = 1.0e6
# The model parameters' upper limit in the nodes (ros_common.MAX_MODEL_VALUE, which imports rclpy).
MAX_MODEL_VALUE = 1.0e6
# velocity_bound's descriptor range in controller_node.py (the CLI applies the same).
VELOCITY_BOUND_RANGE = (1.0e-6, 1.0e3)
# Joint angles (set-points, initial positions): |theta_i| <= 100 rad (16 turns) keeps every
# torque and link sum finite; a set-point further out is a typo, not a pose.
MAX_ANGLE = 100.0


def gain_limit_error(name: str, k: np.ndarray) -> str:
    """Why the gain matrix ``k`` is outside the nodes' limits (|entry| <= MAX_GAIN), or ''."""
    if np.abs(k).max() > MAX_GAIN:
        return f'{name} entries must lie within +-{MAX_GAIN:g}; got {k.ravel().tolist()}'
    return ''


def float_list(value: Any, name: str, length: int) -> list[float]:
    """Return a parameter value as ``length`` finite floats, or raise ConfigError saying why."""
    return parse_numbers(value, name, length, doubles=True, error=ConfigError).tolist()


def check_angles(value: Any, name: str) -> list[float]:
    """Two joint angles within +-MAX_ANGLE rad, or ConfigError naming the value and the bound."""
    angles = float_list(value, name, 2)
    if max(abs(a) for a in angles) > MAX_ANGLE:
        raise ConfigError(f'{name} must lie within +-{MAX_ANGLE:g} rad per joint; got {angles}')
    return angles


@dataclass(frozen=True)
class ControllerConfig:
    law: str
    kp: np.ndarray
    kv: np.ndarray
    q_desired_joint: np.ndarray
    enforce: bool
    velocity_bound: float
    model: ArmModel
    # plant parameter ranges the verdict must cover (parameter model_ranges): {name: (lo, hi)}
    model_ranges: dict[str, tuple[float, float]] | None = None

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'ControllerConfig':
        """From the node's parameter values (names as declared); raises ConfigError."""
        try:
            law = check_law_name(values['control_law'])
        except LawError as err:
            raise ConfigError(f'control_law: {err}') from None
        kp = np.array(float_list(values['kp'], 'kp', 4)).reshape(2, 2)
        kv = np.array(float_list(values['kv'], 'kv', 4)).reshape(2, 2)
        for name, k in (('kp', kp), ('kv', kv)):
            if gain_limit_error(name, k):
                raise ConfigError(gain_limit_error(name, k))
        q_d = np.array(check_angles(values['q_desired'], 'q_desired'))
        vb = values['velocity_bound']
        if isinstance(vb, bool) or not isinstance(vb, (int, float)) or not (
                math.isfinite(vb) and vb > 0):
            raise ConfigError(f'velocity_bound must be a positive finite double (rad/s); '
                              f'got {vb!r}')
        try:
            model = ArmModel.from_mapping({k[len(MODEL_PREFIX):]: v for k, v in values.items()
                                           if k.startswith(MODEL_PREFIX)})
        except (ModelError, TypeError) as err:
            raise ConfigError(str(err)) from None
        ranges_value = values.get('model_ranges', '')
        try:
            ranges = parse_model_ranges(ranges_value, 'model_ranges')
        except RangeError as err:
            raise ConfigError(str(err)) from None
        return cls(law, kp, kv, q_d, bool(values['enforce_conditions']), float(vb), model,
                   ranges or None)

    def validation(self) -> ValidationResult:
        if self.model_ranges:  # every arm in the box, around the controller's model
            return robust_validation(self.law, self.kp, self.kv, self.model, self.model,
                                     self.model_ranges, self.velocity_bound,
                                     equilibria=False)[0]
        return validate(self.law, self.kp, self.kv, self.model, self.velocity_bound)

    def control_law(self) -> ControlLaw:
        return ControlLaw(self.law, self.kp, self.kv, joint_to_link(self.q_desired_joint),
                          self.model)


@dataclass(frozen=True)
class Decision:
    """Whether a parameter set may be applied, why, and (if so) what to apply."""

    successful: bool
    reason: str
    config: ControllerConfig | None = None
    result: ValidationResult | None = None
    law: ControlLaw | None = None


def decide(values: Mapping[str, Any]) -> Decision:
    """Check a change: well-formed, and (if enforced) meeting the law's conditions."""
    try:
        cfg = ControllerConfig.from_values(values)
    except ConfigError as err:
        return Decision(False, str(err))
    result = cfg.validation()
    if not result.accepted and cfg.enforce:
        nearest = nearest_passing(cfg.law, cfg.kp, cfg.kv, result.k_g, result.k_c)
        return Decision(False, f'{result.reason} (set enforce_conditions to false to apply '
                               f'it anyway); nearest accepted: {nearest.paste()}', cfg, result)
    try:
        law = cfg.control_law()
    except LawError as err:
        return Decision(False, str(err), cfg, result)
    reason = '' if result.accepted else f'conditions broken, applied anyway: {result.reason}'
    return Decision(True, reason, cfg, result, law)


def _plain(value: Any) -> Any:
    return value.tolist() if hasattr(value, 'tolist') else value  # array.array -> list


def unchanged_read_only(params: Iterable[Any], declared: Callable[[str], bool],
                        describe: Callable[[str], Any], current: Callable[[str], Any]
                        ) -> list[Any]:
    """Return the read-only parameters in ``params`` set to the value they have: no change at all.

    ``ros2 param load`` of a ``ros2 param dump`` sends every parameter, read-only ones included;
    those must succeed (and are then left out of the change), not fail as if changed.
    """
    same = []
    for p in params:
        if declared(p.name) and describe(p.name).read_only:
            now = current(p.name)
            arrays = hasattr(now, 'tolist') and hasattr(p.value, 'tolist')
            if (type(now) is type(p.value) or arrays) and _plain(now) == _plain(p.value):
                same.append(p)
    return same


def descriptor_refusal(params: Iterable[Any], declared: Callable[[str], bool],
                       describe: Callable[[str], Any]) -> str:
    """Why the descriptors (declared, read-only, range, type) refuse ``params``, or ''.

    rclpy refuses these itself, but its type reason names neither the parameter nor the value
    ("Wrong parameter type, expected 'Type.DOUBLE_ARRAY' got 'Type.INTEGER_ARRAY'"), it lets the
    empty name '' through, and a dry run (~/validate_gains) must give the same answer without
    setting anything.
    """
    for p in params:
        value = _plain(p.value)
        if not p.name or not declared(p.name):
            return (f'parameter {p.name!r} is not declared by this node (undeclared parameters '
                    f'are refused); refused {value!r}')
        d = describe(p.name)
        if d.read_only:
            return (f'{p.name} is read-only: set it at start (-p {p.name}:=... or '
                    f'--params-file); refused {value!r}')
        allowed = '; '.join(x for x in (d.description, d.additional_constraints) if x)
        allowed = f' ({allowed})' if allowed else ''
        if d.floating_point_range and isinstance(value, float):
            low, high = d.floating_point_range[0].from_value, d.floating_point_range[0].to_value
            if not low <= value <= high:  # nan too
                return f'{p.name} must lie in [{low:g}, {high:g}]{allowed}; got {value!r}'
        if d.dynamic_typing or p.type_.value in (0, d.type):  # 0: NOT_SET, left to rclpy
            continue
        expected = type(p.type_)(d.type).name.lower()
        got = p.type_.name.lower()
        hint = ''
        if got.startswith('integer') and expected.startswith('double'):
            hint = ': write the numbers with a decimal point (2.0, not 2)'
        return (f'{p.name} must be of type {expected}{allowed}; got {got} {value!r}'
                f'{hint}')
    return ''


def read_joint_state(names: Sequence[str], positions: Sequence[float],
                     velocities: Sequence[float]) -> tuple[float, float, float, float] | str:
    """Map JointState arrays to (q1, q2, q1', q2') in link coordinates, by name; or say why not."""
    names = list(names)
    if len(positions) != len(names) or len(velocities) != len(names):
        return (f'array lengths differ: {len(names)} names, {len(positions)} positions, '
                f'{len(velocities)} velocities')
    missing = [j for j in JOINT_NAMES if j not in names]
    if missing:
        unknown = [n for n in names if n not in JOINT_NAMES]
        return f'missing joint(s) {missing}' + (f'; unknown names {unknown}' if unknown else '')
    dup = [j for j in JOINT_NAMES if names.count(j) > 1]
    if dup:
        return f'joint(s) {dup} listed more than once'
    idx = [names.index(j) for j in JOINT_NAMES]
    theta = [positions[i] for i in idx]
    dtheta = [velocities[i] for i in idx]
    if not all(math.isfinite(v) for v in theta + dtheta):
        return f'non-finite state: positions {theta}, velocities {dtheta}'
    # q2 = theta1 + theta2 (and its rate) can overflow where both are finite
    if not (math.isfinite(theta[0] + theta[1]) and math.isfinite(dtheta[0] + dtheta[1])):
        return (f'state overflows in link coordinates (q2 = theta1 + theta2): positions '
                f'{theta}, velocities {dtheta}')
    return (*joint_to_link2(theta[0], theta[1]), *joint_to_link2(dtheta[0], dtheta[1]))
