"""The one run/stop/flush loop of every executable: plant, controller, arm, recorder.

``run_nodes`` starts rclpy without its signal handlers, makes the nodes, spins them on one
executor until SIGINT/SIGTERM and then stops them in this order: every node halts its loop,
logs its one-line summary and waits (bounded) until the readers of its ``flushed_on_exit()``
writers took every sample; a node that ``drains_on_stop`` (the recorder) then spins the
executor alone until what DDS still holds is written; finally each node is closed and
destroyed and rclpy shuts down, each teardown call bounded (``TeardownGuard``). What it asks of
a node is ``ProcessNode``.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import os
from pathlib import Path
import re
import signal
import sys
import threading
import time
from typing import Callable, Iterator, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException
import rclpy.logging
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from planar_arm_sim.arm.model import ModelError
from planar_arm_sim.errors import EXIT_OK, EXIT_REFUSED, StartupError
from planar_arm_sim.ros.executors import make_executor
from planar_arm_sim.ros.ros_params import warn_unused_overrides
from planar_arm_sim.ros.rclpy_internals import RCLError

# At exit, how long a node waits at most for its readers to take what it published (a guard:
# a reader that was killed stays matched until its lease runs out, 20 s).
FLUSH_GUARD_S = 3.0
FLUSH_POLL_S = 0.01
# A draining node (the recorder) after the stop: spins until the topics are quiet this long.
DRAIN_IDLE_S = 0.25
DRAIN_MAX_S = 3.0
# A guard: the executor has no callback running when it is shut down.
EXECUTOR_SHUTDOWN_S = 1.0
# A guard on each of rclpy's teardown calls (remove/shutdown the executor, destroy a node, shut
# rclpy down), which take milliseconds: one that never returns (a deadlock below rclpy, seen
# rarely) ends the process with its exit code after one line, instead of hanging it.
TEARDOWN_GUARD_S = 10.0
TEARDOWN_LINE = re.compile(r'^\w+: exit: .+ did not return within [\d.]+ s; leaving with exit '
                           r'code \d+$')  # the one line it prints then


class ProcessNode(Node):
    """What ``run_nodes`` asks of every node it runs; each method has a do-nothing default.

    The loop calls, in this order: ``started()`` once every node is in the executor;
    after the stop signal ``halt_loop()``, ``summary()`` (logged unless empty),
    ``flushed_on_exit()`` (flushed); for a node with ``drains_on_stop``, ``drained()`` while
    it spins alone; at the end, however the run ended, ``close()`` and ``destroy_node()``.
    """

    drains_on_stop = False

    def started(self) -> None:
        """Say the node is running (every node of the process is in the executor)."""

    def halt_loop(self) -> None:
        """Stop stepping for good: whatever is still queued for the node does nothing."""

    def summary(self) -> str:
        """Return the one line logged at exit ('' logs nothing)."""
        return ''

    def flushed_on_exit(self) -> Sequence[Publisher]:
        """Return the writers whose readers take every sample before the node leaves."""
        return ()

    def drained(self) -> int:
        """Return how many messages the node has taken so far (a draining node's progress)."""
        return 0

    def close(self) -> None:
        """Release what the node holds besides rclpy's (the recorder: close its bag)."""


def quiet_on_shutdown(callback: Callable) -> Callable:
    """Make a node callback end silently if its context was shut down under it.

    ``run_nodes()`` never does that (a signal stops the spin loop before anything is torn
    down); this only guards a node spun by someone else's executor whose context is shut down
    mid-callback. Any error while the context is up still propagates.
    """
    @functools.wraps(callback)
    def wrapper(self, *args, **kwargs):
        try:
            return callback(self, *args, **kwargs)
        except Exception:
            if self.context.ok():
                raise
            return None
    return wrapper


def flush_writers(node: Node, publishers: Sequence, guard_s: float = FLUSH_GUARD_S) -> list[str]:
    """Before a node leaves: every reader of ``publishers`` gets all that was published.

    A writer that is destroyed takes its unacknowledged samples with it, and a reader that fell
    behind (a recorder on a loaded core) may still be taking the last ones from the repair
    buffer when the node is told to stop; so first every reader the graph lists is matched,
    then every reliable reader acknowledges the whole history (rmw's wait_for_all_acked). No
    spinning: no callback runs, the loop does not step on. Return the topics whose readers had
    not done so within ``guard_s`` (then the node leaves anyway).
    """
    deadline = time.monotonic() + guard_s
    late = []
    for pub in publishers:
        topic = pub.topic_name
        while (pub.get_subscription_count() < len(node.get_subscriptions_info_by_topic(topic))
               and time.monotonic() < deadline):
            time.sleep(FLUSH_POLL_S)
        left = deadline - time.monotonic()
        if left <= 0 or not pub.wait_for_all_acked(Duration(seconds=left)):
            late.append(topic)
    return late


class TeardownGuard:
    """Bound the teardown calls below rclpy: ``with guard.during('what'):`` each one.

    Everything the process owes has been done before (summaries logged, writers flushed, a bag
    closed): a call that does not return within ``guard_s`` prints one line naming it and ends
    the process with ``code`` (``os._exit``: the hung thread cannot be unwound).
    """

    def __init__(self, program: str, code: int, guard_s: float = TEARDOWN_GUARD_S) -> None:
        self.program, self.code, self.guard_s = program, code, guard_s

    @contextlib.contextmanager
    def during(self, what: str) -> Iterator[None]:
        timer = threading.Timer(self.guard_s, self._expire, (what,))
        timer.daemon = True
        timer.start()
        try:
            yield
        finally:
            timer.cancel()

    def _expire(self, what: str) -> None:
        sys.stdout.flush()
        print(f'{self.program}: exit: {what} did not return within {self.guard_s:g} s; '
              f'leaving with exit code {self.code}', file=sys.stderr, flush=True)
        os._exit(self.code)


class StopSignals:
    """SIGINT/SIGTERM handlers that only set a flag (and count: a second one ends a drain).

    The spin loop sees it, stops, and then the nodes are torn down and the context shut down,
    in that order, so no callback ever runs on a dead context.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self.count = 0
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, _frame) -> None:
        self.received = signum
        self.count += 1

    def __bool__(self) -> bool:
        return self.received is not None


def _init(args: Sequence[str] | None) -> None:
    """Call rclpy.init without rclpy's signal handlers (``run_nodes`` has its own).

    rcl's own "Failed to parse global arguments" log line is silenced: the RCLError raised with
    the reason is printed as one line instead.
    """
    rclpy.logging.set_logger_level('rcl', rclpy.logging.LoggingSeverity.FATAL)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    finally:
        rclpy.logging.set_logger_level('rcl', rclpy.logging.LoggingSeverity.UNSET)


def non_ros_args(argv: Sequence[str]) -> list[str] | None:
    """``argv[1:]`` without its ROS arguments; None (said in one line) if rcl cannot parse them."""
    try:
        return remove_ros_args(args=list(argv))[1:]
    except RCLError as err:
        print(f'[FATAL] cannot start: {_rcl_reason(err)}', file=sys.stderr, flush=True)
        return None


def _rcl_reason(err: Exception) -> str:
    """Return rcl's message without its source locations ("Couldn't parse params file: ...")."""
    text = ' '.join(str(err).split())
    text = text.replace('failed to initialize rcl: ', '')
    return re.sub(r',? at /\S+:\d+', '', text).replace('Error: error not set', '').strip(' .')


def run(node_factory: Callable[[], ProcessNode], args: Sequence[str] | None = None) -> int:
    """Run one node: rclpy.init, spin until SIGINT/SIGTERM, exit 0 quietly; StartupError -> 1."""
    return run_nodes([node_factory], args)


def drain(executor: Executor, node: ProcessNode, stop: StopSignals) -> None:
    """Spin ``executor`` until ``node`` took nothing for DRAIN_IDLE_S (DRAIN_MAX_S at most).

    DDS may still hold messages published before the stop; a second signal ends the drain.
    """
    deadline = time.monotonic() + DRAIN_MAX_S
    last, quiet_since = node.drained(), time.monotonic()
    while stop.count < 2 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if node.drained() != last:
            last, quiet_since = node.drained(), time.monotonic()
        elif time.monotonic() - quiet_since >= DRAIN_IDLE_S:
            break


def run_nodes(factories: Sequence[Callable[[], ProcessNode]],
              args: Sequence[str] | None = None,
              extra: Callable[[list[ProcessNode]], Sequence[ProcessNode]] | None = None,
              stop: StopSignals | None = None) -> int:
    """Run nodes in one process and one executor; exit 0 on SIGINT/SIGTERM, 1 if one can't start.

    rclpy's own signal handlers are off: they shut the context down while a callback may be
    publishing ("context is invalid", [FATAL] in the executor); ``stop`` (made here unless
    given) only sets a flag. A params file or argument rcl cannot parse, a StartupError, a
    model or parameter error at start: one line and exit 1. ``extra(nodes)``, if given, makes
    more nodes once these exist (the composed recorder, given the pairs' writers), spun by the
    same executor. The stop order is the module's docstring.
    """
    stop = StopSignals() if stop is None else stop
    nodes: list[ProcessNode] = []
    executor: Executor | None = None
    spun: list[ProcessNode] = []  # the nodes in the executor
    code = EXIT_OK
    try:
        _init(args)
        for factory in factories:
            nodes.append(factory())
        if extra is not None:
            nodes.extend(extra(list(nodes)))
        warn_unused_overrides(nodes, args)
        # Everything allocated so far (rclpy, numpy, scipy: ~10^5 objects) is permanent: keep
        # the cyclic GC from re-scanning it, which stalled the 1 kHz loop for up to ~20 ms.
        gc.freeze()
        executor = make_executor(nodes[0].context)
        for node in nodes:
            executor.add_node(node)
            spun.append(node)
        for node in nodes:
            node.started()
        # spin_once in a loop, never spin(): EventsExecutor.spin() busy-spins a core and would
        # not return to look at the flag.
        while not stop and nodes[0].context.ok():
            executor.spin_once(timeout_sec=0.1)
        draining = [node for node in nodes if node.drains_on_stop]
        for node in nodes:
            if node.drains_on_stop:
                continue
            node.halt_loop()  # no step after this, whatever is still queued for the node
            if draining:
                executor.remove_node(node)  # the loop stays stopped while the recorder drains
                spun.remove(node)
            line = node.summary()
            if line:
                node.get_logger().info(line)
            late = flush_writers(node, node.flushed_on_exit())
            if late:
                node.get_logger().warning(
                    f'exit: readers of {", ".join(late)} had not taken every sample within '
                    f'{FLUSH_GUARD_S:g} s (a reader gone without leaving the graph?)')
        for node in draining:
            drain(executor, node, stop)
    except ExternalShutdownException:
        pass  # someone else shut the context down: the same quiet end
    except (StartupError, ModelError, ParameterException) as err:
        print(f'[FATAL] {err}', file=sys.stderr, flush=True)
        code = EXIT_REFUSED
    except RCLError as err:
        if nodes:
            raise  # while running: a bug (signals never shut the context down under us)
        # unreadable params file, bad -p/-r argument: rcl says which
        print(f'[FATAL] cannot start: {_rcl_reason(err)}', file=sys.stderr, flush=True)
        code = EXIT_REFUSED
    finally:
        guard = TeardownGuard(Path(sys.argv[0]).name, code)
        if executor is not None:
            # rclpy's teardown order: the executor lets go of the nodes and is shut down
            # before any node is destroyed.
            with guard.during('the executor shutdown'):
                for node in spun:
                    executor.remove_node(node)
                executor.shutdown(timeout_sec=EXECUTOR_SHUTDOWN_S)
        for node in reversed(nodes):
            try:
                node.close()  # unguarded: a bag's index and summary take what they take
            finally:
                with guard.during(f'destroy_node({node.get_name()})'):
                    node.destroy_node()
        with guard.during('rclpy shutdown'):
            rclpy.try_shutdown()
    return code
