"""The suite's tiers: a pytest marker for what a test touches, and a guard that holds them.

    (no marker)  offline: pure Python, no DDS, no child process
    ros          rclpy/DDS inside the test's own process (the ``ros`` fixture, an rclpy Context)
    process      starts child processes: nodes, the CLI, colcon, a venv build, CPU burners
    linter       flake8 / pydocstyle over the tree (child processes of their own)
    slow         a minute or more on a loaded 2-core machine

``make test`` runs every tier; ``make test-fast`` runs ``FAST`` (offline and in-process ROS).
A test carries ``ros`` / ``process`` from the fixtures it uses (``FIXTURE_MARKERS``), or from
its file's ``pytestmark`` or its own mark. The guard fails a test that starts a child process
or initialises an rclpy Context without the marker that says so: a test of the fast tier
cannot start one unseen.
"""

from __future__ import annotations

import sys
from typing import Iterable

MARKERS = {
    'ros': 'rclpy/DDS in the test process (the ros fixture or an rclpy Context)',
    'process': 'starts child processes: nodes, the CLI, colcon, a venv build, CPU burners',
    'linter': 'flake8 / pydocstyle over the tree',
    'slow': 'a minute or more on a loaded 2-core machine',
}
FAST = 'not process and not linter and not slow'
# fixtures that start processes or DDS for every test that uses them, and their tiers
FIXTURE_MARKERS = {
    'ros': ('ros',), 'procs': ('process',), 'colcon_install': ('process',),
    'cpu_load': ('process',),
    'cli_run': ('process',),  # test_reproduce.py: `planar_arm reproduce`
    'bench': ('process', 'slow'),  # test_bench.py: `planar_arm bench --quick`
    'runtime_venv': ('process', 'slow'),  # test_requirements_venv.py: a venv from scratch
}
# markers that allow a child process: a linter runs flake8 as one
MAY_START_PROCESSES = {'process', 'linter'}


class TierError(AssertionError):
    """A test did what its markers do not allow (fails it, names the marker it needs)."""


_running: dict[str, object] = {'test': None, 'markers': frozenset()}


def markers_for(fixturenames: Iterable[str]) -> set[str]:
    """Return the tier markers that these fixtures imply."""
    return {m for f in fixturenames for m in FIXTURE_MARKERS.get(f, ())}


def enter(test: str, markers: Iterable[str]) -> None:
    """Hold ``test`` to ``markers`` until ``leave`` (its setup, call and teardown)."""
    _running.update(test=test, markers=frozenset(markers))


def leave() -> None:
    _running.update(test=None, markers=frozenset())


def check(action: str, needs: set[str]) -> None:
    """Raise TierError if the running test carries none of ``needs``."""
    test, markers = _running['test'], _running['markers']
    if test is not None and not needs & markers:
        raise TierError(f'{test} {action} but is not marked '
                        f'{" or ".join(sorted(needs))} (test/tiers.py)')


def _audit(event: str, args: tuple) -> None:
    if event == 'subprocess.Popen':
        check(f'starts a process ({args[0]})', MAY_START_PROCESSES)


def install() -> None:
    """Install the guard in this process: a child process and an rclpy Context need a marker."""
    sys.addaudithook(_audit)  # every subprocess.Popen, from the test or the code it calls
    from rclpy.context import Context
    init = Context.init
    if getattr(init, 'tier_guard', False):
        return

    def guarded_init(self, *args, **kwargs):
        check('initialises an rclpy Context', {'ros'})
        return init(self, *args, **kwargs)
    guarded_init.tier_guard = True
    Context.init = guarded_init
