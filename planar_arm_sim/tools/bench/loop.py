"""Section 7, the ROS loop: composed (one process) against two processes.

Measured in one run, rounds interleaved, each against its floor:

- lockstep steps/s of ``arm`` (plant and controller composed in one process, one executor)
  against a one-process rclpy ping-pong (two nodes, one executor, JointState out,
  Float64MultiArray back, the nodes' QoS), and of ``plant`` + ``controller`` as two processes
  against the two-process ping-pong of section 3;
- the recorder: the same runs with it (``arm --record``; the ``recorder`` process), the loop's
  slow-down and whether the bag holds every state and command;
- realtime at 1 kHz, composed: rate and period jitter as the plant measures them;
- scaling: 1, 2, 4 namespaced pairs in one composed process and as separate processes.

Rates come from the plants' own /diagnostics (``steps`` over their stamps), CPU from /proc.
``python -m planar_arm_sim.tools.bench.loop profile`` is the cProfile of a composed step.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
from pathlib import Path
import re
import shutil
import subprocess
import sys
import time
from typing import Any, Sequence

import numpy as np

from planar_arm_sim.arm.presets import preset_path
from planar_arm_sim.tools.bench.common import log, STARTUP_TIMEOUT_S
from planar_arm_sim.nodes.names import CLOCK_TOPIC, JOINT_STATES_TOPIC, PLANT_NODE
from planar_arm_sim.tools.bench.pingpong import one_process_round, two_process_round
from planar_arm_sim.tools.bench.processes import (
    alive, cpu_seconds, node_command, PlantsMonitor, start, stop)

PROGRAM = 'planar_arm_sim.tools.bench.loop'
RUNS = itertools.count(1)
# what the recorder prints per topic at the end: '  /joint_states   1234  sensor_msgs/...'
RECORDED = re.compile(r'^\s+(?P<topic>/\S+)\s+(?P<count>\d+)\s+\S+/msg/\S+$', re.M)
PLANT_STEPS = re.compile(rf'\[(?P<node>[\w.]*{PLANT_NODE})\]: plant: stopped at t = '
                         r'[\d.]+ s of sim time after (?P<steps>\d+) steps')


def loop_round(env: dict[str, str], monitor: PlantsMonitor, cmds: dict[str, list[str]],
               plants: int, seconds: float, warmup: float, logs: Path) -> dict[str, Any]:
    """Start ``cmds``; once ``plants`` plants step, measure ``seconds`` after ``warmup``."""
    logs = logs / f'run{next(RUNS)}'  # a log file per process and run: one summary each
    logs.mkdir(parents=True, exist_ok=True)
    monitor.reset()  # a report queued from the run before would count as this one
    procs: dict[str, subprocess.Popen] = {}
    texts: dict[str, str] = {}
    try:
        for name, cmd in cmds.items():
            procs[name] = start(cmd, env, logs / f'{name}.log')
        check = alive(procs)

        def stepping() -> bool:
            return len(monitor.series) >= plants and all(
                int(s[-1][1].get('steps', 0)) > 0 for s in monitor.series.values())
        monitor.spin_until(stepping, STARTUP_TIMEOUT_S, check)
        t_warm = time.monotonic() + warmup
        monitor.spin_until(lambda: time.monotonic() >= t_warm, warmup + 10, check)
        first = {n: s[-1] for n, s in monitor.series.items()}
        cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        t_end = time.monotonic() + seconds
        monitor.spin_until(lambda: time.monotonic() >= t_end, seconds + 10, check)
        # one more report of each plant after the window (diagnostics are 1 Hz)
        marks = {n: s[-1][0] for n, s in monitor.series.items()}
        monitor.spin_until(lambda: all(monitor.series[n][-1][0] > marks[n] for n in marks),
                           10.0, check)
        last = {n: s[-1] for n, s in monitor.series.items()}
        cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
    finally:
        stop(procs)  # the loop first, then a recorder process (demo.stop's order)
        for name in procs:
            texts[name] = (logs / f'{name}.log').read_text(encoding='utf-8', errors='replace')
    rates = {}
    steps_total = 0
    for n in first:
        (t0, v0), (t1, v1) = first[n], last[n]
        steps = int(v1['steps']) - int(v0['steps'])
        steps_total += steps
        rates[n] = steps / (t1 - t0)
    out: dict[str, Any] = {
        'plants': len(rates), 'steps_per_s_each': rates,
        'steps_per_s': float(sum(rates.values())),
        'steps_per_s_per_arm': float(np.mean(list(rates.values()))),
        'cpu_ms_per_step': {n: 1e3 * (cpu1[n] - cpu0[n]) / max(steps_total, 1) for n in procs},
        'logs': texts}
    v1 = last[min(last)][1]
    for key in ('tick_rate_hz', 'tick_jitter_p50_ms', 'tick_jitter_p99_ms', 'tick_jitter_max_ms',
                'command_lag_p99_steps', 'overruns', 'stale_commands'):
        if key in v1:
            out[key] = float(v1[key])
    return out


def bag_check(texts: dict[str, str]) -> dict[str, Any]:
    """Compare what the recorder wrote with what the plant stepped (their final log lines)."""
    text = '\n'.join(texts.values())
    counts = {m['topic']: int(m['count']) for m in RECORDED.finditer(text)}
    steps = [int(m['steps']) for m in PLANT_STEPS.finditer(text)]
    states = next((c for t, c in counts.items() if t.endswith('/' + JOINT_STATES_TOPIC)), None)
    commands = next((c for t, c in counts.items() if t.endswith('/commands')), None)
    n = steps[0] if steps else None
    return {'plant_steps': n, 'states_recorded': states, 'commands_recorded': commands,
            'clock_recorded': counts.get(CLOCK_TOPIC),
            # states 0..N are N + 1 messages; every step answered a state: N commands at least
            'lost_states': None if n is None or states is None else n + 1 - states,
            'lost_commands': None if n is None or commands is None else max(0, n - commands)}


PROFILE_GROUPS = (  # (label, test on the profiled function's file and name), first match wins
    ('Fast DDS publish: serialize + write (C, in rclpy publish)',
     lambda f, n: n == '<built-in method rclpy._rclpy_pybind11.publish>'),
    ('executor: wait, take, deserialize (C, in spin_once)',
     lambda f, n: 'spin_once' in n and f == '~'),
    ('plant node (Python: RK4, labels, ledger, timing)',
     lambda f, n: any(m in f for m in ('plant_node.py', 'plant.py', 'integrate.py', 'model.py',
                                       'timing.py'))),
    ('controller node (Python: the law, the label)',
     lambda f, n: any(m in f for m in ('controller_node.py', 'controller.py', 'controllers'))),
    ('message classes (Python field setters)', lambda f, n: '/msg/_' in f),
    ('rclpy Python layer (executor, publisher, clock)', lambda f, n: '/rclpy/' in f),
)


def profile_composed(steps: int) -> dict[str, float]:
    """Where a composed lockstep step's time goes: cProfile of ``steps`` steps, own time."""
    import cProfile
    import pstats
    import rclpy
    from planar_arm_sim.nodes.controller_node import ControllerNode
    from planar_arm_sim.nodes.plant_node import PlantNode
    from planar_arm_sim.nodes.ros_common import make_executor
    rclpy.init(args=['bench', '--ros-args', '--params-file', str(preset_path('fig4'))])
    plant, controller = PlantNode(), ControllerNode()
    executor = make_executor(plant.context)
    executor.add_node(plant)
    executor.add_node(controller)
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while plant.core.k < 100 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    gc.freeze()
    k0 = plant.core.k
    prof = cProfile.Profile()
    prof.enable()
    while plant.core.k < k0 + steps and time.monotonic() < deadline + 600:
        executor.spin_once(timeout_sec=0.1)
    prof.disable()
    total = 0.0
    share = {label: 0.0 for label, _ in PROFILE_GROUPS}
    share['other'] = 0.0
    for (file, _line, name), v in pstats.Stats(prof).stats.items():
        total += v[2]
        label = next((lb for lb, test in PROFILE_GROUPS if test(file, name)), 'other')
        share[label] += v[2]
    for node in (controller, plant):
        node.destroy_node()
    rclpy.try_shutdown()
    return {k: v / total for k, v in share.items()}


