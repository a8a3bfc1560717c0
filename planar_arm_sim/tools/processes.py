"""The package's executables as child processes: find, start, stop (ROS-free).

The demo, the bench and the tests start ``plant``, ``controller``, ``recorder`` and ``arm``
through these, so each is found, started and stopped one way.
"""

from __future__ import annotations

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys

STOP_TIMEOUT_S = 15.0
# executable -> module, for ``python -m`` where no console script is installed
MODULES = {'plant': 'plant_node', 'controller': 'controller_node', 'recorder': 'recorder',
           'arm': 'composed'}


def executable(name: str) -> list[str]:
    """Return the installed executable next to this interpreter, else ``python -m``."""
    script = Path(sys.executable).parent / name
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    found = shutil.which(name)
    if found:
        return [found]
    return [sys.executable, '-m', f'planar_arm_sim.ros.{MODULES[name]}']


def start(name: str, args: list[str], env: dict[str, str]) -> subprocess.Popen:
    """Start executable ``name`` with ``args`` in a process group (session) of its own."""
    # Own process group: a backgrounded child ignores SIGINT otherwise.
    return subprocess.Popen(executable(name) + args, env=env, start_new_session=True)


def stop(procs: dict[str, subprocess.Popen]) -> dict[str, int | None]:
    """SIGINT each child we started (by PID), wait, escalate to SIGKILL only on a hang.

    The recorder last: the plant and the controller wait at exit until their readers have
    taken every sample, and the recorder is one of those readers. Return each one's exit
    code (None: killed after a hang).
    """
    codes: dict[str, int | None] = {}
    last = {name: p for name, p in procs.items() if name == 'recorder'}
    for wave in ({name: p for name, p in procs.items() if name not in last}, last):
        for p in wave.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for name, p in wave.items():
            try:
                codes[name] = p.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
                codes[name] = None
    return {name: codes[name] for name in procs}
