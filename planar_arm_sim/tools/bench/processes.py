"""The bench's child processes: start, watch, stop them, their CPU, and the plants' diagnostics.

Every rate of the DDS sections comes from the plants' own /diagnostics (``steps`` over their
stamps), every CPU figure from /proc; nothing is read from the hot topics.
"""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
import re
import subprocess
import sys
import time
from typing import Callable, Iterator

from planar_arm_sim.core.names import DIAGNOSTICS_TOPIC, PLANT_NODE, stamp_seconds

# '<ns>planar_arm_plant: ...': the status of a plant, namespaced or not
PLANT_DIAG = re.compile(rf'^(?P<ns>.*?){PLANT_NODE}: ')
ROOT_PLANT = PLANT_NODE


def start(cmd: list[str], env: dict[str, str], log_path: Path) -> subprocess.Popen:
    # Own session: SIGINT reaches a child of a backgrounded process too; output to a log file.
    out = open(log_path, 'ab')
    try:
        return subprocess.Popen(cmd, env=env, start_new_session=True, stdout=out,
                                stderr=subprocess.STDOUT)
    finally:
        out.close()


def alive(procs: dict[str, subprocess.Popen]) -> Callable[[], None]:
    """Return a check that raises once any of ``procs`` has exited."""
    def check() -> None:
        dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
        if dead:
            raise RuntimeError(f'process exited early: {dead}')
    return check


# A burner ends by itself after this long, whatever happens to the bench (a guard: the bench
# ends each one by its PID as soon as the run it loads is over).
BURN_GUARD_S = 900


@contextlib.contextmanager
def cpu_burners(count: int) -> Iterator[list[subprocess.Popen]]:
    """Run ``count`` busy-looping processes of our own while the block runs; end them by PID."""
    code = (f'import time\nend = time.monotonic() + {BURN_GUARD_S}\n'
            'while time.monotonic() < end:\n    pass\n')
    procs: list[subprocess.Popen] = []
    try:
        for _ in range(count):
            procs.append(subprocess.Popen([sys.executable, '-c', code], start_new_session=True,
                                          stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        for p in procs:
            p.wait(timeout=30)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (Linux /proc), s; NaN elsewhere."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class PlantsMonitor:
    """Every plant's /diagnostics (1 Hz) in this process: name -> [(stamp, values)]."""

    def __init__(self, domain: int) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from planar_arm_sim.ros.local_node import LocalNode
        self.local = LocalNode('planar_arm_bench_monitor', domain)
        self.series: dict[str, list[tuple[float, dict[str, str]]]] = {}
        self.since = -math.inf
        self.local.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on, 50)

    def _on(self, msg) -> None:
        stamp = stamp_seconds(msg.header.stamp)
        # A report from before reset() is queued from a plant of an earlier run (plants stamp
        # their diagnostics with the system clock, time.time()'s).
        if stamp < self.since:
            return
        for status in msg.status:
            m = PLANT_DIAG.match(status.name)
            if m:
                values = {kv.key: kv.value for kv in status.values}
                self.series.setdefault(m['ns'] + ROOT_PLANT, []).append((stamp, values))

    def spin_until(self, done: Callable[[], bool], timeout: float,
                   check: Callable[[], None]) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise RuntimeError(f'plants: {sorted(self.series)}; not ready in {timeout:g} s')
            check()
            self.local.spin_once(0.1)

    def next(self, timeout: float, after: float = -1.0,
             check: Callable[[], None] | None = None) -> tuple[float, dict[str, str]]:
        """Return the root plant's first diagnostics stamped later than ``after``."""
        def newer() -> bool:
            s = self.series.get(ROOT_PLANT)
            return bool(s) and s[-1][0] > after
        try:
            self.spin_until(newer, timeout, check or (lambda: None))
        except RuntimeError:
            raise RuntimeError(f'no plant /diagnostics within {timeout:g} s') from None
        return self.series[ROOT_PLANT][-1]

    def reset(self) -> None:
        """Forget every plant: from now on only reports stamped after this call count."""
        self.series.clear()
        self.since = time.time()

    def close(self) -> None:
        self.local.close()
