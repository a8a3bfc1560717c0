"""The suite's tiers (test/tiers.py): markers registered, and the guard that holds them."""

import configparser
from pathlib import Path
import subprocess
import sys

import pytest

from test import tiers

REPO = Path(__file__).resolve().parent.parent


def test_the_tier_markers_are_registered_strictly():
    ini = configparser.ConfigParser()
    ini.read(REPO / 'pytest.ini')
    registered = dict(line.split(':', 1) for line in
                      ini['pytest']['markers'].strip().splitlines())
    assert {k.strip(): v.strip() for k, v in registered.items()} == tiers.MARKERS
    assert '--strict-markers' in ini['pytest']['addopts'].split()
    assert {m for ms in tiers.FIXTURE_MARKERS.values() for m in ms} | tiers.MAY_START_PROCESSES \
        <= set(tiers.MARKERS)


def test_make_test_fast_selects_the_fast_tier():
    makefile = (REPO / 'Makefile').read_text()
    assert f"-m '{tiers.FAST}'" in makefile
    assert 'make test\n' in (REPO / '.ci' / 'run').read_text()


def test_an_unmarked_test_may_not_start_a_process():
    with pytest.raises(tiers.TierError, match='starts a process .* is not marked linter or '
                                              'process'):
        subprocess.run([sys.executable, '-c', 'pass'], check=True)


def test_an_unmarked_test_may_not_initialise_rclpy():
    import rclpy
    context = rclpy.Context()
    with pytest.raises(tiers.TierError, match='initialises an rclpy Context but is not marked '
                                              'ros'):
        rclpy.init(context=context)
    assert not context.ok()


@pytest.mark.process
def test_a_process_test_may_start_a_process():
    assert subprocess.run([sys.executable, '-c', 'pass']).returncode == 0


def test_a_fixture_marks_its_tests(request, ros):
    assert {'ros'} <= {m.name for m in request.node.iter_markers()}
    assert tiers.markers_for(['ros', 'procs', 'tmp_path']) == {'ros', 'process'}
    assert tiers.markers_for(['bench']) == {'process', 'slow'}


@pytest.mark.process
def test_each_file_runs_whole_on_one_worker(tmp_path):
    # The suite's `--dist loadgroup` with the conftest's xdist_group per file: a file's tests,
    # its module fixtures included, stay on one worker (the marks must reach the scheduler).
    (tmp_path / 'pytest.ini').write_text('[pytest]\n')  # not the suite's
    (tmp_path / 'conftest.py').write_text(
        'import pytest\n\n\n'
        '@pytest.hookimpl(tryfirst=True)\n'
        'def pytest_collection_modifyitems(items):\n'
        '    for item in items:\n'
        '        item.add_marker(pytest.mark.xdist_group(item.path.name))\n')
    for name in ('a', 'b'):
        (tmp_path / f'test_{name}.py').write_text(
            'import os\n\n\n' + ''.join(
                f'def test_{i}():\n'
                f'    with open({str(tmp_path / "ran")!r}, "a") as f:\n'
                f'        f.write("{name} " + os.environ["PYTEST_XDIST_WORKER"] + "\\n")\n\n\n'
                for i in range(6)))
    proc = subprocess.run([sys.executable, '-m', 'pytest', '-p', 'no:cacheprovider', '-q',
                           '-n', '2', '--dist', 'loadgroup', '-c', str(tmp_path / 'pytest.ini'),
                           str(tmp_path)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    workers: dict[str, set[str]] = {}
    for line in (tmp_path / 'ran').read_text().splitlines():
        name, worker = line.split()
        workers.setdefault(name, set()).add(worker)
    assert sorted(workers) == ['a', 'b']
    assert all(len(w) == 1 for w in workers.values()), workers


@pytest.mark.process
def test_the_suite_runs_without_xdist_and_pytest_timeout():
    """`colcon test` may run pytest without either plugin: the suite still collects and runs."""
    proc = subprocess.run([sys.executable, '-m', 'pytest', '-p', 'no:cacheprovider', '-q',
                           '-p', 'no:xdist', '-p', 'no:timeout', 'test/test_limits.py'],
                          cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert ' passed' in proc.stdout and 'error' not in proc.stdout.lower(), proc.stdout[-2000:]
