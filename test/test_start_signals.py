"""SIGINT/SIGTERM at random moments of the first 3 s after exec, to every executable.

Each of the five executables is started 20 times (five at a time, one of each) and signalled
once at a random moment of its first 3 s: while the starter runs, while Python loads, during
the imports, while the nodes are made, or in the loop. Whatever the moment, it must end with its
documented exit code (0 for the nodes, 128 + N for planar_arm) and print nothing on stderr but
its nodes' log lines and at most one line of its own.

One outcome is allowed besides: a signal that comes before the starter has blocked it (the
first instant of ``/bin/sh``) ends the process by the signal's default action, as it would any
program. /proc says which moment it was: the test reads the signal's disposition (blocked or
caught, else default) just before sending it; the disposition only moves from default to
blocked to caught while a process starts, so "killed by the signal" passes only if the read
said default. The moments come from a seeded generator, so a failing start can be run again;
whether the test passes does not depend on when the signals arrive.
"""

from __future__ import annotations

from pathlib import Path
import random
import re
import signal
import time

from planar_arm_sim.errors import EXIT_OK, EXIT_SIGNAL_BASE
from planar_arm_sim.ros.run import TEARDOWN_LINE
from planar_arm_sim.tools.processes import executable

STARTS = 20
WINDOW_S = 3.0
SEED = 19
# their nodes' rcutils log lines (planar_arm demo's children write to its stderr too)
LOG_LINE = re.compile(r'^\[(INFO|WARN)\] \[\d+\.\d+\] \[(\w+\.)*planar_arm_\w+\]: ')
OWN_LINE = re.compile(r'^planar_arm: stopped by SIG(INT|TERM)$')


def disposition(pid: int, sig: int) -> str:
    """Return 'blocked', 'caught' or 'default' for ``sig`` in ``pid``'s main thread (/proc)."""
    try:
        text = Path(f'/proc/{pid}/status').read_text(encoding='ascii')
    except (FileNotFoundError, ProcessLookupError):
        return 'gone'
    masks = dict(line.split(':\t', 1) for line in text.splitlines() if ':\t' in line)
    bit = 1 << (sig - 1)
    if int(masks['SigBlk'], 16) & bit:
        return 'blocked'
    return 'caught' if int(masks['SigCgt'], 16) & bit else 'default'


def commands(start: int, tmp: Path) -> dict[str, list[str]]:
    """Return the five command lines of one round, each pair in a namespace of its own."""
    ns = f'/start{start}'
    pair = ['--ros-args', '-r', f'__ns:={ns}']
    return {
        'plant': executable('plant') + pair + ['-p', 'publish_clock:=false'],
        'controller': executable('controller') + pair,
        'recorder': executable('recorder') + ['-o', str(tmp / f'bag{start}'), '--ros-args',
                                              '-r', f'__ns:={ns}'],
        'arm': executable('arm') + ['--ros-args', '-r', f'__ns:={ns}_arm'],
        # the main job; it claims a ROS domain of its own
        'planar_arm': executable('planar_arm') + ['demo', '--duration', '600'],
    }


def expected_code(name: str, sig: int) -> int:
    return EXIT_SIGNAL_BASE + sig if name == 'planar_arm' else EXIT_OK


def judge(name: str, sig: int, state: str, code: int, err: str) -> str | None:
    """Return what is wrong with one signalled start, or None."""
    lines = err.splitlines()
    if code == -sig and state == 'default' and not err:
        return None  # before the starter blocked it: the default action, nothing printed
    if code != expected_code(name, sig):
        return f'exit {code}, expected {expected_code(name, sig)}'
    foreign = [line for line in lines if not LOG_LINE.match(line)]
    # one line of its own: planar_arm's, or a teardown call's that never returned
    if len(foreign) > 1 or any(not (OWN_LINE.match(line) or TEARDOWN_LINE.match(line))
                               for line in foreign):
        return 'stderr holds more than log lines and one line of its own'
    return None


def test_a_stop_signal_in_the_first_seconds_is_quiet(procs, tmp_path):
    rng = random.Random(SEED)
    bad, seen = [], {}
    for start in range(STARTS):
        round_ = []
        for name, argv in commands(start, tmp_path).items():
            sig = rng.choice([signal.SIGINT, signal.SIGTERM])
            proc = procs.spawn(argv, name=name)
            round_.append((time.monotonic() + rng.uniform(0.0, WINDOW_S), name, sig, proc))
        states = []
        for moment, name, sig, proc in sorted(round_, key=lambda r: r[0]):
            time.sleep(max(0.0, moment - time.monotonic()))  # the input: a random moment
            states.append((name, sig, disposition(proc.pid, sig), proc))
            proc.send_signal(sig)
        for name, sig, state, proc in states:
            seen[(name, sig, state)] = seen.get((name, sig, state), 0) + 1
            code, _out, err = proc.wait()
            problem = judge(name, sig, state, code, err)
            if problem:
                bad.append(f'start {start} {name} ({signal.Signals(sig).name}, {state}): '
                           f'{problem}\n{err[-1500:]}')
    assert not bad, '\n'.join(bad)
    # every executable met both signals after its handlers were in place
    for name in commands(0, tmp_path):
        for sig in (signal.SIGINT, signal.SIGTERM):
            assert any(seen.get((name, sig, s)) for s in ('blocked', 'caught')), (name, sig)
