"""``make bench`` / ``planar_arm bench [--json] [--quick]``: every hot path against its floor.

Figures are measured side by side in one run, so the ratios hold on a shared, noisy machine:

1. law cost: us per evaluation of each law and of forward_dynamics, against one 2x2 numpy solve;
2. offline simulation: sim-seconds per wall-second of ``planar_arm simulate`` (dt = 1 ms), and
   the wall time to 1e-6 rad against scipy's solve_ivp (DOP853, RK45) on the same sampled loop;
3. lockstep over DDS: plant and controller as two processes against a raw rclpy ping-pong
   (JointState out, Float64MultiArray back, the nodes' QoS), rounds interleaved;
4. realtime at 1 kHz: achieved rate, period jitter, age of the applied command (the plant's
   own timing, from its /diagnostics);
5. batch: trajectory-seconds per wall-second of planar_arm_sim.closed_loop.batch at N = 1, 100,
   10 000.

``python -m planar_arm_sim.tools.bench ping|pong`` are the ping-pong's two processes.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import gc
import json
import math
import os
from pathlib import Path
import platform
import pstats
import subprocess
import sys
import time
import timeit
from typing import Any, Callable, Sequence

import numpy as np

from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.presets import load_case, preset_path
from planar_arm_sim.nodes.names import DIAGNOSTICS_TOPIC, PLANT_NODE, stamp_seconds

TOLERANCE_RAD = 1e-6
PING_TOPIC = '/planar_arm_bench/state'
PONG_TOPIC = '/planar_arm_bench/command'
STARTUP_TIMEOUT_S = 60.0
# One case per law (contract §4): the gains the paper runs it with.
LAW_CASES = {'pd_gravity': 'fig2', 'pd_desired_gravity': 'fig4', 'computed_torque': 'fig6',
             'augmented_pd': 'fig7'}


def log(text: str) -> None:
    print(f'bench: {text}', file=sys.stderr, flush=True)


def best_time(fn: Callable[[], Any], number: int, repeat: int) -> float:
    """Return seconds per call: the minimum over ``repeat`` runs of ``number`` calls.

    The least disturbed run: other processes only ever add time.
    """
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def case_law(name: str, model: ArmModel | None = None) -> tuple[Any, ControlLaw]:
    c = load_case(name)
    return c, ControlLaw(c.law, c.kp, c.kv, c.q_desired_link, model or ArmModel())


# --- 1. law cost ---------------------------------------------------------------------------

def bench_laws(quick: bool) -> dict[str, Any]:
    number, repeat = (2000, 5) if quick else (20000, 7)
    m = ArmModel()
    q, dq, u = np.array([0.3, -0.4]), np.array([0.5, -0.7]), np.array([1.0, 2.0])
    a, b = m.inertia(q), np.array([1.0, 2.0])
    us = lambda fn: 1e6 * best_time(fn, number, repeat)  # noqa: E731
    out: dict[str, Any] = {
        'baseline_solve_us': us(lambda: np.linalg.solve(a, b)),
        'forward_dynamics_us': us(lambda: m.forward_dynamics(q, dq, u)),
        'accel_closed_form_us': us(lambda: m.accel(0.3, -0.4, 0.5, -0.7, 1.0, 2.0)),
        'laws': {}}
    for name in LAW_NAMES:
        _, law = case_law(LAW_CASES[name], m)
        out['laws'][name] = {
            'call_us': us(lambda: law(q, dq)),  # arrays in and out: what the controller calls
            'evaluate_us': us(lambda: law.evaluate(0.3, -0.4, 0.5, -0.7)),  # floats: simulate
            'matrix_form_us': us(lambda: law.matrix_form(q, dq)),  # the textbook expressions
        }
    for form in ('call_us', 'evaluate_us', 'matrix_form_us'):
        ranked = sorted(LAW_NAMES, key=lambda n: out['laws'][n][form])
        out[f'ranking_{form[:-3]}'] = ranked
    rank = out['ranking_matrix_form']
    out['paper_claim'] = {
        'claim': 'PD + desired gravity is the cheapest law, the augmented PD+ the dearest',
        'textbook_form_confirms': rank[0] == 'pd_desired_gravity' and rank[-1] == 'augmented_pd',
        'closed_form_confirms': (out['ranking_evaluate'][0] == 'pd_desired_gravity'
                                 and out['ranking_evaluate'][-1] == 'augmented_pd')}
    return out


# --- 2. offline simulation ------------------------------------------------------------------

def _held_rhs(model: ArmModel):
    def rhs(_t, x, u1, u2):
        a, b = model.accel(x[0], x[1], x[2], x[3], u1, u2)
        return [x[2], x[3], a, b]
    return rhs


def zoh_dop853_reference(model: ArmModel, law: ControlLaw, x0: np.ndarray, steps: int,
                         dt: float, tol: float = 1e-13) -> np.ndarray:
    """Run the sampled loop, each step solved by Hairer's DOP853 (scipy ``ode``) at ``tol``."""
    from scipy.integrate import ode
    solver = ode(_held_rhs(model)).set_integrator('dop853', rtol=tol, atol=tol, nsteps=100000)
    xs = np.empty((steps + 1, 4))
    xs[0] = x = np.asarray(x0, dtype=float)
    for k in range(steps):
        u = law(x[:2], x[2:])
        solver.set_initial_value(x, k * dt).set_f_params(float(u[0]), float(u[1]))
        x = solver.integrate((k + 1) * dt)
        xs[k + 1] = x
    return xs


def zoh_solve_ivp(model: ArmModel, law: ControlLaw, x0: np.ndarray, steps: int, dt: float,
                  method: str, tol: float) -> np.ndarray:
    """Do what a user writes instead of simulate: solve_ivp over each held step."""
    from scipy.integrate import solve_ivp
    rhs = _held_rhs(model)
    xs = np.empty((steps + 1, 4))
    xs[0] = x = np.asarray(x0, dtype=float)
    for k in range(steps):
        u = law(x[:2], x[2:])
        sol = solve_ivp(rhs, (k * dt, (k + 1) * dt), x, method=method, rtol=tol, atol=tol,
                        args=(float(u[0]), float(u[1])))
        x = sol.y[:, -1]
        xs[k + 1] = x
    return xs


