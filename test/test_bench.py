"""Smoke test of `planar_arm bench --quick --json`: every figure is there and finite.

No timing assertions (the machine is shared): only that each measurement ran and produced a
number, the goals table covers every goal of the issue, and the Markdown report is written.
"""

import copy
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.tools.bench import report

BIN = Path(sys.executable).parent


def finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@pytest.fixture(scope='module')
def bench(tmp_path_factory, ros_env):
    tmp = tmp_path_factory.mktemp('bench')
    report = tmp / 'BENCH.md'
    proc = subprocess.run([str(BIN / 'planar_arm'), 'bench', '--quick', '--json', '--write',
                           str(report), '--logs', str(tmp / 'logs')], env=ros_env,
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout), report.read_text(encoding='utf-8'), proc.stderr


def test_law_cost_figures(bench):
    r = bench[0]['laws']
    for key in ('baseline_solve_us', 'forward_dynamics_us', 'accel_closed_form_us'):
        assert finite(r[key]) and r[key] > 0, key
    assert set(r['laws']) == set(LAW_NAMES)
    for name, v in r['laws'].items():
        for key in ('call_us', 'evaluate_us', 'matrix_form_us'):
            assert finite(v[key]) and v[key] > 0, (name, key)
    assert sorted(r['ranking_call']) == sorted(LAW_NAMES)
    assert r['repeats'] >= 2 and 0 <= r['repeat_spread_median'] <= r['repeat_spread']
    assert isinstance(r['paper_claim']['textbook_form_confirms'], bool)


def test_offline_figures(bench):
    r = bench[0]['offline']
    assert finite(r['sim_s_per_wall_s']) and r['sim_s_per_wall_s'] > 0
    acc = r['accuracy_zoh']
    # RK4 at 1 ms meets the accuracy it is compared at (a correctness check, not a timing)
    assert finite(acc['simulate']['error_rad']) and acc['simulate']['error_rad'] <= 1e-6
    for method in ('DOP853', 'RK45'):
        v = acc[f'solve_ivp_{method}']
        assert v is not None, f'solve_ivp {method} never reached 1e-6 rad'
        assert v['error_rad'] <= 1e-6
        assert finite(v['wall_s']) and finite(v['times_slower_than_simulate'])
    cont = r['continuous_solve_ivp']
    assert finite(cont['zoh_effect_rad']) and all(finite(cont[m]['wall_s'])
                                                  for m in ('DOP853', 'RK45'))


def test_dds_figures(bench):
    r = bench[0]['dds']
    assert 1 <= r['domain_id'] <= 101
    for key in ('steps_per_s', 'step_time_p50_ms', 'step_time_p99_ms',
                'plant_cpu_ms_per_step', 'controller_cpu_ms_per_step'):
        assert finite(r['lockstep'][key]) and r['lockstep'][key] > 0, key
    assert r['executor'] in ('events', 'single')
    for floor in ('ping_pong', 'ping_pong_clock', 'ping_pong_single_executor'):
        for key in ('round_trips_per_s', 'p50_ms', 'p99_ms', 'ping_cpu_ms_per_round_trip'):
            assert finite(r[floor][key]) and r[floor][key] > 0, (floor, key)
    assert finite(r['floor_over_lockstep']) and finite(r['clock_floor_over_lockstep'])
    assert r['lockstep']['step_time_p50_ms'] <= r['lockstep']['step_time_p99_ms']
    rt = r['realtime']
    for key in ('tick_rate_hz', 'tick_jitter_p50_ms', 'tick_jitter_p99_ms',
                'tick_jitter_max_ms', 'command_age_p50_ms', 'command_age_p99_ms',
                'command_lag_p50_steps', 'command_lag_p99_steps', 'command_lag_max_steps',
                'plant_cpu_ms_per_step', 'controller_cpu_ms_per_step'):
        assert finite(rt[key]), key
    assert rt['tick_samples'] > 0 and rt['steps'] > 0


def test_loop_figures(bench):
    """Section 7: composed and two-process loops, floors, recorder, realtime, scaling."""
    r = bench[0]['loop']
    for key in ('composed', 'two_process'):
        assert finite(r[key]['steps_per_s']) and r[key]['steps_per_s'] > 0, key
        assert all(finite(v) and v > 0 for v in r[key]['cpu_ms_per_step'].values()), key
    for key in ('floor_one_process', 'floor_two_process', 'composed_over_two_process',
                'floor1_over_composed', 'floor2_over_two_process'):
        assert finite(r[key]) and r[key] > 0, key
    for key, v in r['record'].items():
        assert v['plant_steps'] > 0 and v['states_recorded'] > 0, key
        assert finite(v['slowdown']), key
    assert r['state_history_depth'] > 0
    rt = r['realtime_composed']
    assert finite(rt['tick_rate_hz']) and finite(rt['tick_jitter_p99_ms'])
    for key in ('composed', 'two_process'):
        assert set(r['scaling'][key]) == {'1', '2'}  # --quick: 1 and 2 arms (4 in make bench)
        assert all(v['steps_per_s_total'] > 0 for v in r['scaling'][key].values())