def two_process_cmds(arms: int, mode: str = 'lockstep', record: Path | None = None
                     ) -> dict[str, list[str]]:
    params = ['--params-file', str(preset_path('fig4'))]
    cmds: dict[str, list[str]] = {}
    if record is not None:
        cmds['recorder'] = node_command('recorder') + ['-o', str(record)]
    for k in range(1, arms + 1):
        ns = [] if arms == 1 else ['-r', f'__ns:=/arm{k}']
        clock = [] if k == 1 else ['-p', 'publish_clock:=false']
        wall = [] if k == 1 else ['-p', 'use_sim_time:=false']
        cmds[f'plant{k}'] = node_command('plant') + ['--ros-args', *params, *ns, '-p',
                                                     f'mode:={mode}', *clock]
        cmds[f'controller{k}'] = node_command('controller') + ['--ros-args', *params, *ns,
                                                               *wall]
    return cmds


def composed_cmds(arms: int, mode: str = 'lockstep', record: Path | None = None
                  ) -> dict[str, list[str]]:
    extra = ['--arms', str(arms)] + (['--record', str(record)] if record is not None else [])
    return {'arm': node_command('arm') + extra + [
        '--ros-args', '--params-file', str(preset_path('fig4')), '-p', f'mode:={mode}']}


PAIRS = (('composed', composed_cmds), ('two_process', two_process_cmds))


