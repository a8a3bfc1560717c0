"""The floor of the DDS figures: a raw rclpy ping-pong with the nodes' messages, QoS, executor.

A state (JointState) out, its answer (Float64MultiArray) back, as fast as it goes, and nothing
else: two messages per round trip, what a lockstep step needs at least (no /clock, no
end-effector point), and no work. Two shapes:

- two processes (``ping`` and ``pong``), the floor of ``plant`` + ``controller``;
- one process (``floor1``): two nodes on one executor, the floor of the composed ``arm``.

Each reports the topics its nodes publish on (rclpy's own /rosout and /parameter_events aside,
which carry nothing per round trip) and the messages it published per round trip, so the
floor is seen to be the two-message one. ``python -m planar_arm_sim.tools.bench.pingpong
ping|pong|floor1`` runs one of them; the functions ``two_process_round`` and
``one_process_round`` run a measurement and return its figures.
"""

from __future__ import annotations

import argparse
import gc
import json
from pathlib import Path
import subprocess
import sys
import time
from typing import Any, Callable, Sequence

import numpy as np

from planar_arm_sim.controllers.numbers import real
from planar_arm_sim.tools.bench.common import STARTUP_TIMEOUT_S
from planar_arm_sim.tools.bench.processes import start
from planar_arm_sim.tools.processes import stop

PING_TOPIC = '/planar_arm_bench/state'
PONG_TOPIC = '/planar_arm_bench/command'
PROGRAM = 'planar_arm_sim.tools.bench.pingpong'


# --- the programs (run in the child processes) ------------------------------------------------

# rclpy's own publishers of every node: they publish on events, never per round trip
RCLPY_TOPICS = ('/rosout', '/parameter_events')


def published_topics(*nodes) -> list[str]:
    """Return the topics ``nodes`` publish on, rclpy's own (RCLPY_TOPICS) aside."""
    return sorted({p.topic_name for n in nodes for p in n.publishers} - set(RCLPY_TOPICS))


def state_sender(node) -> tuple[Callable[[], float], Any, list[int]]:
    """Make the ping's half: a publisher of states and ``send()``, which publishes one.

    ``send()`` returns the ``perf_counter`` time it sent at. Returns (send, the state
    publisher, [states sent so far]).
    """
    from sensor_msgs.msg import JointState
    from planar_arm_sim.ros.qos import STATE_QOS
    pub = node.create_publisher(JointState, PING_TOPIC, STATE_QOS)
    sent_count = [0]

    def send() -> float:
        msg = JointState()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.name = ['joint1', 'joint2']
        msg.position, msg.velocity, msg.effort = [0.1, 0.2], [0.0, 0.0], [0.0, 0.0]
        sent = time.perf_counter()
        pub.publish(msg)
        sent_count[0] += 1
        return sent
    return send, pub, sent_count