def continuous_rhs(model: ArmModel, law: ControlLaw):
    def rhs(_t, x):
        u1, u2 = law.evaluate(x[0], x[1], x[2], x[3])
        a, b = model.accel(x[0], x[1], x[2], x[3], u1, u2)
        return [x[2], x[3], a, b]
    return rhs


def bench_offline(quick: bool) -> dict[str, Any]:
    from scipy.integrate import solve_ivp
    from planar_arm_sim.closed_loop.run import run_case
    from planar_arm_sim.arm.integrate import simulate
    case, law = case_law('fig4')
    m, dt = ArmModel(), 1e-3
    x0 = np.concatenate([case.q0_link, case.dq0_link])
    duration = 5.0 if quick else 20.0
    kp, kv = np.array(case.kp).reshape(2, 2), np.array(case.kv).reshape(2, 2)

    def run() -> None:  # the work of `planar_arm simulate --preset fig4`: the loop + metrics
        run_case(case.law, kp, kv, np.array(case.initial_positions),
                 np.array(case.q_desired_joint), duration, dt)
    wall = best_time(run, 1, 2 if quick else 3)
    out: dict[str, Any] = {'case': 'fig4', 'dt': dt, 'duration_s': duration,
                           'simulate_wall_s': wall, 'sim_s_per_wall_s': duration / wall}

    # Accuracy on the sampled loop (contract §6): every tool against one tight reference.
    horizon = 1.0 if quick else 3.0
    steps = int(round(horizon / dt))
    ref = zoh_dop853_reference(m, law, x0, steps, dt)
    traj = simulate(m, law, case.q0_link, case.dq0_link, horizon, dt)
    rk4_err = float(np.abs(traj.q - ref[:, :2]).max())
    rk4_wall = best_time(lambda: simulate(m, law, case.q0_link, case.dq0_link, horizon, dt),
                         1, 3)
    acc: dict[str, Any] = {'horizon_s': horizon, 'tolerance_rad': TOLERANCE_RAD,
                           'reference': 'DOP853 (scipy ode) rtol = atol = 1e-13 per held step',
                           'simulate': {'error_rad': rk4_err, 'wall_s': rk4_wall}}
    for method in ('DOP853', 'RK45'):
        found = None
        for exp in range(3, 13):
            tol = 10.0 ** -exp
            t0 = time.perf_counter()
            xs = zoh_solve_ivp(m, law, x0, steps, dt, method, tol)
            t1 = time.perf_counter()
            err = float(np.abs(xs[:, :2] - ref[:, :2]).max())
            if err <= TOLERANCE_RAD:
                found = {'rtol_atol': tol, 'error_rad': err, 'wall_s': t1 - t0}
                break
        acc[f'solve_ivp_{method}'] = found
        if found:
            found['times_slower_than_simulate'] = found['wall_s'] / rk4_wall
    out['accuracy_zoh'] = acc

    # The continuous-time loop (no hold): one solve_ivp call, what a user might write first.
    # A different problem (contract §6), reported for scale: its distance from the sampled loop.
    rhs = continuous_rhs(m, law)
    t_eval = np.arange(steps + 1) * dt
    cref = solve_ivp(rhs, (0.0, horizon), x0, method='DOP853', rtol=1e-12, atol=1e-12,
                     t_eval=t_eval).y.T
    cont: dict[str, Any] = {'zoh_effect_rad': float(np.abs(cref[:, :2] - ref[:, :2]).max())}
    for method in ('DOP853', 'RK45'):
        for exp in range(3, 13):
            tol = 10.0 ** -exp
            t0 = time.perf_counter()
            sol = solve_ivp(rhs, (0.0, horizon), x0, method=method, rtol=tol, atol=tol,
                            t_eval=t_eval)
            t1 = time.perf_counter()
            err = float(np.abs(sol.y.T[:, :2] - cref[:, :2]).max())
            if err <= TOLERANCE_RAD:
                cont[method] = {'rtol_atol': tol, 'error_rad': err, 'wall_s': t1 - t0,
                                'rhs_evaluations': int(sol.nfev)}
                break
    out['continuous_solve_ivp'] = cont
    return out


# --- 3, 4. DDS: ping-pong floor, lockstep, realtime --------------------------------------------

class DiagnosticsMonitor:
    """The plant's /diagnostics key-values in this process (1 Hz; nothing on the hot topics)."""

    def __init__(self, domain: int) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from planar_arm_sim.nodes.ros_common import LocalNode
        self.local = LocalNode('planar_arm_bench_monitor', domain)
        self.latest: tuple[float, dict[str, str]] | None = None  # (plant's stamp, values)
        self.local.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag,
                                            10)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name.startswith(PLANT_NODE):
                stamp = stamp_seconds(msg.header.stamp)
                self.latest = (stamp, {kv.key: kv.value for kv in status.values})

    def next(self, timeout: float, after: float = -1.0,
             check: Callable[[], None] | None = None) -> tuple[float, dict[str, str]]:
        """Return the first plant diagnostics stamped later than ``after``."""
        deadline = time.monotonic() + timeout
        while self.latest is None or self.latest[0] <= after:
            if time.monotonic() > deadline:
                raise RuntimeError(f'no plant /diagnostics within {timeout:g} s')
            if check is not None:
                check()
            self.local.spin_once(0.1)
        return self.latest

    def reset(self) -> None:
        self.latest = None

    def close(self) -> None:
        self.local.close()


def _alive(procs: dict[str, subprocess.Popen]) -> Callable[[], None]:
    def check() -> None:
        dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
        if dead:
            raise RuntimeError(f'process exited early: {dead}')
    return check