def _medians(rs: list[dict[str, Any]]) -> dict[str, Any]:
    """Take the medians of the interleaved rounds: rates, CPU per step, each loop vs its floor."""
    med = lambda xs: float(np.median(xs))  # noqa: E731
    out: dict[str, Any] = {}
    for key in ('composed', 'two_process'):
        out[key] = {'steps_per_s': med([x[key]['steps_per_s'] for x in rs]),
                    'cpu_ms_per_step': {n: med([x[key]['cpu_ms_per_step'][n] for x in rs])
                                        for n in rs[0][key]['cpu_ms_per_step']}}
    for key in ('floor_one_process', 'floor_two_process'):
        out[key] = med([x[key]['round_trips_per_s'] for x in rs])
    out['composed_over_two_process'] = med([x['composed']['steps_per_s']
                                            / x['two_process']['steps_per_s'] for x in rs])
    out['floor1_over_composed'] = med([x['floor_one_process']['round_trips_per_s']
                                       / x['composed']['steps_per_s'] for x in rs])
    out['floor2_over_two_process'] = med([x['floor_two_process']['round_trips_per_s']
                                          / x['two_process']['steps_per_s'] for x in rs])
    return out


def _profile(env: dict[str, str], steps: int) -> dict[str, float]:
    proc = subprocess.run([sys.executable, '-m', PROGRAM, 'profile', '--steps', str(steps)],
                          env=env, capture_output=True, text=True,
                          timeout=STARTUP_TIMEOUT_S + 600)
    if proc.returncode != 0:
        raise RuntimeError(f'profile failed: {proc.stderr[-2000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_loop(quick: bool, logs: Path) -> dict[str, Any]:
    from planar_arm_sim.nodes.ros_common import STATE_QOS
    from planar_arm_sim.tools.localhost import claim_domain_id, local_ros_env
    domain, lock = claim_domain_id()
    env = local_ros_env(domain)
    rounds, seconds, warmup = (1, 3.0, 1.0) if quick else (3, 6.0, 2.0)
    logs = logs / 'loop'
    logs.mkdir(parents=True, exist_ok=True)
    monitor = PlantsMonitor(domain)
    # what a recorder may fall behind the plant's state writer before it loses the oldest
    out: dict[str, Any] = {'domain_id': domain, 'rounds': [],
                           'state_history_depth': STATE_QOS.depth}

    def measure(cmds: dict[str, list[str]], plants: int = 1, secs: float = seconds,
                keep_logs: bool = False) -> dict[str, Any]:
        run = loop_round(env, monitor, cmds, plants, secs, warmup, logs)
        if not keep_logs:
            run.pop('logs')
        return run
    try:
        for r in range(rounds):
            log(f'loop round {r + 1}/{rounds}: one-process floor, composed, two-process floor, '
                'two processes')
            out['rounds'].append({
                'floor_one_process': one_process_round(env, seconds, warmup),
                'composed': measure(composed_cmds(1)),
                'floor_two_process': two_process_round(env, seconds, warmup, logs),
                'two_process': measure(two_process_cmds(1))})
        out.update(_medians(out['rounds']))
        out['record'] = {}
        for key, cmds in PAIRS:
            log(f'loop: {key} without and with the recorder')
            bag = logs / f'bag_{key}'
            shutil.rmtree(bag, ignore_errors=True)
            plain = measure(cmds(1))
            rec = measure(cmds(1, record=bag), keep_logs=True)
            out['record'][key] = {'steps_per_s': plain['steps_per_s'],
                                  'steps_per_s_recording': rec['steps_per_s'],
                                  'slowdown': 1.0 - rec['steps_per_s'] / plain['steps_per_s'],
                                  **bag_check(rec['logs'])}
        log('loop: realtime at 1 kHz, composed')
        out['realtime_composed'] = measure(composed_cmds(1, 'realtime'),
                                           secs=3.0 if quick else 10.0)
        log('loop: profile of the composed lockstep (cProfile)')
        out['profile_composed'] = _profile(env, 1000 if quick else 4000)
        out['scaling'] = {'composed': {}, 'two_process': {}}
        for arms in (1, 2) if quick else (1, 2, 4):
            for key, cmds in PAIRS:
                log(f'loop: {arms} arm(s), {key}')
                run = measure(cmds(arms), arms)
                out['scaling'][key][str(arms)] = {
                    'steps_per_s_total': run['steps_per_s'],
                    'steps_per_s_per_arm': run['steps_per_s_per_arm'],
                    'cpu_ms_per_step': float(sum(run['cpu_ms_per_step'].values()))}
    finally:
        monitor.close()
        lock.close()
    return out


def process_main(argv: Sequence[str] | None = None) -> int:
    """``python -m planar_arm_sim.tools.bench.loop profile [--steps N]``: JSON on stdout."""
    p = argparse.ArgumentParser(prog=PROGRAM)
    p.add_argument('role', choices=('profile',))
    p.add_argument('--steps', type=int, default=4000)
    a = p.parse_args(argv)
    print(json.dumps(profile_composed(a.steps)), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(process_main())
