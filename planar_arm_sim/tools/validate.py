"""``planar_arm validate``: gains against the paper's conditions, the rest points, a suggestion.

With ``--model-range`` the verdict covers every arm in the box; with ``--controller-model`` (or a
range) the steady-state error of the mismatched loop, closed form and simulated. With
``--urdf FILE`` the gains of the URDF's n joints (its joint angles): symmetry, definiteness and,
for pd_desired_gravity, eq. (54a) against the certified k_g of ``gravity_bound``; ``--preset
ARM_LAW`` checks one example arm's case (config/urdf/), each option overriding it.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from planar_arm_sim.arm.integrate import SimulationError, step_count
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.arm.paper import DURATION, Q0_JOINT_DEG
from planar_arm_sim.closed_loop.run import run_case
from planar_arm_sim.controllers.conditions import validate
from planar_arm_sim.controllers.laws import ControlLaw, LawError
from planar_arm_sim.controllers.numbers import real
from planar_arm_sim.core.presets import is_urdf_preset
from planar_arm_sim.errors import exact, EXIT_OK, EXIT_REFUSED, UsageError
from planar_arm_sim.limits import DEFAULT_DT
from planar_arm_sim.tools.arguments import (
    add_gain_arguments, check_dt, check_duration, check_velocity_bound, law_and_gains, load_model,
    load_urdf_arm, refuse_with_urdf, URDF_OPTIONS_HELP, urdf_law_and_gains, urdf_preset)
from planar_arm_sim.tools.output import dump_json, validation_dict

HELP = 'check gains against the conditions of contract §3'


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_gain_arguments(p)
    p.add_argument('--dt', type=real, default=None,
                   help='step of the sampled loop for the zero-order-hold check, s '
                   f'({exact(DEFAULT_DT)})')
    p.add_argument('--suggest', action='store_true',
                   help='print the nearest gains that pass (always in --json)')
    p.add_argument('--margin', type=real, default=0.05,
                   help='margin of the suggestion, fraction of each bound (0.05)')
    p.add_argument('--model-range', action='append', metavar='NAME=LOW:HIGH',
                   help='a range of a plant parameter, e.g. m2=1:1.5 (repeatable): the verdict '
                   'is for every arm in the box')
    p.add_argument('--controller-model', help="params file for the controller's model "
                   "(model mismatch); default: the plant's (--model)")
    p.add_argument('--sim-duration', type=real, default=DURATION,
                   help='s of the simulated run next to the steady-state error (%(default)g)')
    p.add_argument('--json', action='store_true')
    p.add_argument('--urdf', metavar='FILE', help=URDF_OPTIONS_HELP)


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
        print_search(result.equilibria_search, len(result.equilibria))
    elif result.equilibria is not None:
        print(f"  equilibria of the closed loop (q' = 0), {len(result.equilibria)} found:")
        print_rest_points(result.equilibria, lambda e: e.q_link_deg, 'link')


def print_search(search: Any, found: int) -> None:
    """Print how many rest points the search found, what it searched, and its notes."""
    print(f"  equilibria of the closed loop (q' = 0), {found} "
          f"{'(all of them)' if search.complete and not search.continuum else 'found'}; "
          f'searched: {search.summary()}')
    for note in search.notes:
        print(f'    note: {note}')


def print_rest_points(equilibria: Any, degrees: Any, frame: str) -> None:
    """Print each rest point in ``frame``'s angles (``degrees(e)``), q_d marked, its stability."""
    for e in equilibria:
        tag = ' (q_d)' if e.is_desired else ''
        print(f'    q = {np.round(degrees(e), 4).tolist()} deg ({frame}){tag}: '
              f'{"locally stable" if e.stable else "NOT stable"} '
              f'(max Re λ = {e.max_real_eigenvalue:.4f})')


def main(args: argparse.Namespace) -> int:
    if args.urdf is not None or is_urdf_preset(args.preset):
        return main_urdf(args)
    from planar_arm_sim.controllers.suggest import nearest_passing
    from planar_arm_sim.controllers.uncertainty import parse_model_ranges, robust_validation
    law, kp, kv, qd_joint_deg = law_and_gains(args)
    q_d = joint_to_link(np.radians(qd_joint_deg))
    dt = check_dt(args.dt if args.dt is not None else DEFAULT_DT)
    vb = check_velocity_bound(args.velocity_bound)
    if not (math.isfinite(args.margin) and 0 < args.margin < 1):
        raise UsageError(f'--margin must lie in (0, 1) (a fraction of each bound); got '
                         f'{args.margin}')
    check_duration(args.sim_duration, '--sim-duration')
    plant = load_model(args.model)
    ctrl_model = load_model(args.controller_model, '--controller-model') \
        if args.controller_model else plant
    ranges = parse_model_ranges(args.model_range, '--model-range') if args.model_range else {}
    if ranges or ctrl_model != plant:  # the steady-state report's simulated run
        step_count(args.sim_duration, dt, '--sim-duration', '--dt')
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
        traj, metrics = run_case(law, kp, kv, np.radians(Q0_JOINT_DEG),
                                 np.radians(qd_joint_deg), duration, dt, arm, ctrl_model)
    except (SimulationError, LawError) as err:
        out['simulated'] = {'duration_s': duration, 'stopped': str(err)}
    else:
        final = metrics['q_final_link_deg']
        gap = None if check.rest_point_deg is None else float(
            np.abs(np.array(final) - np.array(check.rest_point_deg)).max())
        out['simulated'] = {'duration_s': duration, 'q0_joint_deg': list(Q0_JOINT_DEG),
                            'q_final_link_deg': final, 'gap_to_rest_point_deg': gap}
    return out


