"""The goals and BENCHMARKS.md of one run: every figure and every sentence from that run's data.

Nothing here measures: each function reads the dictionary ``planar_arm bench --json`` prints
(the sections' results) and renders it. The prose is generated too, so no figure in the report
is older than the run that wrote it; a goal the run missed gets a note built from its figures.
"""

from __future__ import annotations

import math
import re
from typing import Any, Callable

import numpy as np

Lines = list[str]


def fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return 'n/a'
    if isinstance(x, bool):
        return 'yes' if x else 'no'
    if isinstance(x, (int, np.integer)):
        return str(x)
    if isinstance(x, float) and not math.isfinite(x):
        return 'n/a'
    if abs(x) >= 1e4 or (x != 0 and abs(x) < 1e-3):
        return f'{x:.{digits}g}'
    return f'{x:.{digits}g}' if abs(x) < 100 else f'{x:.0f}'


def _pct(x: float) -> str:
    return f'{100 * x:.0f} %' if math.isfinite(x) else 'n/a'


def _shares(shares: dict[str, float]) -> str:
    return ', '.join(f'{k} {_pct(v)}' for k, v in shares.items())


def _case_title(case: str) -> str:
    return re.sub(r'^fig(\d+)$', r'Fig. \1', case)


# --- goals --------------------------------------------------------------------------------------

# The loop's targets, for an otherwise idle machine (load average below IDLE_LOAD at the start).
IDLE_LOAD = 2.0
COMPOSED_MIN_STEPS_PER_S = 4000
COMPOSED_MIN_OVER_FLOOR = 0.6  # of the one-process two-message ping-pong
TWO_PROCESS_MIN_OVER_FLOOR = 0.8  # of the two-process two-message ping-pong
RECORDING_MAX_SLOWDOWN_PCT = 20.0
REALTIME_HZ = 1000.0
REALTIME_MAX_RATE_ERROR_PCT = 0.5
REALTIME_MAX_JITTER_P99_MS = 0.3
ROUNDS_MAX_SPREAD = 1.2  # max / min of the two-process rounds' steps/s: within 20 %
# The URDF arm path (section 8): the 6-DoF arm's simulate and validate, slowest law.
URDF_SIMULATE_MIN_REAL_TIME = 10.0
URDF_VALIDATE_MAX_CPU_S = 10.0


def recording_label(mode: str, loop: dict[str, Any]) -> str:
    """Name a way of recording (a key of ``loop['recordings']``) for the report."""
    return {'composed': 'composed',
            'two_process': 'two processes',
            'two_process_burners': f'two processes, {loop["burners"]} CPU burners',
            'two_process_recorder_stopped': 'two processes, the recorder stopped '
                                            f'{loop["recorder_stopped_s"]} s'}[mode]


def realtime_rate_error_pct(rt: dict[str, Any]) -> float:
    """Return how far the realtime tick rate is from 1 kHz, in % of it."""
    return 100 * abs(rt.get('tick_rate_hz', math.nan) - REALTIME_HZ) / REALTIME_HZ


def _loop_goals(loop: dict[str, Any]) -> list[tuple[str, float, str, bool]]:
    """(goal, value, target, met) of the ROS loop, from one run."""
    rt = loop['realtime_composed']
    rate_err = realtime_rate_error_pct(rt)
    j99 = rt.get('tick_jitter_p99_ms', math.nan)
    rate = loop['composed']['steps_per_s']
    slowdown = 100 * loop['recording_slowdown']
    out = [
        ('composed lockstep steps/s', rate, f'>= {COMPOSED_MIN_STEPS_PER_S}',
         rate >= COMPOSED_MIN_STEPS_PER_S),
        ('composed lockstep / one-process 2-message floor', loop['composed_over_floor'],
         f'>= {COMPOSED_MIN_OVER_FLOOR}', loop['composed_over_floor'] >= COMPOSED_MIN_OVER_FLOOR),
        ('two-process lockstep / two-process 2-message floor', loop['two_process_over_floor'],
         f'>= {TWO_PROCESS_MIN_OVER_FLOOR}',
         loop['two_process_over_floor'] >= TWO_PROCESS_MIN_OVER_FLOOR),
        ('recording slow-down of the composed loop, %', slowdown,
         f'<= {RECORDING_MAX_SLOWDOWN_PCT:g}', slowdown <= RECORDING_MAX_SLOWDOWN_PCT)]
    for mode, v in loop['recordings'].items():
        lost = v['lost_states'] + v['lost_commands']
        out.append((f'messages lost recording ({recording_label(mode, loop)})', float(lost),
                    '0', lost == 0))
    out += [
        ('composed realtime rate error vs 1 kHz, %', rate_err,
         f'<= {REALTIME_MAX_RATE_ERROR_PCT:g}', rate_err <= REALTIME_MAX_RATE_ERROR_PCT),
        ('composed realtime p99 period jitter, ms', j99, f'<= {REALTIME_MAX_JITTER_P99_MS:g}',
         j99 <= REALTIME_MAX_JITTER_P99_MS),
        ('two-process rounds, max / min steps/s', loop['two_process_spread'],
         f'<= {ROUNDS_MAX_SPREAD:g}', loop['two_process_spread'] <= ROUNDS_MAX_SPREAD)]
    return out