def _start(cmd: list[str], env: dict[str, str], log_path: Path) -> subprocess.Popen:
    # Own session: SIGINT reaches a child of a backgrounded process too; output to a log file.
    out = open(log_path, 'ab')
    try:
        return subprocess.Popen(cmd, env=env, start_new_session=True, stdout=out,
                                stderr=subprocess.STDOUT)
    finally:
        out.close()


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (Linux /proc), s; NaN elsewhere."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _stop(procs: dict[str, subprocess.Popen]) -> None:
    from planar_arm_sim.tools.demo import stop
    stop(procs)


def ping_pong_round(env: dict[str, str], seconds: float, warmup: float, logs: Path,
                    clock: bool = False) -> dict[str, Any]:
    py = sys.executable
    extra = ['--clock'] if clock else []
    procs = {'pong': _start([py, '-m', 'planar_arm_sim.tools.bench', 'pong', *extra], env,
                            logs / 'pong.log')}
    try:
        ping = subprocess.run([py, '-m', 'planar_arm_sim.tools.bench', 'ping', '--seconds',
                               str(seconds), '--warmup', str(warmup), *extra], env=env,
                              capture_output=True, text=True, timeout=STARTUP_TIMEOUT_S + 60)
    finally:
        _stop(procs)
    if ping.returncode != 0:
        raise RuntimeError(f'ping failed ({ping.returncode}): {ping.stderr[-2000:]}')
    return json.loads(ping.stdout.strip().splitlines()[-1])


def _node_cmd(name: str) -> list[str]:
    from planar_arm_sim.tools.demo import executable
    return executable(name)


def nodes_round(env: dict[str, str], monitor: DiagnosticsMonitor, mode: str, seconds: float,
                warmup: float, logs: Path) -> dict[str, Any]:
    """Plant + controller (the installed executables) on the Fig. 4 preset in ``mode``."""
    params = ['--ros-args', '--params-file', str(preset_path('fig4'))]
    plant_args = params + ['-p', f'mode:={mode}']
    monitor.reset()
    procs: dict[str, subprocess.Popen] = {}
    try:
        procs['plant'] = _start(_node_cmd('plant') + plant_args, env, logs / f'plant_{mode}.log')
        procs['controller'] = _start(_node_cmd('controller') + params, env,
                                     logs / f'controller_{mode}.log')
        check = _alive(procs)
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
        _stop(procs)
    steps = int(last['steps']) - int(first['steps'])
    out = {'wall_s': t1 - t0, 'steps': steps, 'steps_per_s': steps / (t1 - t0),
           # CPU each process spends per step (the cost side of the rate), ms
           **{f'{n}_cpu_ms_per_step': 1e3 * (cpu1[n] - cpu0[n]) / max(steps, 1) for n in procs},
           'overruns': int(last['overruns']) - int(first['overruns']),
           'stale_commands': int(last['stale_commands']) - int(first['stale_commands']),
           # lockstep: steps taken without an answer (only with no controller matched)
           'unanswered_steps': int(last.get('unanswered_steps', 0))
           - int(first.get('unanswered_steps', 0))}
    for key in ('step_time_p50_ms', 'step_time_p99_ms', 'tick_rate_hz', 'tick_jitter_p50_ms',
                'tick_jitter_p99_ms', 'tick_jitter_max_ms', 'command_age_p50_ms',
                'command_age_p99_ms', 'command_lag_p50_steps', 'command_lag_p99_steps',
                'command_lag_max_steps', 'step_samples', 'tick_samples'):
        if key in last:
            out[key] = float(last[key])
    return out


def bench_dds(quick: bool, logs: Path) -> dict[str, Any]:
    from planar_arm_sim.tools.localhost import claim_domain_id, local_ros_env
    domain, lock = claim_domain_id()
    env = local_ros_env(domain)
    rounds, seconds, warmup = (1, 3.0, 1.0) if quick else (3, 6.0, 2.0)
    rt_seconds = 3.0 if quick else 10.0
    monitor = DiagnosticsMonitor(domain)
    out: dict[str, Any] = {'domain_id': domain, 'rounds': []}
    try:
        for r in range(rounds):
            log(f'DDS round {r + 1}/{rounds}: raw ping-pong')
            floor = ping_pong_round(env, seconds, warmup, logs)
            log(f'DDS round {r + 1}/{rounds}: ping-pong with /clock as the nodes')
            with_clock = ping_pong_round(env, seconds, warmup, logs, clock=True)
            log(f'DDS round {r + 1}/{rounds}: plant + controller in lockstep')
            lock_run = nodes_round(env, monitor, 'lockstep', seconds, warmup, logs)
            out['rounds'].append({'ping_pong': floor, 'ping_pong_clock': with_clock,
                                  'lockstep': lock_run,
                                  'floor_over_lockstep': floor['round_trips_per_s']
                                  / lock_run['steps_per_s'],
                                  'clock_floor_over_lockstep': with_clock['round_trips_per_s']
                                  / lock_run['steps_per_s']})
        log('DDS: plant realtime at 1 kHz + controller')
        out['realtime'] = nodes_round(env, monitor, 'realtime', rt_seconds, warmup, logs)
    finally:
        monitor.close()
        lock.close()
    med = lambda xs: float(np.median(xs))  # noqa: E731
    rs = out['rounds']
    out['lockstep'] = {
        'steps_per_s': med([r['lockstep']['steps_per_s'] for r in rs]),
        'step_time_p50_ms': med([r['lockstep'].get('step_time_p50_ms', math.nan) for r in rs]),
        'step_time_p99_ms': med([r['lockstep'].get('step_time_p99_ms', math.nan) for r in rs]),
        'unanswered_steps': sum(r['lockstep']['unanswered_steps'] for r in rs),
        'plant_cpu_ms_per_step': med([r['lockstep']['plant_cpu_ms_per_step'] for r in rs]),
        'controller_cpu_ms_per_step': med([r['lockstep']['controller_cpu_ms_per_step']
                                           for r in rs])}
    out['ping_pong'] = {
        'round_trips_per_s': med([r['ping_pong']['round_trips_per_s'] for r in rs]),
        'p50_ms': med([r['ping_pong']['p50_ms'] for r in rs]),
        'p99_ms': med([r['ping_pong']['p99_ms'] for r in rs]),
        'ping_cpu_ms_per_round_trip': med([r['ping_pong']['ping_cpu_ms_per_round_trip']
                                           for r in rs])}
    out['ping_pong_clock'] = {
        k: med([r['ping_pong_clock'][k] for r in rs])
        for k in ('round_trips_per_s', 'p50_ms', 'p99_ms', 'ping_cpu_ms_per_round_trip')}
    out['floor_over_lockstep'] = med([r['floor_over_lockstep'] for r in rs])
    out['clock_floor_over_lockstep'] = med([r['clock_floor_over_lockstep'] for r in rs])
    return out


