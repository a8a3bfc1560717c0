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
import shutil
import subprocess
import sys

import pytest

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
    # pip builds the wheel inside the source tree (build/bdist...): from a copy of the tracked
    # files, so a build running beside this one (another worker, colcon) shares no directory.
    source = venv.parent / 'source'
    tracked = subprocess.run(['git', 'ls-files', '-z'], cwd=REPO, capture_output=True,
                             check=True, timeout=60).stdout.decode().split('\0')
    for name in filter(None, tracked):
        if (REPO / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, source / name)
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
    for module in ('pytest', 'hypothesis', 'pinocchio', 'mcap_ros2'):
        proc = subprocess.run([str(runtime_venv / 'bin' / 'python'), '-c', f'import {module}'],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode != 0, f'{module} is in the runtime venv'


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
                  'tqdm': 'python3-tqdm'}
OPTIONAL = {'distributed', 'dask'}  # planar_arm sweep --scheduler: the `distributed` extra


def imported_top_level() -> set[str]:
    import ast
    names = set()
    for path in list((REPO / 'planar_arm_sim').glob('*.py')) + list(
            (REPO / 'controllers').glob('*.py')):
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
            pypi = {'yaml': 'pyyaml'}.get(module, module)
            assert f'\n{pypi}==' in '\n' + requirements, f'requirements.txt lacks {pypi}'