def _urdf_goals(ur: dict[str, Any]) -> list[tuple[str, float, str, bool]]:
    """(goal, value, target, met) of the URDF arm's simulate and validate, from one run."""
    rate = min(v['simulate']['real_time_factor'] for v in ur['laws'].values())
    cpu = max(v['validate']['cpu_s'] for v in ur['laws'].values())
    return [
        (f'URDF {ur["arm"]} simulate, x real time (slowest law)', rate,
         f'>= {URDF_SIMULATE_MIN_REAL_TIME:g}', rate >= URDF_SIMULATE_MIN_REAL_TIME),
        (f'URDF {ur["arm"]} validate, CPU s (slowest law)', cpu,
         f'<= {URDF_VALIDATE_MAX_CPU_S:g}', cpu <= URDF_VALIDATE_MAX_CPU_S)]


def goals(r: dict[str, Any]) -> list[dict[str, Any]]:
    """Each goal of the sections that ran: its value in this run, its target, met or not."""
    laws, off = r.get('laws'), r.get('offline')
    out = []

    def goal(text: str, value: float | None, target: str, met: bool | None) -> None:
        out.append({'goal': text, 'value': value, 'target': target, 'met': met})
    if laws:
        worst = max(v['call_us'] for v in laws['laws'].values())
        goal('each law <= 10 us per evaluation (slowest law)', worst, '<= 10 us', worst <= 10)
    if off:
        goal('offline simulation, x real time', off['sim_s_per_wall_s'], '>= 50',
             off['sim_s_per_wall_s'] >= 50)
        ratios = [v['times_slower_than_simulate'] for k, v in off['accuracy_zoh'].items()
                  if k.startswith('solve_ivp') and v]
        best = min(ratios) if ratios else None
        goal('solve_ivp wall time / simulate wall time, same 1e-6 rad', best, '>= 10',
             None if best is None else best >= 10)
    if r.get('loop'):
        for g in _loop_goals(r['loop']):
            goal(*g)
    b = r.get('batch')
    if b:
        v = b['runs']['10000']['trajectory_s_per_wall_s']
        goal('batch trajectory-s per wall-s at N = 10 000', v, '>= 10 000', v >= 10000)
    eq = r.get('equilibria')
    if eq:
        goal('equilibria of one gain set, CPU s (slowest case)', eq['max_cpu_s'], '<= 0.3',
             eq['max_cpu_s'] <= 0.3)
        v = eq['import_cli']['process_cpu_s']
        goal('importing the CLI, CPU s of a fresh process', v, '<= 0.5', v <= 0.5)
    ur = r.get('urdf')
    if ur:
        for g in _urdf_goals(ur):
            goal(*g)
    return out


# --- the sections of BENCHMARKS.md ------------------------------------------------------------

def _header(r: dict[str, Any]) -> Lines:
    mc = r['machine']
    start = mc['load_average'][0]
    idle = (f'below {IDLE_LOAD:g}: an otherwise idle machine, as the targets assume'
            if start < IDLE_LOAD else
            f'not below {IDLE_LOAD:g}: taken under load, the targets are for an otherwise idle '
            'machine')
    domain = f' ROS domain {r["domain_id"]}.' if 'domain_id' in r else ''
    lines = [
        '# Benchmarks', '',
        f'Written by `planar_arm bench{" --quick" if r["quick"] else ""}` on {r["date"]}, '
        f'{mc["cpu"]}, {mc["cores"]} cores ({mc["platform"]}), Python {mc["python"]}, '
        f'numpy {mc["numpy"]}; load average (1, 5, 15 min) at the start {mc["load_average"]}, '
        f'at the end {r["load_average_end"]} (at the start {idle}).{domain} The ratios '
        'within this run are what count; regenerate with `make bench`.', '',
        '## Goals', '', '| goal | value | target | pass |', '|---|---|---|---|']
    verdict = {True: 'pass', False: 'fail', None: 'n/a'}
    for g in r['goals']:
        lines.append(f'| {g["goal"]} | {fmt(g["value"])} | {g["target"]} | '
                     f'{verdict[g["met"]]} |')
    return lines