def _ros_pingpong(role: str, seconds: float, warmup: float, clock: bool = False) -> int:
    """One side of the raw floor: JointState out, Float64MultiArray back, the nodes' QoS.

    With ``clock`` the ping also publishes /clock before each state and the pong runs on sim
    time (rclpy's TimeSource takes every /clock), as the plant and controller do.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from planar_arm_sim.nodes.ros_common import (
        CLOCK_QOS, CLOCK_TOPIC, COMMAND_QOS, LOOP_READER_QOS, make_executor, NEWEST_STATE_QOS,
        STATE_QOS)
    rclpy.init()
    overrides = [Parameter('use_sim_time', Parameter.Type.BOOL, True)] \
        if clock and role == 'pong' else []
    node = rclpy.create_node(f'planar_arm_bench_{role}', parameter_overrides=overrides)
    executor = make_executor(node.context)  # the executor the nodes spin with
    executor.add_node(node)
    gc.freeze()  # as ros_common.run does for the nodes
    try:
        if role == 'pong':  # the controller's part: one answer per state
            pub = node.create_publisher(Float64MultiArray, PONG_TOPIC, COMMAND_QOS)
            node.create_subscription(JointState, PING_TOPIC, lambda msg: pub.publish(
                Float64MultiArray(data=[msg.position[0], msg.position[1]])), NEWEST_STATE_QOS)
            while node.context.ok():  # as ros_common.run: never EventsExecutor.spin()
                executor.spin_once(timeout_sec=0.1)
            return 0
        # ping, the plant's part: publish a state, wait for the answer, repeat
        pub = node.create_publisher(JointState, PING_TOPIC, STATE_QOS)
        clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS) if clock else None
        times: list[float] = []
        state = {'sent': 0.0, 'counting': False}

        def send() -> None:
            msg = JointState()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.name = ['joint1', 'joint2']
            msg.position, msg.velocity, msg.effort = [0.1, 0.2], [0.0, 0.0], [0.0, 0.0]
            state['sent'] = time.perf_counter()
            if clock_pub is not None:
                clock_pub.publish(Clock(clock=msg.header.stamp))
            pub.publish(msg)

        def on_answer(_msg) -> None:
            if state['counting']:
                times.append(time.perf_counter() - state['sent'])
            send()
        sub = node.create_subscription(Float64MultiArray, PONG_TOPIC, on_answer,
                                       LOOP_READER_QOS)
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while pub.get_subscription_count() == 0 or sub.get_publisher_count() == 0:
            if time.monotonic() > deadline:
                print('ping: no peer', file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=0.05)
        executor.spin_once(timeout_sec=0.3)  # let discovery settle on the peer's side too
        send()
        start = time.monotonic()
        t_count = None
        cpu0 = 0.0
        while True:
            now = time.monotonic()
            if t_count is None and now - start >= warmup:
                state['counting'], t_count = True, time.perf_counter()
                cpu0 = time.process_time()
            if t_count is not None and now - start >= warmup + seconds:
                break
            executor.spin_once(timeout_sec=0.1)
            if time.perf_counter() - state['sent'] > 0.5:  # a state lost before discovery
                send()
        wall = time.perf_counter() - t_count
        cpu = time.process_time() - cpu0
        state['counting'] = False
        arr = np.array(times)
        print(json.dumps({'round_trips': len(arr), 'seconds': wall,
                          'round_trips_per_s': len(arr) / wall,
                          'ping_cpu_ms_per_round_trip': 1e3 * cpu / max(len(arr), 1),
                          'p50_ms': 1e3 * float(np.percentile(arr, 50)),
                          'p99_ms': 1e3 * float(np.percentile(arr, 99))}), flush=True)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()


# --- 5. batch -------------------------------------------------------------------------------

def bench_batch(quick: bool) -> dict[str, Any]:
    from planar_arm_sim.closed_loop.batch import GainBatch, simulate_batch
    from planar_arm_sim.arm.integrate import simulate
    case, law = case_law('fig2')
    m = ArmModel()
    kp0, kv0 = np.array(case.kp).reshape(2, 2), np.array(case.kv).reshape(2, 2)
    durations = {1: 1.0, 100: 1.0, 10000: 0.5} if quick else {1: 2.0, 100: 2.0, 10000: 2.0}
    out: dict[str, Any] = {'law': case.law, 'dt': 1e-3, 'runs': {}}
    for n, duration in durations.items():
        scale = np.linspace(0.5, 2.0, n)[:, None, None]  # n gain sets around the paper's
        gains = GainBatch.build(case.law, kp0 * scale, kv0 * scale, case.q_desired_link, m)
        wall = best_time(lambda: simulate_batch(m, gains, case.q0_link, case.dq0_link, duration),
                         1, 1 if n == 10000 else 2)
        out['runs'][str(n)] = {'duration_s': duration, 'wall_s': wall,
                               'trajectory_s_per_wall_s': n * duration / wall,
                               'ns_per_loop_step': 1e9 * wall / (n * round(duration / 1e-3))}
    duration = durations[1]
    wall = best_time(lambda: simulate(m, law, case.q0_link, case.dq0_link, duration), 1, 3)
    out['scalar_simulate_trajectory_s_per_wall_s'] = duration / wall
    out['profile_n10000'] = profile_batch(0.1 if quick else 0.3)
    return out


def profile_batch(duration: float) -> dict[str, float]:
    """Where a batch step's time goes at N = 10 000 (cProfile, own time per function)."""
    from planar_arm_sim.closed_loop import batch
    case = load_case('fig2')
    kp0, kv0 = np.array(case.kp).reshape(2, 2), np.array(case.kv).reshape(2, 2)
    scale = np.linspace(0.5, 2.0, 10000)[:, None, None]
    gains = batch.GainBatch.build(case.law, kp0 * scale, kv0 * scale, case.q_desired_link)
    prof = cProfile.Profile()
    prof.runcall(batch.simulate_batch, ArmModel(), gains, case.q0_link, case.dq0_link, duration)
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())
    share: dict[str, float] = {}
    for (_file, _line, func), v in stats.items():
        key = {'trig': 'trigonometry (half-angle tan)', 'accel': 'dynamics (accel)',
               'kernel': 'control law kernel', '_run_block': 'RK4 combination and checks'
               }.get(func)
        if key:
            share[key] = share.get(key, 0.0) + v[2] / total
    share['other'] = max(0.0, 1.0 - sum(share.values()))
    return share


