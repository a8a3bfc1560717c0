"""A venv built from requirements.txt alone (+ this package, --no-deps) runs what users run.

The nodes in closed loop, the recorder and ``planar_arm analyze`` (with its figure): if a runtime
dependency were only in requirements-dev.txt, this is where it would show. Slow (a venv and a pip
install from the local cache, about 1-2 minutes).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import subprocess
import sys

import pytest

from test.stock_jazzy import clone

REPO = Path(__file__).resolve().parent.parent
PIP_TIMEOUT_S = 1200


# pytest-xdist may tear a module or session fixture down within its file and set it up again:
# the costly result is made once per test process and kept here.
BUILT: dict[str, Path] = {}


@pytest.fixture(scope='module')
def runtime_venv(tmp_path_factory) -> Path:
    if 'venv' not in BUILT:
        BUILT['venv'] = _runtime_venv(tmp_path_factory)
    return BUILT['venv']


def _runtime_venv(tmp_path_factory) -> Path:
    venv = tmp_path_factory.mktemp('runtime') / 'venv'
    subprocess.run([sys.executable, '-m', 'venv', str(venv)], check=True, timeout=300)
    py = venv / 'bin' / 'python'
    pip = [str(py), '-m', 'pip', 'install', '--quiet', '--disable-pip-version-check',
           '--no-compile']
    # pip builds the wheel inside the source tree (build/bdist...): from a copy of the tree's
    # files, so a build running beside this one (another worker, colcon) shares no directory.
    source = venv.parent / 'source'
    clone(str(REPO), str(source))
    for args in (['-r', str(REPO / 'requirements.txt')], ['--no-deps', str(source)]):
        proc = subprocess.run(pip + args, capture_output=True, text=True, timeout=PIP_TIMEOUT_S,
                              env={k: v for k, v in os.environ.items() if k != 'PYTHONPATH'})
        assert proc.returncode == 0, f'pip install {args} failed:\n{proc.stderr[-3000:]}'
    return venv


def venv_env(venv: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'VIRTUAL_ENV')}
    env['AMENT_PREFIX_PATH'] = str(venv)  # the wheels' ament index, and nothing else
    env['PATH'] = f'{venv / "bin"}{os.pathsep}{env.get("PATH", "")}'
    env['PYTHONUNBUFFERED'] = '1'
    return env


def test_runtime_venv_has_no_test_tools(runtime_venv):
    # otherwise the runs below could lean on a dev-only package
    for module in ('pytest', 'hypothesis', 'mcap_ros2'):
        proc = subprocess.run([str(runtime_venv / 'bin' / 'python'), '-c', f'import {module}'],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode != 0, f'{module} is in the runtime venv'


def test_runtime_venv_builds_the_example_arms(runtime_venv, tmp_path):
    # Pinocchio is a runtime dependency: requirements.txt alone builds a URDF arm
    code = ('from planar_arm_sim.arm.urdf_model import UrdfArm; '
            'from planar_arm_sim.core.presets import share_dir; '
            "print(*(UrdfArm(share_dir() / 'urdf' / name).n "
            "for name in ('planar_3link.urdf', 'arm_6dof.urdf')))")
    proc = subprocess.run([str(runtime_venv / 'bin' / 'python'), '-c', code], cwd=tmp_path,
                          env=venv_env(runtime_venv), capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['3', '6'], proc.stdout


def test_runtime_venv_runs_nodes_recorder_and_analyze(runtime_venv, tmp_path):
    env = venv_env(runtime_venv)
    bin_ = runtime_venv / 'bin'
    bag = tmp_path / 'bag'
    demo = subprocess.run(
        [str(bin_ / 'planar_arm'), 'demo', '--duration', '0.4', '--record', str(bag),
         '--domain-id', os.environ['ROS_DOMAIN_ID']],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    out = demo.stdout + demo.stderr
    assert demo.returncode == 0, out
    steps = re.search(r'demo: (\d+) lockstep steps', demo.stdout)
    assert steps and int(steps.group(1)) >= 400, out
    assert "'plant': 0" in demo.stdout and "'controller': 0" in demo.stdout, out
    assert "'recorder': 0" in demo.stdout, out
    assert (bag / 'metadata.yaml').is_file()
    plot = tmp_path / 'run.png'
    analyze = subprocess.run(
        [str(bin_ / 'planar_arm'), 'analyze', str(bag), '--json', '--plot', str(plot)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert analyze.returncode == 0, analyze.stdout + analyze.stderr
    result = json.loads(analyze.stdout)
    # the states of the run are in the bag (the recorder may miss the very first ones: volatile)
    assert result['t_final'] >= 0.4 - 1e-9 and result['samples'] >= 300
    assert plot.is_file() and plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    # the executables are the venv's own, not the dev venv's: a wheel's sh starter runs the
    # python3 beside it
    lines = (bin_ / 'plant').read_text().splitlines()
    assert lines[0] == '#!/bin/sh' and 'python="${0%/*}/python3"' in lines
    assert os.access(bin_ / 'python3', os.X_OK)


# --- the same, statically: every import has its entry where each installer looks ------------

ROS_PACKAGES = ('rclpy', 'rcl_interfaces', 'rosgraph_msgs', 'sensor_msgs', 'std_msgs', 'std_srvs',
                'diagnostic_msgs', 'geometry_msgs', 'ament_index_python')
PYPI_TO_ROSDEP = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
                  'matplotlib': 'python3-matplotlib', 'rosbags': 'python3-rosbags-pip',
                  'tqdm': 'python3-tqdm', 'pinocchio': 'pinocchio',
                  # no key of its own: the key of its ROS 2 decoder installs it with pip
                  'mcap': 'mcap-ros2-support'}
# the import's name where the PyPI package has another
PYPI_NAMES = {'yaml': 'pyyaml', 'pinocchio': 'pin'}
OPTIONAL = {'distributed', 'dask'}  # planar_arm sweep --scheduler: the `distributed` extra


def imported_top_level() -> set[str]:
    import ast
    names = set()
    for path in list((REPO / 'planar_arm_sim').rglob('*.py')) + list(
            (REPO / 'controllers').rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - {'planar_arm_sim', '__future__'}


def test_every_runtime_import_is_declared_for_pip_and_rosdep():
    import xml.etree.ElementTree as ET
    used = imported_top_level()
    requirements = (REPO / 'requirements.txt').read_text(encoding='utf-8').lower()
    deps = {e.text for e in ET.parse(REPO / 'package.xml').getroot().iter('exec_depend')}
    unknown = used - set(ROS_PACKAGES) - set(PYPI_TO_ROSDEP) - OPTIONAL
    assert not unknown, f'imports with no known declaration: {unknown}'
    for name in used & set(ROS_PACKAGES):
        assert name in deps, f'package.xml lacks <exec_depend>{name}</exec_depend>'
        if name != 'ament_index_python':  # part of the ament index wheels rclpy pulls in
            wheel = 'ros-jazzy-' + name.replace('_', '-')
            assert wheel in requirements, f'requirements.txt lacks {wheel}'
    for module, key in PYPI_TO_ROSDEP.items():
        if module in used:
            assert key in deps, f'package.xml lacks <exec_depend>{key}</exec_depend>'
            pypi = PYPI_NAMES.get(module, module)
            assert f'\n{pypi}==' in '\n' + requirements, f'requirements.txt lacks {pypi}'


# What the tests need, where `colcon test` after `rosdep install` and `make test` look for it:
# each import of test/ (pip name, rosdep key), and the tools and plugins the suite runs.
TEST_IMPORTS = {'pytest': ('pytest', 'python3-pytest'),
                'hypothesis': ('hypothesis', 'python3-hypothesis'),
                'pinocchio': ('pin', 'pinocchio'),
                'mcap_ros2': ('mcap-ros2-support', 'mcap-ros2-support'),
                'PIL': ('pillow', 'python3-pil'),
                'urdf_parser_py': ('urdfdom-py', 'urdfdom_py')}
TEST_TOOLS = {'pytest-xdist': 'python3-pytest-xdist', 'pytest-timeout': 'python3-pytest-timeout',
              'flake8': 'python3-flake8', 'flake8-quotes': 'python3-flake8-quotes',
              'flake8-docstrings': 'python3-flake8-docstrings', 'pydocstyle': 'pydocstyle',
              'colcon-common-extensions': 'python3-colcon-common-extensions'}
OPTIONAL_IN_TESTS = {'distributed'}  # test_sweep.py: skipped with its reason when absent


def imports_of_tests() -> set[str]:
    import ast
    names = set()
    for path in (REPO / 'test').glob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - {'planar_arm_sim', 'test', '__future__'}


def test_every_test_dependency_is_declared_for_pip_and_rosdep():
    import ast
    import xml.etree.ElementTree as ET
    root = ET.parse(REPO / 'package.xml').getroot()
    deps = {e.text for e in root.iter('test_depend')}
    runtime = {e.text for e in root.iter('exec_depend')}
    dev = ''.join((REPO / name).read_text(encoding='utf-8').lower()  # -r requirements.txt
                  for name in ('requirements-dev.txt', 'requirements.txt'))
    used = imports_of_tests()
    unknown = used - set(TEST_IMPORTS) - set(ROS_PACKAGES) - set(PYPI_TO_ROSDEP)
    assert not unknown, f'test imports with no known declaration: {unknown}'
    for name in used & set(ROS_PACKAGES) | used & set(PYPI_TO_ROSDEP):
        key = PYPI_TO_ROSDEP.get(name, name)
        assert key in runtime | deps, f'package.xml lacks <test_depend>{key}</test_depend>'
    needed = [TEST_IMPORTS[name] for name in used & set(TEST_IMPORTS)] + list(TEST_TOOLS.items())
    for pypi, key in needed:  # a test_depend, or an exec_depend the nodes need too
        assert key in deps | runtime, f'package.xml lacks <test_depend>{key}</test_depend>'
        assert f'\n{pypi.lower()}==' in '\n' + dev, f'requirements-dev.txt lacks {pypi}'
    for path in (REPO / 'test').glob('*.py'):  # an optional module: importorskip alone
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [
                    node.module or '']
                assert not {n.split('.')[0] for n in names} & OPTIONAL_IN_TESTS, (
                    f'{path.name}:{node.lineno} imports an optional module: use '
                    'pytest.importorskip(name, reason=...)')
