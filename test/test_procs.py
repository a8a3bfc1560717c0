"""The tests' process launcher (test/procs.py) on plain Python children, no ROS.

A child that writes more than a pipe holds does not block; SIGINT reaches it by PID in its own
session, even when the test run itself ignores SIGINT; a child that ignores the signal fails
the test at the guard and is killed; teardown ends what a test left running.
"""

from __future__ import annotations

import os
import signal
import sys

import pytest

from test.procs import Procs

# Prints 1 MiB on each stream (a pipe holds 64 KiB), says 'ready', waits for SIGINT.
CHATTY = """
import signal, sys, time
sys.stdout.write('o' * 2**20 + '\\n'); sys.stderr.write('e' * 2**20 + '\\n')
print('ready', flush=True)
try:
    signal.pause()
except KeyboardInterrupt:
    print('bye', flush=True)
"""
DEAF = """
import signal
signal.signal(signal.SIGINT, signal.SIG_IGN)
print('deaf', flush=True)
while True:
    signal.pause()
"""


def python(code: str) -> list[str]:
    return [sys.executable, '-c', code]


def test_a_chatty_child_neither_blocks_nor_misses_its_signal(procs):
    child = procs.spawn(python(CHATTY), name='chatty')
    assert child.wait_printed('ready') == 'ready'
    assert os.getsid(child.pid) == child.pid, 'not in a session of its own'
    code, out, err = child.stop(signal.SIGINT)
    assert code == 0 and out.endswith('ready\nbye\n') and len(err) > 2**20
    assert child.stop() is child.result  # stopped once; the same answer again
    child.result.assert_clean()


def test_a_child_of_a_run_that_ignores_sigint_still_gets_it(procs):
    """As when the tests run in the background (bash ``&`` ignores SIGINT in its children)."""
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        child = procs.spawn(python(CHATTY), name='chatty')
    finally:
        signal.signal(signal.SIGINT, before)
    child.wait_printed('ready')
    code, out, _ = child.stop(signal.SIGINT)
    assert code == 0 and out.endswith('bye\n')


def test_a_child_that_ignores_the_signal_fails_at_the_guard_and_is_killed(procs):
    child = procs.spawn(python(DEAF), name='deaf')
    child.wait_printed('deaf')
    with pytest.raises(pytest.fail.Exception, match='deaf did not exit within 0.5 s'):
        child.stop(signal.SIGINT, guard=0.5)
    assert not child.alive()


def test_an_early_exit_fails_the_running_predicate_with_the_output(procs):
    procs.spawn(python('import sys; print("gone"); sys.exit(3)'), name='quitter')
    procs.started[0].popen.wait()
    with pytest.raises(pytest.fail.Exception, match=r'quitter exited \(3\) early[^$]*gone'):
        procs.running()
    with pytest.raises(AssertionError, match='quitter: exit 3'):
        procs.started[0].wait().assert_clean()


@pytest.mark.process
def test_close_ends_what_a_test_left_running(tmp_path, ros_env):
    launcher = Procs(tmp_path, ros_env)
    child = launcher.spawn(python(DEAF), name='left')
    child.wait_printed('deaf')
    launcher.close()
    assert child.popen.returncode == -signal.SIGKILL
