"""``planar_arm``: one loop over the commands; each command's module owns its options and main.

The offline tools (validate, simulate, reproduce, sweep), the ROS demo, analyze, reindex and
bench. An input error prints one line, ``planar_arm COMMAND: error: ...``. Exit codes: 0
success / accepted, 1 refused by the gain conditions, 2 bad input, 3 the simulation stopped
(non-finite state).
"""

from __future__ import annotations

import argparse
import signal
import sys
from typing import Sequence

from planar_arm_sim.errors import EXIT_BAD_INPUT, EXIT_SIGNAL_BASE, Interrupted, UsageError
from planar_arm_sim.tools import (
    analyze, bench, demo, reindex, reproduce, simulate, sweep, validate)

# Each command's module holds HELP (its line in `planar_arm --help`), add_arguments(parser) and
# main(args) -> exit code, as a ros2cli verb does.
COMMANDS = {'validate': validate, 'simulate': simulate, 'reproduce': reproduce, 'demo': demo,
            'analyze': analyze, 'reindex': reindex, 'bench': bench, 'sweep': sweep}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='planar_arm', description='The planar two-link arm of the paper: validate gains, '
        'simulate the closed loop, reproduce Figs. 2-8, run the ROS demo.')
    sub = parser.add_subparsers(dest='command', required=True)
    for name, command in COMMANDS.items():
        p = sub.add_parser(name, help=command.HELP)
        command.add_arguments(p)
        p.set_defaults(main=command.main)
    return parser


def _interrupt(signum: int, _frame) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)  # the first one stops it; main restores the handlers
    raise Interrupted(signum)


def main(argv: Sequence[str] | None = None) -> int:
    # SIGINT/SIGTERM: one line and 128 + N (demo and bench stop their children first, with
    # handlers of their own)
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _run(argv)
    except Interrupted as stop:
        print(f'planar_arm: stopped by {signal.Signals(stop.signum).name}', file=sys.stderr)
        return EXIT_SIGNAL_BASE + stop.signum
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _run(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.main(args)
    # every input error of planar_arm_sim.errors is a ValueError, except UsageError; OSError: a
    # file named on the command line is missing, a directory, ...
    except (UsageError, ValueError, OSError) as err:
        print(f'planar_arm {args.command}: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == '__main__':
    sys.exit(main())