def answer_states(node) -> list[int]:
    """Make the pong's half, the controller's part: one answer per state; [answers so far]."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from planar_arm_sim.ros.qos import COMMAND_QOS, NEWEST_STATE_QOS
    pub = node.create_publisher(Float64MultiArray, PONG_TOPIC, COMMAND_QOS)
    answered = [0]

    def answer(msg) -> None:
        pub.publish(Float64MultiArray(data=[msg.position[0], msg.position[1]]))
        answered[0] += 1
    node.create_subscription(JointState, PING_TOPIC, answer, NEWEST_STATE_QOS)
    return answered


def on_answers(node, callback: Callable[[Any], None]):
    """Subscribe the ping to the answers, with the reader QoS of the plant."""
    from std_msgs.msg import Float64MultiArray
    from planar_arm_sim.ros.qos import LOOP_READER_QOS
    return node.create_subscription(Float64MultiArray, PONG_TOPIC, callback, LOOP_READER_QOS)


def _matched(executor, pub, sub) -> bool:
    """Spin until the state publisher has a reader and the answer reader a writer (or give up)."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while pub.get_subscription_count() == 0 or sub.get_publisher_count() == 0:
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def _ros_pingpong(role: str, seconds: float, warmup: float) -> int:
    """One side of the two-process floor: ``ping`` (the plant's part) or ``pong``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from planar_arm_sim.ros.executors import make_executor
    rclpy.init()
    node = rclpy.create_node(f'planar_arm_bench_{role}')
    executor = make_executor(node.context)  # the executor the nodes spin with
    executor.add_node(node)
    gc.freeze()  # as run.run_nodes does for the nodes
    try:
        if role == 'pong':
            answer_states(node)
            while node.context.ok():  # as run.run_nodes: never EventsExecutor.spin()
                executor.spin_once(timeout_sec=0.1)
            return 0
        # ping, the plant's part: publish a state, wait for the answer, repeat
        send, pub, sent_count = state_sender(node)
        times: list[float] = []
        state = {'sent': 0.0, 'counting': False, 'answered': False}

        def on_answer(_msg) -> None:
            if state['counting']:
                times.append(time.perf_counter() - state['sent'])
            state['answered'] = True
            state['sent'] = send()
        sub = on_answers(node, on_answer)
        if not _matched(executor, pub, sub):
            print('ping: no peer', file=sys.stderr)
            return 1
        executor.spin_once(timeout_sec=0.3)  # let discovery settle on the peer's side too
        state['sent'] = send()
        start_t = time.monotonic()
        t_count = None
        cpu0 = 0.0
        sent0 = 0
        while True:
            now = time.monotonic()
            if t_count is None and now - start_t >= warmup:
                state['counting'], t_count = True, time.perf_counter()
                cpu0, sent0 = time.process_time(), sent_count[0]
            if t_count is not None and now - start_t >= warmup + seconds:
                break
            executor.spin_once(timeout_sec=0.1)
            # a first state lost before discovery settled: send it again, until an answer
            # came (from then on the reliable writer delivers: one state per round trip)
            if not state['answered'] and time.perf_counter() - state['sent'] > 0.5:
                state['sent'] = send()
        wall = time.perf_counter() - t_count
        cpu = time.process_time() - cpu0
        state['counting'] = False
        arr = np.array(times)
        print(json.dumps({'round_trips': len(arr), 'seconds': wall,
                          'round_trips_per_s': len(arr) / wall,
                          # the ping's states per round trip (the pong answers each once)
                          'states_per_round_trip': (sent_count[0] - sent0) / max(len(arr), 1),
                          'ping_topics': published_topics(node),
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


def one_process_floor(seconds: float, warmup: float) -> int:
    """Two nodes, one executor, one process: a state out, its answer back, as fast as it goes."""
    import rclpy
    from planar_arm_sim.ros.executors import make_executor
    rclpy.init()
    ping = rclpy.create_node('planar_arm_bench_ping')
    pong = rclpy.create_node('planar_arm_bench_pong')
    executor = make_executor(ping.context)
    executor.add_node(ping)
    executor.add_node(pong)
    answered = answer_states(pong)
    send, pub, sent_count = state_sender(ping)
    count = [0]

    def on_answer(_msg) -> None:
        count[0] += 1
        send()
    sub = on_answers(ping, on_answer)
    if not _matched(executor, pub, sub):
        print('floor1: the two nodes never matched', file=sys.stderr)
        return 1
    gc.freeze()
    send()
    start_t = time.monotonic()
    while time.monotonic() - start_t < warmup:
        executor.spin_once(timeout_sec=0.1)
    n0, t0, c0 = count[0], time.perf_counter(), time.process_time()
    published0 = sent_count[0] + answered[0]
    while time.perf_counter() - t0 < seconds:
        executor.spin_once(timeout_sec=0.1)
    wall, cpu, n = time.perf_counter() - t0, time.process_time() - c0, count[0] - n0
    published = sent_count[0] + answered[0] - published0
    print(json.dumps({'round_trips': n, 'seconds': wall, 'round_trips_per_s': n / wall,
                      'messages_per_round_trip': published / max(n, 1),
                      'topics': published_topics(ping, pong),
                      'cpu_ms_per_round_trip': 1e3 * cpu / max(n, 1)}), flush=True)
    for node in (pong, ping):
        node.destroy_node()
    rclpy.try_shutdown()
    return 0


# --- the measurements (run in the bench's process) --------------------------------------------

def _last_json(proc: subprocess.CompletedProcess, what: str) -> dict[str, Any]:
    if proc.returncode != 0:
        raise RuntimeError(f'{what} failed ({proc.returncode}): {proc.stderr[-2000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def two_process_round(env: dict[str, str], seconds: float, warmup: float,
                      logs: Path) -> dict[str, Any]:
    """Run pong in the background and ping for ``seconds`` after ``warmup``: ping's figures."""
    py = sys.executable
    procs = {'pong': start([py, '-m', PROGRAM, 'pong'], env, logs / 'pong.log')}
    try:
        ping = subprocess.run([py, '-m', PROGRAM, 'ping', '--seconds', str(seconds),
                               '--warmup', str(warmup)], env=env,
                              capture_output=True, text=True, timeout=STARTUP_TIMEOUT_S + 60)
    finally:
        stop(procs)
    return _last_json(ping, 'ping')


def one_process_round(env: dict[str, str], seconds: float, warmup: float) -> dict[str, Any]:
    proc = subprocess.run([sys.executable, '-m', PROGRAM, 'floor1', '--seconds', str(seconds),
                           '--warmup', str(warmup)], env=env, capture_output=True, text=True,
                          timeout=STARTUP_TIMEOUT_S + 60)
    return _last_json(proc, 'one-process ping-pong')


def process_main(argv: Sequence[str] | None = None) -> int:
    """``python -m planar_arm_sim.tools.bench.pingpong ping|pong|floor1``."""
    p = argparse.ArgumentParser(prog=PROGRAM)
    p.add_argument('role', choices=('ping', 'pong', 'floor1'))
    p.add_argument('--seconds', type=real, default=3.0)
    p.add_argument('--warmup', type=real, default=1.0)
    a = p.parse_args(argv)
    if a.role == 'floor1':
        return one_process_floor(a.seconds, a.warmup)
    return _ros_pingpong(a.role, a.seconds, a.warmup)


if __name__ == '__main__':
    raise SystemExit(process_main())
