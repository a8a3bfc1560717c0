"""The one way the tests run the product's executables as processes.

Each process starts in a session of its own (as a terminal would start it: a child in the
background ignores SIGINT otherwise) with the test's ROS environment (conftest.py: the
session's ROS_DOMAIN_ID, discovery on LOCALHOST), writes its stdout and its stderr to files (a
pipe nobody reads fills up and blocks the child), is signalled by its PID only and waited for
with a generous guard. The ``procs`` fixture (conftest.py) hands a test a ``Procs``, which ends
by SIGKILL whatever the test left running, however it ended.

    plant = procs.start('plant', ros_args=['-p', 'dt:=0.004'])      # venv console script
    ctrl = procs.start('controller', install=colcon_install)        # a colcon build's
    ...
    code, out, err = plant.stop(signal.SIGTERM)                     # or plant.stop().text

The guards are seconds, the only seconds here: what a test waits for is counted (states,
steps, lines printed), never timed.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
from typing import Iterator, Mapping, Sequence

import pytest

VENV_BIN = Path(sys.executable).parent
# Deadlock guards, never bounds: a clean exit takes a second or two even on a loaded machine
# (a plant first waits for its readers to acknowledge its history).
STOP_GUARD_S = 120.0
PRINT_GUARD_S = 120.0
_POLL_S = 0.05


@dataclass(frozen=True)
class Exited:
    """How a process ended: its exit code and all it wrote; unpacks as (code, out, err)."""

    name: str
    code: int
    out: str
    err: str

    def __iter__(self) -> Iterator:
        return iter((self.code, self.out, self.err))

    @property
    def text(self) -> str:
        """Return stdout then stderr (log lines go to stderr, so they come last)."""
        return self.out + self.err

    def assert_clean(self) -> None:
        """Exit code 0 and no traceback."""
        assert self.code == 0 and 'Traceback' not in self.text, \
            f'{self.name}: exit {self.code}\n{self.text[-2000:]}'


def _ignore(signum, frame) -> None:
    pass


def _children_start_with_default_signals() -> None:
    """Let children start with SIGINT and SIGTERM at their defaults, as from a terminal.

    A test run started in the background (``make test &``, nohup) ignores SIGINT, and SIG_IGN
    survives exec: every child would ignore it too. A handler does not survive exec, so a
    handler that does nothing keeps this process as deaf as before and gives the children
    the default. (Only the main thread may set one; pytest runs the tests there.)
    """
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) == signal.SIG_IGN:
            signal.signal(sig, _ignore)


class Proc:
    """One started executable; its output in ``<name>-<n>.out`` and ``.err`` in the log dir."""

    def __init__(self, argv: Sequence[str], env: Mapping[str, str], log_dir: Path,
                 name: str) -> None:
        self.name = name
        self.argv = [str(a) for a in argv]
        stem = log_dir / f'{name}-{time.monotonic_ns()}'
        self.out_path, self.err_path = stem.with_suffix('.out'), stem.with_suffix('.err')
        self._out = open(self.out_path, 'w', encoding='utf-8')
        self._err = open(self.err_path, 'w', encoding='utf-8')
        _children_start_with_default_signals()
        self.popen = subprocess.Popen(self.argv, env=dict(env), stdin=subprocess.DEVNULL,
                                      stdout=self._out, stderr=self._err, text=True,
                                      start_new_session=True)
        self.result: Exited | None = None

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stdout(self) -> str:
        return self.out_path.read_text(encoding='utf-8', errors='replace')

    def stderr(self) -> str:
        return self.err_path.read_text(encoding='utf-8', errors='replace')

    def output(self) -> str:
        """Return all it has written so far, stdout then stderr."""
        return self.stdout() + self.stderr()

    def tail(self, chars: int = 2000) -> str:
        """Return the end of its output, for a failure message."""
        return f'{self.name} (pid {self.pid}):\n{self.output()[-chars:]}'

    def printed(self, text: str) -> bool:
        """Return whether ``text`` stands in a line of its stdout or stderr so far."""
        return text in self.output()

    def wait_printed(self, text: str, guard: float = PRINT_GUARD_S) -> str:
        """Wait until a line holding ``text`` is printed; return that line.

        Fails the test if the process exits first or the guard runs out.
        """
        deadline = time.monotonic() + guard
        while True:
            running = self.alive()  # read before the output: nothing is missed at exit
            line = next((x for x in self.output().splitlines() if text in x), None)
            if line is not None:
                return line
            if not running:
                pytest.fail(f'{self.name} exited ({self.popen.returncode}) without printing '
                            f'{text!r}\n{self.tail()}')
            if time.monotonic() > deadline:
                pytest.fail(f'{self.name} printed no {text!r} within {guard:g} s\n{self.tail()}')
            time.sleep(_POLL_S)

    def running(self) -> bool:
        """Fail the test if it has exited; else True (a predicate for ``ros.spin_until``)."""
        if not self.alive():
            pytest.fail(f'{self.name} exited ({self.popen.returncode}) early\n{self.tail()}')
        return True

    def send_signal(self, sig: int) -> None:
        """Send ``sig`` to this PID (only), if it is still running."""
        if self.alive():
            self.popen.send_signal(sig)

    def kill(self) -> None:
        """SIGKILL: no handler runs, as when a node crashes."""
        self.send_signal(signal.SIGKILL)
        self.wait()

    def wait(self, guard: float = STOP_GUARD_S) -> Exited:
        """Wait for it to exit (it was signalled, or ends by itself); the same answer again.

        Past the guard it is killed and the test fails.
        """
        if self.result is not None:
            return self.result
        try:
            code = self.popen.wait(timeout=guard)
        except subprocess.TimeoutExpired:
            self.close()
            pytest.fail(f'{self.name} did not exit within {guard:g} s\n{self.tail()}')
        self._close_files()
        self.result = Exited(self.name, code, self.stdout(), self.stderr())
        return self.result

    def stop(self, sig: int = signal.SIGINT, guard: float = STOP_GUARD_S) -> Exited:
        """Send ``sig`` unless it has exited already, then wait (see ``wait``)."""
        if self.result is None:
            self.send_signal(sig)
        return self.wait(guard)

    def close(self) -> None:
        """End it by SIGKILL if it still runs; never fails (teardown)."""
        if self.alive():
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        try:
            self.popen.wait(timeout=30)
        except subprocess.TimeoutExpired:  # cannot happen for SIGKILL short of a kernel hang
            pass
        self._close_files()

    def _close_files(self) -> None:
        self._out.close()
        self._err.close()


class Procs:
    """The processes a test starts; ``close`` ends the ones still running."""

    def __init__(self, log_dir: Path, env: Mapping[str, str]) -> None:
        self.log_dir = log_dir
        self.env = dict(env)
        self.started: list[Proc] = []

    def start(self, name: str, *args: str, ros_args: Sequence[str] = (), install=None,
              env: Mapping[str, str] | None = None) -> Proc:
        """Start ``name [ARGS] [--ros-args ROS_ARGS]``.

        ``name`` is a console script of the venv, or with ``install`` (conftest's
        ColconInstall) an executable of that colcon build, run with its environment (what
        sourcing install/setup.bash gives).
        """
        if install is not None:
            exe, default_env = install.executable(name), install.env()
        else:
            exe, default_env = VENV_BIN / name, self.env
        argv = [exe, *args] + (['--ros-args', *ros_args] if ros_args else [])
        return self.spawn(argv, name=name, env=env if env is not None else default_env)

    def spawn(self, argv: Sequence[str], *, name: str,
              env: Mapping[str, str] | None = None) -> Proc:
        """Start any command line (e.g. the one launch_ros would run)."""
        proc = Proc(argv, env if env is not None else self.env, self.log_dir, name)
        self.started.append(proc)
        return proc

    def running(self) -> bool:
        """Fail the test if a process it has not stopped has exited; else True (a predicate).

        For ``ros.spin_until(lambda: procs.running() and ...)``.
        """
        return all(proc.running() for proc in self.started if proc.result is None)

    def stop_all(self, procs: Sequence[Proc] | None = None,
                 sig: int = signal.SIGINT) -> list[Exited]:
        """Stop ``procs`` (default: every one started) in order, each before the next."""
        return [p.stop(sig) for p in (self.started if procs is None else procs)]

    def close(self) -> None:
        for proc in reversed(self.started):
            proc.close()
