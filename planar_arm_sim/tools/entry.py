"""The executables' first Python: quiet SIGINT/SIGTERM from the first instruction.

``scripts/planar_arm`` (installed as plant, controller, recorder, arm and planar_arm) starts
the interpreter with both signals blocked, so one that comes while Python and its site-packages
load stays pending (Python's own handler would end in a ``KeyboardInterrupt`` traceback or
``Fatal Python error: init_import_site``). ``main`` puts a handler in place, unblocks them, and
only then imports the command: a signal from here until the command sets its own handlers ends
the process at once, quietly, with the command's documented exit code. Standard library only,
so nothing heavy loads before the handler is in place.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from typing import NoReturn

from planar_arm_sim.errors import EXIT_BAD_INPUT, EXIT_OK, EXIT_SIGNAL_BASE

# executable -> (module, function); each returns its exit code.
EXECUTABLES = {
    'planar_arm': ('planar_arm_sim.tools.cli', 'main'),
    'plant': ('planar_arm_sim.ros.plant_node', 'main'),
    'controller': ('planar_arm_sim.ros.controller_node', 'main'),
    'recorder': ('planar_arm_sim.ros.recorder', 'main'),
    'arm': ('planar_arm_sim.ros.composed', 'main'),
}
SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


def exit_code_on_signal(executable: str, signum: int) -> int:
    """Return the exit code for a stop signal before ``executable`` set its own handlers.

    The nodes end on a signal with 0 (README); planar_arm, a batch command, with the shell's
    128 + N, as an interrupted command does.
    """
    return EXIT_SIGNAL_BASE + signum if executable == 'planar_arm' else EXIT_OK


def main() -> NoReturn:
    """Run the executable named by argv[0] with quiet stop signals until it takes them over."""
    name = os.path.basename(sys.argv[0])
    if name not in EXECUTABLES:
        print(f'planar_arm_sim: error: no executable named {name!r} (one of '
              f'{", ".join(EXECUTABLES)})', file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)

    def leave(signum: int, _frame) -> None:
        os._exit(exit_code_on_signal(name, signum))  # nothing is open yet that needs closing

    for sig in SIGNALS:
        signal.signal(sig, leave)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)  # a pending one is handled here
    module, function = EXECUTABLES[name]
    code = getattr(importlib.import_module(module), function)()
    if name in NODES:
        leave_now(code)
    sys.exit(code)


# The executables that run ROS nodes: their teardown (run.run_nodes) has done all they owe.
NODES = frozenset(EXECUTABLES) - {'planar_arm'}


def leave_now(code: int) -> NoReturn:
    """End a node process with ``code`` once its teardown has returned: stdio flushed, no more.

    Everything the process owes is done by then (summaries logged, writers flushed, the bag
    closed, the nodes destroyed, rclpy shut down, each teardown call bounded). What is left is
    the interpreter's own finalization, where a recorder was seen to hang for minutes after its
    bag was closed and rclpy shut down (the DDS participant's destructors at exit); os._exit
    skips it.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can reach it
            pass
    os._exit(0 if code is None else int(code))
