"""``planar_arm simulate``: the closed loop offline (RK4, zero-order hold), after the validator.

Refuses gains the validator refuses unless ``--no-enforce``; prints the run's metrics (``--json``:
the same as a dict) and writes the trajectory with ``--csv``. With ``--urdf FILE`` it runs the
arm of that URDF (n joints, in its joint angles, the controller's model being the plant), whose
gain conditions the validator does not check; ``--preset ARM_LAW`` (config/urdf/) gives the
URDF, the gains, q_d, q0 and dt of one example arm's case, each overridden by its option.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from planar_arm_sim.arm.integrate import SimulationError, step_count
from planar_arm_sim.arm.metrics import joint_summary_lines, summary_lines
from planar_arm_sim.arm.model import joint_to_link, LINK_TO_JOINT
from planar_arm_sim.core.presets import is_urdf_preset, load_case
from planar_arm_sim.arm.paper import DURATION, Q0_JOINT_DEG
from planar_arm_sim.closed_loop.run import run_case, run_urdf_case
from planar_arm_sim.controllers.conditions import validate
from planar_arm_sim.controllers.laws import LawError
from planar_arm_sim.controllers.numbers import parse_vector, real
from planar_arm_sim.errors import exact, EXIT_DIVERGED, EXIT_OK, EXIT_REFUSED, UsageError
from planar_arm_sim.limits import DEFAULT_DT
from planar_arm_sim.core.paths import output_path
from planar_arm_sim.tools.arguments import (
    add_gain_arguments, angles_deg, check_dt, check_duration, check_velocity_bound, law_and_gains,
    load_model, load_urdf_arm, refuse_with_urdf, URDF_OPTIONS_HELP, urdf_law_and_gains,
    urdf_preset, urdf_vector)
from planar_arm_sim.tools.output import dump_json

HELP = 'closed loop offline (RK4, zero-order hold)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_gain_arguments(p)
    p.add_argument('--controller-model', help="params file for the controller's model "
                   "(model mismatch); default: the plant's")
    p.add_argument('--q0-deg', help='initial joint position, deg (default 0,0)')
    p.add_argument('--duration', type=real, default=DURATION, help='s (default %(default)g)')
    p.add_argument('--dt', type=real, default=None,
                   help=f"integration step, s (default: the preset's, else {exact(DEFAULT_DT)})")
    p.add_argument('--no-enforce', action='store_true', help='run gains the validator refuses')
    p.add_argument('--json', action='store_true')
    p.add_argument('--csv', help='write the trajectory to this CSV file')
    p.add_argument('--urdf', metavar='FILE', help=URDF_OPTIONS_HELP)


def write_csv(path: str, traj) -> None:
    theta = traj.q @ LINK_TO_JOINT.T  # rows: [q1, q2 - q1]
    data = np.column_stack([traj.t, traj.q, traj.dq, theta, traj.u])
    header = ('t_s,q1_link_rad,q2_link_rad,dq1_link_rad_s,dq2_link_rad_s,'
              'theta1_joint_rad,theta2_joint_rad,u1_Nm,u2_Nm')
    np.savetxt(path, data, delimiter=',', header=header, comments='', fmt='%.12g')


def main(args: argparse.Namespace) -> int:
    if args.urdf is not None or is_urdf_preset(args.preset):
        return main_urdf(args)
    law, kp, kv, qd_deg = law_and_gains(args)
    case = load_case(args.preset) if args.preset else None
    q0_deg = angles_deg(parse_vector(args.q0_deg, '--q0-deg'), '--q0-deg') \
        if args.q0_deg is not None else (
        np.degrees(case.initial_positions) if case else np.array(Q0_JOINT_DEG))
    dt = check_dt(args.dt if args.dt is not None else (case.dt if case else DEFAULT_DT))
    check_duration(args.duration)
    step_count(args.duration, dt, '--duration', '--dt')
    if args.csv is not None:
        output_path(args.csv, '--csv')
    enforce = not args.no_enforce and (case.enforce_conditions if case else True)
    plant = load_model(args.model)
    ctrl_model = load_model(args.controller_model, '--controller-model') if args.controller_model \
        else plant
    result = validate(law, kp, kv, ctrl_model, check_velocity_bound(args.velocity_bound),
                      q_desired=joint_to_link(np.radians(qd_deg)), dt=dt, plant=plant)
    if result.sampling is not None and not result.sampling.holds:
        print(f'warning: {result.sampling.reason}', file=sys.stderr)
    if not result.accepted and enforce:
        print(f'refused: {result.reason} (pass --no-enforce to run it anyway)', file=sys.stderr)
        return EXIT_REFUSED
    if not result.accepted:
        print(f'warning: conditions broken, running anyway: {result.reason}', file=sys.stderr)
    try:
        traj, metrics = run_case(law, kp, kv, np.radians(q0_deg), np.radians(qd_deg),
                                 args.duration, dt, plant, ctrl_model)
    except LawError as err:
        raise UsageError(str(err)) from None
    except SimulationError as err:
        print(f'simulation stopped: {err}', file=sys.stderr)
        return EXIT_DIVERGED
    out = {'accepted': result.accepted, 'reason': result.reason, 'law': law,
           'kp': kp.ravel().tolist(), 'kv': kv.ravel().tolist(), 'dt': dt,
           'duration': args.duration, 'q0_joint_deg': list(map(float, q0_deg)),
           'qd_joint_deg': list(map(float, qd_deg)), **metrics}
    if args.csv is not None:
        try:
            write_csv(args.csv, traj)
        except OSError as err:
            raise UsageError(f'--csv {args.csv}: cannot write it: {err.strerror}') from None
    if args.json:
        print(dump_json(out))
    else:
        print_run_summary(out)
    return EXIT_OK


def print_run_summary(out: dict[str, Any]) -> None:
    print(f'{out["law"]}: {"accepted" if out["accepted"] else "REFUSED"} - {out["reason"]}')
    print('\n'.join(summary_lines(out)))


def main_urdf(args: argparse.Namespace) -> int:
    """Simulate the URDF's arm in its joint angles, the gains checked first (``validate_n``)."""
    case = urdf_preset(args)
    refuse_with_urdf(args, ('model', 'controller_model', 'csv') if case else
                     ('preset', 'model', 'controller_model', 'csv'))
    arm = load_urdf_arm(args.urdf)
    law, kp, kv, qd_deg = urdf_law_and_gains(args, arm, case)
    q0_deg = urdf_vector(args.q0_deg, '--q0-deg', arm) if args.q0_deg is not None \
        else (np.degrees(case.initial_positions) if case else np.zeros(arm.n))
    dq0 = case.initial_velocities if case else None
    dt = check_dt(args.dt if args.dt is not None else (case.dt if case else DEFAULT_DT))
    check_duration(args.duration)
    step_count(args.duration, dt, '--duration', '--dt')
    from planar_arm_sim.controllers.conditions_n import arm_bounds, NEEDS, validate_n
    vb = check_velocity_bound(args.velocity_bound)
    if args.no_enforce:  # certifying k_g or k_c takes seconds: not for a run told to skip it
        accepted, reason = None, 'the gains are not checked (--no-enforce)'
    else:
        result = validate_n(law, kp, kv, arm_bounds(arm, vb, NEEDS[law]))
        accepted, reason = result.accepted, result.reason
        enforce = case.enforce_conditions if case else True
        if not accepted and enforce:
            print(f'refused: {reason} (pass --no-enforce to run it anyway)', file=sys.stderr)
            return EXIT_REFUSED
        if not accepted:
            print(f'warning: conditions broken, running anyway: {reason}', file=sys.stderr)
    try:
        _, metrics = run_urdf_case(law, kp, kv, np.radians(q0_deg), np.radians(qd_deg),
                                   args.duration, dt, arm, dq0)
    except LawError as err:
        raise UsageError(str(err)) from None
    except SimulationError as err:
        print(f'simulation stopped: {err}', file=sys.stderr)
        return EXIT_DIVERGED
    if accepted is None:
        print(f'note: {reason}', file=sys.stderr)
    out = {'accepted': accepted, 'reason': reason, 'law': law, 'urdf': args.urdf, 'arm': arm.name,
           'joint_names': list(arm.joint_names), 'kp': kp.ravel().tolist(),
           'kv': kv.ravel().tolist(), 'dt': dt, 'duration': args.duration,
           'q0_joint_deg': list(map(float, q0_deg)), 'qd_joint_deg': list(map(float, qd_deg)),
           **metrics}
    if args.json:
        print(dump_json(out))
    else:
        print_urdf_summary(out)
    return EXIT_OK


def print_urdf_summary(out: dict[str, Any]) -> None:
    print(f'{out["law"]} on {out["arm"]} ({len(out["joint_names"])} joints): '
          + ({True: 'accepted - ', False: 'REFUSED - '}.get(out['accepted'], '')
             + out['reason']))
    print('\n'.join(joint_summary_lines(out)))
