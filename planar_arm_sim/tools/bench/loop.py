"""Section 7, the ROS loop: lockstep against its floors, the record, realtime, scaling.

Measured in one run, rounds interleaved (report.py holds the targets):

- each round: the one-process two-message ping-pong floor (pingpong, ``floor1``), ``arm``
  (plant and controller composed: one process, one executor), ``arm --record``, the
  two-process floor (``ping`` + ``pong``), and ``plant`` + ``controller`` as two processes;
  from the rounds: each loop's rate against its floor, the recording's slow-down of the
  composed loop, and the spread of the two-process rounds (max / min);
- recordings, each bag counted by ``recording_loss``: every composed one of the rounds, and
  the two processes with the ``recorder`` process on its own, under CPU burners, and stopped
  (SIGSTOP) for a while then continued (SIGCONT); every recording plant is told about its
  recorder (``recorders``), which is part of the loop's back-pressure;
- realtime at 1 kHz, composed: achieved rate and period jitter as the plant measures them;
- scaling: 1, 2, 4 namespaced pairs in one composed process and as separate processes.

Rates come from the plants' own /diagnostics (``steps`` over their stamps), CPU from /proc, a
recording's loss from its bag and the plant's exit summary.
``python -m planar_arm_sim.tools.bench.loop profile`` is the cProfile of a composed step.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from planar_arm_sim.core.presets import load_case, preset_path
from planar_arm_sim.limits import DEFAULT_PRESET
from planar_arm_sim.controllers.numbers import integer
from planar_arm_sim.tools.bench.common import log, STARTUP_TIMEOUT_S
from planar_arm_sim.core.names import (
    COMMANDS_TOPIC, JOINT_STATES_TOPIC, PLANT_NODE, RECORDER_NODE, resolve, stamp_from_label)
from planar_arm_sim.tools.bench.pingpong import one_process_round, two_process_round
from planar_arm_sim.tools.bench.processes import (
    alive, cpu_burners, cpu_seconds, PlantsMonitor, start)
from planar_arm_sim.tools.processes import executable as node_command, stop
from planar_arm_sim.tools.localhost import local_ros_env

PROGRAM = 'planar_arm_sim.tools.bench.loop'
PRESET = DEFAULT_PRESET
RUNS = itertools.count(1)
BURNERS = 4  # busy-looping processes of the loaded recording
RECORDER_STOP_S = 5  # how long the recorder process is stopped (SIGSTOP) in its recording
# A recording plant waits for its recorder's acknowledgements and runs at most a window past
# them (``recorders``: the recorder's node name, resolved); it is not started paused, so its
# first state goes out once the controller is matched and the recorder has acknowledged.
RECORDING_PARAMS = ['-p', f'recorders:=/{RECORDER_NODE}', '-p', 'start_paused:=false']
# the plant's exit summary (plant_node.summary), one line per plant process; it prints the sim
# time to 1 ms, so it is within half of that of steps x dt (plus float noise)
SUMMARY_T_ROUNDING_S = 0.5e-3 + 1e-9
PLANT_STEPS = re.compile(rf'\[(?P<node>[\w.]*{PLANT_NODE})\]: plant: stopped at t = '
                         r'(?P<t>[\d.]+) s of sim time after (?P<steps>\d+) steps')

Wait = Callable[[float], None]
During = Callable[[dict[str, subprocess.Popen], Wait], None]


def loop_round(env: dict[str, str], monitor: PlantsMonitor, cmds: dict[str, list[str]],
               plants: int, seconds: float, warmup: float, logs: Path,
               during: During | None = None) -> dict[str, Any]:
    """Start ``cmds``; once ``plants`` plants step, measure ``seconds`` after ``warmup``.

    ``during(procs, wait)`` runs at the start of the measured window (``wait(s)`` spins for
    ``s`` seconds). Every process is stopped before this returns; the figures include each
    one's log and exit code, read after it exited.
    """
    logs = logs / f'run{next(RUNS)}'  # a log file per process and run: one summary each
    logs.mkdir(parents=True, exist_ok=True)
    monitor.reset()  # a report queued from the run before would count as this one
    procs: dict[str, subprocess.Popen] = {}
    texts: dict[str, str] = {}
    codes: dict[str, int | None] = {}
    try:
        for name, cmd in cmds.items():
            procs[name] = start(cmd, env, logs / f'{name}.log')
        check = alive(procs)

        def wait(secs: float) -> None:
            t = time.monotonic() + secs
            monitor.spin_until(lambda: time.monotonic() >= t, secs + 10, check)

        def stepping() -> bool:
            return len(monitor.series) >= plants and all(
                int(s[-1][1].get('steps', 0)) > 0 for s in monitor.series.values())
        monitor.spin_until(stepping, STARTUP_TIMEOUT_S, check)
        wait(warmup)
        first = {n: s[-1] for n, s in monitor.series.items()}
        cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        t_end = time.monotonic() + seconds
        if during is not None:
            during(procs, wait)
        wait(max(0.0, t_end - time.monotonic()))
        # one more report of each plant after the window (diagnostics are 1 Hz)
        marks = {n: s[-1][0] for n, s in monitor.series.items()}
        monitor.spin_until(lambda: all(monitor.series[n][-1][0] > marks[n] for n in marks),
                           10.0, check)
        last = {n: s[-1] for n, s in monitor.series.items()}
        cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
    finally:
        codes = stop(procs)  # the loop first, then a recorder process (demo.stop's order)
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
        'logs': texts, 'exit_codes': codes}
    v1 = last[min(last)][1]
    for key in ('tick_rate_hz', 'tick_jitter_p50_ms', 'tick_jitter_p99_ms', 'tick_jitter_max_ms',
                'tick_samples', 'command_lag_p99_steps', 'overruns', 'stale_commands'):
        if key in v1:
            out[key] = float(v1[key])
    return out


# --- what a recording lost ----------------------------------------------------------------------

class LossAccountingError(RuntimeError):
    """A recording's figures contradict each other: a bug of the count, never a loss figure."""


