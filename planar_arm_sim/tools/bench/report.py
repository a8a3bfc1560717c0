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
    return f'{100 * x:.0f} %'


def _shares(shares: dict[str, float]) -> str:
    return ', '.join(f'{k} {_pct(v)}' for k, v in shares.items())


def _case_title(case: str) -> str:
    return re.sub(r'^fig(\d+)$', r'Fig. \1', case)


# --- goals --------------------------------------------------------------------------------------

def _loop_goals(loop: dict[str, Any]) -> list[tuple[str, float, str, bool]]:
    """(goal, value, target, met) of issue 12, from one run."""
    rec = loop['record']
    rt = loop['realtime_composed']
    rate_err = abs(rt.get('tick_rate_hz', math.nan) - 1000.0) / 1000.0
    j99 = rt.get('tick_jitter_p99_ms', math.nan)
    worst_slow = max(rec[k]['slowdown'] for k in rec)
    lost = sum((rec[k]['lost_states'] or 0) + (rec[k]['lost_commands'] or 0) for k in rec)
    return [
        ('composed lockstep steps/s', loop['composed']['steps_per_s'], '>= 2500',
         loop['composed']['steps_per_s'] >= 2500),
        ('one-process floor / composed rate', loop['floor1_over_composed'], '<= 1.3',
         loop['floor1_over_composed'] <= 1.3),
        ('two-process lockstep steps/s', loop['two_process']['steps_per_s'], '>= 1000',
         loop['two_process']['steps_per_s'] >= 1000),
        ('two-process floor / two-process rate', loop['floor2_over_two_process'], '<= 1.15',
         loop['floor2_over_two_process'] <= 1.15),
        ('composed realtime rate error vs 1 kHz', rate_err, '<= 1 %', rate_err <= 0.01),
        ('composed realtime p99 period jitter, ms', j99, '<= 0.5 ms (idle machine)',
         j99 <= 0.5),
        ('recorder slow-down of the loop (worse of the two)', worst_slow, '<= 20 %',
         worst_slow <= 0.2),
        ('messages the recorder lost', float(lost), '0', lost == 0),
    ]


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
    dds = r.get('dds')
    if dds:
        rate = dds['lockstep']['steps_per_s']
        goal('lockstep steps/s', rate, '>= 1000', rate >= 1000)
        ratio = dds['floor_over_lockstep']
        goal('raw ping-pong floor / lockstep rate', ratio, '<= 1.5', ratio <= 1.5)
        rt = dds['realtime']
        rate_err = abs(rt.get('tick_rate_hz', math.nan) - 1000.0) / 1000.0
        goal('realtime rate error vs 1 kHz', rate_err, '<= 1 %', rate_err <= 0.01)
        j99 = rt.get('tick_jitter_p99_ms', math.nan)
        goal('realtime p99 period jitter, ms', j99, '<= 0.5 ms (idle machine)', j99 <= 0.5)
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
    return out


# --- the sections of BENCHMARKS.md ------------------------------------------------------------