def _laws(laws: dict[str, Any]) -> Lines:
    lines = ['', '## 1. Law cost (µs per evaluation, best of repeated runs)', '',
             f'Floor: one 2×2 `np.linalg.solve` = {fmt(laws["baseline_solve_us"])} µs. '
             f'`forward_dynamics` (textbook, with the solve) = '
             f'{fmt(laws["forward_dynamics_us"])} µs; `ArmModel.accel` (closed form, '
             f'floats) = {fmt(laws["accel_closed_form_us"])} µs.', '',
             '| law | `law(q, dq)` (arrays, the nodes) | `law.evaluate` (floats, simulate) '
             '| textbook matrix form |', '|---|---|---|---|']
    for name, v in laws['laws'].items():
        lines.append(f'| {name} | {fmt(v["call_us"])} | {fmt(v["evaluate_us"])} | '
                     f'{fmt(v["matrix_form_us"])} |')
    pc = laws['paper_claim']
    verdict = {True: 'confirms', False: 'does not confirm'}
    base = laws['laws']['pd_desired_gravity']
    conversions = [v['call_us'] - v['evaluate_us'] for v in laws['laws'].values()]
    lines += ['', f'The paper\'s claim ({pc["claim"]}): the textbook form '
                  f'{verdict[pc["textbook_form_confirms"]]} it (cheapest to dearest: '
                  f'{", ".join(laws["ranking_matrix_form"])}); the closed form '
                  f'{verdict[pc["closed_form_confirms"]]} it '
                  f'({", ".join(laws["ranking_evaluate"])}, by `evaluate`; by `law(q, dq)`, '
                  f'whose array conversions add {fmt(min(conversions))} to '
                  f'{fmt(max(conversions))} µs to each law: '
                  f'{", ".join(laws["ranking_call"])}). Cost relative to '
                  'pd_desired_gravity, textbook / closed form: ' + ', '.join(
                      f'{n} {fmt(v["matrix_form_us"] / base["matrix_form_us"], 2)} / '
                      f'{fmt(v["evaluate_us"] / base["evaluate_us"], 2)}'
                      for n, v in laws['laws'].items() if n != 'pd_desired_gravity')
              + f' (the median of the {laws["repeats"]} repeats of a figure lies '
              f'{_pct(laws["repeat_spread_median"])} above its best in this run, typically, '
              f'and up to {_pct(laws["repeat_spread"])}: ratios closer to 1 than that are '
              'noise).']
    return lines


def _offline(off: dict[str, Any]) -> Lines:
    acc = off['accuracy_zoh']
    loosest, tightest = acc['tolerances_tried']
    lines = ['', f'## 2. Offline simulation ({_case_title(off["case"])} case, '
                 f'dt = {1e3 * off["dt"]:g} ms)', '',
             f'`planar_arm simulate` work (loop + metrics), {off["duration_s"]:g} s: '
             f'{fmt(off["simulate_wall_s"])} s wall = **{fmt(off["sim_s_per_wall_s"])}× '
             'real time**.', '',
             f'Accuracy on the sampled loop (command held over each step, contract §6), '
             f'{acc["horizon_s"]:g} s, against {acc["reference"]}; each solve_ivp at the '
             f'loosest rtol = atol ({loosest:g} … {tightest:g}) that reaches '
             f'{acc["tolerance_rad"]:g} rad:', '',
             '| tool | tolerance | max error, rad | wall, s | × simulate |',
             '|---|---|---|---|---|',
             '| simulate (RK4, one step per sample) | — | '
             f'{fmt(acc["simulate"]["error_rad"])} '
             f'| {fmt(acc["simulate"]["wall_s"])} | 1 |']
    for method in ('DOP853', 'RK45'):
        v = acc.get(f'solve_ivp_{method}')
        if v:
            lines.append(f'| solve_ivp {method}, per held step | {v["rtol_atol"]:g} | '
                         f'{fmt(v["error_rad"])} | {fmt(v["wall_s"])} | '
                         f'{fmt(v["times_slower_than_simulate"])} |')
        else:
            lines.append(f'| solve_ivp {method} | none reached it | | | |')
    cont = off['continuous_solve_ivp']
    lines += ['', 'For scale, the continuous-time loop (no hold: a different problem, '
                  f'{fmt(cont["zoh_effect_rad"])} rad away from the sampled one) in one '
                  'solve_ivp call at the loosest tolerance reaching '
                  f'{acc["tolerance_rad"]:g} rad of its own reference: ' + '; '.join(
                      f'{m} {fmt(v["wall_s"])} s ({v["rhs_evaluations"]} evaluations, '
                      f'tol {v["rtol_atol"]:g})' for m, v in cont.items()
                      if isinstance(v, dict)) + '.']
    return lines


