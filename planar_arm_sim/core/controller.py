"""The controller node's logic without ROS: its parameters, parameter sets -> a law, states -> U.

Parameters use the wire's conventions (joint coordinates, rad); gains act on the paper's
absolute-angle error (contract §5), so the law runs in link coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

import numpy as np

from planar_arm_sim.controllers.conditions import validate
from planar_arm_sim.controllers.suggest import nearest_passing, nearest_passing_n
from planar_arm_sim.controllers.uncertainty import parse_model_ranges, RangeError, \
    robust_validation
from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES, LawError
from planar_arm_sim.controllers.laws_n import ControlLawN
from planar_arm_sim.arm.model import ArmModel, JOINT_NAMES, joint_to_link, joint_to_link2, \
    ModelError
from planar_arm_sim.arm.urdf_model import link_angles_map
from planar_arm_sim.errors import ConfigError, GainError
from planar_arm_sim.core.params import (
    angles_parameter, ARM_PARAMETERS, BOOL, by_name, DOUBLE, DOUBLE_ARRAY, MODEL_PARAMETERS,
    arm_source, model_from, ParameterSpec, STRING, STRING_ARRAY, table_refusal, urdf_arm_from)
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.limits import (
    DEFAULT_PRESET, DEFAULT_VELOCITY_BOUND, MAX_GAIN, VELOCITY_BOUND_RANGE)

# The defaults are the default preset's case (the paper's Fig. 4, eq. 107, with the set-point
# of eq. 102 in joint coordinates), read from its params file.
DEFAULT_CASE = load_case(DEFAULT_PRESET)


def _gain(name: str, default: list[float], description: str, n: int = 2) -> ParameterSpec:
    return ParameterSpec(name, DOUBLE_ARRAY, default, description, size=n * n,
                         bounds=(-MAX_GAIN, MAX_GAIN), per='entry',
                         shape='[k11, k12, k21, k22]' if n == 2 else f'[k11, ..., k{n}{n}]',
                         constraints='symmetric, negative definite (the conditions of the law)')


GAIN_COORDINATES = 'gain_coordinates'
COORDINATES = ('joint', 'link')

# Declared with the arm's source, before the rest: it decides what the gains act on.
GAIN_COORDINATES_PARAMETER = ParameterSpec(
    GAIN_COORDINATES, STRING, '',
    "what Kp, Kv and k_g act on: joint (the URDF's joint angles) or link (absolute link angles "
    "q_i = theta_1 + ... + theta_i, the paper's: a planar arm with parallel axes); '' = link for "
    "the paper's arm, joint for a URDF arm", read_only=True, choices=('',) + COORDINATES)


def controller_parameters(arm: Any = None) -> tuple[ParameterSpec, ...]:
    """Return the controller's parameters in declaration order: the paper's arm or a URDF ``arm``.

    A URDF arm sizes the gains (n x n), q_desired and joints to its n joints, names its
    joints, and has neither model.* nor model_ranges (the URDF is its model). Its gains have
    no default: they are the arm's own (e.g. a preset, config/urdf/).
    """
    if arm is None:
        n, law, kp, kv = 2, DEFAULT_CASE.law, list(DEFAULT_CASE.kp), list(DEFAULT_CASE.kv)
        q_d, joints, on = list(DEFAULT_CASE.q_desired_joint), list(JOINT_NAMES), 'absolute link'
        angles = '[theta1, theta2], rad (paper: [pi/2, -3pi/4])'
    else:
        n, law, kp, kv = arm.n, DEFAULT_CASE.law, [0.0] * arm.n ** 2, [0.0] * arm.n ** 2
        q_d, joints, on = [0.0] * arm.n, list(arm.joint_names), 'gain_coordinates'
        angles = '[' + ', '.join(arm.joint_names) + '], rad'
    square = f'{n}x{n} row-major, NEGATIVE definite (paper sign)'
    return (
        *ARM_PARAMETERS,
        GAIN_COORDINATES_PARAMETER,
        ParameterSpec('control_law', STRING, law,
                      'the law: pd_gravity (eq. 11), pd_desired_gravity (eq. 22), computed_torque '
                      '(eq. 55-56), augmented_pd (eq. 71)', choices=LAW_NAMES),
        _gain('kp', kp, f'Kp, {square}, acting on the {on} angle error phi = q - q_d', n),
        _gain('kv', kv, f"Kv, {square}, acting on q'", n),
        angles_parameter('q_desired', q_d, f'set-point in joint coordinates {angles}', size=n),
        ParameterSpec('enforce_conditions', BOOL, True,
                      "refuse law/gain/model changes that break the paper's conditions (eq. 21, "
                      '54, 64, 100); false: apply them with a warning'),
        ParameterSpec('velocity_bound', DOUBLE, DEFAULT_VELOCITY_BOUND,
                      "|q'| bound used for k_c of eq. (94), rad/s", bounds=VELOCITY_BOUND_RANGE),
        *(() if arm is not None else (ParameterSpec(
            'model_ranges', STRING, '',
            "ranges of the arm's parameters the gains must pass for (a payload), NAME=LOW:HIGH "
            "separated by spaces or commas, e.g. 'm2=1:1.5 a2=0.25:0.3'; '' = the model is "
            'exact', constraints='NAME=LOW:HIGH ...'),)),
        ParameterSpec('diagnostics_period', DOUBLE, 1.0, 'period of /diagnostics, wall-clock s',
                      read_only=True, bounds=(0.01, 3600.0)),
        ParameterSpec('joints', STRING_ARRAY, joints,
                      'the joints read from joint_states by name (any order; other joints '
                      'ignored) and commanded: ' + (
                          "[the paper's joint 1 (shoulder), joint 2 (elbow)]" if arm is None else
                          "the URDF's joints, in any order") + '; data[i] of the commands is the '
                      'effort of joints[i] (a ros2_control arm: docs/ros2_control.md)',
                      read_only=True, size=n,
                      shape='[shoulder, elbow]' if arm is None else ''),
        *(MODEL_PARAMETERS if arm is None else ()),
    )


# The paper's arm: README "Controller parameters".
CONTROLLER_PARAMETERS = controller_parameters()
CONTROLLER_TABLE = by_name(CONTROLLER_PARAMETERS)


class UrdfContext:
    """The controller's URDF arm in its gain coordinates, and the certified bounds of its gains.

    Fixed for the node's life (urdf, robot_description and gain_coordinates are read-only); the
    bounds (k_g, k_c: a branch and bound each) are computed once per velocity bound
    (``arm_bounds`` remembers them).
    """

    def __init__(self, arm: Any, coordinates: str) -> None:
        self.arm = arm
        self.coordinates = coordinates
        self.table = by_name(controller_parameters(arm))  # the node's table for this arm

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'UrdfContext | None':
        """Return the context the arm parameters name, None for the paper's arm; ConfigError."""
        coordinates = str(values.get(GAIN_COORDINATES, ''))
        if arm_source(values) is None:
            if coordinates == 'joint':
                raise ConfigError(
                    f"{GAIN_COORDINATES} = 'joint' needs a URDF arm (urdf or robot_description): "
                    "the paper's arm runs in its absolute link angles (e.g. urdf:="
                    'package://planar_arm_sim/urdf/planar_arm.urdf for its joint angles)')
            return None
        coordinates = coordinates or 'joint'
        arm = urdf_arm_from(values)
        if coordinates == 'link':
            arm = urdf_arm_from(values, link_angles_map(arm.n))
        return cls(arm, coordinates)

    def bounds(self, velocity_bound: float) -> Any:
        """Return k_g and k_c of the arm for ``velocity_bound`` (computed once each)."""
        from planar_arm_sim.controllers.conditions_n import arm_bounds
        return arm_bounds(self.arm, float(velocity_bound))


