"""Session-wide set-up: DDS on loopback only, and a ROS domain id no other run is using.

Every test that touches ROS gets its own rclpy Context (``ros`` fixture) on that domain, an
executor, bounded spinning, and a teardown that always runs.
"""

from __future__ import annotations

import os
from pathlib import Path
import sys
import time
from typing import Callable, Iterator

import pytest

from planar_arm_sim.tools.localhost import claim_domain_id, local_ros_env
from test import tiers
from test.procs import Procs

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent
_lock_handle = None


def pytest_configure(config: pytest.Config) -> None:
    global _lock_handle
    # pytest-xdist workers inherit the controller's environment: each claims a domain of its
    # own, or two workers' tests would talk to each other's nodes
    if os.environ.get('PLANAR_ARM_TEST_DOMAIN_ID') is None or os.environ.get(
            'PYTEST_XDIST_WORKER'):
        domain, _lock_handle = claim_domain_id()  # held for the whole session
        os.environ['PLANAR_ARM_TEST_DOMAIN_ID'] = str(domain)
    os.environ.update(local_ros_env(int(os.environ['PLANAR_ARM_TEST_DOMAIN_ID'])))
    venv = str(VENV_BIN.parent)
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '')
    if venv not in prefixes.split(os.pathsep):
        os.environ['AMENT_PREFIX_PATH'] = venv + (os.pathsep + prefixes if prefixes else '')
    # matplotlib builds its font cache with fc-list the first time it is imported on a machine:
    # a child process of the library, not of the test that happens to import it first
    import matplotlib.font_manager  # noqa: F401
    tiers.install()


# These share the session's `colcon build` (colcon_install): on one pytest-xdist worker, so it is
# built once.
COLCON_FILES = {'test_colcon_build.py', 'test_faults.py', 'test_nodes_process.py'}
# The groups that take longest, handed out first (longest processing time first) so the two
# workers end together instead of one running a long file alone at the end. An order only.
LONGEST_FIRST = ('test_bench.py', 'colcon', 'test_shutdown.py', 'test_nodes.py',
                 'test_start_signals.py', 'test_isolation.py', 'test_requirements_venv.py')


@pytest.hookimpl(tryfirst=True)  # before `-m` selects by the markers
def pytest_collection_modifyitems(config: pytest.Config, items: list) -> None:
    """Mark each test's tier by the fixtures it uses; group the tests for `--dist loadgroup`.

    Tiers: test/tiers.py. Each file runs whole on one pytest-xdist worker (its module fixtures
    are built once, its tests run in file order), the colcon files together; the longest
    groups first.
    """
    groups = {}
    for item in items:
        for marker in sorted(tiers.markers_for(item.fixturenames)):
            item.add_marker(marker)
        name = item.path.name
        groups[item] = 'colcon' if name in COLCON_FILES else name
        if config.pluginmanager.hasplugin('xdist'):  # `colcon test` may run without it
            item.add_marker(pytest.mark.xdist_group(groups[item]))
    rank = {group: k for k, group in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(groups[item], len(rank)))  # stable: file order kept


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem):
    """Hold the test to its tier markers over its setup, call and teardown (tiers.install)."""
    tiers.enter(item.nodeid, {m.name for m in item.iter_markers() if m.name in tiers.MARKERS})
    try:
        yield
    finally:
        tiers.leave()