def test_recorder_accounting_counts_what_the_logs_say():
    from planar_arm_sim.tools.bench.loop import bag_check
    texts = {'plant1': '[INFO] [1.0] [planar_arm_plant]: plant: stopped at t = 2.000 s of sim '
                       'time after 2000 steps (0 without an answer, 0 late answers dropped)\n',
             'recorder': 'recorder: closed b (mcap, rosbag2 metadata version 9): 6 messages\n'
                         '  /joint_states                  1990  sensor_msgs/msg/JointState\n'
                         '  /effort_controller/commands    2000  std_msgs/msg/Float64MultiArray\n'
                         '  /clock                         2001  rosgraph_msgs/msg/Clock\n'}
    got = bag_check(texts)
    assert got == {'plant_steps': 2000, 'states_recorded': 1990, 'commands_recorded': 2000,
                   'clock_recorded': 2001, 'lost_states': 11, 'lost_commands': 0}


def test_batch_figures(bench):
    r = bench[0]['batch']
    assert set(r['runs']) == {'1', '100', '10000'}
    for n, v in r['runs'].items():
        assert finite(v['trajectory_s_per_wall_s']) and v['trajectory_s_per_wall_s'] > 0, n
        assert finite(v['ns_per_loop_step'])
    assert finite(r['scalar_simulate_trajectory_s_per_wall_s'])
    shares = r['profile_n10000']
    assert sum(shares.values()) == pytest.approx(1.0, abs=1e-6)
    assert shares['trigonometry (half-angle tan)'] > 0
    assert finite(r['numpy_pass_ns_per_element']) and r['numpy_pass_ns_per_element'] > 0


def test_equilibria_figures(bench):
    r = bench[0]['equilibria']
    for name, v in r['cases'].items():
        assert finite(v['cpu_s']) and finite(v['old_cpu_s']), name
        assert v['complete'] and v['old_agrees'], name
        assert v['count'] >= v['old_count'] >= 1, name
    far = r['cases']['Kp = diag(-0.1, -20), 79 rest points']
    assert (far['count'], far['old_count']) == (79, 61)
    for key in ('import_cli', 'import_cli_with_scipy_optimize', 'import_numpy'):
        assert finite(r[key]['wall_s']) and finite(r[key]['process_cpu_s'])


def test_goals_and_report(bench):
    r, report, _ = bench
    goals = r['goals']
    # the goals: law, offline x2, lockstep x2, realtime x2, the loop's 8 (issue 12), batch,
    # equilibria, CLI import
    assert len(goals) == 18
    for g in goals:
        assert finite(g['value']), g
        assert isinstance(g['met'], bool), g
    for heading in ('## Goals', '## 1. Law cost', '## 2. Offline simulation',
                    '## 3. Lockstep over DDS', '## 4. Realtime mode at 1 kHz', '## 5. Batch',
                    '## 6. Equilibria', '## 7. The ROS loop', '### The recorder',
                    '### Scaling'):
        assert heading in report
    assert r['date'][:4] in report and r['machine']['cpu'] in report
    missed = [g for g in goals if not g['met']]
    if missed:  # every missed goal gets a measured note
        assert '## What bounds the missed goals' in report and r['notes']


def _scaled(x, count=None):
    """``x`` with its i-th float figure multiplied by 1.3 + 0.01 i (ints, names kept).

    A different factor for each figure: a ratio of two figures changes too.
    """
    count = count if count is not None else [0]
    if isinstance(x, dict):
        return {k: _scaled(v, count) for k, v in x.items()}
    if isinstance(x, list):
        return [_scaled(v, count) for v in x]
    if isinstance(x, float):
        count[0] += 1
        return x * (1.3 + 0.01 * count[0])
    return x


def _fixed(x):
    """Return the numbers the run holds as integers or in its names (counts, case names)."""
    if isinstance(x, dict):
        return {n for k, v in x.items() for n in _fixed(v) | set(NUMBER.findall(str(k)))}
    if isinstance(x, list):
        return {n for v in x for n in _fixed(v)}
    if isinstance(x, str):
        return set(NUMBER.findall(x))
    return {str(x)} if isinstance(x, int) and not isinstance(x, bool) else set()


NUMBER = re.compile(r'(?<![\w.])\d+(?:\.\d+)?(?:e[+-]?\d+)?')


def test_the_prose_is_generated_from_the_run(bench):
    """Every note, with every goal missed, changes with the figures: no frozen number in it.

    The same run with each of its float figures scaled by its own factor renders each note
    again; a number that reads the same in both renderings is frozen text, unless the run holds
    it as an integer or in a name (counts, cores, case names) or it is a label (section 3, 1 ms,
    N = 10 000, 1 / CPU).
    """
    r = copy.deepcopy(bench[0])
    r['goals'] = [dict(g, met=False) for g in r['goals']]
    notes = report.notes(r)
    assert len(notes) == 8  # lockstep, realtime, the loop's four, batch, equilibria
    scaled = _scaled(r)
    allowed = _fixed(r) | {'0', '1', '3', '7', '10', '000'}
    for note, other in zip(notes, report.notes(scaled)):
        assert note != other, note
        frozen = set(NUMBER.findall(note)) & set(NUMBER.findall(other)) - allowed
        assert not frozen, f'frozen figures {sorted(frozen)} in: {note}'
    assert 'py-spy' not in bench[1] and 'when this bench was written' not in bench[1]
