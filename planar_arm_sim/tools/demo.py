"""``make demo`` / ``planar_arm demo``: the plant and a controller as two processes over DDS.

``--composed`` (``make demo COMPOSED=1``): the two nodes in one process instead (``arm``).

Starts ``plant`` and ``controller`` (the installed executables, as ``ros2 run`` would) on a paper
preset or a params file, on loopback only and a domain of their own; watches ``joint_states``
until the requested sim time has run; prints the final state against q_d and the settle time;
stops both with SIGINT and reports their exit codes. The PyPI-only equivalent of
``ros2 launch planar_arm_sim arm.launch.py``, with the same arguments (launch_support).
"""

from __future__ import annotations

import argparse
import contextlib
from dataclasses import dataclass
import math
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Iterator

import numpy as np

from planar_arm_sim.arm.integrate import step_count
from planar_arm_sim.controllers.numbers import integer, real
from planar_arm_sim.errors import ConfigError, EXIT_BAD_INPUT, EXIT_SIGNAL_BASE
from planar_arm_sim.core.launch_support import (
    DEFAULT_PRESET, LaunchArgumentError, namespace, pair_parameters, params_file_text)
from planar_arm_sim.core.names import (
    COMMANDS_TOPIC, CONTROLLER_NODE, JOINT_STATES_TOPIC, PLANT_NODE, RECORDER_NODE, resolve,
    stamp_seconds)
from planar_arm_sim.core.params import urdf_arm_from
from planar_arm_sim.core.paths import output_path
from planar_arm_sim.tools.localhost import claim_domain_id, local_ros_env
from planar_arm_sim.tools.processes import start, stop
from planar_arm_sim.arm.metrics import frame_metrics, metrics_from_joint_states, settle_verdict
from planar_arm_sim.arm.model import JOINT_NAMES
from planar_arm_sim.core.presets import load_case, NAMES

STARTUP_TIMEOUT_S = 60.0
MONITOR_NODE = 'planar_arm_demo_monitor'
_NODE_OF = {'plant': PLANT_NODE, 'controller': CONTROLLER_NODE}  # executable -> node name

HELP = 'plant + controller nodes in closed loop over DDS'


def add_arguments(p: argparse.ArgumentParser) -> None:
    # The arguments of launch/arm.launch.py (preset, params_file, mode, namespace, record).
    p.add_argument('--preset', choices=NAMES, default=DEFAULT_PRESET,
                   help='a paper case config/paper/PRESET.yaml or an example URDF arm '
                   'config/urdf/PRESET.yaml (default %(default)s)')
    p.add_argument('--params-file', help='a params file for both nodes; replaces --preset')
    p.add_argument('--mode', choices=('lockstep', 'realtime'),
                   help="plant mode (default: the params file's; lockstep in every preset)")
    p.add_argument('--namespace', default='', help='namespace of the pair (default: the root)')
    p.add_argument('--record', help='also record the run to this rosbag2 directory')
    p.add_argument('--duration', type=real, default=10.0, help='sim seconds (default 10)')
    p.add_argument('--domain-id', type=integer, help='ROS_DOMAIN_ID (default: a free one)')
    p.add_argument('--composed', action='store_true',
                   help='run both nodes (and the recorder) in one process, one executor: the '
                   '`arm` executable')
    p.add_argument('--no-clock', action='store_true',
                   help='the plant does not publish /clock (publish_clock:=false) and the '
                   'controller runs on wall time: for a second pair in a shared domain')