def plant_steps(text: str, exit_code: int | None) -> tuple[int, float]:
    """Return (steps, final sim time in s) from a plant process's exit summary line.

    ``exit_code`` is the process's, after it exited (None: it was killed, so it wrote no
    summary). Only a plant that has exited has a final step count: any figure read while it
    runs (its /diagnostics) is older than the last states the recorder may have written.
    """
    if exit_code is None:
        raise LossAccountingError('the plant was killed, not stopped: no final step count')
    found = list(PLANT_STEPS.finditer(text))
    if len(found) != 1:
        raise LossAccountingError(f'{len(found)} plant exit summaries in the log, expected one')
    return int(found[0]['steps']), float(found[0]['t'])


def bag_stamps(bag: Path, namespace: str = '/') -> tuple[list[int], list[int | None]]:
    """Read a bag: the header stamp (ns) of every state, the stamp every command answers.

    A command answers the state its label names (``names.stamp_from_label``); None for a
    command without such a label. Every message counts, copies included.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    states_topic = resolve(namespace, JOINT_STATES_TOPIC)
    commands_topic = resolve(namespace, COMMANDS_TOPIC)
    states: list[int] = []
    answers: list[int | None] = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        wanted = [c for c in reader.connections if c.topic in (states_topic, commands_topic)]
        for conn, _t, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == states_topic:
                stamp = msg.header.stamp
                states.append(stamp.sec * 1_000_000_000 + stamp.nanosec)
            else:
                dims = msg.layout.dim
                answers.append(stamp_from_label(dims[0].label) if dims else None)
    return states, answers


def loss_figures(steps: int, dt_ns: int, states: Iterable[int],
                 answers: Iterable[int | None]) -> dict[str, Any]:
    """Count what a recording lost: the states and answers the plant's steps imply, less the bag's.

    A plant that took ``steps`` steps published the states 0 .. ``steps`` (stamped k dt) and
    stepped on an answer to each of the states 0 .. ``steps`` - 1; an answer to its last state
    may be recorded too, but the plant never stepped on it. So

        lost states   = steps + 1 - distinct state stamps in the bag,
        lost commands = steps - distinct stamps answered, the last state's left out.

    Distinct, because a copy is not a state: the lockstep plant sends the same state again (same
    stamp, same bits) while it waits for its answer, and a copy may be answered again; counting
    messages counts every copy, so a bag with copies would cover a loss, or make it negative.
    ``steps`` is the count the plant gave when it exited (``plant_steps``): a count read while
    it ran is lower than what the recorder wrote after it, which also makes a loss negative.
    A negative loss, or a stamp in the bag that is not one of those states, cannot come from a
    recording: it means the count is wrong, so it raises LossAccountingError instead of
    becoming a figure.
    """
    states = list(states)
    answers = list(answers)
    last = steps * dt_ns  # the stamp of the plant's last state
    distinct = set(states)
    answered = {a for a in answers if a is not None}
    answered_steps = answered - {last}
    lost_states = steps + 1 - len(distinct)
    lost_commands = steps - len(answered_steps)
    if lost_states < 0 or lost_commands < 0:
        raise LossAccountingError(
            f'negative loss: {len(distinct)} distinct states and {len(answered_steps)} '
            f'distinct answers in the bag for a plant that took {steps} steps')
    for what, stamps in (('state', distinct), ('answered', answered)):
        stray = sorted(s for s in stamps if s < 0 or s > last or s % dt_ns)
        if stray:
            raise LossAccountingError(
                f'{len(stray)} {what} stamps in the bag are not of a state the plant '
                f'published in its {steps} steps (first t = {stray[0] * 1e-9:.9f} s)')
    return {'plant_steps': steps, 'states_distinct': len(distinct),
            'state_copies': len(states) - len(distinct), 'answers_distinct': len(answered_steps),
            'answer_copies': len(answers) - len(answered) - answers.count(None),
            'unlabelled_commands': answers.count(None), 'last_state_answered': last in answered,
            'lost_states': lost_states, 'lost_commands': lost_commands}


def recording_loss(bag: Path, plant_log: str, exit_code: int | None, dt: float,
                   namespace: str = '/') -> dict[str, Any]:
    """Return ``loss_figures`` of a bag and the plant that was recorded, after both exited."""
    steps, t_final = plant_steps(plant_log, exit_code)
    dt_ns = int(round(dt * 1e9))  # as PlantCore: state k is stamped k dt_ns
    if abs(t_final - steps * dt_ns * 1e-9) > SUMMARY_T_ROUNDING_S:
        raise LossAccountingError(f'the plant stopped at t = {t_final} s after {steps} steps of '
                                  f'{dt:g} s: it was reset, its stamps are not k dt')
    states, answers = bag_stamps(bag, namespace)
    return loss_figures(steps, dt_ns, states, answers)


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
    from planar_arm_sim.ros.controller_node import ControllerNode
    from planar_arm_sim.ros.plant_node import PlantNode
    from planar_arm_sim.ros.executors import make_executor
    rclpy.init(args=['bench', '--ros-args', '--params-file', str(preset_path(PRESET))])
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


def two_process_cmds(arms: int = 1, mode: str = 'lockstep', record: Path | None = None
                     ) -> dict[str, list[str]]:
    """``plant`` + ``controller`` per arm; with ``record``, the ``recorder`` first, in the loop."""
    params = ['--params-file', str(preset_path(PRESET))]
    cmds: dict[str, list[str]] = {}
    if record is not None:
        cmds['recorder'] = node_command('recorder') + ['-o', str(record)]
    recording = RECORDING_PARAMS if record is not None else []
    for k in range(1, arms + 1):
        ns = [] if arms == 1 else ['-r', f'__ns:=/arm{k}']
        clock = [] if k == 1 else ['-p', 'publish_clock:=false']
        cmds[f'plant{k}'] = node_command('plant') + ['--ros-args', *params, *ns, '-p',
                                                     f'mode:={mode}', *clock, *recording]
        cmds[f'controller{k}'] = node_command('controller') + ['--ros-args', *params, *ns]
    return cmds


def composed_cmds(arms: int = 1, mode: str = 'lockstep', record: Path | None = None
                  ) -> dict[str, list[str]]:
    """``arm`` (``--arms``); with ``record``, ``--record`` (its recorder writes in-process)."""
    extra = ['--arms', str(arms)] + (['--record', str(record)] if record is not None else [])
    return {'arm': node_command('arm') + extra + [
        '--ros-args', '--params-file', str(preset_path(PRESET)), '-p', f'mode:={mode}']}


PAIRS = (('composed', composed_cmds), ('two_process', two_process_cmds))
# where the recorded plant's log is, per way of running
PLANT_PROCESS = {'composed': 'arm', 'two_process': 'plant1'}


def _medians(rs: list[dict[str, Any]]) -> dict[str, Any]:
    """Take the medians of the interleaved rounds: rates, each loop against its floor, spread."""
    med = lambda xs: float(np.median(xs))  # noqa: E731
    out: dict[str, Any] = {}
    for key in ('composed', 'composed_recording', 'two_process'):
        out[key] = {'steps_per_s': med([x[key]['steps_per_s'] for x in rs]),
                    'cpu_ms_per_step': {n: med([x[key]['cpu_ms_per_step'][n] for x in rs])
                                        for n in rs[0][key]['cpu_ms_per_step']}}
    for key in ('floor_one_process', 'floor_two_process'):
        out[key] = med([x[key]['round_trips_per_s'] for x in rs])
    out['composed_over_floor'] = med([x['composed']['steps_per_s']
                                      / x['floor_one_process']['round_trips_per_s'] for x in rs])
    out['two_process_over_floor'] = med([x['two_process']['steps_per_s']
                                         / x['floor_two_process']['round_trips_per_s']
                                         for x in rs])
    out['recording_slowdown'] = 1.0 - med([x['composed_recording']['steps_per_s']
                                           / x['composed']['steps_per_s'] for x in rs])
    two = [x['two_process']['steps_per_s'] for x in rs]
    out['two_process_spread'] = max(two) / min(two)
    return out


LOSS_SUMS = ('plant_steps', 'states_distinct', 'state_copies', 'answers_distinct',
             'answer_copies', 'unlabelled_commands', 'lost_states', 'lost_commands')


def _recording_mode(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One way of recording: its runs, their losses summed, their median rate."""
    out: dict[str, Any] = {'runs': runs,
                           'steps_per_s': float(np.median([r['steps_per_s'] for r in runs]))}
    for key in LOSS_SUMS:
        out[key] = sum(int(r[key]) for r in runs)
    return out


