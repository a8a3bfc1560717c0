"""Keep DDS on this machine: loopback-only discovery and a ROS domain id nobody else holds."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
import tempfile
from typing import IO

LOCK_DIR = Path(tempfile.gettempdir()) / 'planar_arm_sim_domains'
DOMAIN_RANGE = range(1, 102)  # valid ids for Fast DDS with localhost-only discovery


def claim_domain_id() -> tuple[int, IO[str]]:
    """Claim an id, held by an flock for as long as the returned handle stays open.

    Parallel runs (tests, demos, benchmarks) on this machine therefore never share a domain.
    """
    LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAIN_RANGE)
    for i in range(len(DOMAIN_RANGE)):
        domain = DOMAIN_RANGE[(start + i) % len(DOMAIN_RANGE)]
        handle = open(LOCK_DIR / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError(f'no free ROS domain id in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1}')


def local_ros_env(domain: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Return ``base`` (default os.environ) with loopback-only discovery on ``domain``."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env
