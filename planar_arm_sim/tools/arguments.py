"""The options and input checks that ``planar_arm validate`` and ``simulate`` share.

The gain options (``--preset``, ``--law``, ``--kp``, ``--kv``, ``--qd-deg``, ``--velocity-bound``,
``--model``) and the checks of the model file, the step and the velocity bound: each raises
UsageError naming the option, the value and what is allowed: the nodes' ranges, from
``planar_arm_sim/limits.py``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import yaml

from planar_arm_sim.arm.model import ArmModel, ModelError
from planar_arm_sim.arm.urdf_model import UrdfArm
from planar_arm_sim.arm.paper import QD_JOINT_DEG as PAPER_QD_JOINT_DEG
from planar_arm_sim.core.presets import (
    is_urdf_preset, load_case, load_urdf_case, NAMES, PRESETS, urdf_path, UrdfCase)
from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.controllers.numbers import parse_matrix, parse_numbers, parse_vector, real
from planar_arm_sim.errors import exact, UsageError
from planar_arm_sim.limits import (
    DEFAULT_VELOCITY_BOUND, DT_RANGE, MAX_ANGLE, MAX_DURATION, MAX_GAIN, MAX_MODEL_VALUE,
    VELOCITY_BOUND_RANGE)


def add_gain_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--preset', choices=NAMES, metavar='NAME',
                   help=f"a paper case ({', '.join(PRESETS)}: config/paper/NAME.yaml) or an "
                   "example URDF arm's (ARM_LAW: config/urdf/NAME.yaml, its urdf, gains, q_d, "
                   'q0 and dt)')
    p.add_argument('--law', help=f'one of {", ".join(LAW_NAMES)}')
    p.add_argument('--kp', help="Kp, 4 numbers row-major: --kp=-20,5,5,-10 or --kp='[...]'")
    p.add_argument('--kv', help='Kv, 4 numbers row-major (negative definite, paper sign)')
    p.add_argument('--qd-deg', help='desired joint position, deg (default '
                   f'{PAPER_QD_JOINT_DEG[0]:g},{PAPER_QD_JOINT_DEG[1]:g})')
    p.add_argument('--velocity-bound', type=real, default=DEFAULT_VELOCITY_BOUND,
                   help="|q'| bound for k_c of eq. (94), rad/s (default %(default)s)")
    p.add_argument('--model', help='params file with the model (default: Table 1)')


def load_model(path: str | None, label: str = '--model') -> ArmModel:
    if path is None:
        return ArmModel()
    try:
        model = ArmModel.from_yaml(path)
    except FileNotFoundError:
        raise UsageError(f'{label}: no such file: {path}') from None
    except OSError as err:  # a directory, no permission
        raise UsageError(f'{label} {path}: cannot read it: {err.strerror}') from None
    except yaml.YAMLError as err:
        problem, mark = getattr(err, 'problem', None), getattr(err, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise UsageError(f'{label} {path}: not valid YAML: {problem or type(err).__name__}'
                         f'{where}') from None
    except (ModelError, TypeError) as err:
        raise UsageError(f'{label} {path}: {err}') from None
    for name, value in model.to_dict().items():
        if value > MAX_MODEL_VALUE:  # the nodes' parameter range
            raise UsageError(f'{label} {path}: model parameter {name} must be <= '
                             f"{exact(MAX_MODEL_VALUE)} (the nodes' range); got {value}")
    return model


def dt_refusal(value: float, label: str = '--dt') -> str:
    """Why ``value`` is not a step the plant node accepts (DT_RANGE, s), or ''."""
    low, high = DT_RANGE
    if isinstance(value, (int, float)) and not isinstance(value, bool) and low <= value <= high:
        return ''
    return (f"{label} must lie in [{exact(low)}, {exact(high)}] s (the plant node's range); "
            f'got {value}')


def check_dt(value: float) -> float:
    reason = dt_refusal(value)
    if reason:
        raise UsageError(reason)
    return value


def check_duration(value: float, label: str = '--duration') -> float:
    if not (math.isfinite(value) and 0 <= value <= MAX_DURATION):
        raise UsageError(f'{label} must be in [0, {exact(MAX_DURATION)}] s; got {value}')
    return value


def check_velocity_bound(value: float) -> float:
    low, high = VELOCITY_BOUND_RANGE  # the controller node's range
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f'--velocity-bound must be a positive finite number of rad/s; '
                         f'got {value}')
    if not low <= value <= high:
        raise UsageError(f'--velocity-bound must lie in [{exact(low)}, {exact(high)}] rad/s (the '
                         f"controller node's range); got {value}")
    return value


def law_and_gains(args: argparse.Namespace) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    case = load_case(args.preset) if getattr(args, 'preset', None) else None  # a paper case
    law = args.law or (case.law if case else None)
    if law is None:
        raise UsageError('--law is required (or --preset)')
    if law not in LAW_NAMES:
        raise UsageError(f'unknown law {law!r}; allowed: {", ".join(LAW_NAMES)}')
    kp = args.kp if args.kp is not None else (list(case.kp) if case else None)
    kv = args.kv if args.kv is not None else (list(case.kv) if case else None)
    if kp is None or kv is None:
        raise UsageError('--kp and --kv are required (or --preset)')
    qd = args.qd_deg if args.qd_deg is not None else (
        np.degrees(case.q_desired_joint) if case else PAPER_QD_JOINT_DEG)
    kp, kv = parse_matrix(kp, 'kp'), parse_matrix(kv, 'kv')
    check_gains(kp, kv)
    return law, kp, kv, angles_deg(parse_vector(qd, '--qd-deg'), '--qd-deg')


def check_gains(kp: np.ndarray, kv: np.ndarray) -> None:
    for name, k in (('kp', kp), ('kv', kv)):
        if not np.abs(k).max() <= MAX_GAIN:  # the nodes' limit: beyond it the numbers overflow
            raise UsageError(f'{name} entries must lie within +-{exact(MAX_GAIN)}; got '
                             f'{k.ravel().tolist()}')


# --- an arm of n joints from a URDF (--urdf) ----------------------------------------------------

URDF_OPTIONS_HELP = ('the arm of this URDF file (n revolute joints, its joint angles): --kp and '
                     '--kv are n*n numbers row-major, --qd-deg and --q0-deg n joint angles')


def load_urdf_arm(path: str) -> UrdfArm:
    """Return the arm of the URDF file ``path`` in its joint angles; UsageError saying why not."""
    try:
        return UrdfArm(path)
    except ModelError as err:
        raise UsageError(f'--urdf {path}: {err}') from None


def refuse_with_urdf(args: argparse.Namespace, options: tuple[str, ...]) -> None:
    """Refuse the first of ``options`` (dest names) given beside --urdf, naming it."""
    for dest in options:
        if getattr(args, dest, None) not in (None, False):
            flag = '--' + dest.replace('_', '-')
            raise UsageError(f"{flag} does not apply with --urdf (it describes the paper's "
                             'two-link arm)')


def urdf_preset(args: argparse.Namespace) -> UrdfCase | None:
    """Return the URDF preset ``--preset`` names (None if none); set ``args.urdf`` to its file.

    ``--urdf`` beside it must name the same file.
    """
    if not is_urdf_preset(getattr(args, 'preset', None)):
        return None
    case = load_urdf_case(args.preset)
    given = args.urdf
    args.urdf = str(case.urdf_file)
    if given is not None and urdf_path(given).resolve() != case.urdf_file.resolve():
        raise UsageError(f'--urdf {given} is not the arm of --preset {case.name} ({case.urdf}); '
                         'leave --urdf out with a URDF preset')
    return case


def urdf_vector(value: str, label: str, arm: UrdfArm) -> np.ndarray:
    """Return n joint angles in deg from ``value``, n the URDF's joints (UsageError if not)."""
    n = arm.n
    what = f'{n} numbers (one angle per joint of {arm.name}: {", ".join(arm.joint_names)})'
    return angles_deg(parse_numbers(value, label, n, what=what, error=UsageError), label)