def _header(r: dict[str, Any]) -> Lines:
    mc = r['machine']
    lines = [
        '# Benchmarks', '',
        f'Written by `planar_arm bench{" --quick" if r["quick"] else ""}` on {r["date"]}, '
        f'{mc["cpu"]}, {mc["cores"]} cores ({mc["platform"]}), Python {mc["python"]}, '
        f'numpy {mc["numpy"]}; load average at start {mc["load_average"]}, at end '
        f'{r["load_average_end"]}. The machine is shared: absolute figures are noisy, the '
        'ratios within this run are what count. Regenerate with `make bench`.', '',
        '## Goals', '', '| goal | value | target | met |', '|---|---|---|---|']
    for g in r['goals']:
        lines.append(f'| {g["goal"]} | {fmt(g["value"])} | {g["target"]} | {fmt(g["met"])} |')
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
    ll, pp, ppc = dds['lockstep'], dds['ping_pong'], dds['ping_pong_clock']
    pps = dds['ping_pong_single_executor']
    return ['', '## 3. Lockstep over DDS (two processes each, rounds interleaved)', '',
            '| | steps (round trips) / s | p50 step, ms | p99 step, ms |',
            '|---|---|---|---|',
            f'| raw rclpy ping-pong (the floor) | {fmt(pp["round_trips_per_s"])} | '
            f'{fmt(pp["p50_ms"])} | {fmt(pp["p99_ms"])} |',
            f'| ping-pong + /clock each step (pong on sim time, as the nodes) | '
            f'{fmt(ppc["round_trips_per_s"])} | {fmt(ppc["p50_ms"])} | '
            f'{fmt(ppc["p99_ms"])} |',
            f'| raw ping-pong on the SingleThreadedExecutor (PLANAR_ARM_EXECUTOR=single) | '
            f'{fmt(pps["round_trips_per_s"])} | {fmt(pps["p50_ms"])} | '
            f'{fmt(pps["p99_ms"])} |',
            f'| plant + controller, lockstep | {fmt(ll["steps_per_s"])} | '
            f'{fmt(ll["step_time_p50_ms"])} | {fmt(ll["step_time_p99_ms"])} |', '',
            f'Floor / lockstep = **{fmt(dds["floor_over_lockstep"])}**, floor with '
            f'/clock / lockstep = {fmt(dds["clock_floor_over_lockstep"])} (median of '
            f'{len(dds["rounds"])} rounds: '
            + ', '.join(fmt(x['floor_over_lockstep']) for x in dds['rounds'])
            + f'); steps without an answer: {ll["unanswered_steps"]}. Per step the plant '
            'publishes /clock and /joint_states and the controller receives both, where '
            'the floor has one message each way. CPU per step: plant '
            f'{fmt(ll["plant_cpu_ms_per_step"])} ms, controller '
            f'{fmt(ll["controller_cpu_ms_per_step"])} ms; the ping side of the floor '
            f'{fmt(pp["ping_cpu_ms_per_round_trip"])} ms per round trip on the nodes\' '
            f'executor (`{dds["executor"]}`), {fmt(pps["ping_cpu_ms_per_round_trip"])} ms on '
            'the SingleThreadedExecutor.']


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
             'vectorized Newton, Kantorovich) against the multi-start it replaced '
             '(scipy hybr from a grid of starts, `find_equilibria_multistart`; kept as the '
             'reference).',
             '', '| case | law | rest points (stable) | proven complete | CPU, s | '
             'old: rest points | old CPU, s | × faster | old list agrees |',
             '|---|---|---|---|---|---|---|---|---|']
    for name, v in eq['cases'].items():
        lines.append(f'| {name} | {v["law"]} | {v["count"]} ({v["stable"]}) | '
                     f'{fmt(v["complete"])} ({v["method"]}) | {fmt(v["cpu_s"])} | '
                     f'{v["old_count"]} | {fmt(v["old_cpu_s"])} | {fmt(v["speedup"])} | '
                     f'{fmt(v["old_agrees"])} |')
    ic, io, inp = eq['import_cli'], eq['import_cli_with_scipy_optimize'], eq['import_numpy']
    lines += ['', f'Importing the CLI (`import planar_arm_sim.tools.cli`, fresh interpreter): '
                  f'{fmt(ic["wall_s"])} s wall, {fmt(ic["process_cpu_s"])} s CPU for the '
                  f'process; with scipy.optimize as it was imported before: '
                  f'{fmt(io["wall_s"])} s wall, {fmt(io["process_cpu_s"])} s CPU; numpy '
                  f'alone: {fmt(inp["wall_s"])} s wall, {fmt(inp["process_cpu_s"])} s CPU.']
    return lines