def _dds(dds: dict[str, Any]) -> Lines:
    pp, pps = dds['ping_pong'], dds['ping_pong_single_executor']
    return ['', '## 3. The executor at the two-process floor (rounds interleaved)', '',
            'The two-process ping-pong: a state out, its answer back, two messages per round '
            'trip and no work (the floor of section 7).', '',
            '| executor | round trips / s | p50 round trip, ms | p99 round trip, ms '
            '| ping CPU per round trip, ms |', '|---|---|---|---|---|',
            f"| the nodes' (`{dds['executor']}`) | {fmt(pp['round_trips_per_s'])} | "
            f'{fmt(pp["p50_ms"])} | {fmt(pp["p99_ms"])} | '
            f'{fmt(pp["ping_cpu_ms_per_round_trip"])} |',
            f'| SingleThreadedExecutor (PLANAR_ARM_EXECUTOR=single) | '
            f'{fmt(pps["round_trips_per_s"])} | {fmt(pps["p50_ms"])} | {fmt(pps["p99_ms"])} | '
            f'{fmt(pps["ping_cpu_ms_per_round_trip"])} |', '',
            f'Medians of {len(dds["rounds"])} rounds.']


def _realtime(rt: dict[str, Any]) -> Lines:
    return ['', '## 4. Realtime mode at 1 kHz (plant + controller, the timing the plant '
                f'measures over its last {fmt(rt.get("tick_samples"))} ticks)', '',
            '| achieved rate, Hz | jitter p50, ms | jitter p99, ms | jitter max, ms '
            '| command age p50, ms | command age p99, ms | command lag p50 / p99 / max, '
            'steps | overruns | stale |',
            '|---|---|---|---|---|---|---|---|---|',
            f'| {fmt(rt.get("tick_rate_hz"), 5)} | {fmt(rt.get("tick_jitter_p50_ms"))} | '
            f'{fmt(rt.get("tick_jitter_p99_ms"))} | {fmt(rt.get("tick_jitter_max_ms"))} | '
            f'{fmt(rt.get("command_age_p50_ms"))} | {fmt(rt.get("command_age_p99_ms"))} | '
            + ' / '.join(fmt(rt.get(f'command_lag_{q}_steps')) for q in ('p50', 'p99', 'max'))
            + f' | {rt["overruns"]} | {rt["stale_commands"]} |', '',
            f'CPU per tick: plant {fmt(rt.get("plant_cpu_ms_per_step"))} ms, controller '
            f'{fmt(rt.get("controller_cpu_ms_per_step"))} ms, of the 1 ms period.']


def _batch(b: dict[str, Any]) -> Lines:
    lines = ['', f'## 5. Batch ({b["law"]}, dt = {1e3 * b["dt"]:g} ms, N gain sets stepped '
                 'together)', '',
             '| N | sim s each | wall, s | trajectory-s / wall-s | ns per loop-step |',
             '|---|---|---|---|---|']
    for n, v in b['runs'].items():
        lines.append(f'| {n} | {v["duration_s"]:g} | {fmt(v["wall_s"])} | '
                     f'{fmt(v["trajectory_s_per_wall_s"])} | {fmt(v["ns_per_loop_step"])} |')
    lines += ['', f'Scalar `simulate`, one loop: '
                  f'{fmt(b["scalar_simulate_trajectory_s_per_wall_s"])} trajectory-s / '
                  'wall-s. Where a step goes at N = 10 000 (cProfile): '
                  + _shares(b['profile_n10000']) + '.']
    return lines