class UrdfLaw:
    """A law on a URDF arm, fed and answering in the controller's ``joints`` order.

    The state comes in as joint angles and rates (``joints`` order); the law runs in the
    arm's coordinates (URDF joint order, then q = T theta) and its joint torques go out in
    ``joints`` order again.
    """

    def __init__(self, law: ControlLawN, joints: Sequence[str]) -> None:
        self.law = law
        self.arm = law.model
        names = list(self.arm.joint_names)
        self.to_urdf = [list(joints).index(j) for j in names]  # urdf joint k = joints[to_urdf[k]]
        self.to_joints = [names.index(j) for j in joints]

    def evaluate(self, theta: Sequence[float], dtheta: Sequence[float]) -> list[float]:
        """U for the joints, in ``joints`` order (N m)."""
        th = np.array([theta[i] for i in self.to_urdf])
        dth = np.array([dtheta[i] for i in self.to_urdf])
        u = self.law(self.arm.from_joint(th), self.arm.from_joint(dth, 'dtheta'))
        return [float(u[k]) for k in self.to_joints]


@dataclass(frozen=True)
class ControllerConfig:
    law: str
    kp: np.ndarray
    kv: np.ndarray
    q_desired_joint: np.ndarray
    enforce: bool
    velocity_bound: float
    model: ArmModel | None
    # plant parameter ranges the verdict must cover (parameter model_ranges): {name: (lo, hi)}
    model_ranges: dict[str, tuple[float, float]] | None = None
    joints: tuple[str, ...] = JOINT_NAMES  # the names of the arm's joints on the wire
    urdf: UrdfContext | None = None  # a URDF arm (then ``model`` is None)

    @classmethod
    def from_values(cls, values: Mapping[str, Any],
                    urdf: UrdfContext | None = None) -> 'ControllerConfig':
        """From the node's parameter values, which passed the table; raises ConfigError."""
        if urdf is not None:
            return cls._urdf_config(values, urdf)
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

    @classmethod
    def _urdf_config(cls, values: Mapping[str, Any], urdf: UrdfContext) -> 'ControllerConfig':
        arm = urdf.arm
        n = arm.n
        joints = tuple(values.get('joints', arm.joint_names))
        if sorted(joints) != sorted(arm.joint_names):
            raise ConfigError(f"joints must name the URDF arm's {n} joints "
                              f'{list(arm.joint_names)} (in any order); got {list(joints)}')
        kp = np.array(values['kp'], dtype=float).reshape(n, n)
        kv = np.array(values['kv'], dtype=float).reshape(n, n)
        if not (kp.any() and kv.any()):
            raise ConfigError(
                f'kp and kv are the gains of the URDF arm {arm.name}: {n * n} numbers each '
                f'({n}x{n} row-major, negative definite, on its {urdf.coordinates} angles), '
                'with no default; got ' + ' and '.join(
                    f'{name} = 0' for name, k in (('kp', kp), ('kv', kv)) if not k.any()) +
                ' (a preset: config/urdf/)')
        return cls(str(values['control_law']), kp, kv, np.array(values['q_desired'], dtype=float),
                   bool(values['enforce_conditions']), float(values['velocity_bound']), None,
                   None, joints, urdf)

    def validation(self) -> Any:
        """Return the verdict of the law's conditions (ValidationResult or ValidationN)."""
        if self.urdf is not None:
            from planar_arm_sim.controllers.conditions_n import validate_n
            return validate_n(self.law, self.kp, self.kv, self.urdf.bounds(self.velocity_bound),
                              arm=self.urdf.arm, q_desired=self.q_desired)
        if self.model_ranges:  # every arm in the box, around the controller's model
            return robust_validation(self.law, self.kp, self.kv, self.model, self.model,
                                     self.model_ranges, self.velocity_bound,
                                     equilibria=False)[0]
        return validate(self.law, self.kp, self.kv, self.model, self.velocity_bound)

    @property
    def q_desired(self) -> np.ndarray:
        """q_d in the law's coordinates (the paper's arm: link angles)."""
        if self.urdf is not None:
            return self.urdf.arm.from_joint(self.q_desired_joint, 'q_desired')
        return joint_to_link(self.q_desired_joint)

    def control_law(self) -> Any:
        if self.urdf is not None:
            return UrdfLaw(ControlLawN(self.law, self.kp, self.kv, self.q_desired,
                                       self.urdf.arm), self.joints)
        return ControlLaw(self.law, self.kp, self.kv, self.q_desired, self.model)