def _loop(loop: dict[str, Any], cores: int) -> Lines:
    c, t = loop['composed'], loop['two_process']
    lines = ['', '## 7. The ROS loop: composed (one process) against two processes', '',
             '| | lockstep steps (round trips) / s | CPU per step, ms |', '|---|---|---|',
             f'| one-process rclpy ping-pong (floor of composed) | '
             f'{fmt(loop["floor_one_process"])} | |',
             f'| `arm`: plant + controller composed | {fmt(c["steps_per_s"])} | '
             + ', '.join(f'{n} {fmt(v)}' for n, v in c['cpu_ms_per_step'].items()) + ' |',
             f'| two-process rclpy ping-pong (floor of two processes) | '
             f'{fmt(loop["floor_two_process"])} | |',
             f'| `plant` + `controller`, two processes | {fmt(t["steps_per_s"])} | '
             + ', '.join(f'{n} {fmt(v)}' for n, v in t['cpu_ms_per_step'].items()) + ' |', '',
             f'Composed / two processes = **{fmt(loop["composed_over_two_process"])}**; '
             f'one-process floor / composed = **{fmt(loop["floor1_over_composed"])}**; '
             f'two-process floor / two processes = {fmt(loop["floor2_over_two_process"])} '
             f'(medians of {len(loop["rounds"])} interleaved rounds).', '',
             '### The recorder', '',
             '| | steps/s | steps/s recording | slow-down | plant steps | states in the bag '
             '| commands in the bag | lost states / commands |',
             '|---|---|---|---|---|---|---|---|']
    for key, v in loop['record'].items():
        lines.append(f'| {key.replace("_", " ")} | {fmt(v["steps_per_s"])} | '
                     f'{fmt(v["steps_per_s_recording"])} | {_pct(v["slowdown"])} | '
                     f'{fmt(v["plant_steps"])} | {fmt(v["states_recorded"])} | '
                     f'{fmt(v["commands_recorded"])} | {fmt(v["lost_states"])} / '
                     f'{fmt(v["lost_commands"])} |')
    rt = loop['realtime_composed']
    lines += ['', '### Realtime at 1 kHz, composed', '',
              '| rate, Hz | jitter p50, ms | jitter p99, ms | jitter max, ms | overruns | stale '
              '| CPU per tick, ms |', '|---|---|---|---|---|---|---|',
              f'| {fmt(rt.get("tick_rate_hz"))} | {fmt(rt.get("tick_jitter_p50_ms"))} | '
              f'{fmt(rt.get("tick_jitter_p99_ms"))} | {fmt(rt.get("tick_jitter_max_ms"))} | '
              f'{fmt(rt.get("overruns"))} | {fmt(rt.get("stale_commands"))} | '
              f'{fmt(sum(rt["cpu_ms_per_step"].values()))} |']
    lines += _scaling(loop['scaling'], cores)
    prof = loop.get('profile_composed')
    if prof:
        lines += ['', '### Where a composed lockstep step goes (cProfile, own time)', '',
                  '| part | share |', '|---|---|'] + [
                      f'| {k} | {_pct(v)} |' for k, v in prof.items()]
    return lines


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
    if r.get('notes'):
        lines += ['', '## What bounds the missed goals', ''] + [f'- {n}' for n in r['notes']]
    return '\n'.join(lines) + '\n'


# --- what bounds the missed goals: one note per missed area, in this run's figures -------------

def _profile_part(prof: dict[str, float], *prefixes: str) -> float:
    return sum(v for k, v in prof.items() if k.startswith(prefixes))


def _note_lockstep(r: dict[str, Any]) -> str:
    dds = r['dds']
    ll, pp, ppc = dds['lockstep'], dds['ping_pong'], dds['ping_pong_clock']
    pps = dds['ping_pong_single_executor']
    text = (
        f'Lockstep: a step costs the plant {fmt(ll["plant_cpu_ms_per_step"])} ms and the '
        f'controller {fmt(ll["controller_cpu_ms_per_step"])} ms of CPU, one after the other '
        '(each waits for the other), against '
        f'{fmt(pp["ping_cpu_ms_per_round_trip"])} ms per round trip on each side of the raw '
        f'ping-pong ({fmt(pp["round_trips_per_s"])}/s). The nodes carry one more message '
        'per step, /clock (the plant publishes it, the controller on sim time takes it): '
        'the ping-pong doing the same falls to '
        f'{fmt(ppc["round_trips_per_s"])}/s ({fmt(ppc["ping_cpu_ms_per_round_trip"])} ms per '
        f'round trip), {fmt(dds["clock_floor_over_lockstep"])}x the lockstep rate.')
    prof = (r.get('loop') or {}).get('profile_composed')
    if prof:
        text += (
            " This run's cProfile of the same two nodes composed in one process (section 7) "
            'puts their own Python (plant and controller node code: RK4, the law, labels, '
            f'ledger, timing) at {_pct(_profile_part(prof, "plant node", "controller node"))} '
            "of a step, and Fast DDS publish, the executor, the message classes and rclpy's "
            'Python layer at '
            f'{_pct(_profile_part(prof, "Fast DDS", "executor", "message", "rclpy"))}.')
    text += (
        ' Both sides here spin on the executor of the nodes (ros_common.make_executor: '
        f'`{dds["executor"]}`); on the SingleThreadedExecutor the raw ping-pong makes '
        f'{fmt(pps["round_trips_per_s"])}/s at {fmt(pps["ping_cpu_ms_per_round_trip"])} ms of '
        'CPU per round trip. What would move it: /clock at a lower rate than the states, or '
        'plant and controller composed in one process.')
    return text


def _note_realtime(r: dict[str, Any]) -> str:
    rt = r['dds']['realtime']
    cpu = rt['plant_cpu_ms_per_step'] + rt['controller_cpu_ms_per_step']
    return (
        f'Realtime: one 1 ms tick costs the plant {fmt(rt["plant_cpu_ms_per_step"])} ms '
        f'of CPU and the controller {fmt(rt["controller_cpu_ms_per_step"])} ms (its answer '
        f'and the /clock it takes): {fmt(cpu)} core-ms per ms on a machine with '
        f'{r["machine"]["cores"]} cores shared with other work (load average '
        f'{r["machine"]["load_average"]} at the start). The plant is late whenever it '
        'waits for a core, which is the jitter tail and the missed ticks. rclpy runs '
        'the timer from its Python executor; an idle or isolated core, a real-time '
        'priority, or the cheaper per-message paths above would move it.')