def _equilibria(eq: dict[str, Any]) -> Lines:
    lines = ['', '## 6. Equilibria of one gain set (CPU s, best of repeated runs)', '',
             'The search of controllers/equilibria.py (region proof, cell exclusion, '
             'vectorized Newton, Kantorovich) against a multi-start root search '
             '(scipy hybr from a grid of starts, `find_equilibria_multistart` of '
             'tools/bench/equilibria.py: the reference).',
             '', '| case | law | rest points (stable) | proven complete | CPU, s | '
             'multi-start: rest points | multi-start CPU, s | × faster | '
             'multi-start list agrees |',
             '|---|---|---|---|---|---|---|---|---|']
    for name, v in eq['cases'].items():
        lines.append(f'| {name} | {v["law"]} | {v["count"]} ({v["stable"]}) | '
                     f'{fmt(v["complete"])} ({v["method"]}) | {fmt(v["cpu_s"])} | '
                     f'{v["old_count"]} | {fmt(v["old_cpu_s"])} | {fmt(v["speedup"])} | '
                     f'{fmt(v["old_agrees"])} |')
    ic, io, inp = eq['import_cli'], eq['import_cli_with_scipy_optimize'], eq['import_numpy']
    lines += ['', f'Importing the CLI (`import planar_arm_sim.tools.cli`, fresh interpreter): '
                  f'{fmt(ic["wall_s"])} s wall, {fmt(ic["process_cpu_s"])} s CPU for the '
                  f'process; with scipy.optimize loaded too: '
                  f'{fmt(io["wall_s"])} s wall, {fmt(io["process_cpu_s"])} s CPU; numpy '
                  f'alone: {fmt(inp["wall_s"])} s wall, {fmt(inp["process_cpu_s"])} s CPU.']
    return lines


def _loop(loop: dict[str, Any], cores: int) -> Lines:
    lines = ['', '## 7. The ROS loop: lockstep against its floors, the record, realtime', '',
             '### Lockstep, rounds interleaved (steps or round trips / s)', '',
             '| round | one-process floor | composed | / floor | composed recording '
             '| two-process floor | two processes | / floor |',
             '|---|---|---|---|---|---|---|---|']
    for k, x in enumerate(loop['rounds'], 1):
        f1 = x['floor_one_process']['round_trips_per_s']
        f2 = x['floor_two_process']['round_trips_per_s']
        c, t = x['composed']['steps_per_s'], x['two_process']['steps_per_s']
        lines.append(f'| {k} | {fmt(f1)} | {fmt(c)} | {fmt(c / f1)} | '
                     f'{fmt(x["composed_recording"]["steps_per_s"])} | {fmt(f2)} | {fmt(t)} | '
                     f'{fmt(t / f2)} |')
    c, cr, t = loop['composed'], loop['composed_recording'], loop['two_process']
    lines += [
        f'| median | {fmt(loop["floor_one_process"])} | {fmt(c["steps_per_s"])} | '
        f'{fmt(loop["composed_over_floor"])} | {fmt(cr["steps_per_s"])} | '
        f'{fmt(loop["floor_two_process"])} | {fmt(t["steps_per_s"])} | '
        f'{fmt(loop["two_process_over_floor"])} |', '',
        'A floor is the two-message ping-pong of its shape (pingpong.py: the state and its '
        "answer, nothing else); a ratio is the median of the rounds' ratios. Recording slows "
        f'the composed loop by **{_pct(loop["recording_slowdown"])}**; the two-process rounds '
        f'spread by **{fmt(loop["two_process_spread"])}x** (max / min). CPU per step (ms, '
        'medians): composed ' + _cpu(c) + '; composed recording ' + _cpu(cr)
        + '; two processes ' + _cpu(t) + '.', '',
        '### What each recording lost', '',
        "Counted in the bag against the plant's exit summary (loop.loss_figures): states "
        'expected = plant steps + 1, commands expected = plant steps; a copy of a state (same '
        'stamp) or of an answer counts once. The composed arm (`arm --record`) writes its '
        'own messages in-process as it publishes them; every two-process plant is told about '
        'its recorder process (`recorders`), which holds it back.', '',
        '| recording | runs | steps/s | plant steps | distinct states | state copies '
        '| distinct answers | answer copies | lost states | lost commands |',
        '|---|---|---|---|---|---|---|---|---|---|']
    for mode, v in loop['recordings'].items():
        lines.append(f'| {recording_label(mode, loop)} | {len(v["runs"])} | '
                     f'{fmt(v["steps_per_s"])} | {v["plant_steps"]} | {v["states_distinct"]} | '
                     f'{v["state_copies"]} | {v["answers_distinct"]} | {v["answer_copies"]} | '
                     f'{v["lost_states"]} | {v["lost_commands"]} |')
    rt = loop['realtime_composed']
    lines += ['', '### Realtime at 1 kHz, composed', '',
              '| rate, Hz | rate error, % | jitter p50, ms | jitter p99, ms | jitter max, ms '
              '| overruns | stale | CPU per tick, ms |', '|---|---|---|---|---|---|---|---|',
              f'| {fmt(rt.get("tick_rate_hz"), 5)} | {fmt(realtime_rate_error_pct(rt))} | '
              f'{fmt(rt.get("tick_jitter_p50_ms"))} | {fmt(rt.get("tick_jitter_p99_ms"))} | '
              f'{fmt(rt.get("tick_jitter_max_ms"))} | {fmt(rt.get("overruns"))} | '
              f'{fmt(rt.get("stale_commands"))} | {fmt(sum(rt["cpu_ms_per_step"].values()))} |']
    lines += _scaling(loop['scaling'], cores)
    prof = loop.get('profile_composed')
    if prof:
        lines += ['', '### Where a composed lockstep step goes (cProfile, own time)', '',
                  '| part | share |', '|---|---|'] + [
                      f'| {k} | {_pct(v)} |' for k, v in prof.items()]
    return lines


