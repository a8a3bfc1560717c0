"""Smoke test of `planar_arm bench --quick --json`: every figure is there and finite.

No timing assertions (the machine is shared): only that each measurement ran and produced a
number, the goals table covers every target with its verdict, and the Markdown report is
written. The loss count of a recording and the bench's ROS domain are checked exactly, offline.
"""

import copy
import fcntl
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.errors import UsageError
from planar_arm_sim.tools.bench import report, urdf as urdf_bench
from planar_arm_sim.tools.bench.common import ros_domain
from planar_arm_sim.tools.bench.loop import (
    LossAccountingError, loss_figures, plant_steps, recording_loss)
from planar_arm_sim.tools.bench.pingpong import PING_TOPIC, PONG_TOPIC
from planar_arm_sim.tools.localhost import DOMAIN_RANGE

BIN = Path(sys.executable).parent


def finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@pytest.fixture(scope='module')
def bench(tmp_path_factory, ros_env):
    """Return (JSON, report, stderr, domain) of one `bench --quick` per test session.

    pytest-xdist may run this file's tests on both workers: they share one run through a
    directory of the session's and a lock, so the bench runs once.
    """
    base = tmp_path_factory.getbasetemp()
    shared = (base.parent if os.environ.get('PYTEST_XDIST_WORKER') else base) / 'bench-quick'
    shared.mkdir(exist_ok=True)
    with open(shared / 'lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not (shared / 'result.json').is_file():
            _bench(shared, ros_env)
    return (json.loads((shared / 'result.json').read_text(encoding='utf-8')),
            (shared / 'BENCH.md').read_text(encoding='utf-8'),
            (shared / 'stderr.txt').read_text(encoding='utf-8'),
            int((shared / 'domain').read_text(encoding='utf-8')))


def _bench(folder: Path, ros_env: dict[str, str]) -> None:
    report = folder / 'BENCH.md'
    proc = subprocess.run([str(BIN / 'planar_arm'), 'bench', '--quick', '--json', '--write',
                           str(report), '--logs', str(folder / 'logs')], env=ros_env,
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    json.loads(proc.stdout)  # whole, before another worker reads it
    (folder / 'stderr.txt').write_text(proc.stderr, encoding='utf-8')
    (folder / 'domain').write_text(ros_env['ROS_DOMAIN_ID'], encoding='utf-8')
    (folder / 'result.json').write_text(proc.stdout, encoding='utf-8')  # last: marks it done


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


def test_the_bench_runs_on_the_callers_ros_domain(bench):
    domain = bench[3]  # ROS_DOMAIN_ID of the environment the bench was started with
    r = bench[0]
    assert r['domain_id'] == r['dds']['domain_id'] == r['loop']['domain_id'] == domain
    assert f'ROS domain {domain}.' in bench[1]


def test_ros_domain_is_claimed_only_when_unset():
    assert ros_domain({'ROS_DOMAIN_ID': '217'}) == (217, None)
    assert ros_domain({'ROS_DOMAIN_ID': ' 0 '}) == (0, None)
    for unset in ({}, {'ROS_DOMAIN_ID': ''}):
        domain, lock = ros_domain(unset)
        try:
            assert domain in DOMAIN_RANGE and lock is not None
            other, other_lock = ros_domain(unset)  # held: the next claim gets another id
            other_lock.close()
            assert other != domain
        finally:
            lock.close()
    for bad in ('abc', '-1', '233', '1.5'):
        with pytest.raises(UsageError, match='ROS_DOMAIN_ID'):
            ros_domain({'ROS_DOMAIN_ID': bad})


def test_dds_figures(bench):
    r = bench[0]['dds']
    assert r['executor'] in ('events', 'single')
    for floor in ('ping_pong', 'ping_pong_single_executor'):
        for key in ('round_trips_per_s', 'p50_ms', 'p99_ms', 'ping_cpu_ms_per_round_trip'):
            assert finite(r[floor][key]) and r[floor][key] > 0, (floor, key)
        assert r[floor]['p50_ms'] <= r[floor]['p99_ms']
    rt = r['realtime']
    for key in ('tick_rate_hz', 'tick_jitter_p50_ms', 'tick_jitter_p99_ms',
                'tick_jitter_max_ms', 'command_age_p50_ms', 'command_age_p99_ms',
                'command_lag_p50_steps', 'command_lag_p99_steps', 'command_lag_max_steps',
                'plant_cpu_ms_per_step', 'controller_cpu_ms_per_step'):
        assert finite(rt[key]), key
    assert rt['tick_samples'] > 0 and rt['steps'] > 0


def test_the_floors_carry_two_messages_a_round_trip(bench):
    """A state out, its answer back: the floors publish on those two topics and nothing else."""
    for x in bench[0]['loop']['rounds']:
        one, two = x['floor_one_process'], x['floor_two_process']
        assert one['topics'] == sorted([PING_TOPIC, PONG_TOPIC])
        # one answer per state; a round trip in flight at either end of the window
        assert abs(one['messages_per_round_trip'] - 2) <= 2 / one['round_trips']
        assert two['ping_topics'] == [PING_TOPIC]
        assert abs(two['states_per_round_trip'] - 1) <= 1 / two['round_trips']
    for x in bench[0]['dds']['rounds']:
        for floor in x.values():
            assert floor['ping_topics'] == [PING_TOPIC]


RECORDINGS = ('composed', 'two_process', 'two_process_burners',
              'two_process_recorder_stopped')


def test_loop_figures(bench):
    """Section 7: the loops against their floors, the recordings, realtime, scaling."""
    r = bench[0]['loop']
    assert len(r['rounds']) == 1  # --quick: 1 round (3 in make bench)
    for key in ('composed', 'composed_recording', 'two_process'):
        assert finite(r[key]['steps_per_s']) and r[key]['steps_per_s'] > 0, key
        assert all(finite(v) and v > 0 for v in r[key]['cpu_ms_per_step'].values()), key
    for key in ('floor_one_process', 'floor_two_process', 'composed_over_floor',
                'two_process_over_floor', 'recording_slowdown'):
        assert finite(r[key]), key
    rates = [x['two_process']['steps_per_s'] for x in r['rounds']]
    assert r['two_process_spread'] == max(rates) / min(rates)
    assert (r['burners'], r['recorder_stopped_s']) == (4, 5)
    assert tuple(r['recordings']) == RECORDINGS
    assert len(r['recordings']['composed']['runs']) == len(r['rounds'])
    for mode, v in r['recordings'].items():
        for run in v['runs']:
            assert run['plant_steps'] > 0 and run['states_distinct'] > 0, mode
            assert run['lost_states'] >= 0 and run['lost_commands'] >= 0, mode
            assert run['states_distinct'] + run['lost_states'] == run['plant_steps'] + 1, mode
        assert v['lost_states'] == sum(x['lost_states'] for x in v['runs']), mode
    rt = r['realtime_composed']
    assert finite(rt['tick_rate_hz']) and finite(rt['tick_jitter_p99_ms'])
    for key in ('composed', 'two_process'):
        assert set(r['scaling'][key]) == {'1', '2'}  # --quick: 1 and 2 arms (4 in make bench)
        assert all(v['steps_per_s_total'] > 0 for v in r['scaling'][key].values())


# --- a recording's loss, counted ----------------------------------------------------------------

DT_NS = 1_000_000  # the Fig. 4 preset's 1 ms


def test_a_copy_counts_once():
    """States 0..3 with state 1 three times and answers to 0..2 (answer 1 twice): none lost."""
    got = loss_figures(3, DT_NS, [0, DT_NS, DT_NS, DT_NS, 2 * DT_NS, 3 * DT_NS],
                       [0, DT_NS, DT_NS, 2 * DT_NS])
    assert got == {'plant_steps': 3, 'states_distinct': 4, 'state_copies': 2,
                   'answers_distinct': 3, 'answer_copies': 1, 'unlabelled_commands': 0,
                   'last_state_answered': False, 'lost_states': 0, 'lost_commands': 0}


def test_the_answer_to_the_last_state_is_not_a_step():
    got = loss_figures(3, DT_NS, [k * DT_NS for k in range(4)],
                       [k * DT_NS for k in range(4)] + [None])
    assert got['last_state_answered'] and got['answers_distinct'] == 3
    assert (got['lost_states'], got['lost_commands'], got['unlabelled_commands']) == (0, 0, 1)


def test_missing_states_and_answers_are_lost():
    got = loss_figures(5, DT_NS, [0, DT_NS, 4 * DT_NS, 5 * DT_NS], [0, 3 * DT_NS])
    assert (got['lost_states'], got['lost_commands']) == (2, 3)


def test_a_negative_loss_is_a_bug_not_a_figure():
    """A step count read while the plant ran is lower than what the bag holds: raise."""
    with pytest.raises(LossAccountingError, match='negative loss'):
        loss_figures(2, DT_NS, [k * DT_NS for k in range(5)], [])
    with pytest.raises(LossAccountingError, match='negative loss'):
        loss_figures(1, DT_NS, [0, DT_NS], [0, DT_NS, 2 * DT_NS])
    # no negative total, but a state after the plant's last (or off the step grid)
    for states in ([0, DT_NS, 3 * DT_NS], [0, DT_NS // 2]):
        with pytest.raises(LossAccountingError, match='not of a state the plant published'):
            loss_figures(2, DT_NS, states, [])


SUMMARY = ('[INFO] [1.0] [planar_arm_plant]: plant: stopped at t = 0.003 s of sim time after '
           '3 steps (0 without an answer, 0 late answers dropped)\n')


def test_the_step_count_is_the_exit_summarys():
    assert plant_steps(SUMMARY, 0) == (3, 0.003)
    with pytest.raises(LossAccountingError, match='killed'):
        plant_steps(SUMMARY, None)  # killed: no final count
    for text in ('', SUMMARY * 2):
        with pytest.raises(LossAccountingError, match='exit summaries'):
            plant_steps(text, 0)


def _write_bag(path: Path, states: list[int], answers: list[int | None]) -> None:
    """Write a bag: /joint_states stamped ``states`` (ns), commands answering ``answers``."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import get_typestore, Stores
    ts = get_typestore(Stores.ROS2_JAZZY)
    t = ts.types
    with Writer(path, version=9) as w:
        js = w.add_connection('/joint_states', 'sensor_msgs/msg/JointState', typestore=ts)
        cmd = w.add_connection('/effort_controller/commands', 'std_msgs/msg/Float64MultiArray',
                               typestore=ts)
        for k, ns in enumerate(states):
            sec, nanosec = divmod(ns, 1_000_000_000)
            msg = t['sensor_msgs/msg/JointState'](
                header=t['std_msgs/msg/Header'](
                    stamp=t['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                    frame_id=''),
                name=['joint1', 'joint2'], position=np.zeros(2), velocity=np.zeros(2),
                effort=np.zeros(2))
            w.write(js, 1000 + 2 * k, ts.serialize_cdr(msg, msg.__msgtype__))
        for k, ns in enumerate(answers):
            dims = [] if ns is None else [t['std_msgs/msg/MultiArrayDimension'](
                label=f'stamp={ns // 1_000_000_000}.{ns % 1_000_000_000:09d};state={"0" * 64}',
                size=2, stride=2)]
            msg = t['std_msgs/msg/Float64MultiArray'](
                layout=t['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0),
                data=np.zeros(2))
            w.write(cmd, 1001 + 2 * k, ts.serialize_cdr(msg, msg.__msgtype__))


def test_recording_loss_reads_distinct_stamps_from_the_bag(tmp_path):
    bag = tmp_path / 'bag'
    states = [0, DT_NS, DT_NS, 2 * DT_NS, 3 * DT_NS]  # state 1 sent twice
    _write_bag(bag, states, [0, DT_NS, DT_NS, 2 * DT_NS, 3 * DT_NS, None])
    got = recording_loss(bag, SUMMARY, 0, 0.001)
    assert got == {'plant_steps': 3, 'states_distinct': 4, 'state_copies': 1,
                   'answers_distinct': 3, 'answer_copies': 1, 'unlabelled_commands': 1,
                   'last_state_answered': True, 'lost_states': 0, 'lost_commands': 0}
    # the same bag against a count taken two steps early: a bug, raised
    early = SUMMARY.replace('0.003 s', '0.001 s').replace('after 3 steps', 'after 1 steps')
    with pytest.raises(LossAccountingError):
        recording_loss(bag, early, 0, 0.001)
    # a summary whose sim time is not steps x dt (a reset plant): its stamps are not k dt
    reset = SUMMARY.replace('0.003 s', '0.002 s')
    with pytest.raises(LossAccountingError, match='reset'):
        recording_loss(bag, reset, 0, 0.001)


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


def test_urdf_figures(bench):
    """Section 8: every law's simulate of the 6-DoF arm ran and converged, every validate ran."""
    r = bench[0]['urdf']
    assert r['arm'] == urdf_bench.ARM_FILE and r['duration_s'] == urdf_bench.DURATION_S
    assert set(r['laws']) == set(LAW_NAMES)
    for law, v in r['laws'].items():
        sim, val = v['simulate'], v['validate']
        assert sim['exit_code'] == 0, law
        assert finite(sim['cpu_s']) and sim['cpu_s'] > 0, law
        assert sim['real_time_factor'] == pytest.approx(r['duration_s'] / sim['cpu_s']), law
        # the gains converge at this step: the loop ends at q_d, settled within the run
        assert sim['final_error_deg'] < 1e-6 and 0 < sim['settle_time_s'] < r['duration_s'], law
        assert val['exit_code'] in (0, 1) and val['accepted'] == (val['exit_code'] == 0), law
        assert finite(val['cpu_s']) and val['cpu_s'] > 0, law
        assert (v['kp_diagonal'], v['kv_diagonal']) == tuple(
            list(g) for g in urdf_bench.law_gains(law))
    parts = r['step_parts']
    assert finite(parts['forward_dynamics_us']) and finite(parts['forward_dynamics_checked_us'])
    assert set(parts['law_us']) == set(LAW_NAMES)


def test_the_urdf_commands_are_the_clis():
    """The section's argument lists parse with planar_arm's own parser: each law's preset."""
    from planar_arm_sim.tools.cli import build_parser
    for law in LAW_NAMES:
        case = urdf_bench.law_case(law)
        assert case.law == law and case.dt == urdf_bench.DT_S
        kp, kv = urdf_bench.law_gains(law)
        assert np.array_equal(np.diag(kp), case.kp) and np.array_equal(np.diag(kv), case.kv)
        for command in ('simulate', 'validate'):
            args = build_parser().parse_args(urdf_bench.command_argv(command, law))
            assert args.command == command and args.preset == f'arm_6dof_{law}' and args.json
        sim = build_parser().parse_args(urdf_bench.command_argv('simulate', law))
        assert (sim.duration, sim.dt, sim.no_enforce) == (urdf_bench.DURATION_S,
                                                          urdf_bench.DT_S, True)


def test_the_docs_name_the_urdf_presets():
    text = (Path(__file__).resolve().parent.parent / 'docs' / 'performance.md').read_text(
        encoding='utf-8')
    for law in LAW_NAMES:
        assert f'arm_6dof_{law}' in text, law


def test_goals_and_report(bench):
    r, text = bench[:2]
    goals = r['goals']
    # law, offline x2, the loop's 11 (composed rate and ratio, two-process ratio, recording
    # slow-down, 4 recordings' loss, realtime rate and jitter, rounds' spread), batch,
    # equilibria, CLI import, the URDF arm's simulate and validate
    assert len(goals) == 19
    for g in goals:
        assert finite(g['value']), g
        assert isinstance(g['met'], bool), g
        row = f'| {g["goal"]} | {report.fmt(g["value"])} | {g["target"]} | '
        assert row + ('pass |' if g['met'] else 'fail |') in text, row
    for heading in ('## Goals', '## 1. Law cost', '## 2. Offline simulation',
                    '## 3. The executor', '## 4. Realtime mode at 1 kHz', '## 5. Batch',
                    '## 6. Equilibria', '## 7. The ROS loop', '### What each recording lost',
                    '### Realtime at 1 kHz, composed', '### Scaling', '## 8. The URDF arm path'):
        assert heading in text
    assert r['date'][:4] in text and r['machine']['cpu'] in text
    assert (f'at the start {r["machine"]["load_average"]}, at the end '
            f'{r["load_average_end"]}') in text
    missed = [g for g in goals if not g['met']]
    if missed:  # every missed goal gets a measured note
        assert '## What bounds the missed goals' in text and r['notes']


def _loop_figures(**changes) -> dict:
    """Return a loop section's figures meeting every target; ``changes`` replace some."""
    recordings = {m: {'lost_states': 0, 'lost_commands': 0} for m in RECORDINGS}
    loop = {'composed': {'steps_per_s': 4000.0}, 'composed_over_floor': 0.6,
            'two_process_over_floor': 0.8, 'recording_slowdown': 0.2,
            'recordings': recordings, 'burners': 4, 'recorder_stopped_s': 5,
            'realtime_composed': {'tick_rate_hz': 995.0, 'tick_jitter_p99_ms': 0.3},
            'two_process_spread': 1.2}
    for key, value in changes.items():
        loop[key] = value
    return loop


def _verdicts(loop: dict) -> dict:
    return {g['goal']: g['met'] for g in report.goals({'loop': loop})}


def test_each_target_passes_at_its_bound_and_fails_beyond():
    """Each target of the loop: met on its bound, missed just past it, the others kept."""
    assert all(_verdicts(_loop_figures()).values())
    beyond = {
        'composed lockstep steps/s': {'composed': {'steps_per_s': 3999.0}},
        'composed lockstep / one-process 2-message floor': {'composed_over_floor': 0.599},
        'two-process lockstep / two-process 2-message floor': {'two_process_over_floor': 0.799},
        'recording slow-down of the composed loop, %': {'recording_slowdown': 0.201},
        'composed realtime rate error vs 1 kHz, %': {
            'realtime_composed': {'tick_rate_hz': 1005.1, 'tick_jitter_p99_ms': 0.3}},
        'composed realtime p99 period jitter, ms': {
            'realtime_composed': {'tick_rate_hz': 1000.0, 'tick_jitter_p99_ms': 0.301}},
        'two-process rounds, max / min steps/s': {'two_process_spread': 1.201},
    }
    for mode in RECORDINGS:
        recordings = {m: {'lost_states': 0, 'lost_commands': 0} for m in RECORDINGS}
        recordings[mode] = {'lost_states': 0, 'lost_commands': 1}
        label = report.recording_label(mode, _loop_figures())
        beyond[f'messages lost recording ({label})'] = {'recordings': recordings}
    assert set(beyond) == set(_verdicts(_loop_figures()))
    for goal, change in beyond.items():
        verdicts = _verdicts(_loop_figures(**change))
        assert [g for g, met in verdicts.items() if not met] == [goal], goal


# what every integer figure of the run reads as in the blank rendering: no count has it
BLANK_INT = 987654321


def _blank(x):
    """``x`` with every float figure NaN and every integer BLANK_INT (names and flags kept)."""
    if isinstance(x, dict):
        return {k: _blank(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_blank(v) for v in x]
    if isinstance(x, float):
        return math.nan
    return BLANK_INT if isinstance(x, int) and not isinstance(x, bool) else x


def _named(x):
    """Return the numbers the run holds in its names and texts (case names, dates, the CPU)."""
    if isinstance(x, dict):
        return {n for k, v in x.items() for n in _named(v) | set(NUMBER.findall(str(k)))}
    if isinstance(x, list):
        return {n for v in x for n in _named(v)}
    return set(NUMBER.findall(x)) if isinstance(x, str) else set()


NUMBER = re.compile(r'(?<![\w.])\d+(?:\.\d+)?(?:e[+-]?\d+)?')


def test_the_prose_is_generated_from_the_run(bench):
    """Every note, with every goal missed, shows figures of the run and no frozen number.

    The same run with every float figure replaced by NaN (which reads n/a) and every integer
    by BLANK_INT renders each note again: a number left in that rendering is frozen text,
    unless the run holds it in a name (case names, the CPU) or it is a label (1 / CPU,
    N = 10 000). Exact: no rounding can make a figure read the same in both renderings.
    """
    r = copy.deepcopy(bench[0])
    r['goals'] = [dict(g, met=False) for g in r['goals']]
    notes = report.notes(r)
    assert len(notes) == 9  # the loop's six, batch, equilibria, the URDF arm
    allowed = _named(r) | {str(BLANK_INT), '1', '10', '000'}
    for note, blank in zip(notes, report.notes(_blank(r))):
        assert note != blank, note  # it shows at least one figure of the run
        frozen = set(NUMBER.findall(blank)) - allowed
        assert not frozen, f'frozen figures {sorted(frozen)} in: {blank}'
    assert 'py-spy' not in bench[1] and 'when this bench was written' not in bench[1]


def test_piped_stderr_has_no_progress(bench):
    err = bench[2]  # the bench's stderr was a pipe: no progress line, no measurement names
    assert '\r' not in err and 'sections' not in err and 'DDS round' not in err, err[-2000:]


def test_progress_counts_sections_and_names_the_measurement(tmp_path):
    import io
    from planar_arm_sim.tools.bench import _measure
    from planar_arm_sim.tools.output import Progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True
    for quiet in (False, True):
        stderr, r = Terminal(), {}
        with Progress('bench', 1, 'sections', quiet=quiet, stream=stderr) as bar:
            _measure(r, True, ['laws'], tmp_path, bar)
            assert bar.done == 1
        assert set(r['laws']['laws']) == set(LAW_NAMES)
        shown = stderr.getvalue()
        if quiet:
            assert shown == ''
        else:
            assert ', law cost' in shown and '1/1 sections' in shown, shown