def _note_composed(loop: dict[str, Any]) -> str:
    c, prof = loop['composed'], loop.get('profile_composed') or {}
    cpu = sum(c['cpu_ms_per_step'].values())
    split = _shares(dict(sorted(prof.items(), key=lambda kv: -kv[1])))
    return (
        f'Composed lockstep: {fmt(c["steps_per_s"])} steps/s at {fmt(cpu)} ms of CPU per '
        'step; everything runs on one core, one callback after the other, so the rate is '
        f'about 1 / CPU per step ({fmt(1e3 / cpu if cpu else None)}/s). Where it goes: '
        f'{split}. The one-process floor (a state out, its answer back, no work) makes '
        f'{fmt(loop["floor_one_process"])} round trips/s: the executor and Fast DDS cost '
        'per message, not the arm, bound the loop; each step carries /clock, the state, the '
        'end-effector point and the command, and the controller on sim time takes /clock '
        'too. What would move it: fewer messages per step (no /clock subscription in the '
        'controller: its time from the state), or an intra-process path that skips DDS '
        "(rclpy has none; rclcpp's composition does).")


def _note_two_process(loop: dict[str, Any], machine: dict[str, Any]) -> str:
    t = loop['two_process']
    return (
        f'Two processes: {fmt(t["steps_per_s"])} steps/s against a floor of '
        f'{fmt(loop["floor_two_process"])} round trips/s; CPU per step '
        + ', '.join(f'{n} {fmt(v)} ms' for n, v in t['cpu_ms_per_step'].items())
        + '. The two processes wait for each other, so a step costs the sum, on a machine '
        f'whose load average was {machine["load_average"]} at the start of the run.')


def _note_recorder(loop: dict[str, Any]) -> str:
    rec = loop['record']
    composed = rec.get('composed', {})
    counts = [composed.get(k) for k in ('states_recorded', 'commands_recorded',
                                        'clock_recorded')]
    steps = composed.get('plant_steps')
    per_step = (sum(counts) / steps if steps and None not in counts else None)
    return (
        'The recorder: ' + '; '.join(
            f'{k.replace("_", " ")} {fmt(v["steps_per_s"])} -> '
            f'{fmt(v["steps_per_s_recording"])} steps/s, lost states {fmt(v["lost_states"])}'
            for k, v in rec.items())
        + ". In one process it shares the loop's core (a raw take and an MCAP write per "
        f'message, {fmt(per_step, 2)} messages per step in its bag); as a process of its own '
        "it competes for the cores, and a reader that falls more than the writers' history "
        f'({fmt(loop.get("state_history_depth"))} samples) behind loses the oldest.')


def _note_realtime_composed(loop: dict[str, Any]) -> str:
    rt = loop['realtime_composed']
    return (
        f'Realtime, composed: {fmt(rt.get("tick_rate_hz"))} Hz, p99 jitter '
        f'{fmt(rt.get("tick_jitter_p99_ms"))} ms at '
        f'{fmt(sum(rt["cpu_ms_per_step"].values()))} ms of CPU per 1 ms tick: the tick '
        'fits the period only with a core to itself; on this shared machine the timer '
        'waits for one (the jitter tail).')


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


NoteRule = tuple[str, tuple[str, ...], Callable[[dict[str, Any]], str]]


def notes(r: dict[str, Any]) -> list[str]:
    """Measured explanations for the goals this run missed (``r['goals']``)."""
    missed = {g['goal'] for g in r['goals'] if g['met'] is False}
    loop = r.get('loop')
    rules: list[NoteRule] = [  # (the section it needs, goal prefixes, the note)
        ('dds', ('lockstep', 'raw'), _note_lockstep),
        ('dds', ('realtime',), _note_realtime),
        ('loop', ('composed lockstep', 'one-process'), lambda r: _note_composed(loop)),
        ('loop', ('two-process',), lambda r: _note_two_process(loop, r['machine'])),
        ('loop', ('recorder', 'messages the recorder'), lambda r: _note_recorder(loop)),
        ('loop', ('composed realtime',), lambda r: _note_realtime_composed(loop)),
        ('batch', ('batch',), lambda r: _note_batch(r['batch'])),
        ('equilibria', ('equilibria', 'importing'), lambda r: _note_equilibria(r['equilibria'])),
    ]
    return [note(r) for section, prefixes, note in rules
            if r.get(section) and any(g.startswith(prefixes) for g in missed)]
