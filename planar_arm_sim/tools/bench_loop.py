"""The ROS loop's figures of ``make bench`` (section 7): composed against two processes.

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
``python -m planar_arm_sim.tools.bench_loop floor1`` is the one-process ping-pong.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import math
from pathlib import Path
import re
import shutil
import subprocess
import sys
import time
from typing import Any, Callable, Sequence

import numpy as np

from planar_arm_sim.arm.presets import preset_path
from planar_arm_sim.nodes.names import (
    CLOCK_TOPIC, DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, PLANT_NODE, stamp_seconds)

STARTUP_TIMEOUT_S = 60.0
RUNS = itertools.count(1)
PLANT_DIAG = re.compile(rf'^(?P<ns>.*?){PLANT_NODE}: ')
# what the recorder prints per topic at the end: '  /joint_states   1234  sensor_msgs/...'
RECORDED = re.compile(r'^\s+(?P<topic>/\S+)\s+(?P<count>\d+)\s+\S+/msg/\S+$', re.M)
PLANT_STEPS = re.compile(rf'\[(?P<node>[\w.]*{PLANT_NODE})\]: plant: stopped at t = '
                         r'[\d.]+ s of sim time after (?P<steps>\d+) steps')


def log(text: str) -> None:
    print(f'[bench] {text}', file=sys.stderr, flush=True)


class PlantsMonitor:
    """Every plant's /diagnostics (1 Hz) in this process: name -> [(stamp, values)]."""

    def __init__(self, domain: int) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from planar_arm_sim.nodes.ros_common import LocalNode
        self.local = LocalNode('planar_arm_bench_loop_monitor', domain)
        self.series: dict[str, list[tuple[float, dict[str, str]]]] = {}
        self.local.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on, 50)

    def _on(self, msg) -> None:
        stamp = stamp_seconds(msg.header.stamp)
        for status in msg.status:
            m = PLANT_DIAG.match(status.name)
            if m:
                values = {kv.key: kv.value for kv in status.values}
                self.series.setdefault(m['ns'] + PLANT_NODE, []).append((stamp, values))

    def spin_until(self, done: Callable[[], bool], timeout: float,
                   check: Callable[[], None]) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise RuntimeError(f'plants: {sorted(self.series)}; not ready in {timeout:g} s')
            check()
            self.local.spin_once(0.1)

    def close(self) -> None:
        self.local.close()


def loop_round(env: dict[str, str], monitor: PlantsMonitor, cmds: dict[str, list[str]],
               plants: int, seconds: float, warmup: float, logs: Path) -> dict[str, Any]:
    """Start ``cmds``; once ``plants`` plants step, measure ``seconds`` after ``warmup``."""
    from planar_arm_sim.tools.bench import _alive, _start, cpu_seconds, _stop
    logs = logs / f'run{next(RUNS)}'  # a log file per process and run: one summary each
    logs.mkdir(parents=True, exist_ok=True)
    monitor.series.clear()
    procs: dict[str, subprocess.Popen] = {}
    texts: dict[str, str] = {}
    try:
        for name, cmd in cmds.items():
            procs[name] = _start(cmd, env, logs / f'{name}.log')
        check = _alive(procs)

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
        # the loop first, then a recorder process: it writes what is still on its way
        _stop({n: p for n, p in procs.items() if n != 'recorder'})
        _stop({n: p for n, p in procs.items() if n == 'recorder'})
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


def floor_round(env: dict[str, str], one_process: bool, seconds: float, warmup: float,
                logs: Path) -> dict[str, Any]:
    if one_process:
        proc = subprocess.run([sys.executable, '-m', 'planar_arm_sim.tools.bench_loop', 'floor1',
                               '--seconds', str(seconds), '--warmup', str(warmup)], env=env,
                              capture_output=True, text=True, timeout=STARTUP_TIMEOUT_S + 60)
        if proc.returncode != 0:
            raise RuntimeError(f'one-process ping-pong failed: {proc.stderr[-2000:]}')
        return json.loads(proc.stdout.strip().splitlines()[-1])
    from planar_arm_sim.tools.bench import ping_pong_round
    return ping_pong_round(env, seconds, warmup, logs)


