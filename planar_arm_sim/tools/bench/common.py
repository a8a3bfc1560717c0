"""What every section of the bench shares: timing, the paper case of each law, the machine."""

from __future__ import annotations

import os
from pathlib import Path
import platform
import sys
import timeit
from typing import Any, Callable, IO

import numpy as np

from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.errors import UsageError

STARTUP_TIMEOUT_S = 60.0  # a deadlock guard for a process to start, never a measurement


# The ids rmw_fastrtps accepts: its ports (7400 + 250 id + offsets) stay below 65536.
DOMAIN_IDS = range(0, 233)


def ros_domain(environ: dict[str, str] | None = None) -> tuple[int, IO[str] | None]:
    """Return the bench's ROS domain: ``ROS_DOMAIN_ID`` when it is set, else a free one.

    A set (non-empty) ``ROS_DOMAIN_ID`` is the caller's choice and is used as it is (no lock:
    the caller owns that domain); only when it is unset is an id claimed with
    ``planar_arm_sim.tools.localhost.claim_domain_id``, held by the returned handle (close it
    when done). A value that is not an id rmw accepts is a UsageError.
    """
    from planar_arm_sim.tools.localhost import claim_domain_id
    text = (os.environ if environ is None else environ).get('ROS_DOMAIN_ID', '').strip()
    if not text:
        return claim_domain_id()
    if not text.isdigit() or int(text) not in DOMAIN_IDS:
        raise UsageError(f'ROS_DOMAIN_ID={text!r}: must be an integer in '
                         f'{DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1}')
    return int(text), None


def log(text: str) -> None:
    print(f'bench: {text}', file=sys.stderr, flush=True)


def repeat_times(fn: Callable[[], Any], number: int, repeat: int) -> list[float]:
    """Seconds per call of each of ``repeat`` runs of ``number`` calls."""
    return [t / number for t in timeit.repeat(fn, number=number, repeat=repeat)]


def best_time(fn: Callable[[], Any], number: int, repeat: int) -> float:
    """Return seconds per call: the minimum over ``repeat`` runs of ``number`` calls.

    The least disturbed run: other processes only ever add time.
    """
    return min(repeat_times(fn, number, repeat))


def case_law(name: str, model: ArmModel | None = None) -> tuple[Any, ControlLaw]:
    c = load_case(name)
    return c, ControlLaw(c.law, c.kp, c.kv, c.q_desired_link, model or ArmModel())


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
