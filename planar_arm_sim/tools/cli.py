"""``planar_arm``: the offline tools (validate, simulate, reproduce) and the ROS demo.

Exit codes: 0 success / accepted, 1 refused by the gain conditions, 2 bad input,
3 the simulation stopped (non-finite state).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Sequence

import numpy as np
import yaml

from planar_arm_sim.controllers.conditions import GainError, parse_matrix, parse_vector, validate
from planar_arm_sim.nodes.controller import gain_limit_error, MAX_MODEL_VALUE, VELOCITY_BOUND_RANGE
from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES, LawError
from planar_arm_sim.arm.integrate import DEFAULT_DT, SimulationError
from planar_arm_sim.arm.metrics import summary_lines
from planar_arm_sim.arm.model import ArmModel, joint_to_link, ModelError
from planar_arm_sim.arm.presets import load_case, PRESETS
from planar_arm_sim.closed_loop.run import run_case
from planar_arm_sim.tools import bench
from planar_arm_sim.tools.output import dump_json, validation_dict
from planar_arm_sim.errors import (EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_OK, EXIT_REFUSED,
                                   UsageError)

PAPER_Q0_JOINT_DEG = (0.0, 0.0)
PAPER_QD_JOINT_DEG = (90.0, -135.0)
MAX_ANGLE_DEG = 1.0e6


def _model(path: str | None, label: str = '--model') -> ArmModel:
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
                             f"{MAX_MODEL_VALUE:g} (the nodes' range); got {value}")
    return model


def _dt(value: float) -> float:
    if not (math.isfinite(value) and 0 < value <= 0.1):
        raise UsageError(f'--dt must be in (0, 0.1] s; got {value}')
    return value


def _velocity_bound(value: float) -> float:
    low, high = VELOCITY_BOUND_RANGE  # the controller node's range
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f'--velocity-bound must be a positive finite number of rad/s; '
                         f'got {value}')
    if not low <= value <= high:
        raise UsageError(f'--velocity-bound must lie in [{low:g}, {high:g}] rad/s (the '
                         f"controller node's range); got {value}")
    return value


# --- validate ----------------------------------------------------------------------------------

def print_validation(result) -> None:
    verdict = 'ACCEPTED' if result.accepted else 'REFUSED'
    print(f'{verdict}: {result.reason}')
    print(f'  k_g = {result.k_g:.4f}  [{result.k_g_method}; eq. (6) would give '
          f'{result.k_g_eq6:.4f}]')
    print(f'  k_c = {result.k_c:.4f}  [{result.k_c_method}]')
    print(f'  eig(Kp) = {np.round(result.kp_eigenvalues, 4).tolist()}, '
          f'eig(Kv) = {np.round(result.kv_eigenvalues, 4).tolist()}')
    if result.kv_bound is not None:
        print(f'  Kv bound (100b): λmax(Kv) < {result.kv_bound:.4f}')
    for c in result.checks:
        mark = 'ok  ' if c.holds else 'FAIL'
        value = 'n/a' if c.value is None else f'{c.value:.4f}'
        bound = 'n/a' if c.bound is None else f'{c.bound:.6g}'
        margin = 'n/a' if c.margin is None else f'{c.margin:+.4f}'
        print(f'  [{mark}] eq. ({c.equation}) {c.condition}: value {value}, bound {bound}, '
              f'margin {margin}')
    for note in result.notes:
        print(f'  note: {note}')
    if result.sampling is not None:
        print(f'  {"" if result.sampling.holds else "WARNING: "}{result.sampling.reason} '
              '(beyond the paper; not a reason to refuse)')
    if result.equilibria_search is not None:
        search = result.equilibria_search
        print(f"  equilibria of the closed loop (q' = 0), {len(result.equilibria)} "
              f"{'(all of them)' if search.complete and not search.continuum else 'found'}; "
              f'searched: {search.summary()}')
        for note in search.notes:
            print(f'    note: {note}')
    elif result.equilibria is not None:
        print(f"  equilibria of the closed loop (q' = 0), {len(result.equilibria)} found:")
        for e in result.equilibria:
            tag = ' (q_d)' if e.is_desired else ''
            print(f'    q = {np.round(e.q_link_deg, 4).tolist()} deg (link){tag}: '
                  f'{"locally stable" if e.stable else "NOT stable"} '
                  f'(max Re λ = {e.max_real_eigenvalue:.4f})')


def cmd_validate(args: argparse.Namespace) -> int:
    from planar_arm_sim.controllers.suggest import nearest_passing
    from planar_arm_sim.controllers.uncertainty import parse_model_ranges, robust_validation
    law, kp, kv, qd_joint_deg = _law_and_gains(args)
    q_d = joint_to_link(np.radians(qd_joint_deg))
    dt = _dt(args.dt if args.dt is not None else DEFAULT_DT)
    vb = _velocity_bound(args.velocity_bound)
    if not (math.isfinite(args.margin) and 0 < args.margin < 1):
        raise UsageError(f'--margin must lie in (0, 1) (a fraction of each bound); got '
                         f'{args.margin}')
    if not (math.isfinite(args.sim_duration) and 0 <= args.sim_duration <= 3600):
        raise UsageError(f'--sim-duration must be in [0, 3600] s; got {args.sim_duration}')
    plant = _model(args.model)
    ctrl_model = _model(args.controller_model, '--controller-model') \
        if args.controller_model else plant
    ranges = parse_model_ranges(args.model_range, '--model-range') if args.model_range else {}
    result = validate(law, kp, kv, ctrl_model, vb, q_desired=q_d, equilibria=True, dt=dt,
                      plant=plant)
    robust = None
    if ranges:
        nominal = result
        result, robust = robust_validation(law, kp, kv, ctrl_model, plant, ranges, vb, q_d)
        result.equilibria, result.equilibria_search = nominal.equilibria, \
            nominal.equilibria_search
        result.sampling = nominal.sampling
    suggestion = nearest_passing(law, kp, kv, result.k_g, result.k_c, args.margin,
                                 passes=result.accepted)
    mismatch = None
    if robust is not None or ctrl_model != plant:
        mismatch = steady_state_report(law, kp, kv, q_d, qd_joint_deg, ctrl_model, plant,
                                       robust, ranges, vb, args.sim_duration, dt)
    if args.json:
        doc = validation_dict(result)
        doc['suggestion'] = suggestion.to_dict()
        if robust is not None:
            doc['model_ranges'] = robust.to_dict()
        if mismatch is not None:
            doc['steady_state'] = mismatch
        print(dump_json(doc))
    else:
        print_validation(result)
        if robust is not None:
            print_robust(robust)
        if mismatch is not None:
            print_steady_state(mismatch)
        if args.suggest:
            print_suggestion(suggestion)
    return EXIT_OK if result.accepted else EXIT_REFUSED


def steady_state_report(law: str, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray,
                        qd_joint_deg: np.ndarray, ctrl_model: ArmModel, plant: ArmModel,
                        robust, ranges, velocity_bound: float, duration: float,
                        dt: float) -> dict[str, Any]:
    """Report the rest point near q_d when the plant differs from the controller's model.

    Closed form (first order), exact (the equilibria), and where a simulated run from q0 = 0
    ends.
    """
    from planar_arm_sim.controllers.uncertainty import check_arm
    if robust is not None and robust.arms:
        top = max((c for c in robust.arms if c.offset_deg is not None),
                  key=lambda c: float(np.abs(c.offset_deg).max()), default=robust.arms[0])
        arm = ArmModel(**{**plant.to_dict(), **top.arm})
        check, label = top, 'the arm of the box with the largest steady-state error'
    else:
        ctrl = ControlLaw(law, kp, kv, q_d, ctrl_model)
        arm = plant
        check = check_arm(ctrl, plant, {k: None for k in plant.to_dict()
                                        if getattr(plant, k) != getattr(ctrl_model, k)},
                          'plant', velocity_bound)
        label = "the plant (--model) under the controller's model (--controller-model)"
    out: dict[str, Any] = {'law': law, 'arm': check.arm, 'which': label,
                           'rest_point_deg': check.rest_point_deg,
                           'rest_point_stable': check.rest_point_stable,
                           'offset_deg': check.offset_deg,
                           'offset_first_order_deg': check.offset_first_order_deg,
                           'simulated': None}
    try:
        traj, metrics = run_case(law, kp, kv, np.radians(PAPER_Q0_JOINT_DEG),
                                 np.radians(qd_joint_deg), duration, dt, arm, ctrl_model)
    except (SimulationError, LawError) as err:
        out['simulated'] = {'duration_s': duration, 'stopped': str(err)}
    else:
        final = metrics['q_final_link_deg']
        gap = None if check.rest_point_deg is None else float(
            np.abs(np.array(final) - np.array(check.rest_point_deg)).max())
        out['simulated'] = {'duration_s': duration, 'q0_joint_deg': list(PAPER_Q0_JOINT_DEG),
                            'q_final_link_deg': final, 'gap_to_rest_point_deg': gap}
    return out


def print_robust(r) -> None:
    ranges = ' '.join(f'{k}={lo:g}:{hi:g}' for k, (lo, hi) in r.ranges.items())
    worst = ', '.join(f'{k} = {v:g}' for k, v in r.worst_case_arm.items())
    print(f'  model ranges {ranges}: verdict for every arm in the box; worst case (largest k_g, '
          f'k_c) {worst}: k_g = {r.k_g_worst:.4f}, k_c = {r.k_c_worst:.4f}')
    print(f'    ({r.proof})')
    for c in r.arms:
        arm = ', '.join(f'{k} = {v:.4g}' for k, v in c.arm.items())
        off = 'none' if c.offset_deg is None else _degs(c.offset_deg)
        first = 'n/a' if c.offset_first_order_deg is None else _degs(c.offset_first_order_deg)
        print(f'    {c.kind:6s} {arm}: k_g {c.k_g:.4f}, {c.equilibria} rest point(s), '
              f'{c.stable_equilibria} stable{"" if c.complete else " (NOT proven complete)"}; '
              f'steady-state error {off} deg (first order {first})')
    if r.worst_offset_arm is not None:
        arm = ', '.join(f'{k} = {v:.4g}' for k, v in r.worst_offset_arm.items())
        print(f'    largest steady-state error: {r.worst_offset_deg:.4f} deg at {arm}')


def _degs(values) -> str:
    return str([round(float(x), 4) + 0.0 for x in values])  # + 0.0: no '-0.0'


def print_steady_state(m: dict[str, Any]) -> None:
    arm = ', '.join(f'{k} = {v:.4g}' for k, v in m['arm'].items())
    print(f"  steady state of {m['law']} with {m['which']} ({arm}):")
    if m['rest_point_deg'] is None:
        print('    no rest point found')
    else:
        first = 'n/a' if m['offset_first_order_deg'] is None else _degs(
            m['offset_first_order_deg'])
        print(f"    rest point near q_d {_degs(m['rest_point_deg'])} deg (link), "
              f"{'stable' if m['rest_point_stable'] else 'NOT stable'}; error "
              f"{_degs(m['offset_deg'])} deg (closed form, first order: {first} deg)")
    sim = m['simulated']
    if 'stopped' in sim:
        print(f"    simulated run: stopped: {sim['stopped']}")
    else:
        gap = sim['gap_to_rest_point_deg']
        print(f"    simulated run, q0 = 0, {sim['duration_s']:g} s: ends at "
              f"{_degs(sim['q_final_link_deg'])} deg (link)"
              + ('' if gap is None else f', {gap:.2g} deg from the rest point'))


def print_suggestion(s) -> None:
    if s.unchanged:
        print('  nearest accepted: the gains themselves (they pass)')
        return
    bounds = ', '.join(f'{k} {v:.6g}' for k, v in s.targets.items())
    print(f'  nearest accepted (Frobenius distance {s.distance:.6g}; symmetric, margin '
          f'{s.margin * 100:g} % of each bound: {bounds}):')
    print(f'    {s.paste()}')


def _law_and_gains(args: argparse.Namespace) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    case = load_case(args.preset) if getattr(args, 'preset', None) else None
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
    for name, k in (('kp', kp), ('kv', kv)):
        if gain_limit_error(name, k):  # the nodes' limit: beyond it the numbers overflow
            raise UsageError(gain_limit_error(name, k))
    return law, kp, kv, _angles_deg(parse_vector(qd, '--qd-deg'), '--qd-deg')


def _angles_deg(values: np.ndarray, label: str) -> np.ndarray:
    # Beyond this an angle has no meaning left and its conversions overflow.
    if np.abs(values).max() > MAX_ANGLE_DEG:
        raise UsageError(f'{label} entries must lie within +-{MAX_ANGLE_DEG:g} deg; got '
                         f'{values.tolist()}')
    return values


# --- simulate ----------------------------------------------------------------------------------

def write_csv(path: str, traj) -> None:
    theta = (traj.q @ np.array([[1.0, -1.0], [0.0, 1.0]]))  # rows: [q1, q2 - q1]
    data = np.column_stack([traj.t, traj.q, traj.dq, theta, traj.u])
    header = ('t_s,q1_link_rad,q2_link_rad,dq1_link_rad_s,dq2_link_rad_s,'
              'theta1_joint_rad,theta2_joint_rad,u1_Nm,u2_Nm')
    np.savetxt(path, data, delimiter=',', header=header, comments='', fmt='%.12g')


def cmd_simulate(args: argparse.Namespace) -> int:
    law, kp, kv, qd_deg = _law_and_gains(args)
    case = load_case(args.preset) if args.preset else None
    q0_deg = _angles_deg(parse_vector(args.q0_deg, '--q0-deg'), '--q0-deg') \
        if args.q0_deg is not None else (
        np.degrees(case.initial_positions) if case else np.array(PAPER_Q0_JOINT_DEG))
    dt = _dt(args.dt if args.dt is not None else (case.dt if case else DEFAULT_DT))
    if not (math.isfinite(args.duration) and 0 <= args.duration <= 3600):
        raise UsageError(f'--duration must be in [0, 3600] s; got {args.duration}')
    enforce = not args.no_enforce and (case.enforce_conditions if case else True)
    plant = _model(args.model)
    ctrl_model = _model(args.controller_model, '--controller-model') if args.controller_model \
        else plant
    result = validate(law, kp, kv, ctrl_model, _velocity_bound(args.velocity_bound),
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
    if args.csv:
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


# --- reproduce, demo: separate modules (matplotlib, rclpy are imported only there) ------------

def cmd_reproduce(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.reproduce import reproduce
    return reproduce(args.out, dt=args.dt, figures=not args.no_figures)


def _namespace(text: str) -> str:
    from planar_arm_sim.nodes.ros_common import namespace_arg
    try:
        return namespace_arg(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def cmd_demo(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.demo import run_demo
    return run_demo(args)


def cmd_analyze(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.analyze import run_analyze
    return run_analyze(args)


def cmd_sweep(args: argparse.Namespace) -> int:
    from planar_arm_sim.tools.sweep import cli_sweep
    return cli_sweep(args)


def _add_gain_args(p: argparse.ArgumentParser) -> None:
    p.add_argument('--preset', choices=PRESETS, help='load a paper case (config/paper/NAME.yaml)')
    p.add_argument('--law', help=f'one of {", ".join(LAW_NAMES)}')
    p.add_argument('--kp', help="Kp, 4 numbers row-major: --kp=-20,5,5,-10 or --kp='[...]'")
    p.add_argument('--kv', help='Kv, 4 numbers row-major (negative definite, paper sign)')
    p.add_argument('--qd-deg', help='desired joint position, deg (default 90,-135)')
    p.add_argument('--velocity-bound', type=float, default=1.0,
                   help="|q'| bound for k_c of eq. (94), rad/s (default 1.0)")
    p.add_argument('--model', help='params file with the model (default: Table 1)')


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='planar_arm', description='The planar two-link arm of the paper: validate gains, '
        'simulate the closed loop, reproduce Figs. 2-8, run the ROS demo.')
    sub = parser.add_subparsers(dest='command', required=True)

    p = sub.add_parser('validate', help='check gains against the conditions of contract §3')
    _add_gain_args(p)
    p.add_argument('--dt', type=float, default=None,
                   help='step of the sampled loop for the zero-order-hold check, s (0.001)')
    p.add_argument('--suggest', action='store_true',
                   help='print the nearest gains that pass (always in --json)')
    p.add_argument('--margin', type=float, default=0.05,
                   help='margin of the suggestion, fraction of each bound (0.05)')
    p.add_argument('--model-range', action='append', metavar='NAME=LOW:HIGH',
                   help='a range of a plant parameter, e.g. m2=1:1.5 (repeatable): the verdict '
                   'is for every arm in the box')
    p.add_argument('--controller-model', help="params file for the controller's model "
                   "(model mismatch); default: the plant's (--model)")
    p.add_argument('--sim-duration', type=float, default=20.0,
                   help='s of the simulated run next to the steady-state error (20)')
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser('simulate', help='closed loop offline (RK4, zero-order hold)')
    _add_gain_args(p)
    p.add_argument('--controller-model', help="params file for the controller's model "
                   "(model mismatch); default: the plant's")
    p.add_argument('--q0-deg', help='initial joint position, deg (default 0,0)')
    p.add_argument('--duration', type=float, default=20.0, help='s (default 20)')
    p.add_argument('--dt', type=float, default=None, help='integration step, s (default 0.001)')
    p.add_argument('--no-enforce', action='store_true', help='run gains the validator refuses')
    p.add_argument('--json', action='store_true')
    p.add_argument('--csv', help='write the trajectory to this CSV file')
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser('reproduce', help='the seven paper cases: table and figures')
    p.add_argument('--out', default='out/reproduce', help='output directory')
    p.add_argument('--dt', type=float, default=DEFAULT_DT)
    p.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser('demo', help='plant + controller nodes in closed loop over DDS')
    # The arguments of launch/arm.launch.py (preset, params_file, mode, namespace, record).
    p.add_argument('--preset', choices=PRESETS, default='fig4',
                   help='paper case, config/paper/PRESET.yaml (default fig4)')
    p.add_argument('--params-file', help='a params file for both nodes; replaces --preset')
    p.add_argument('--mode', choices=('lockstep', 'realtime'),
                   help="plant mode (default: the params file's; lockstep in every preset)")
    p.add_argument('--namespace', default='', help='namespace of the pair (default: the root)')
    p.add_argument('--record', help='also record the run to this rosbag2 directory')
    p.add_argument('--duration', type=float, default=10.0, help='sim seconds (default 10)')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: a free one)')
    p.add_argument('--composed', action='store_true',
                   help='run both nodes (and the recorder) in one process, one executor: the '
                   '`arm` executable')
    p.add_argument('--no-clock', action='store_true',
                   help='the plant does not publish /clock (publish_clock:=false) and the '
                   'controller runs on wall time: for a second pair in a shared domain')
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser('analyze', help='metrics, parameter changes and figure of a rosbag2 bag')
    p.add_argument('bag', metavar='BAG_DIR', help='rosbag2 directory (MCAP or sqlite3)')
    p.add_argument('--json', action='store_true', help='the simulate --json fields, and more')
    p.add_argument('--plot', metavar='FILE.png', help="draw q, q' and U against sim time, "
                   'with q_d, the settle band and the settle time')
    p.add_argument('--compare-offline', action='store_true',
                   help='also run simulate with the parameters found in the bag, from its first '
                   'state: the largest difference (and a dotted overlay with --plot)')
    p.add_argument('--qd-deg', help="set-point, joint deg (default: the controller's "
                   'q_desired from /parameter_events, else 90,-135)')
    p.add_argument('--namespace', type=_namespace, default='/',
                   help='the pair to analyse: <ns>/joint_states, <ns>/effort_controller/'
                   'commands and the parameters of <ns>/planar_arm_controller (default /)')
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser('bench', help=bench.HELP)
    bench.add_arguments(p)
    p.set_defaults(func=bench.main)

    p = sub.add_parser('sweep', help='a gain grid: validator accepts vs converges (CSV, PNG)')
    p.add_argument('--law', required=True, help=f'one of {", ".join(LAW_NAMES)}')
    p.add_argument('--kp-grid', help='diag(Kp) grid: START:STOP:NUM (both entries) or '
                   'X0:X1:NX,Y0:Y1:NY, e.g. --kp-grid=-30:-1:40')
    p.add_argument('--kv-grid', help='diag(Kv) grid, same form')
    p.add_argument('--kp', help="base Kp, 4 numbers row-major (default: the law's paper case)")
    p.add_argument('--kv', help='base Kv, 4 numbers row-major')
    p.add_argument('--q0-deg', help='initial joint position, deg (default 0,0)')
    p.add_argument('--qd-deg', help='desired joint position, deg (default 90,-135)')
    p.add_argument('--duration', type=float, default=20.0, help='sim s per gain set (20)')
    p.add_argument('--dt', type=float, default=DEFAULT_DT, help='integration step, s (0.001)')
    p.add_argument('--tol-deg', type=float, default=0.1, help='converged: |q - q_d| (deg) and '
                   "|q'| (deg/s) within this at the end (0.1)")
    p.add_argument('--velocity-bound', type=float, default=1.0,
                   help="|q'| bound for k_c of eq. (94), rad/s (1.0)")
    p.add_argument('--workers', type=int, default=1, help='local processes (1)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='a dask.distributed scheduler, e.g. '
                   'tcp://127.0.0.1:8786 (optional extra)')
    p.add_argument('--out', default='out/sweep', help='output directory (out/sweep)')
    p.add_argument('--no-plot', action='store_true', help='CSV only')
    p.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    p.set_defaults(func=cmd_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (UsageError, GainError, ModelError, LawError, ValueError) as err:
        print(f'planar_arm {args.command}: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as err:  # a file named on the command line: missing, a directory, ...
        print(f'planar_arm {args.command}: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == '__main__':
    sys.exit(main())