def _profile(env: dict[str, str], steps: int) -> dict[str, float]:
    proc = subprocess.run([sys.executable, '-m', PROGRAM, 'profile', '--steps', str(steps)],
                          env=env, capture_output=True, text=True,
                          timeout=STARTUP_TIMEOUT_S + 600)
    if proc.returncode != 0:
        raise RuntimeError(f'profile failed: {proc.stderr[-2000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_loop(quick: bool, logs: Path, domain: int,
               note: Callable[[str], None] = log) -> dict[str, Any]:
    env = local_ros_env(domain)
    dt = load_case(PRESET).dt
    rounds, seconds, warmup = (1, 1.0, 0.5) if quick else (3, 6.0, 2.0)  # quick: a smoke run
    logs = logs / 'loop'
    logs.mkdir(parents=True, exist_ok=True)
    monitor = PlantsMonitor(domain)
    bags = itertools.count(1)
    out: dict[str, Any] = {'domain_id': domain, 'rounds': [], 'burners': BURNERS,
                           'recorder_stopped_s': RECORDER_STOP_S}

    def measure(cmds: dict[str, list[str]], plants: int = 1, secs: float = seconds,
                during: During | None = None) -> dict[str, Any]:
        run = loop_round(env, monitor, cmds, plants, secs, warmup, logs, during)
        run.pop('logs')
        run.pop('exit_codes')
        return run

    def record(key: str, secs: float = seconds, during: During | None = None
               ) -> dict[str, Any]:
        """One recording of ``key`` (composed, two_process) and what its bag lost."""
        bag = logs / f'bag{next(bags)}_{key}'
        shutil.rmtree(bag, ignore_errors=True)
        cmds = dict(PAIRS)[key](record=bag)
        run = loop_round(env, monitor, cmds, 1, secs, warmup, logs, during)
        plant = PLANT_PROCESS[key]
        loss = recording_loss(bag, run.pop('logs')[plant], run.pop('exit_codes')[plant], dt)
        return {**run, **loss}

    def stop_recorder(procs: dict[str, subprocess.Popen], wait: Wait) -> None:
        pid = procs['recorder'].pid
        os.kill(pid, signal.SIGSTOP)
        try:
            wait(RECORDER_STOP_S)
        finally:
            os.kill(pid, signal.SIGCONT)
    try:
        for r in range(rounds):
            note(f'loop round {r + 1}/{rounds}: one-process floor, composed, composed '
                 'recording, two-process floor, two processes')
            out['rounds'].append({
                'floor_one_process': one_process_round(env, seconds, warmup),
                'composed': measure(composed_cmds()),
                'composed_recording': record('composed'),
                'floor_two_process': two_process_round(env, seconds, warmup, logs),
                'two_process': measure(two_process_cmds())})
        out.update(_medians(out['rounds']))
        rec = out['recordings'] = {
            'composed': _recording_mode([x['composed_recording'] for x in out['rounds']])}
        note('loop: two processes recording')
        rec['two_process'] = _recording_mode([record('two_process')])
        note(f'loop: two processes recording, under {BURNERS} CPU burners')
        with cpu_burners(BURNERS):
            rec['two_process_burners'] = _recording_mode([record('two_process')])
        note(f'loop: two processes recording, the recorder stopped for {RECORDER_STOP_S} s')
        rec['two_process_recorder_stopped'] = _recording_mode([record(
            'two_process', RECORDER_STOP_S + seconds, stop_recorder)])
        note('loop: realtime at 1 kHz, composed')
        out['realtime_composed'] = measure(composed_cmds(mode='realtime'),
                                           secs=1.5 if quick else 10.0)
        note('loop: profile of the composed lockstep (cProfile)')
        out['profile_composed'] = _profile(env, 500 if quick else 4000)
        out['scaling'] = {'composed': {}, 'two_process': {}}
        for arms in (1, 2) if quick else (1, 2, 4):
            for key, cmds in PAIRS:
                note(f'loop: {arms} arm(s), {key}')
                run = measure(cmds(arms), arms)
                out['scaling'][key][str(arms)] = {
                    'steps_per_s_total': run['steps_per_s'],
                    'steps_per_s_per_arm': run['steps_per_s_per_arm'],
                    'cpu_ms_per_step': float(sum(run['cpu_ms_per_step'].values()))}
    finally:
        monitor.close()
    return out


def process_main(argv: Sequence[str] | None = None) -> int:
    """``python -m planar_arm_sim.tools.bench.loop profile [--steps N]``: JSON on stdout."""
    p = argparse.ArgumentParser(prog=PROGRAM)
    p.add_argument('role', choices=('profile',))
    p.add_argument('--steps', type=integer, default=4000)
    a = p.parse_args(argv)
    print(json.dumps(profile_composed(a.steps)), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(process_main())