def _cpu(run: dict[str, Any]) -> str:
    return ', '.join(f'{n} {fmt(v)}' for n, v in run['cpu_ms_per_step'].items())


def _scaling(sc: dict[str, Any], cores: int) -> Lines:
    lines = ['', '### Scaling: namespaced pairs', '',
             '| arms | composed: steps/s total | per arm | CPU ms per step | two processes '
             'each: steps/s total | per arm | CPU ms per step |', '|---|---|---|---|---|---|---|']
    for arms in sc['composed']:
        a, b = sc['composed'][arms], sc['two_process'][arms]
        lines.append(f'| {arms} | {fmt(a["steps_per_s_total"])} | {fmt(a["steps_per_s_per_arm"])}'
                     f' | {fmt(a["cpu_ms_per_step"])} | {fmt(b["steps_per_s_total"])} | '
                     f'{fmt(b["steps_per_s_per_arm"])} | {fmt(b["cpu_ms_per_step"])} |')
    one, most = sc['composed'].get('1'), sc['composed'].get(max(sc['composed'], key=int))
    if one and most:
        n = max(sc['composed'], key=int)
        spread = sc['two_process'][n]['steps_per_s_total'] / sc['two_process']['1'][
            'steps_per_s_total']
        lines += ['', f'Composed, {n} arms share one executor, so one core: the total rate is '
                  f'{fmt(most["steps_per_s_total"] / one["steps_per_s_total"])}x that of one '
                  f'arm, each arm {fmt(most["steps_per_s_per_arm"] / one["steps_per_s_per_arm"])}x'
                  f'; as processes the pairs spread over the {cores} cores '
                  f'({fmt(spread)}x the total of one pair).']
    return lines


def _diagonal(values: list[float]) -> str:
    return 'diag(' + ', '.join(f'{x:g}' for x in values) + ')'