# --- 6. equilibria and the CLI's start ---------------------------------------------------------

EQUILIBRIA_CASES = {
    # name: (law, Kp, Kv, plant parameters differing from Table 1)
    'fig5 (108)': ('pd_desired_gravity', [[-10.0, -1.0], [-1.0, -20.0]],
                   [[-2.0, -1.0], [-1.0, -6.0]], {}),
    'Kp = diag(-0.1, -20), 79 rest points': ('pd_desired_gravity', [[-0.1, 0.0], [0.0, -20.0]],
                                             [[-2.0, -1.0], [-1.0, -6.0]], {}),
    '(114a) with Kp = [[-3, 1], [1, -2]]': ('pd_desired_gravity', [[-3.0, 1.0], [1.0, -2.0]],
                                            [[-2.0, 1.0], [1.0, -3.0]], {}),
    'fig8, exact model (theory)': ('augmented_pd', [[-3.0, 1.0], [1.0, -2.0]],
                                   [[-2.0, 1.0], [1.0, -3.0]], {}),
    'fig6, plant m2 = 1.5 kg': ('computed_torque', [[-4.0, 0.0], [0.0, -4.0]],
                                [[-4.0, 0.0], [0.0, -4.0]], {'m2': 1.5}),
}


def _cpu_best(fn: Callable[[], Any], repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def _same(new: list, old: list) -> bool:
    # every rest point the old method found is in the new list, same class, to 1e-10 rad
    for o in old:
        d = [float(np.abs(np.array(o.q_link) - e.q_link).max()) for e in new]
        if not d or min(d) > 1e-10 or new[int(np.argmin(d))].stable is not o.stable:
            return False
    return True


def _import_seconds(code: str, repeat: int) -> dict[str, float]:
    prog = ('import resource, time; t = time.perf_counter(); ' + code + '; '
            'w = time.perf_counter() - t; u = resource.getrusage(resource.RUSAGE_SELF); '
            'print(w, u.ru_utime + u.ru_stime)')
    walls, cpus = [], []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, '-c', prog], capture_output=True, text=True,
                             check=True).stdout.split()
        walls.append(float(out[0]))
        cpus.append(float(out[1]))
    return {'wall_s': min(walls), 'process_cpu_s': min(cpus)}


def bench_equilibria(quick: bool) -> dict[str, Any]:
    """Benchmark controllers.equilibria against the method it replaced.

    controllers.equilibria (cell exclusion + vectorized Newton) against the method it replaced
    (scipy hybr from a grid of starts, kept as find_equilibria_multistart).
    """
    from planar_arm_sim.controllers.equilibria import (
        find_equilibria_multistart, search_equilibria)
    q_d = np.array([math.pi / 2, -math.pi / 4])
    out: dict[str, Any] = {'cases': {}}
    for name, (law_name, kp, kv, plant_values) in EQUILIBRIA_CASES.items():
        plant = ArmModel(**plant_values)
        law = ControlLaw(law_name, kp, kv, q_d)
        eqs, search = search_equilibria(law, plant)
        new_cpu = _cpu_best(lambda: search_equilibria(law, plant), 2 if quick else 5)
        old = find_equilibria_multistart(law, plant)
        old_cpu = _cpu_best(lambda: find_equilibria_multistart(law, plant), 1)
        out['cases'][name] = {
            'law': law_name, 'cells_tested': search.cells_tested, 'count': len(eqs),
            'stable': sum(e.stable for e in eqs),
            'complete': search.complete, 'method': search.method, 'cpu_s': new_cpu,
            'old_count': len(old), 'old_cpu_s': old_cpu, 'old_agrees': _same(eqs, old),
            'speedup': old_cpu / new_cpu if new_cpu > 0 else None}
    out['max_cpu_s'] = max(v['cpu_s'] for v in out['cases'].values())
    repeat = 2 if quick else 3
    out['import_cli'] = _import_seconds('import planar_arm_sim.tools.cli', repeat)
    # what the CLI imported before (scipy.optimize at the top of the validator)
    out['import_cli_with_scipy_optimize'] = _import_seconds(
        'import planar_arm_sim.tools.cli, scipy.optimize', repeat)
    return out


# --- goals, report ----------------------------------------------------------------------------

