"""Sections 3 and 4: two processes over DDS: the executor, and realtime at 1 kHz.

Rounds interleave the two-process two-message ping-pong on the nodes' executor and on the
SingleThreadedExecutor (what the executor choice is worth at the floor); then the installed
``plant`` + ``controller`` in realtime mode at 1 kHz on the default preset (Fig. 4), timed by
the plant itself (its /diagnostics). The lockstep loop against its floors is section 7 (``loop``).
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import time
from typing import Any, Callable

import numpy as np

from planar_arm_sim.core.presets import preset_path
from planar_arm_sim.limits import DEFAULT_PRESET
from planar_arm_sim.tools.bench.common import log, STARTUP_TIMEOUT_S
from planar_arm_sim.tools.bench.pingpong import two_process_round
from planar_arm_sim.tools.bench.processes import alive, cpu_seconds, PlantsMonitor, start
from planar_arm_sim.tools.processes import executable as node_command, stop
from planar_arm_sim.tools.localhost import local_ros_env

# what the plant's diagnostics report, copied into the figures when present
TIMING_KEYS = ('step_time_p50_ms', 'step_time_p99_ms', 'tick_rate_hz', 'tick_jitter_p50_ms',
               'tick_jitter_p99_ms', 'tick_jitter_max_ms', 'command_age_p50_ms',
               'command_age_p99_ms', 'command_lag_p50_steps', 'command_lag_p99_steps',
               'command_lag_max_steps', 'step_samples', 'tick_samples')
FLOOR_KEYS = ('round_trips_per_s', 'p50_ms', 'p99_ms', 'ping_cpu_ms_per_round_trip')


def nodes_round(env: dict[str, str], monitor: PlantsMonitor, mode: str, seconds: float,
                warmup: float, logs: Path) -> dict[str, Any]:
    """Plant + controller (the installed executables) on the default preset in ``mode``."""
    params = ['--ros-args', '--params-file', str(preset_path(DEFAULT_PRESET))]
    plant_args = params + ['-p', f'mode:={mode}']
    monitor.reset()
    procs: dict[str, subprocess.Popen] = {}
    try:
        procs['plant'] = start(node_command('plant') + plant_args, env,
                               logs / f'plant_{mode}.log')
        procs['controller'] = start(node_command('controller') + params, env,
                                    logs / f'controller_{mode}.log')
        check = alive(procs)
        # running: the plant has stepped (lockstep starts once both peers are matched)
        stamp, values = monitor.next(STARTUP_TIMEOUT_S, check=check)
        while int(values.get('steps', 0)) == 0:
            stamp, values = monitor.next(STARTUP_TIMEOUT_S, stamp, check)
        end_warmup = time.monotonic() + warmup
        while time.monotonic() < end_warmup:
            stamp, values = monitor.next(10.0, stamp, check)
        t0, first = stamp, values
        cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            stamp, values = monitor.next(10.0, stamp, check)
        t1, last = stamp, values
        cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
    finally:
        stop(procs)
    steps = int(last['steps']) - int(first['steps'])
    out = {'wall_s': t1 - t0, 'steps': steps, 'steps_per_s': steps / (t1 - t0),
           # CPU each process spends per step (the cost side of the rate), ms
           **{f'{n}_cpu_ms_per_step': 1e3 * (cpu1[n] - cpu0[n]) / max(steps, 1) for n in procs},
           'overruns': int(last['overruns']) - int(first['overruns']),
           'stale_commands': int(last['stale_commands']) - int(first['stale_commands']),
           # lockstep: steps taken without an answer (only with no controller matched)
           'unanswered_steps': int(last.get('unanswered_steps', 0))
           - int(first.get('unanswered_steps', 0))}
    for key in TIMING_KEYS:
        if key in last:
            out[key] = float(last[key])
    return out


def bench_dds(quick: bool, logs: Path, domain: int,
              note: Callable[[str], None] = log) -> dict[str, Any]:
    """Measure the executor's share of the floor (rounds interleaved), then realtime at 1 kHz."""
    env = local_ros_env(domain)
    single = dict(env, PLANAR_ARM_EXECUTOR='single')  # the executor make_executor replaces
    rounds, seconds, warmup = (1, 1.5, 0.5) if quick else (3, 6.0, 2.0)
    rt_seconds = 1.5 if quick else 10.0
    monitor = PlantsMonitor(domain)
    out: dict[str, Any] = {'domain_id': domain, 'rounds': [],
                           'executor': os.environ.get('PLANAR_ARM_EXECUTOR', 'events')}
    try:
        for r in range(rounds):
            note(f'DDS round {r + 1}/{rounds}: two-process ping-pong, the executor of the nodes')
            floor = two_process_round(env, seconds, warmup, logs)
            note(f'DDS round {r + 1}/{rounds}: the same on the SingleThreadedExecutor')
            on_single = two_process_round(single, seconds, warmup, logs)
            out['rounds'].append({'ping_pong': floor, 'ping_pong_single_executor': on_single})
        note('DDS: plant realtime at 1 kHz + controller')
        out['realtime'] = nodes_round(env, monitor, 'realtime', rt_seconds, warmup, logs)
    finally:
        monitor.close()
    med = lambda xs: float(np.median(xs))  # noqa: E731
    rs = out['rounds']
    for floor in ('ping_pong', 'ping_pong_single_executor'):
        out[floor] = {k: med([r[floor][k] for r in rs]) for k in FLOOR_KEYS}
    return out