@dataclass(frozen=True)
class Decision:
    """Whether a parameter set may be applied, why, and (if so) what to apply."""

    successful: bool
    reason: str
    config: ControllerConfig | None = None
    result: Any = None  # ValidationResult (the paper's arm) or ValidationN (a URDF arm)
    law: Any = None  # ControlLaw or UrdfLaw


def decide(values: Mapping[str, Any], urdf: UrdfContext | None = None) -> Decision:
    """Check a parameter set: the table's bounds, and (if enforced) the law's conditions.

    ``urdf``: the controller's URDF arm (None: the paper's arm).
    """
    reason = table_refusal(CONTROLLER_TABLE if urdf is None else urdf.table, values)
    if reason:
        return Decision(False, reason)
    try:
        cfg = ControllerConfig.from_values(values, urdf)
    except ConfigError as err:
        return Decision(False, str(err))
    try:
        result = cfg.validation()
    except (GainError, ModelError) as err:
        return Decision(False, str(err), cfg)
    if not result.accepted and cfg.enforce:
        return Decision(False, f'{result.reason} (set enforce_conditions to false to apply '
                               f'it anyway){nearest_text(cfg, result)}', cfg, result)
    try:
        law = cfg.control_law()
    except LawError as err:
        return Decision(False, str(err), cfg, result)
    reason = '' if result.accepted else f'conditions broken, applied anyway: {result.reason}'
    return Decision(True, reason, cfg, result, law)