class RosHarness:
    """An rclpy Context + SingleThreadedExecutor; nodes added here are destroyed at teardown."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list = []

    def add(self, node_cls, **kwargs):
        node = node_cls(context=self.context, **kwargs)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name: str):
        """Add a plain helper node on this context: probes, service clients."""
        from rclpy.node import Node
        node = Node(name, context=self.context)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 30.0,
                   max_cycles: int = 10_000_000) -> bool:
        """Spin until ``predicate()`` is true, ``timeout`` wall seconds pass, or max_cycles."""
        deadline = time.monotonic() + timeout
        cycles = 0
        while not predicate():
            if time.monotonic() > deadline or cycles >= max_cycles:
                return False
            self.executor.spin_once(timeout_sec=0.05)
            cycles += 1
        return True

    def quiesce(self, nodes: list, guard: float = 600.0) -> None:
        """Spin until nothing of ``nodes`` is on its way or waiting to be taken.

        Counted, not timed: every writer of ``nodes`` is acknowledged by all its readers
        (``flush_writers``: the samples are in the readers' queues, another process's too), then
        one pass over the executor's work runs what is ready; done once a pass finds no
        message, request or response waiting. Timers may fall due in any pass: they run, and
        what they publish is not waited for (a periodic report is never done). A node taken off
        the executor publishes nothing more.
        """
        from rclpy.executors import TimeoutException
        from rclpy.timer import Timer
        from planar_arm_sim.ros.run import flush_writers
        deadline = time.monotonic() + guard
        while True:
            for node in nodes:
                late = flush_writers(node, node.publishers, max(deadline - time.monotonic(), 0))
                assert not late, f'{node.get_name()}: readers of {late} never took everything'

            def this_pass() -> bool:  # a new object each time: a new pass (one wait's snapshot)
                return False
            messages = False
            while True:
                try:
                    handler, entity, _ = self.executor.wait_for_ready_callbacks(
                        timeout_sec=0, condition=this_pass)
                except TimeoutException:
                    break
                handler()
                handler.result()  # raises what the callback raised
                messages |= not isinstance(entity, Timer)
            if not messages:
                return

    def call(self, client, request, timeout: float = 10.0):
        """Call a service and spin until the answer comes; fails the test on timeout."""
        assert client.wait_for_service(timeout_sec=timeout), f'{client.srv_name} not available'
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), f'{client.srv_name}: no answer'
        return future.result()

    def close(self) -> None:
        import rclpy
        self.executor.shutdown(timeout_sec=1.0)
        for node in reversed(self.nodes):
            try:
                node.destroy_node()
            except Exception:  # teardown must finish whatever a test left behind
                pass
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()


class ColconInstall:
    """A `colcon build` of this repo: ``prefix`` is install/planar_arm_sim.

    ``output``: what the README's stock-Jazzy block printed (test/stock_jazzy.py).
    """

    def __init__(self, prefix: Path, output: str = '') -> None:
        self.prefix = prefix
        self.output = output

    def executable(self, name: str) -> Path:
        return self.prefix / 'lib' / 'planar_arm_sim' / name

    def env(self) -> dict[str, str]:
        """Return what sourcing install/setup.bash provides: PYTHONPATH, AMENT_PREFIX_PATH."""
        py = f'python{sys.version_info.major}.{sys.version_info.minor}'
        env = dict(os.environ)
        env['PYTHONPATH'] = str(self.prefix / 'lib' / py / 'site-packages')
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(
            p for p in (str(self.prefix), os.environ.get('AMENT_PREFIX_PATH', '')) if p)
        env['PYTHONUNBUFFERED'] = '1'
        return env


# pytest-xdist may tear a module or session fixture down within its file and set it up again:
# the costly result is made once per test process and kept here.
BUILT: dict[str, ColconInstall] = {}


@pytest.fixture(scope='session')
def colcon_install(tmp_path_factory) -> ColconInstall:
    """Build the package with the venv's colcon into a temp dir, once per test process."""
    if 'colcon' not in BUILT:
        BUILT['colcon'] = _colcon_build(tmp_path_factory)
    return BUILT['colcon']


def _colcon_build(tmp_path_factory) -> ColconInstall:
    """Build as the README's stock-Jazzy block says, line by line (test/stock_jazzy.py)."""
    from test.stock_jazzy import run_block
    if not (VENV_BIN / 'colcon').is_file():
        pytest.fail(f'{VENV_BIN / "colcon"} missing: run `make venv` first')
    before = {d: (REPO / d).exists() for d in ('build', 'install', 'log')}
    proc, home = run_block(tmp_path_factory.mktemp('stock-jazzy'))
    assert proc.returncode == 0, f'the stock-Jazzy block failed:\n{proc.stdout}\n{proc.stderr}'
    assert 'Finished <<< planar_arm_sim' in proc.stdout, proc.stdout
    for d, existed in before.items():  # the build must not litter the source tree
        assert existed or not (REPO / d).exists(), f'colcon created {REPO / d}'
    return ColconInstall(home / 'ros2_ws' / 'install' / 'planar_arm_sim', proc.stdout)


@pytest.fixture(scope='session')
def ros_env() -> dict[str, str]:
    """Return the environment for subprocesses that talk ROS: same domain, loopback only."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture
def procs(tmp_path, ros_env) -> Iterator[Procs]:
    """Start the product's executables as processes (test/procs.py); teardown ends them all."""
    launcher = Procs(tmp_path, ros_env)
    try:
        yield launcher
    finally:
        launcher.close()


# A CPU burner spins until its parent (this test process) is gone: teardown ends it by PID, and
# one left behind by a killed test run ends by itself. No wall-clock limit: the load lasts as
# long as the tests that use it, however slowly they run.
BURNER = ('import os\nparent = os.getppid()\nwhile os.getppid() == parent:\n'
          '    for _ in range(100000):\n        pass\n')


@pytest.fixture(scope='module')
def cpu_load() -> Iterator[list]:
    """Run 2 x the core count of busy-looping processes of our own, for the tests of this module.

    Four on two cores: with the other worker's tests beside them, a load of 8-10, as loaded as
    the machines where wall-clock timeouts changed the physics.
    """
    import signal
    import subprocess
    procs = [subprocess.Popen([sys.executable, '-c', BURNER], start_new_session=True)
             for _ in range(2 * (os.cpu_count() or 1))]
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
        for p in procs:
            p.wait(timeout=30)