def goals(r: dict[str, Any]) -> list[dict[str, Any]]:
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
        from planar_arm_sim.tools.bench_loop import goals as loop_goals
        for g in loop_goals(r['loop']):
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


def machine() -> dict[str, Any]:
    cpu = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return {'host': platform.node(), 'cpu': cpu or platform.processor(),
            'cores': os.cpu_count(), 'python': platform.python_version(),
            'numpy': np.__version__, 'platform': platform.platform(),
            'load_average': [round(x, 2) for x in os.getloadavg()]}


def _f(x: Any, digits: int = 3) -> str:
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


def markdown(r: dict[str, Any]) -> str:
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
        lines.append(f'| {g["goal"]} | {_f(g["value"])} | {g["target"]} | {_f(g["met"])} |')
    laws = r.get('laws')
    if laws:
        lines += ['', '## 1. Law cost (µs per evaluation, best of repeated runs)', '',
                  f'Floor: one 2×2 `np.linalg.solve` = {_f(laws["baseline_solve_us"])} µs. '
                  f'`forward_dynamics` (textbook, with the solve) = '
                  f'{_f(laws["forward_dynamics_us"])} µs; `ArmModel.accel` (closed form, '
                  f'floats) = {_f(laws["accel_closed_form_us"])} µs.', '',
                  '| law | `law(q, dq)` (arrays, the nodes) | `law.evaluate` (floats, simulate) '
                  '| textbook matrix form |', '|---|---|---|---|']
        for name, v in laws['laws'].items():
            lines.append(f'| {name} | {_f(v["call_us"])} | {_f(v["evaluate_us"])} | '
                         f'{_f(v["matrix_form_us"])} |')
        pc = laws['paper_claim']
        verdict = {True: 'confirms', False: 'does not confirm'}
        base = laws['laws']['pd_desired_gravity']
        lines += ['', f'The paper\'s claim ({pc["claim"]}): the textbook form '
                      f'{verdict[pc["textbook_form_confirms"]]} it (cheapest to dearest: '
                      f'{", ".join(laws["ranking_matrix_form"])}); the closed form '
                      f'{verdict[pc["closed_form_confirms"]]} it '
                      f'({", ".join(laws["ranking_evaluate"])}, by `evaluate`; by `law(q, dq)`, '
                      f'whose array conversions cost about the same for every law: '
                      f'{", ".join(laws["ranking_call"])}). Cost relative to '
                      'pd_desired_gravity, textbook / closed form: ' + ', '.join(
                          f'{n} {_f(v["matrix_form_us"] / base["matrix_form_us"], 2)} / '
                          f'{_f(v["evaluate_us"] / base["evaluate_us"], 2)}'
                          for n, v in laws['laws'].items() if n != 'pd_desired_gravity')
                  + ' (ratios within ~10 % are noise on this machine).']
    off = r.get('offline')
    if off:
        acc = off['accuracy_zoh']
        lines += ['', '## 2. Offline simulation (Fig. 4 case, dt = 1 ms)', '',
                  f'`planar_arm simulate` work (loop + metrics), {off["duration_s"]:g} s: '
                  f'{_f(off["simulate_wall_s"])} s wall = **{_f(off["sim_s_per_wall_s"])}× '
                  'real time**.', '',
                  f'Accuracy on the sampled loop (command held over each step, contract §6), '
                  f'{acc["horizon_s"]:g} s, against {acc["reference"]}; each solve_ivp at the '
                  f'loosest rtol = atol (10⁻³ … 10⁻¹²) that reaches {TOLERANCE_RAD:g} rad:', '',
                  '| tool | tolerance | max error, rad | wall, s | × simulate |',
                  '|---|---|---|---|---|',
                  '| simulate (RK4, one step per sample) | — | '
                  f'{_f(acc["simulate"]["error_rad"])} '
                  f'| {_f(acc["simulate"]["wall_s"])} | 1 |']
        for method in ('DOP853', 'RK45'):
            v = acc.get(f'solve_ivp_{method}')
            if v:
                lines.append(f'| solve_ivp {method}, per held step | {v["rtol_atol"]:g} | '
                             f'{_f(v["error_rad"])} | {_f(v["wall_s"])} | '
                             f'{_f(v["times_slower_than_simulate"])} |')
            else:
                lines.append(f'| solve_ivp {method} | none reached it | | | |')
        cont = off['continuous_solve_ivp']
        lines += ['', 'For scale, the continuous-time loop (no hold: a different problem, '
                      f'{_f(cont["zoh_effect_rad"])} rad away from the sampled one) in one '
                      'solve_ivp call at the loosest tolerance reaching 1e-6 rad of its own '
                      'reference: ' + '; '.join(
                          f'{m} {_f(v["wall_s"])} s ({v["rhs_evaluations"]} evaluations, '
                          f'tol {v["rtol_atol"]:g})' for m, v in cont.items()
                          if isinstance(v, dict)) + '.']
    dds = r.get('dds')
    if dds:
        ll, pp, ppc = dds['lockstep'], dds['ping_pong'], dds['ping_pong_clock']
        lines += ['', '## 3. Lockstep over DDS (two processes each, rounds interleaved)', '',
                  '| | steps (round trips) / s | p50 step, ms | p99 step, ms |',
                  '|---|---|---|---|',
                  f'| raw rclpy ping-pong (the floor) | {_f(pp["round_trips_per_s"])} | '
                  f'{_f(pp["p50_ms"])} | {_f(pp["p99_ms"])} |',
                  f'| ping-pong + /clock each step (pong on sim time, as the nodes) | '
                  f'{_f(ppc["round_trips_per_s"])} | {_f(ppc["p50_ms"])} | '
                  f'{_f(ppc["p99_ms"])} |',
                  f'| plant + controller, lockstep | {_f(ll["steps_per_s"])} | '
                  f'{_f(ll["step_time_p50_ms"])} | {_f(ll["step_time_p99_ms"])} |', '',
                  f'Floor / lockstep = **{_f(dds["floor_over_lockstep"])}**, floor with '
                  f'/clock / lockstep = {_f(dds["clock_floor_over_lockstep"])} (median of '
                  f'{len(dds["rounds"])} rounds: '
                  + ', '.join(_f(x['floor_over_lockstep']) for x in dds['rounds'])
                  + f'); steps without an answer: {ll["unanswered_steps"]}. Per step the plant '
                  'publishes /clock and /joint_states and the controller receives both, where '
                  'the floor has one message each way. CPU per step: plant '
                  f'{_f(ll["plant_cpu_ms_per_step"])} ms, controller '
                  f'{_f(ll["controller_cpu_ms_per_step"])} ms; the ping side of the floor '
                  f'{_f(pp["ping_cpu_ms_per_round_trip"])} ms per round trip.']
        rt = dds['realtime']
        lines += ['', '## 4. Realtime mode at 1 kHz (plant + controller, the timing the plant '
                      'measures over its last 5000 ticks)', '',
                  '| achieved rate, Hz | jitter p50, ms | jitter p99, ms | jitter max, ms '
                  '| command age p50, ms | command age p99, ms | command lag p50 / p99 / max, '
                  'steps | overruns | stale |',
                  '|---|---|---|---|---|---|---|---|---|',
                  f'| {_f(rt.get("tick_rate_hz"), 5)} | {_f(rt.get("tick_jitter_p50_ms"))} | '
                  f'{_f(rt.get("tick_jitter_p99_ms"))} | {_f(rt.get("tick_jitter_max_ms"))} | '
                  f'{_f(rt.get("command_age_p50_ms"))} | {_f(rt.get("command_age_p99_ms"))} | '
                  + ' / '.join(_f(rt.get(f'command_lag_{q}_steps')) for q in ('p50', 'p99', 'max'))
                  + f' | {rt["overruns"]} | {rt["stale_commands"]} |', '',
                  f'CPU per tick: plant {_f(rt.get("plant_cpu_ms_per_step"))} ms, controller '
                  f'{_f(rt.get("controller_cpu_ms_per_step"))} ms, of the 1 ms period.']
    b = r.get('batch')
    if b:
        lines += ['', f'## 5. Batch ({b["law"]}, dt = 1 ms, N gain sets stepped together)', '',
                  '| N | sim s each | wall, s | trajectory-s / wall-s | ns per loop-step |',
                  '|---|---|---|---|---|']
        for n, v in b['runs'].items():
            lines.append(f'| {n} | {v["duration_s"]:g} | {_f(v["wall_s"])} | '
                         f'{_f(v["trajectory_s_per_wall_s"])} | {_f(v["ns_per_loop_step"])} |')
        lines += ['', f'Scalar `simulate`, one loop: '
                      f'{_f(b["scalar_simulate_trajectory_s_per_wall_s"])} trajectory-s / '
                      'wall-s. Where a step goes at N = 10 000 (cProfile): ' + ', '.join(
                          f'{k} {100 * v:.0f} %' for k, v in b['profile_n10000'].items()) + '.']
    eq = r.get('equilibria')
    if eq:
        lines += ['', '## 6. Equilibria of one gain set (CPU s, best of repeated runs)', '',
                  'The search of controllers/equilibria.py (region proof, cell exclusion, '
                  'vectorized Newton, Kantorovich) against the multi-start it replaced '
                  '(scipy hybr from up to 41 × 41 starts within 6π; kept as the reference).',
                  '', '| case | law | rest points (stable) | proven complete | CPU, s | '
                  'old: rest points | old CPU, s | × faster | old list agrees |',
                  '|---|---|---|---|---|---|---|---|---|']
        for name, v in eq['cases'].items():
            lines.append(f'| {name} | {v["law"]} | {v["count"]} ({v["stable"]}) | '
                         f'{_f(v["complete"])} ({v["method"]}) | {_f(v["cpu_s"])} | '
                         f'{v["old_count"]} | {_f(v["old_cpu_s"])} | {_f(v["speedup"])} | '
                         f'{_f(v["old_agrees"])} |')
        ic, io = eq['import_cli'], eq['import_cli_with_scipy_optimize']
        lines += ['', f'Importing the CLI (`import planar_arm_sim.tools.cli`, fresh interpreter): '
                      f'{_f(ic["wall_s"])} s wall, {_f(ic["process_cpu_s"])} s CPU for the '
                      f'process; with scipy.optimize as it was imported before: '
                      f'{_f(io["wall_s"])} s wall, {_f(io["process_cpu_s"])} s CPU.']
    if r.get('loop'):
        from planar_arm_sim.tools.bench_loop import markdown as loop_markdown
        lines += loop_markdown(r['loop'], _f, r['machine']['cores'])
    if r.get('notes'):
        lines += ['', '## What bounds the missed goals', ''] + [f'- {n}' for n in r['notes']]
    return '\n'.join(lines) + '\n'