def nearest_text(cfg: ControllerConfig, result: Any) -> str:
    """Return '; nearest accepted: ...' for a refusal (the nearest gains that pass)."""
    if cfg.urdf is not None:
        bounds = cfg.urdf.bounds(cfg.velocity_bound)
        nearest = nearest_passing_n(cfg.law, cfg.kp, cfg.kv, bounds.k_g.upper, bounds.k_c.upper)
    else:
        nearest = nearest_passing(cfg.law, cfg.kp, cfg.kv, result.k_g, result.k_c)
    return f'; nearest accepted: {nearest.paste()}'


def read_joint_angles(names: Sequence[str], positions: Sequence[float],
                      velocities: Sequence[float], joints: Sequence[str]
                      ) -> tuple[list[float], list[float]] | str:
    """Map JointState arrays to (theta, theta') of ``joints``, by name, in that order; or why not.

    For a URDF arm; other names in the message are ignored.
    """
    names, joints = list(names), list(joints)
    if names == joints and len(positions) == len(velocities) == len(names):
        theta, dtheta = list(positions), list(velocities)
    else:
        picked = _by_name(names, positions, velocities, joints)
        if isinstance(picked, str):
            return picked
        theta, dtheta = picked
    if not all(math.isfinite(v) for v in theta + dtheta):
        # NaN is also joint_state_broadcaster's value of a state interface the arm lacks
        return (f'non-finite state of joints {joints}: positions {theta}, velocities '
                f'{dtheta}')
    return theta, dtheta


def read_joint_state(names: Sequence[str], positions: Sequence[float],
                     velocities: Sequence[float], joints: Sequence[str] = JOINT_NAMES
                     ) -> tuple[float, float, float, float] | str:
    """Map JointState arrays to (q1, q2, q1', q2') in link coordinates, by name; or say why not.

    ``joints``: the names of the paper's joint 1 and joint 2 (parameter ``joints``); other
    names in the message are ignored.
    """
    picked = read_joint_angles(names, positions, velocities, joints)
    if isinstance(picked, str):
        return picked
    theta, dtheta = picked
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