def _urdf(ur: dict[str, Any]) -> Lines:
    parts = ur['step_parts']
    lines = ['', f'## 8. The URDF arm path ({ur["arm"]}, {len(ur["qd_joint_deg"])} joints)', '',
             f'`planar_arm simulate --preset {ur["arm"].split(".")[0]}_<law> --no-enforce` '
             f'over {fmt(ur["duration_s"])} s of sim time at dt = {1e3 * ur["dt"]:g} ms from '
             f'q0 = {ur["q0_joint_deg"]} to q_d = {ur["qd_joint_deg"]} deg (joint), and '
             "`planar_arm validate --preset`, each run in the bench's process through its "
             f'command (CPU s of the command, best of {ur["repeats"]}).', '',
             '| law | Kp | Kv | simulate CPU, s | × real time | µs per step | final error, deg '
             '| settle, s | validate CPU, s | validator |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for law, v in ur['laws'].items():
        sim, val = v['simulate'], v['validate']
        lines.append(f'| {law} | {_diagonal(v["kp_diagonal"])} | {_diagonal(v["kv_diagonal"])} '
                     f'| {fmt(sim["cpu_s"])} | {fmt(sim["real_time_factor"])} | '
                     f'{fmt(sim["us_per_step"])} | {fmt(sim["final_error_deg"])} | '
                     f'{fmt(sim["settle_time_s"])} | {fmt(val["cpu_s"])} | '
                     f'{"accepted" if val["accepted"] else "not accepted"} '
                     f'(exit {val["exit_code"]}) |')
    lines += ['', f"A step is four forward dynamics (Pinocchio's ABA without the argument "
                  f'checks, {fmt(parts["forward_dynamics_us"])} µs each; '
                  f'{fmt(parts["forward_dynamics_checked_us"])} µs through the checked API) '
                  'and one law call (' + ', '.join(
                      f'{law} {fmt(us)} µs' for law, us in parts['law_us'].items())
              + "); the rest is the RK4 stages' array arithmetic and the loop."]
    return lines


def markdown(r: dict[str, Any]) -> str:
    """BENCHMARKS.md of the run ``r``: the goals, each section that ran, the notes."""
    lines = _header(r)
    for key, render in (('laws', _laws), ('offline', _offline), ('dds', _dds)):
        if r.get(key):
            lines += render(r[key])
    if r.get('dds'):
        lines += _realtime(r['dds']['realtime'])
    for key, render in (('batch', _batch), ('equilibria', _equilibria)):
        if r.get(key):
            lines += render(r[key])
    if r.get('loop'):
        lines += _loop(r['loop'], r['machine']['cores'])
    if r.get('urdf'):
        lines += _urdf(r['urdf'])
    if r.get('notes'):
        lines += ['', '## What bounds the missed goals', ''] + [f'- {n}' for n in r['notes']]
    return '\n'.join(lines) + '\n'


# --- what bounds the missed goals: one note per missed area, in this run's figures -------------

def _note_composed(loop: dict[str, Any]) -> str:
    c, prof = loop['composed'], loop.get('profile_composed') or {}
    cpu = sum(c['cpu_ms_per_step'].values())
    split = _shares(dict(sorted(prof.items(), key=lambda kv: -kv[1])))
    return (
        f'Composed lockstep: {fmt(c["steps_per_s"])} steps/s at {fmt(cpu)} ms of CPU per '
        'step; everything runs on one core, one callback after the other, so the rate is '
        f'about 1 / CPU per step ({fmt(1e3 / cpu if cpu else None)}/s). Where it goes: '
        f'{split}. The one-process floor (the same two messages, no work) makes '
        f"{fmt(loop['floor_one_process'])} round trips/s, so the nodes' own work per step "
        f'is what stands between them ({fmt(loop["composed_over_floor"])}x the floor).')


def _note_two_process(loop: dict[str, Any], machine: dict[str, Any]) -> str:
    t = loop['two_process']
    return (
        f'Two processes: {fmt(t["steps_per_s"])} steps/s against a floor of '
        f'{fmt(loop["floor_two_process"])} round trips/s '
        f'({fmt(loop["two_process_over_floor"])}x); CPU per step '
        + _cpu(t) + '. The two processes wait for each other, so a step costs the sum, on a '
        f'machine whose load average was {machine["load_average"]} at the start of the run.')


def _note_recording(loop: dict[str, Any]) -> str:
    c, cr = loop['composed'], loop['composed_recording']
    extra = sum(cr['cpu_ms_per_step'].values()) - sum(c['cpu_ms_per_step'].values())
    return (
        f'Recording, composed: {fmt(c["steps_per_s"])} -> {fmt(cr["steps_per_s"])} steps/s '
        '(rounds: ' + ', '.join(
            f'{fmt(x["composed"]["steps_per_s"])} -> '
            f'{fmt(x["composed_recording"]["steps_per_s"])}' for x in loop['rounds'])
        + f"); the recorder node writes the pair's messages as they are published, on the "
        f"loop's own core: {fmt(extra)} ms of CPU per step for serializing each message once "
        'more (rclpy) and writing it to the bag (rosbags), two messages a step; a recorder '
        'process would use the other core, and wait on the loop instead (its acknowledgements).')


def _note_loss(loop: dict[str, Any]) -> str:
    return 'Recordings: ' + '; '.join(
        f'{recording_label(mode, loop)}: {v["lost_states"]} states and {v["lost_commands"]} '
        f'commands lost of {v["plant_steps"]} plant steps ({v["states_distinct"]} distinct '
        f'states, {v["state_copies"]} copies)' for mode, v in loop['recordings'].items()) + (
        '. A plant told about its recorder does not step past a state the recorder has not '
        "acknowledged by more than a window; a loss means a state left the writer's repair "
        'buffer before the recorder took it.')


def _note_realtime_composed(loop: dict[str, Any], machine: dict[str, Any]) -> str:
    rt = loop['realtime_composed']
    return (
        f'Realtime, composed: {fmt(rt.get("tick_rate_hz"), 5)} Hz '
        f'({fmt(realtime_rate_error_pct(rt))} % off), period jitter p50 / p99 / max '
        f'{fmt(rt.get("tick_jitter_p50_ms"))} / {fmt(rt.get("tick_jitter_p99_ms"))} / '
        f'{fmt(rt.get("tick_jitter_max_ms"))} ms, {fmt(rt.get("overruns"))} overruns, at '
        f'{fmt(sum(rt["cpu_ms_per_step"].values()))} ms of CPU per tick: the tick fits the '
        'period only while the process has a core when its timer is due; on this machine '
        f'(load average {machine["load_average"]} at the start) it waits for one, which is '
        'the jitter tail.')


def _note_spread(loop: dict[str, Any], r: dict[str, Any]) -> str:
    rates = [x['two_process']['steps_per_s'] for x in loop['rounds']]
    floors = [x['floor_two_process']['round_trips_per_s'] for x in loop['rounds']]
    return (
        'Two-process rounds: ' + ', '.join(fmt(x) for x in rates)
        + f' steps/s, max / min {fmt(loop["two_process_spread"])}, between floors of '
        + ', '.join(fmt(x) for x in floors)
        + f' round trips/s; load average {r["machine"]["load_average"]} at the start of the '
        f'run, {r["load_average_end"]} at the end.')


def _note_batch(b: dict[str, Any]) -> str:
    ns = b['runs']['10000']['ns_per_loop_step']
    one_pass = b['numpy_pass_ns_per_element']
    return (
        f'Batch: {fmt(ns)} ns per loop-step at N = 10 000, the time of '
        f'{fmt(ns / one_pass)} numpy passes over the block (one pass, c = a * b over its '
        f'10 000 floats, takes {fmt(one_pass)} ns per element here): every numpy operation '
        "of RK4's stages (trigonometry, dynamics), the law and the update streams the whole "
        'block through memory; profile: ' + _shares(b['profile_n10000'])
        + '. A fused compiled kernel (numba, C) keeping a loop-step in registers would be '
        'the next step, as would --workers on more cores.')


def _note_equilibria(eq: dict[str, Any]) -> str:
    name, v = max(eq['cases'].items(), key=lambda kv: kv[1]['cpu_s'])
    return (
        f'Equilibria: the slowest case, {name}, tested {v["cells_tested"]} cells in '
        f'{fmt(v["cpu_s"])} s of CPU (the search is vectorized numpy: its cost is the '
        'cells near the rest points, where the exclusion bound is weakest); the CLI '
        f'import took {fmt(eq["import_cli"]["process_cpu_s"])} s CPU, of which importing '
        f'numpy alone takes {fmt(eq["import_numpy"]["process_cpu_s"])} s. CPU is counted per '
        'process, so a loaded machine inflates it less than the wall time '
        f'({fmt(eq["import_cli"]["wall_s"])} s here).')


def _note_urdf(ur: dict[str, Any]) -> str:
    law, v = min(ur['laws'].items(), key=lambda kv: kv[1]['simulate']['real_time_factor'])
    vlaw, vv = max(ur['laws'].items(), key=lambda kv: kv[1]['validate']['cpu_s'])
    parts = ur['step_parts']
    sim = v['simulate']
    dynamics = 4 * parts['forward_dynamics_us']
    return (
        f'URDF arm: {law} simulates {fmt(sim["real_time_factor"])}x real time, '
        f'{fmt(sim["us_per_step"])} µs of CPU per step, of which the forward dynamics of the '
        f'RK4 stages take {fmt(dynamics)} µs and the law {fmt(parts["law_us"][law])} µs; the '
        'rest is the numpy arithmetic of the stages and the loop. The slowest validate, '
        f'{vlaw}, took {fmt(vv["validate"]["cpu_s"])} s of CPU.')


NoteRule = tuple[str, tuple[str, ...], Callable[[dict[str, Any]], str]]


def notes(r: dict[str, Any]) -> list[str]:
    """Measured explanations for the goals this run missed (``r['goals']``)."""
    missed = {g['goal'] for g in r['goals'] if g['met'] is False}
    loop = r.get('loop')
    rules: list[NoteRule] = [  # (the section it needs, goal prefixes, the note)
        ('loop', ('composed lockstep',), lambda r: _note_composed(loop)),
        ('loop', ('two-process lockstep',), lambda r: _note_two_process(loop, r['machine'])),
        ('loop', ('recording slow-down',), lambda r: _note_recording(loop)),
        ('loop', ('messages lost',), lambda r: _note_loss(loop)),
        ('loop', ('composed realtime',), lambda r: _note_realtime_composed(loop, r['machine'])),
        ('loop', ('two-process rounds',), lambda r: _note_spread(loop, r)),
        ('batch', ('batch',), lambda r: _note_batch(r['batch'])),
        ('equilibria', ('equilibria', 'importing'), lambda r: _note_equilibria(r['equilibria'])),
        ('urdf', ('URDF',), lambda r: _note_urdf(r['urdf'])),
    ]
    return [note(r) for section, prefixes, note in rules
            if r.get(section) and any(g.startswith(prefixes) for g in missed)]