def notes(r: dict[str, Any]) -> list[str]:
    """Measured explanations for the goals this run missed."""
    out = []
    missed = {g['goal'] for g in r['goals'] if g['met'] is False}
    dds = r.get('dds')
    if dds and any(g.startswith('lockstep') or g.startswith('raw') for g in missed):
        ll, pp, ppc = dds['lockstep'], dds['ping_pong'], dds['ping_pong_clock']
        out.append(
            f'Lockstep: a step costs the plant {_f(ll["plant_cpu_ms_per_step"])} ms and the '
            f'controller {_f(ll["controller_cpu_ms_per_step"])} ms of CPU, one after the '
            'other (each waits for the other), against '
            f'{_f(pp["ping_cpu_ms_per_round_trip"])} ms per round trip on each side of the raw '
            f'ping-pong ({_f(pp["round_trips_per_s"])}/s). The nodes carry one more message '
            'per step, /clock (the plant publishes it, the controller on sim time takes it): '
            'the ping-pong doing the same falls to '
            f'{_f(ppc["round_trips_per_s"])}/s ({_f(ppc["ping_cpu_ms_per_round_trip"])} ms per '
            f'round trip), {_f(dds["clock_floor_over_lockstep"])}x the lockstep rate. A '
            'py-spy profile of both nodes in lockstep (`py-spy record --native`, taken when '
            'this bench was written) puts the arm’s own work (RK4, the law, the message '
            'fields) at a few % of each process; the rest is Fast DDS publish (the reliable '
            'writer waking its event and receive threads), the wait for the peer, and '
            'the executor (both sides here use the executor of the nodes, '
            'ros_common.make_executor: the EventsExecutor of rclpy driven by spin_once, about '
            'half the CPU per message of '
            'the SingleThreadedExecutor). What would move it: /clock at a lower rate than the '
            'states, or plant and controller composed in one process.')
    if dds and any(g.startswith('realtime') for g in missed):
        rt = dds['realtime']
        cpu = rt['plant_cpu_ms_per_step'] + rt['controller_cpu_ms_per_step']
        out.append(
            f'Realtime: one 1 ms tick costs the plant {_f(rt["plant_cpu_ms_per_step"])} ms '
            f'of CPU and the controller {_f(rt["controller_cpu_ms_per_step"])} ms (its answer '
            f'and the /clock it takes): {_f(cpu)} core-ms per ms on a machine with '
            f'{r["machine"]["cores"]} cores shared with other work (load average '
            f'{r["machine"]["load_average"]} at the start). The plant is late whenever it '
            'waits for a core, which is the jitter tail and the missed ticks. rclpy runs '
            'the timer from its Python executor; an idle or isolated core, a real-time '
            'priority, or the cheaper per-message paths above would move it.')
    if r.get('loop'):
        from planar_arm_sim.tools.bench_loop import notes as loop_notes
        out += loop_notes(r['loop'], _f, missed, r['machine'])
    b = r.get('batch')
    if b and any(g.startswith('batch') for g in missed):
        prof = b['profile_n10000']
        ns = b['runs']['10000']['ns_per_loop_step']
        out.append(
            f'Batch: {_f(ns)} ns per loop-step at N = 10 000, i.e. ~270 numpy passes over '
            'the block (4 trigonometry + 4 dynamics evaluations of RK4, the law, the update); '
            'profile: ' + ', '.join(f'{k} {100 * v:.0f} %' for k, v in prof.items())
            + '. Each pass streams the arrays through memory at ~0.6-1 ns per element, so the '
            'floor of one-ufunc-at-a-time numpy is ~200 ns per loop-step (5 000 '
            'trajectory-s/s); a fused compiled kernel (numba, C) keeping a loop’s ~300 flops '
            'in registers would be the next step, as would --workers on more cores.')
    eq = r.get('equilibria')
    if eq and any(g.startswith('equilibria') or g.startswith('importing') for g in missed):
        name, v = max(eq['cases'].items(), key=lambda kv: kv[1]['cpu_s'])
        out.append(
            f'Equilibria: the slowest case, {name}, tested {v["cells_tested"]} cells in '
            f'{_f(v["cpu_s"])} s of CPU (the search is vectorized numpy: its cost is the '
            'cells near the rest points, where the exclusion bound is weakest); the CLI '
            f'import took {_f(eq["import_cli"]["process_cpu_s"])} s CPU, about half of it '
            'numpy itself. CPU is counted per process, so a loaded machine inflates it less '
            f'than the wall time ({_f(eq["import_cli"]["wall_s"])} s here).')
    return out