def one_process_floor(seconds: float, warmup: float) -> int:
    """Two nodes, one executor, one process: a state out, its answer back, as fast as it goes."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from planar_arm_sim.tools.bench import PING_TOPIC, PONG_TOPIC  # the two-process floor's topics
    from planar_arm_sim.nodes.ros_common import (
        COMMAND_QOS, LOOP_READER_QOS, make_executor, NEWEST_STATE_QOS, STATE_QOS)
    rclpy.init()
    ping = rclpy.create_node('planar_arm_bench_ping')
    pong = rclpy.create_node('planar_arm_bench_pong')
    executor = make_executor(ping.context)
    executor.add_node(ping)
    executor.add_node(pong)
    answer = pong.create_publisher(Float64MultiArray, PONG_TOPIC, COMMAND_QOS)
    pong.create_subscription(JointState, PING_TOPIC, lambda m: answer.publish(
        Float64MultiArray(data=[m.position[0], m.position[1]])), NEWEST_STATE_QOS)
    state = ping.create_publisher(JointState, PING_TOPIC, STATE_QOS)
    count = [0]

    def send() -> None:
        msg = JointState()
        msg.header.stamp = ping.get_clock().now().to_msg()
        msg.name = ['joint1', 'joint2']
        msg.position, msg.velocity, msg.effort = [0.1, 0.2], [0.0, 0.0], [0.0, 0.0]
        state.publish(msg)

    def on_answer(_msg) -> None:
        count[0] += 1
        send()
    sub = ping.create_subscription(Float64MultiArray, PONG_TOPIC, on_answer,
                                   LOOP_READER_QOS)
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while state.get_subscription_count() == 0 or sub.get_publisher_count() == 0:
        if time.monotonic() > deadline:
            print('floor1: the two nodes never matched', file=sys.stderr)
            return 1
        executor.spin_once(timeout_sec=0.05)
    gc.freeze()
    send()
    start = time.monotonic()
    while time.monotonic() - start < warmup:
        executor.spin_once(timeout_sec=0.1)
    n0, t0, c0 = count[0], time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        executor.spin_once(timeout_sec=0.1)
    wall, cpu, n = time.perf_counter() - t0, time.process_time() - c0, count[0] - n0
    print(json.dumps({'round_trips': n, 'seconds': wall, 'round_trips_per_s': n / wall,
                      'cpu_ms_per_round_trip': 1e3 * cpu / max(n, 1)}), flush=True)
    for node in (pong, ping):
        node.destroy_node()
    rclpy.try_shutdown()
    return 0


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


def _exe(name: str) -> list[str]:
    from planar_arm_sim.tools.demo import executable
    return executable(name)


def two_process_cmds(arms: int, mode: str = 'lockstep', record: Path | None = None
                     ) -> dict[str, list[str]]:
    params = ['--params-file', str(preset_path('fig4'))]
    cmds: dict[str, list[str]] = {}
    if record is not None:
        cmds['recorder'] = _exe('recorder') + ['-o', str(record)]
    for k in range(1, arms + 1):
        ns = [] if arms == 1 else ['-r', f'__ns:=/arm{k}']
        clock = [] if k == 1 else ['-p', 'publish_clock:=false']
        wall = [] if k == 1 else ['-p', 'use_sim_time:=false']
        cmds[f'plant{k}'] = _exe('plant') + ['--ros-args', *params, *ns, '-p',
                                             f'mode:={mode}', *clock]
        cmds[f'controller{k}'] = _exe('controller') + ['--ros-args', *params, *ns, *wall]
    return cmds


def composed_cmds(arms: int, mode: str = 'lockstep', record: Path | None = None
                  ) -> dict[str, list[str]]:
    extra = ['--arms', str(arms)] + (['--record', str(record)] if record is not None else [])
    return {'arm': _exe('arm') + extra + ['--ros-args', '--params-file',
                                          str(preset_path('fig4')), '-p', f'mode:={mode}']}


def bench_loop(quick: bool, logs: Path) -> dict[str, Any]:
    from planar_arm_sim.tools.localhost import claim_domain_id, local_ros_env
    domain, lock = claim_domain_id()
    env = local_ros_env(domain)
    rounds, seconds, warmup = (1, 3.0, 1.0) if quick else (3, 6.0, 2.0)
    logs = logs / 'loop'
    logs.mkdir(parents=True, exist_ok=True)
    monitor = PlantsMonitor(domain)
    out: dict[str, Any] = {'domain_id': domain, 'rounds': []}
    med = lambda xs: float(np.median(xs))  # noqa: E731
    try:
        for r in range(rounds):
            log(f'loop round {r + 1}/{rounds}: one-process floor, composed, two-process floor, '
                'two processes')
            row = {'floor_one_process': floor_round(env, True, seconds, warmup, logs),
                   'composed': loop_round(env, monitor, composed_cmds(1), 1, seconds, warmup,
                                          logs),
                   'floor_two_process': floor_round(env, False, seconds, warmup, logs),
                   'two_process': loop_round(env, monitor, two_process_cmds(1), 1, seconds,
                                             warmup, logs)}
            for key in ('composed', 'two_process'):
                row[key].pop('logs')
            out['rounds'].append(row)
        rs = out['rounds']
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
        out['record'] = {}
        for key, cmds in (('composed', composed_cmds), ('two_process', two_process_cmds)):
            log(f'loop: {key} without and with the recorder')
            bag = logs / f'bag_{key}'
            shutil.rmtree(bag, ignore_errors=True)
            plain = loop_round(env, monitor, cmds(1), 1, seconds, warmup, logs)
            rec = loop_round(env, monitor, cmds(1, record=bag), 1, seconds, warmup, logs)
            out['record'][key] = {'steps_per_s': plain['steps_per_s'],
                                  'steps_per_s_recording': rec['steps_per_s'],
                                  'slowdown': 1.0 - rec['steps_per_s'] / plain['steps_per_s'],
                                  **bag_check(rec['logs'])}
        log('loop: realtime at 1 kHz, composed')
        rt = loop_round(env, monitor, composed_cmds(1, 'realtime'), 1,
                        3.0 if quick else 10.0, warmup, logs)
        rt.pop('logs')
        out['realtime_composed'] = rt
        log('loop: profile of the composed lockstep (cProfile)')
        proc = subprocess.run([sys.executable, '-m', 'planar_arm_sim.tools.bench_loop', 'profile',
                               '--steps', str(1000 if quick else 4000)], env=env,
                              capture_output=True, text=True, timeout=STARTUP_TIMEOUT_S + 600)
        if proc.returncode != 0:
            raise RuntimeError(f'profile failed: {proc.stderr[-2000:]}')
        out['profile_composed'] = json.loads(proc.stdout.strip().splitlines()[-1])
        out['scaling'] = {'composed': {}, 'two_process': {}}
        for arms in (1, 2) if quick else (1, 2, 4):
            for key, cmds in (('composed', composed_cmds), ('two_process', two_process_cmds)):
                log(f'loop: {arms} arm(s), {key}')
                run = loop_round(env, monitor, cmds(arms), arms, seconds, warmup, logs)
                run.pop('logs')
                out['scaling'][key][str(arms)] = {
                    'steps_per_s_total': run['steps_per_s'],
                    'steps_per_s_per_arm': run['steps_per_s_per_arm'],
                    'cpu_ms_per_step': float(sum(run['cpu_ms_per_step'].values()))}
    finally:
        monitor.close()
        lock.close()
    return out


def goals(loop: dict[str, Any]) -> list[tuple[str, float, str, bool]]:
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


def markdown(loop: dict[str, Any], fmt: Callable[[Any], str], cores: int) -> list[str]:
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
                     f'{fmt(v["steps_per_s_recording"])} | {100 * v["slowdown"]:.0f} % | '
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
              f'{fmt(sum(rt["cpu_ms_per_step"].values()))} |', '',
              '### Scaling: namespaced pairs', '',
              '| arms | composed: steps/s total | per arm | CPU ms per step | two processes '
              'each: steps/s total | per arm | CPU ms per step |', '|---|---|---|---|---|---|---|']
    sc = loop['scaling']
    for arms in sc['composed']:
        a, b = sc['composed'][arms], sc['two_process'][arms]
        lines.append(f'| {arms} | {fmt(a["steps_per_s_total"])} | {fmt(a["steps_per_s_per_arm"])}'
                     f' | {fmt(a["cpu_ms_per_step"])} | {fmt(b["steps_per_s_total"])} | '
                     f'{fmt(b["steps_per_s_per_arm"])} | {fmt(b["cpu_ms_per_step"])} |')
    one, four = sc['composed'].get('1'), sc['composed'].get(max(sc['composed'], key=int))
    if one and four:
        n = max(sc['composed'], key=int)
        spread = sc['two_process'][n]['steps_per_s_total'] / sc['two_process']['1'][
            'steps_per_s_total']
        lines += ['', f'Composed, {n} arms share one executor, so one core: the total rate is '
                  f'{fmt(four["steps_per_s_total"] / one["steps_per_s_total"])}x that of one '
                  f'arm, each arm {fmt(four["steps_per_s_per_arm"] / one["steps_per_s_per_arm"])}x'
                  f'; as processes the pairs spread over the {cores} cores '
                  f'({fmt(spread)}x the total of one pair).']
    prof = loop.get('profile_composed')
    if prof:
        lines += ['', '### Where a composed lockstep step goes (cProfile, own time)', '',
                  '| part | share |', '|---|---|'] + [
                      f'| {k} | {100 * v:.0f} % |' for k, v in prof.items()]
    return lines


def notes(loop: dict[str, Any], fmt: Callable[[Any], str], missed: set[str],
          machine: dict[str, Any]) -> list[str]:
    """Say what bounds the loop's missed goals, in this run's figures."""
    out = []
    c, prof = loop['composed'], loop.get('profile_composed') or {}
    cpu = sum(c['cpu_ms_per_step'].values())
    if any(g.startswith(('composed lockstep', 'one-process')) for g in missed):
        split = ', '.join(f'{k} {100 * v:.0f} %' for k, v in
                          sorted(prof.items(), key=lambda kv: -kv[1]))
        out.append(
            f'Composed lockstep: {fmt(c["steps_per_s"])} steps/s at {fmt(cpu)} ms of CPU per '
            'step; everything runs on one core, one callback after the other, so the rate is '
            f'about 1 / CPU per step. Where it goes: {split}. The one-process floor (two '
            'messages per step, no work) makes '
            f'{fmt(loop["floor_one_process"])} round trips/s: the executor and Fast DDS cost '
            'per message, not the arm, bound the loop; each step carries four messages '
            '(/clock, the state, the end-effector point, the command) and the controller on '
            'sim time takes /clock too. What would move it: fewer messages per step (no '
            '/clock subscription in the controller: its time from the state), or an '
            "intra-process path that skips DDS (rclpy has none; rclcpp's composition does).")
    t = loop['two_process']
    if any(g.startswith('two-process') for g in missed):
        out.append(
            f'Two processes: {fmt(t["steps_per_s"])} steps/s against a floor of '
            f'{fmt(loop["floor_two_process"])} round trips/s; CPU per step '
            + ', '.join(f'{n} {fmt(v)} ms' for n, v in t['cpu_ms_per_step'].items())
            + f'. The two processes wait for each other, so a step costs the sum, on a machine '
            f'whose load average was {machine["load_average"]} at the start of the run.')
    if any(g.startswith(('recorder', 'messages the recorder')) for g in missed):
        rec = loop['record']
        out.append(
            'The recorder: ' + '; '.join(
                f'{k.replace("_", " ")} {fmt(v["steps_per_s"])} -> '
                f'{fmt(v["steps_per_s_recording"])} steps/s, lost states {fmt(v["lost_states"])}'
                for k, v in rec.items())
            + ". In one process it shares the loop's core (a raw take and an MCAP write per "
            'message, three messages per step); as a process of its own it competes for the '
            "cores, and a reader that falls more than the writers' history (5000 samples) "
            'behind loses the oldest.')
    if any(g.startswith('composed realtime') for g in missed):
        rt = loop['realtime_composed']
        out.append(
            f'Realtime, composed: {fmt(rt.get("tick_rate_hz"))} Hz, p99 jitter '
            f'{fmt(rt.get("tick_jitter_p99_ms"))} ms at '
            f'{fmt(sum(rt["cpu_ms_per_step"].values()))} ms of CPU per 1 ms tick: the tick '
            'fits the period only with a core to itself; on this shared machine the timer '
            'waits for one (the jitter tail).')
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='planar_arm_sim.tools.bench_loop')
    p.add_argument('role', choices=('floor1', 'profile'))
    p.add_argument('--seconds', type=float, default=3.0)
    p.add_argument('--warmup', type=float, default=1.0)
    p.add_argument('--steps', type=int, default=4000)
    a = p.parse_args(argv)
    if a.role == 'profile':
        print(json.dumps(profile_composed(a.steps)), flush=True)
        return 0
    return one_process_floor(a.seconds, a.warmup)


if __name__ == '__main__':
    raise SystemExit(main())