class Monitor:
    """Collects /joint_states and the last command in the demo's own process."""

    def __init__(self, domain: int, ns: str = '', joints: tuple[str, ...] = JOINT_NAMES) -> None:
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from planar_arm_sim.ros.local_node import LocalNode
        from planar_arm_sim.ros.qos import RECORD_QOS
        self.local = LocalNode(MONITOR_NODE, domain, ns)
        self.node = self.local.node
        self.joints = list(joints)
        self.samples: list[tuple[float, list, list, list]] = []
        self.last_command = None
        self.state_topic = resolve(ns, JOINT_STATES_TOPIC)
        # the plant waits for this reader (wait_for_readers) before its first state
        self.state_sub = self.node.create_subscription(JointState, self.state_topic,
                                                       self._on_state, RECORD_QOS)
        self.node.create_subscription(Float64MultiArray, resolve(ns, COMMANDS_TOPIC),
                                      self._on_command, RECORD_QOS)

    def _on_state(self, msg) -> None:
        idx = [list(msg.name).index(j) for j in self.joints]
        t = stamp_seconds(msg.header.stamp)
        self.samples.append((t, [msg.position[i] for i in idx], [msg.velocity[i] for i in idx],
                             [msg.effort[i] for i in idx]))

    def _on_command(self, msg) -> None:
        self.last_command = list(msg.data)

    def sim_time(self) -> float:
        return self.samples[-1][0] if self.samples else -1.0

    def spin_once(self) -> None:
        self.local.spin_once()

    def spin_for(self, seconds: float) -> None:
        until = time.monotonic() + seconds
        while time.monotonic() < until:
            self.spin_once()

    def close(self) -> None:
        self.local.close()


@dataclass(frozen=True)
class Pair:
    """The pair a demo starts: each node's parameters and what the report needs of them."""

    ns: str
    params: dict[str, dict]  # node name -> its parameters
    source: str  # 'preset NAME' or the params file
    law: str
    q_desired: np.ndarray  # joint angles, rad
    dt: float
    mode: str
    enforce: bool
    joints: tuple[str, ...] = JOINT_NAMES  # the plant's joints, as on the wire
    urdf: str = ''  # the arm's name when it is a URDF arm ('' : the paper's)

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> 'Pair':
        """From the demo's options (launch_support's rules); raises LaunchArgumentError."""
        ns = namespace(args.namespace or '')
        params = pair_parameters(args.preset, args.params_file or '', args.mode or '', ns)
        plant_p, ctrl_p = params[PLANT_NODE], params[CONTROLLER_NODE]
        # the controller's defaults, for what a params file leaves out
        paper = load_case(DEFAULT_PRESET)
        try:
            arm = urdf_arm_from(plant_p)
        except ConfigError as err:
            raise LaunchArgumentError(f"the plant's {err}") from None
        joints = JOINT_NAMES if arm is None else arm.joint_names
        q_d = ctrl_p.get('q_desired', paper.q_desired_joint if arm is None else [0.0] * arm.n)
        return cls(ns, params, args.params_file or f'preset {args.preset}',
                   ctrl_p.get('control_law', paper.law), np.array(q_d, dtype=float),
                   float(plant_p.get('dt', paper.dt)), plant_p.get('mode', 'lockstep'),
                   bool(ctrl_p.get('enforce_conditions', True)), tuple(joints),
                   '' if arm is None else arm.name)


def ros_arguments(pair: Pair, folder: str, no_clock: bool,
                  recorder: bool = False) -> dict[str, list[str]]:
    """Each node's ROS arguments: its namespace and a params file written into ``folder``.

    The plant waits for this demo's monitor (and in realtime for the controller) before its
    first state, and with ``recorder`` for the recorder process (``recorders``), so what they
    see starts at t = 0 whatever the order the processes come up in.
    """
    ros_args = {}
    for node, values in pair.params.items():
        # keyed by the node's fully qualified name, as launch_ros writes its parameter files
        path = Path(folder) / f'{node}.yaml'
        path.write_text(params_file_text(node, pair.ns, values), encoding='utf-8')
        ros_args[node] = (['--ros-args'] + (['-r', f'__ns:={pair.ns}'] if pair.ns else [])
                          + ['--params-file', str(path)])
    waits = [MONITOR_NODE] + ([CONTROLLER_NODE] if pair.mode == 'realtime' else [])
    ros_args[PLANT_NODE] += ['-p', f'wait_for_readers:={",".join(waits)}']
    if recorder:  # the recorder process: root namespace, the pair's topics by --namespace
        ros_args[PLANT_NODE] += ['-p', f'recorders:=/{RECORDER_NODE}']
    if no_clock:  # another plant publishes /clock
        ros_args[PLANT_NODE] += ['-p', 'publish_clock:=false']
    return ros_args