def urdf_law_and_gains(args: argparse.Namespace, arm: UrdfArm, case: UrdfCase | None = None
                       ) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """Return (law, Kp, Kv, q_d in deg) for the URDF's n joints, each size checked.

    An option not given comes from ``case`` (a URDF preset), if any.
    """
    law, kp_text, kv_text, qd_text = args.law, args.kp, args.kv, args.qd_deg
    if case is not None:
        law = law if law is not None else case.law
        kp_text = kp_text if kp_text is not None else case.kp.ravel().tolist()
        kv_text = kv_text if kv_text is not None else case.kv.ravel().tolist()
        qd_text = qd_text if qd_text is not None else np.degrees(case.q_desired).tolist()
    if law is None:
        raise UsageError('--law is required')
    if law not in LAW_NAMES:
        raise UsageError(f'unknown law {law!r}; allowed: {", ".join(LAW_NAMES)}')
    for flag, value in (('--kp', kp_text), ('--kv', kv_text), ('--qd-deg', qd_text)):
        if value is None:
            raise UsageError(f'{flag} is required with --urdf')
    n = arm.n
    what = f'{n * n} numbers (a {n}x{n} matrix, row-major, for the {n} joints of {arm.name})'
    kp, kv = (parse_numbers(value, name, n * n, what=what, rows=n, error=UsageError)
              .reshape(n, n) for name, value in (('kp', kp_text), ('kv', kv_text)))
    check_gains(kp, kv)
    return law, kp, kv, urdf_vector(qd_text, '--qd-deg', arm)


def angles_deg(values: np.ndarray, label: str) -> np.ndarray:
    """Return joint angles in deg if each is within the nodes' +-MAX_ANGLE rad; else UsageError."""
    if not np.abs(np.radians(values)).max() <= MAX_ANGLE:
        raise UsageError(f'{label} entries must lie within +-{exact(MAX_ANGLE)} rad '
                         f"(+-{math.degrees(MAX_ANGLE):.2f} deg, the nodes' limit); got "
                         f'{values.tolist()} deg')
    return values
