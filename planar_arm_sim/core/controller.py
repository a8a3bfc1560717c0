"""The controller node's logic without ROS: its parameters, parameter sets -> a law, states -> U.

Parameters use the wire's conventions (joint coordinates, rad); gains act on the paper's
absolute-angle error (contract §5), so the law runs in link coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

import numpy as np

from planar_arm_sim.controllers.conditions import validate, ValidationResult
from planar_arm_sim.controllers.suggest import nearest_passing
from planar_arm_sim.controllers.uncertainty import parse_model_ranges, RangeError, \
    robust_validation
from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES, LawError
from planar_arm_sim.arm.model import ArmModel, JOINT_NAMES, joint_to_link, joint_to_link2, \
    ModelError
from planar_arm_sim.errors import ConfigError
from planar_arm_sim.core.params import (
    angles_parameter, BOOL, by_name, DOUBLE, DOUBLE_ARRAY, MODEL_PARAMETERS, model_from,
    ParameterSpec, STRING, STRING_ARRAY, table_refusal)
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.limits import (
    DEFAULT_PRESET, DEFAULT_VELOCITY_BOUND, MAX_GAIN, VELOCITY_BOUND_RANGE)

# The defaults are the default preset's case (the paper's Fig. 4, eq. 107, with the set-point
# of eq. 102 in joint coordinates), read from its params file.
DEFAULT_CASE = load_case(DEFAULT_PRESET)


def _gain(name: str, default: list[float], description: str) -> ParameterSpec:
    return ParameterSpec(name, DOUBLE_ARRAY, default, description, size=4,
                         bounds=(-MAX_GAIN, MAX_GAIN), per='entry', shape='[k11, k12, k21, k22]',
                         constraints='symmetric, negative definite (the conditions of the law)')


# The controller's parameters, in declaration order (README "Controller parameters").
CONTROLLER_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('control_law', STRING, DEFAULT_CASE.law,
                  'the law: pd_gravity (eq. 11), pd_desired_gravity (eq. 22), computed_torque '
                  '(eq. 55-56), augmented_pd (eq. 71)', choices=LAW_NAMES),
    _gain('kp', list(DEFAULT_CASE.kp), 'Kp, 2x2 row-major, NEGATIVE definite (paper sign), '
                                       'acting on the absolute link angle error phi = q - q_d'),
    _gain('kv', list(DEFAULT_CASE.kv), 'Kv, 2x2 row-major, NEGATIVE definite (paper sign), '
                                       "acting on q'"),
    angles_parameter('q_desired', list(DEFAULT_CASE.q_desired_joint),
                     'set-point in joint coordinates [theta1, theta2], rad (paper: [pi/2, '
                     '-3pi/4])'),
    ParameterSpec('enforce_conditions', BOOL, True,
                  "refuse law/gain/model changes that break the paper's conditions (eq. 21, 54, "
                  '64, 100); false: apply them with a warning'),
    ParameterSpec('velocity_bound', DOUBLE, DEFAULT_VELOCITY_BOUND,
                  "|q'| bound used for k_c of eq. (94), rad/s", bounds=VELOCITY_BOUND_RANGE),
    ParameterSpec('model_ranges', STRING, '',
                  "ranges of the arm's parameters the gains must pass for (a payload), "
                  "NAME=LOW:HIGH separated by spaces or commas, e.g. 'm2=1:1.5 a2=0.25:0.3'; '' "
                  '= the model is exact', constraints='NAME=LOW:HIGH ...'),
    ParameterSpec('diagnostics_period', DOUBLE, 1.0, 'period of /diagnostics, wall-clock s',
                  read_only=True, bounds=(0.01, 3600.0)),
    ParameterSpec('joints', STRING_ARRAY, list(JOINT_NAMES),
                  'the joints read from joint_states by name (any order; other joints ignored) '
                  "and commanded: [the paper's joint 1 (shoulder), joint 2 (elbow)]; data[i] of "
                  'the commands is the effort of joints[i] (a ros2_control arm: '
                  'docs/ros2_control.md)', read_only=True, size=2, shape='[shoulder, elbow]'),
    *MODEL_PARAMETERS,
)
CONTROLLER_TABLE = by_name(CONTROLLER_PARAMETERS)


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
    joints: tuple[str, ...] = JOINT_NAMES  # the names of joint 1 and joint 2 on the wire

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'ControllerConfig':
        """From the node's parameter values, which passed the table; raises ConfigError."""
        try:
            model = model_from(values)
        except (ModelError, TypeError) as err:
            raise ConfigError(str(err)) from None
        try:
            ranges = parse_model_ranges(values.get('model_ranges', ''), 'model_ranges')
        except RangeError as err:
            raise ConfigError(str(err)) from None
        return cls(str(values['control_law']), np.array(values['kp'], dtype=float).reshape(2, 2),
                   np.array(values['kv'], dtype=float).reshape(2, 2),
                   np.array(values['q_desired'], dtype=float),
                   bool(values['enforce_conditions']), float(values['velocity_bound']), model,
                   ranges or None, tuple(values.get('joints', JOINT_NAMES)))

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
    """Check a parameter set: the table's bounds, and (if enforced) the law's conditions."""
    reason = table_refusal(CONTROLLER_TABLE, values)
    if reason:
        return Decision(False, reason)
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