@contextlib.contextmanager
def stop_signals(stopped: list[int]) -> Iterator[None]:
    """Append SIGINT / SIGTERM to ``stopped`` while inside (the watching ends; the pair stops)."""
    previous = {sig: signal.signal(sig, lambda signum, _frame: stopped.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def start_pair(args: argparse.Namespace, pair: Pair, ros_args: dict[str, list[str]],
               env: dict[str, str], procs: dict[str, subprocess.Popen]) -> None:
    """Start the processes into ``procs``; the plant waits for its readers (ros_arguments)."""
    if getattr(args, 'composed', False):
        # one process: both nodes (and the recorder) in one executor; the ROS arguments are
        # both nodes' (params files keyed by node name)
        merged = ros_args[PLANT_NODE] + ros_args[CONTROLLER_NODE][1:]
        procs['arm'] = start('arm', ([] if args.record is None else ['--record', args.record])
                             + merged, env)
        return
    if args.record is not None:
        procs['recorder'] = start('recorder', ['-o', args.record, '--namespace', pair.ns or '/'],
                                  env)
    for name in ('plant', 'controller'):
        procs[name] = start(name, ros_args[_NODE_OF[name]], env)


def watch(duration: float, monitor: Monitor, procs: dict[str, subprocess.Popen],
          stopped: list[int]) -> tuple[int, float | None]:
    """Spin the monitor until ``duration`` s of sim time: (exit code, wall time of 1st state)."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    first_wall = None
    while monitor.sim_time() < duration - 1e-9 and not stopped:
        monitor.spin_once()
        dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
        if dead:
            print(f'demo: process exited early: {dead}', file=sys.stderr)
            return 1, first_wall
        if monitor.samples and first_wall is None:
            first_wall = time.monotonic()
        if first_wall is None and time.monotonic() > deadline:
            print('demo: no /joint_states within '
                  f'{STARTUP_TIMEOUT_S:g} s', file=sys.stderr)
            return 1, first_wall
    return 0, first_wall


def report(pair: Pair, monitor: Monitor, wall: float, codes: dict[str, int | None],
           duration: float) -> None:
    """Print the run's rate, its final state against q_d, the settle time and the exit codes.

    The run is ``duration`` s of sim time: states the monitor took after it (before the stop
    reached the plant) are not part of it; the command of its last state is then the effort
    the next state carries (what was applied over that step).
    """
    samples, last_command = run_samples(monitor.samples, duration, monitor.last_command)
    t, pos, vel, eff = (np.array(x) for x in zip(*samples))
    if pair.urdf:
        tail = eff[-1:] if last_command is None else np.asarray(last_command)[None, :]
        m = frame_metrics(t, pos, vel, np.vstack([eff[1:], tail]), pair.q_desired, 'joint')
    else:
        m = metrics_from_joint_states(t, pos, vel, eff, pair.q_desired, last_command)
    r = lambda v: np.round(v, 4).tolist()  # noqa: E731
    # the rate over what this monitor saw: from its first state (t = 0 unless it matched late)
    steps = int(round((t[-1] - t[0]) / pair.dt))
    missed = steps + 1 - len(t)
    print(f'demo: {steps} {pair.mode} steps in {wall:.2f} s wall = '
          f'{steps / max(wall, 1e-9):.0f} steps/s ({(t[-1] - t[0]) / max(wall, 1e-9):.2f}x '
          'real time)'
          + (f'; the monitor matched late, at t = {t[0]:.3f} s' if t[0] > 0 else '')
          + (f'; the monitor missed {missed} states' if missed else ''))
    if pair.urdf:
        print(f'  final t = {t[-1]:.3f} s: {pair.urdf} joints {", ".join(pair.joints)}: q = '
              f'{r(m["q_final_joint_deg"])} deg (joint), q_d = {r(m["q_desired_joint_deg"])} '
              f'deg, error = {r(m["final_error_joint_deg"])} deg')
        print(f'  u = {r(m["u_final"])} N m')
    else:
        print(f'  final t = {t[-1]:.3f} s: q = {r(m["q_final_link_deg"])} deg (link), q_d = '
              f'{r(m["q_desired_link_deg"])} deg, error = {r(m["final_error_link_deg"])} deg')
        print(f'  joint angles {r(m["q_final_joint_deg"])} deg; u = {r(m["u_final"])} N m')
    print(f'  {verdict(m, pair.enforce)}')
    print(f'  exit codes: {codes}')


def run_samples(samples: list, duration: float, last_command: list | None
                ) -> tuple[list, list | None]:
    """Return the samples up to ``duration`` s of sim time, and the command of the last one.

    A state after it carries, as its effort, the command applied over the step from the last
    kept state; without one the command is ``last_command`` (the newest the monitor saw).
    """
    kept = [s for s in samples if s[0] <= duration + 1e-9]
    if not kept:  # the monitor matched after the run's end: report what it saw
        return samples, last_command
    later = samples[len(kept):]
    return kept, (list(later[0][3]) if later else last_command)


def verdict(m: dict[str, Any], enforce: bool = True) -> str:
    """Return the demo's verdict on a run's metrics: settled in the band, or not when it ended."""
    line = settle_verdict(m)
    if m['settle_time_s'] is None and not enforce:
        line += ' (enforce_conditions is false: the gains may break the conditions, as fig5 does'
        line += ' on purpose)'
    return line


def check_run(args: argparse.Namespace, pair: Pair) -> None:
    """Refuse (ValueError, one line) a --duration or --record the run cannot have, up front."""
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise LaunchArgumentError(f'--duration must be a finite number of seconds > 0; got '
                                  f'{args.duration}')
    # the monitor keeps every state: the offline runs' cap on steps holds here too
    step_count(args.duration, pair.dt, '--duration', "the plant's dt")
    if args.record is not None:
        output_path(args.record, '--record', directory=True, new=True)


def main(args: argparse.Namespace) -> int:
    try:
        pair = Pair.from_args(args)
        check_run(args, pair)
    except ValueError as err:  # LaunchArgumentError, StepLimitError, OutputPathError
        print(f'demo: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    stopped: list[int] = []
    # Ctrl-C / SIGTERM end the watching; the children are then stopped as at the end of a run
    with stop_signals(stopped):
        code = _demo(args, pair, stopped)
    return EXIT_SIGNAL_BASE + stopped[0] if stopped else code


def _demo(args: argparse.Namespace, pair: Pair, stopped: list[int]) -> int:
    lock = None
    if args.domain_id is None:
        domain, lock = claim_domain_id()
    else:
        domain = args.domain_id
    env = local_ros_env(domain)
    print(f'demo: {pair.source} ({pair.law}), {args.duration:g} s of sim time, {pair.mode}'
          + (f', namespace {pair.ns}' if pair.ns else '')
          + f', ROS_DOMAIN_ID={domain}, discovery LOCALHOST', flush=True)
    monitor = Monitor(domain, pair.ns, pair.joints)
    files = tempfile.TemporaryDirectory(prefix='planar_arm_demo_')
    ros_args = ros_arguments(pair, files.name, args.no_clock,
                             args.record is not None and not getattr(args, 'composed', False))
    procs: dict[str, subprocess.Popen] = {}
    wall0 = time.monotonic()
    code = 0
    try:
        try:
            if not stopped:
                start_pair(args, pair, ros_args, env, procs)
                code, first_wall = watch(args.duration, monitor, procs, stopped)
                wall = time.monotonic() - (first_wall or wall0)
        finally:
            codes = stop(procs)
    finally:
        if stopped:
            print(f'demo: stopped by {signal.Signals(stopped[0]).name} at t = '
                  f'{monitor.sim_time():.3f} s of sim time', flush=True)
        for _ in range(10):  # drain what is still queued
            monitor.spin_once()
        monitor.close()
        if lock is not None:
            lock.close()
        files.cleanup()
    if not monitor.samples:
        return code or 1
    report(pair, monitor, wall, codes, args.duration)
    return code or (1 if any(c != 0 for c in codes.values()) else 0)