def run_bench(args: argparse.Namespace) -> int:
    quick = bool(args.quick)
    logs = Path(args.logs or ('out/bench' if not quick else '/tmp/planar_arm_bench'))
    logs.mkdir(parents=True, exist_ok=True)
    r: dict[str, Any] = {'quick': quick, 'machine': machine(),
                         'date': datetime.datetime.now().astimezone().isoformat(
                             timespec='seconds')}
    all_sections = ['laws', 'offline', 'dds', 'loop', 'batch', 'equilibria']
    sections = args.only.split(',') if args.only else all_sections
    t0 = time.monotonic()
    if 'laws' in sections:
        log('law cost')
        r['laws'] = bench_laws(quick)
    if 'offline' in sections:
        log('offline simulation and solve_ivp')
        r['offline'] = bench_offline(quick)
    if 'dds' in sections:
        r['dds'] = bench_dds(quick, logs)
    if 'loop' in sections:
        from planar_arm_sim.tools.bench_loop import bench_loop
        r['loop'] = bench_loop(quick, logs)
    if 'batch' in sections:
        log('batch')
        r['batch'] = bench_batch(quick)
    if 'equilibria' in sections:
        log('equilibria')
        r['equilibria'] = bench_equilibria(quick)
    r['load_average_end'] = [round(x, 2) for x in os.getloadavg()]
    r['wall_s'] = time.monotonic() - t0
    r['goals'] = goals(r)
    r['notes'] = notes(r)
    write = args.write if args.write is not None else (None if quick else 'BENCHMARKS.md')
    if write:
        Path(write).write_text(markdown(r), encoding='utf-8')
        log(f'wrote {write}')
    if args.json:
        print(json.dumps(r, indent=2, default=float, allow_nan=True))
    else:
        print(markdown(r))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m planar_arm_sim.tools.bench ping|pong``: the ping-pong's processes."""
    p = argparse.ArgumentParser(prog='planar_arm_sim.tools.bench')
    p.add_argument('role', choices=('ping', 'pong'))
    p.add_argument('--seconds', type=float, default=3.0)
    p.add_argument('--warmup', type=float, default=1.0)
    p.add_argument('--clock', action='store_true', help='also /clock, as the nodes')
    a = p.parse_args(argv)
    return _ros_pingpong(a.role, a.seconds, a.warmup, a.clock)


if __name__ == '__main__':
    raise SystemExit(main())