def print_robust(r) -> None:
    ranges = ' '.join(f'{k}={exact(lo)}:{exact(hi)}' for k, (lo, hi) in r.ranges.items())
    worst = ', '.join(f'{k} = {exact(v)}' for k, v in r.worst_case_arm.items())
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


def main_urdf(args: argparse.Namespace) -> int:
    """Validate n x n gains for the URDF's arm: exit 0 accepted, 1 refused or not proven."""
    from planar_arm_sim.controllers.conditions_n import arm_bounds, validate_n
    from planar_arm_sim.controllers.suggest import nearest_passing_n
    case = urdf_preset(args)
    refuse_with_urdf(args, ('model', 'controller_model', 'model_range') if case
                     else ('preset', 'model', 'controller_model', 'model_range'))
    vb = check_velocity_bound(args.velocity_bound)
    if not (math.isfinite(args.margin) and 0 < args.margin < 1):
        raise UsageError(f'--margin must lie in (0, 1) (a fraction of each bound); got '
                         f'{args.margin}')
    arm = load_urdf_arm(args.urdf)
    if args.qd_deg is None and case is None:
        args.qd_deg = ','.join(['0'] * arm.n)
    law, kp, kv, qd_deg = urdf_law_and_gains(args, arm, case)
    bounds = arm_bounds(arm, vb)
    result = validate_n(law, kp, kv, bounds, arm=arm, q_desired=np.radians(qd_deg),
                        equilibria=True)
    suggestion = nearest_passing_n(law, kp, kv, bounds.k_g.upper, bounds.k_c.upper,
                                   args.margin, passes=result.accepted)
    out = {'urdf': args.urdf, 'arm': arm.name, 'joint_names': list(arm.joint_names),
           'q_desired_deg': [float(x) for x in qd_deg], **result.to_dict()}
    for name, bound in (('k_g', bounds.k_g), ('k_c', bounds.k_c)):
        out.update({f'{name}_evaluations': bound.evaluations, f'{name}_reached': bound.reached,
                    f'{name}_method': bound.method})
    out['suggestion'] = suggestion.to_dict()
    if args.json:
        print(dump_json(out))
    else:
        print_validation_n(result, arm, bounds)
        if args.suggest:
            print_suggestion(suggestion)
    return EXIT_OK if result.accepted else EXIT_REFUSED


def print_validation_n(result, arm, bounds) -> None:
    verdict = 'ACCEPTED' if result.accepted else (
        'REFUSED' if result.decided else 'REFUSED (not proven)')
    print(f'{verdict}: {result.reason}')
    print(f'  {arm.name}: {arm.n} joints ({", ".join(arm.joint_names)}), joint angles')
    for name, bound, what in (('k_g', bounds.k_g, 'dG/dq'), ('k_c', bounds.k_c, 'c(q)')):
        print(f'  {name} in [{bound.lower:.4f}, {bound.upper:.4f}] (certified upper bound; gap '
              f'{bound.gap:.2%}, {bound.evaluations} evaluations of {what}) [{bound.method}]')
    print(f'  eig(Kp) = {np.round(result.kp_eigenvalues, 4).tolist()}, '
          f'eig(Kv) = {np.round(result.kv_eigenvalues, 4).tolist()}')
    if result.kv_bound is not None:
        print(f'  Kv bound (100b) with the upper k_c: λmax(Kv) < {result.kv_bound:.4f}')
    for c in result.checks:
        mark = 'ok  ' if c.holds else ('open' if c.condition in result.undecided else 'FAIL')
        value = 'n/a' if c.value is None else f'{c.value:.4f}'
        bound = 'n/a' if c.bound is None else f'{c.bound:.6g}'
        print(f'  [{mark}] eq. ({c.equation}) {c.condition}: value {value}, bound {bound}')
    for note in result.notes:
        print(f'  note: {note}')
    if result.equilibria_search is not None:
        print_search(result.equilibria_search, len(result.equilibria))
        print_rest_points(result.equilibria, lambda e: e.joint_deg, 'joint')
