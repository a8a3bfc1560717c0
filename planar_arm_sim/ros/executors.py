"""The executor every process of this package spins: ``PLANAR_ARM_EXECUTOR`` = events | single."""

from __future__ import annotations

import os

from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor

from planar_arm_sim.errors import StartupError

EXECUTORS = ('events', 'single')


def make_executor(context: Context) -> Executor:
    """Make the executor the processes spin with: ``PLANAR_ARM_EXECUTOR`` = events | single.

    rclpy's EventsExecutor (experimental in Jazzy) costs less CPU per message than the
    SingleThreadedExecutor, which rebuilds its wait set for every callback; ``make bench``
    measures the two on its ping-pong (BENCHMARKS.md, section 3). Driven by
    ``spin_once(timeout)`` it idles instead of busy-spinning as its ``spin()`` does.
    ``single`` is the conservative fallback. The recorder spins it too: under load it loses
    no more than the SingleThreadedExecutor (docs/wire.md, the recorder's executor).
    """
    choice = os.environ.get('PLANAR_ARM_EXECUTOR', 'events')
    if choice not in EXECUTORS:
        raise StartupError(f'PLANAR_ARM_EXECUTOR must be one of {", ".join(EXECUTORS)}; '
                           f'got {choice!r}')
    if choice == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)
