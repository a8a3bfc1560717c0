"""SIGINT/SIGTERM at random moments of a busy loop.

The plant, the controller and the recorder (started as `make demo RECORD=…` starts them)
exit 0 with nothing on stderr but their log lines.

The moment is chosen by counting /joint_states samples, not by sleeping; the seed is fixed so a
failing cycle can be run again.
"""

from __future__ import annotations

from pathlib import Path
import random
import re
import signal
import subprocess
import sys

import pytest

from sensor_msgs.msg import JointState

from planar_arm_sim.ros.run import TEARDOWN_LINE
from planar_arm_sim.tools.processes import executable
from planar_arm_sim.ros.qos import RECORD_QOS

REPO = Path(__file__).resolve().parent.parent
CYCLES = 20
SEED = 9
FORBIDDEN = ('Traceback', 'FATAL', 'Exception', 'Failed to publish', 'ERROR')
# what the nodes may print on stderr: rcutils log lines of their own (start-up and exit lines)
LOG_LINE = re.compile(r'^\[(INFO|WARN)\] \[\d+\.\d+\] \[planar_arm_(plant|controller)\]: ')


def test_random_stops_of_a_busy_loop_are_quiet(ros, procs, tmp_path):
    rng = random.Random(SEED)
    probe = ros.node('shutdown_probe')
    states: list[JointState] = []
    reader = None
    params = str(REPO / 'config' / 'paper' / 'fig4.yaml')
    noisy = []
    for cycle in range(CYCLES):
        mode = rng.choice(['lockstep', 'lockstep', 'realtime'])
        n_stop = rng.choice([1, rng.randint(2, 100), rng.randint(100, 800)])
        sig = rng.choice([signal.SIGINT, signal.SIGTERM])
        tmp = tmp_path / f'cycle{cycle}'
        tmp.mkdir()
        ros_args = ['--ros-args', '--params-file', params]
        started = [procs.spawn(executable('recorder') + ['-o', str(tmp / 'bag')], name='recorder'),
                   procs.spawn(executable('plant') + ros_args + ['-p', f'mode:={mode}'],
                               name='plant'),
                   procs.spawn(executable('controller') + ros_args, name='controller')]
        # all three in their loops (each says so once its signal handlers are set) ...
        ready = ('recorder: recording', 'plant: mode', 'controller: law')
        assert ros.spin_until(lambda: procs.running() and all(
            p.printed(text) for p, text in zip(started, ready)), timeout=180), cycle
        # ... and n_stop states of this cycle's loop counted, by a reader made for this cycle:
        # the last cycle's plant has exited, none of its states can reach it
        if reader is not None:
            probe.destroy_subscription(reader)
        del states[:]
        reader = probe.create_subscription(JointState, '/joint_states', states.append,
                                           RECORD_QOS)
        assert ros.spin_until(lambda: procs.running() and len(states) >= n_stop, timeout=180), \
            f'cycle {cycle}: {len(states)} states'
        order = list(started)
        rng.shuffle(order)
        for p in order:
            p.send_signal(sig)
        results = {p.name: p.wait() for p in started}
        for name, (code, out, err) in results.items():
            bad = [w for w in FORBIDDEN if w in err or w in out]
            foreign = [line for line in err.splitlines() if not LOG_LINE.match(line)]
            # the one line a teardown call that never returned leaves (run.TeardownGuard)
            if len(foreign) == 1 and TEARDOWN_LINE.match(foreign[0]):
                foreign = []
            if code != 0 or bad or foreign:
                noisy.append(f'cycle {cycle} ({mode}, {signal.Signals(sig).name} after '
                             f'{n_stop} states) {name}: exit {code}, {bad}, stderr:\n'
                             f'{err[-1500:]}')
        assert 'recorder: closed' in results['recorder'].out
        assert 'plant: stopped at t = ' in results['plant'].err
    assert not noisy, '\n'.join(noisy)


HUNG_TEARDOWN = """
import sys
import threading
from planar_arm_sim.ros.run import TeardownGuard
guard = TeardownGuard('plant', int(sys.argv[1]), guard_s=0.5)
with guard.during('a call that returns'):
    pass
print('summary line', flush=True)
with guard.during('destroy_node(planar_arm_plant)'):
    threading.Event().wait()  # never returns
"""


@pytest.mark.process
@pytest.mark.parametrize('code', [0, 1])
def test_a_teardown_call_that_never_returns_ends_the_process_with_its_code(code):
    proc = subprocess.run([sys.executable, '-c', HUNG_TEARDOWN, str(code)],
                          capture_output=True, text=True, timeout=300)
    assert (proc.returncode, proc.stdout) == (code, 'summary line\n')
    assert proc.stderr == ('plant: exit: destroy_node(planar_arm_plant) did not return within '
                           f'0.5 s; leaving with exit code {code}\n')
    assert TEARDOWN_LINE.match(proc.stderr.rstrip('\n'))


class Stream:
    """sys.stdout or sys.stderr, standing in: what was written, and when it was flushed."""

    def __init__(self, log: list) -> None:
        self.log = log

    def write(self, text: str) -> int:
        if text:  # print() also writes its end, '' here
            self.log.append(('write', text))
        return len(text)

    def flush(self) -> None:
        self.log.append(('flush', self))


@pytest.mark.parametrize('name, leaves', [('recorder', True), ('plant', True),
                                          ('planar_arm', False)])
def test_a_node_process_leaves_with_its_code_once_its_teardown_returned(
        monkeypatch, name, leaves):
    """After run_nodes, os._exit: the interpreter's finalization (where it hung) never runs."""
    import types
    from planar_arm_sim.tools import entry
    log: list = []
    out, err = Stream(log), Stream(log)
    command = types.ModuleType('stand_in_command')
    command.main = lambda: (print('closed the bag', end=''), 3)[1]  # unflushed, then its code
    monkeypatch.setitem(sys.modules, 'stand_in_command', command)
    monkeypatch.setitem(entry.EXECUTABLES, name, ('stand_in_command', 'main'))
    monkeypatch.setattr(sys, 'argv', [f'/opt/bin/{name}'])
    monkeypatch.setattr(sys, 'stdout', out)
    monkeypatch.setattr(sys, 'stderr', err)
    monkeypatch.setattr(signal, 'signal', lambda *args: None)  # keep pytest's handlers
    monkeypatch.setattr(signal, 'pthread_sigmask', lambda *args: None)

    def os_exit(code: int):
        log.append(('os._exit', code))
        raise SystemExit(code)

    monkeypatch.setattr(entry.os, '_exit', os_exit)
    with pytest.raises(SystemExit) as ended:
        entry.main()
    assert ended.value.code == 3
    if leaves:
        assert log == [('write', 'closed the bag'), ('flush', out), ('flush', err),
                       ('os._exit', 3)]
    else:  # planar_arm: an ordinary exit, finalization and all
        assert ('os._exit', 3) not in log