def read_joint_state(names: Sequence[str], positions: Sequence[float],
                     velocities: Sequence[float], joints: Sequence[str] = JOINT_NAMES
                     ) -> tuple[float, float, float, float] | str:
    """Map JointState arrays to (q1, q2, q1', q2') in link coordinates, by name; or say why not.

    ``joints``: the names of the paper's joint 1 and joint 2 (parameter ``joints``); other
    names in the message are ignored.
    """
    names = list(names)
    if len(names) == len(positions) == len(velocities) == 2 and names == list(joints):
        theta, dtheta = [positions[0], positions[1]], [velocities[0], velocities[1]]
    else:
        picked = _by_name(names, positions, velocities, list(joints))
        if isinstance(picked, str):
            return picked
        theta, dtheta = picked
    if not all(math.isfinite(v) for v in theta + dtheta):
        # NaN is also joint_state_broadcaster's value of a state interface the arm lacks
        return (f'non-finite state of joints {list(joints)}: positions {theta}, velocities '
                f'{dtheta}')
    # q2 = theta1 + theta2 (and its rate) can overflow where both are finite
    if not (math.isfinite(theta[0] + theta[1]) and math.isfinite(dtheta[0] + dtheta[1])):
        return (f'state overflows in link coordinates (q2 = theta1 + theta2): positions '
                f'{theta}, velocities {dtheta}')
    return (*joint_to_link2(theta[0], theta[1]), *joint_to_link2(dtheta[0], dtheta[1]))


def _by_name(names: list[str], positions: Sequence[float], velocities: Sequence[float],
             joints: list[str]) -> tuple[list[float], list[float]] | str:
    """Pick the joints' positions and velocities by name, in ``joints`` order; or say why not."""
    missing = [j for j in joints if j not in names]
    if missing:
        unknown = [n for n in names if n not in joints]
        return f'missing joint(s) {missing}' + (f'; unknown names {unknown}' if unknown else '')
    dup = [j for j in joints if names.count(j) > 1]
    if dup:
        return f'joint(s) {dup} listed more than once'
    for field, values in (('position', positions), ('velocity', velocities)):
        if not len(values):  # a state without the field at all, not a malformed one
            return (f'no {field} for joint(s) {joints}: the message has {len(names)} names and '
                    f'no {"velocities" if field == "velocity" else "positions"}')
    if len(positions) != len(names) or len(velocities) != len(names):
        return (f'array lengths differ: {len(names)} names, {len(positions)} positions, '
                f'{len(velocities)} velocities')
    idx = [names.index(j) for j in joints]
    return [positions[i] for i in idx], [velocities[i] for i in idx]
