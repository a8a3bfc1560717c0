"""`colcon build` of the repo into a temp directory, and `ros2 run`-style use of the result."""

import json
import os
import re
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from planar_arm_sim.core.presets import URDF_PRESETS
from test.stock_jazzy import DONE, readme_block, run_block, UNDERLAY

pytestmark = [pytest.mark.slow, pytest.mark.process]  # colcon builds

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = REPO / '.venv' / 'bin'
PACKAGE = 'planar_arm_sim'
PY = f'python{sys.version_info.major}.{sys.version_info.minor}'
EXECUTABLES = ('planar_arm', 'plant', 'controller', 'recorder', 'arm')
# where `ros2 run planar_arm_sim planar_arm` finds it, in the workspace the README builds
PACKAGE_EXECUTABLE = '~/ros2_ws/install/planar_arm_sim/lib/planar_arm_sim/planar_arm'
SHARE_FILES = ['package.xml', 'config/arm.yaml', 'config/controllers.yaml',
               'urdf/planar_arm.urdf', 'urdf/planar_3link.urdf', 'urdf/arm_6dof.urdf',
               'launch/arm.launch.py', 'rviz/planar_arm.rviz',
               'README.md', 'docs/contract.md', 'docs/nodes.md', 'docs/urdf.md',
               'docs/node_graph.png', 'docs/reproduce/fig4.png',
               'docs/reproduce/reproduce.md'] + [
    f'config/paper/fig{n}.yaml' for n in range(2, 9)] + [
    f'config/urdf/{name}.yaml' for name in URDF_PRESETS]


@pytest.fixture(scope='module')
def install_prefix(colcon_install) -> Path:
    return colcon_install.prefix


def test_the_readme_stock_jazzy_block_ran_as_written(colcon_install):
    """The install under test is the block's (conftest.py): it ran to its last line."""
    lines = readme_block()
    assert lines[0] == f'source {UNDERLAY}' and lines[-1].startswith('ros2 launch ')
    order = [next(k for k, line in enumerate(lines) if line.startswith(start)) for start in (
        'mkdir -p ~/ros2_ws/src', 'rosdep install', 'colcon build', 'source install/setup.bash',
        'ros2 launch')]
    assert order == sorted(order), lines
    launch = colcon_install.prefix / 'share' / PACKAGE / 'launch' / 'arm.launch.py'
    assert f'{DONE}{launch}' in colcon_install.output.splitlines(), colcon_install.output[-2000:]


@pytest.mark.parametrize('line, says', [
    ('rosdep install --from-paths src -y', 'needs --from-paths src --ignore-src -y'),
    ('rosdep install --from-paths src --ignore-src -y --rosdistro', 'unexpected argument'),
    ('ros2 launch no_such_package arm.launch.py', 'no_such_package'),
])
def test_the_stand_ins_refuse_what_a_stock_jazzy_would_not_run(tmp_path, line, says):
    proc, _ = run_block(tmp_path, [f'source {UNDERLAY}', 'mkdir -p ~/ws/src && cd ~/ws', line])
    assert proc.returncode != 0 and says in proc.stderr, proc.stderr


@pytest.mark.parametrize('name', EXECUTABLES)
def test_executables_installed_where_ros2_run_looks(install_prefix, name):
    path = install_prefix / 'lib' / PACKAGE / name
    assert path.is_file(), path
    assert os.access(path, os.X_OK), f'{path} is not executable'


@pytest.mark.parametrize('rel', SHARE_FILES)
def test_share_files_installed(install_prefix, rel):
    assert (install_prefix / 'share' / PACKAGE / rel).is_file()


def test_ament_index_marker(install_prefix):
    marker = install_prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    assert marker.is_file()


def test_installed_package_is_the_one_used(install_prefix, colcon_install):
    # Otherwise the run below would silently exercise the editable source install in .venv.
    code = ('import planar_arm_sim, planar_arm_sim.core.presets as p; '
            'print(planar_arm_sim.__file__); print(p.share_dir())')
    proc = subprocess.run([str(VENV_BIN / 'python'), '-c', code], cwd=install_prefix,
                          env=colcon_install.env(), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    module_file, share = proc.stdout.split()
    assert Path(module_file).is_relative_to(install_prefix / 'lib'), module_file
    assert Path(share) == install_prefix / 'share' / PACKAGE


def test_installed_planar_arm_validates_fig4(install_prefix, colcon_install):
    script = install_prefix / 'lib' / PACKAGE / 'planar_arm'
    # ros2 run executes the file itself (the sh starter): the interpreter it starts must be the
    # one colcon built with, the venv's python.
    lines = script.read_text(encoding='utf-8').splitlines()
    assert lines[0] == '#!/bin/sh'
    assert f'python={VENV_BIN / "python"}' in lines
    proc = subprocess.run([str(script), 'validate', '--preset', 'fig4', '--json'],
                          cwd=install_prefix, env=colcon_install.env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f'{proc.stdout}\n{proc.stderr}'
    result = json.loads(proc.stdout)
    assert result['accepted'] is True
    assert result['law'] == 'pd_desired_gravity'


def test_colcon_test_runs_the_suite(colcon_install, tmp_path):
    # `colcon test` (ament_python: pytest in the package, pytest.ini's testpaths) finds test/;
    # one small selection here, the whole suite is `make test`.
    base = colcon_install.prefix.parent.parent
    cmd = [str(VENV_BIN / 'colcon'), '--log-base', str(tmp_path / 'log'), 'test',
           '--base-paths', str(base / 'src'), '--build-base', str(base / 'build'),
           '--install-base', str(base / 'install'), '--event-handlers', 'console_direct-',
           '--pytest-args', '-k', 'test_model and closed_form']
    env = dict(os.environ)
    env.pop('PYTHONPATH', None)
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, f'{proc.stdout}\n{proc.stderr}'
    report = (base / 'build' / PACKAGE / 'pytest.xml').read_text(encoding='utf-8')
    suite = ET.fromstring(report)
    suite = suite if suite.tag == 'testsuite' else suite.find('testsuite')
    tests, failures = int(suite.get('tests')), int(suite.get('failures'))
    assert tests > 0 and failures == 0 and int(suite.get('errors')) == 0, report[:2000]
    assert all('test_model' in c.get('classname', '') for c in suite.iter('testcase'))


def test_a_symlink_install_runs_from_the_source_tree(tmp_path):
    """`colcon build --symlink-install`: the executables run, the package imports the sources."""
    lines = [line.replace('colcon build', 'colcon build --symlink-install')
             for line in readme_block() if not line.startswith('ros2 launch')]
    lines.append(f'{PACKAGE_EXECUTABLE} validate --preset fig4 && python3 -c "import '
                 'planar_arm_sim.controllers.laws as m; print(m.__file__)"')
    proc, home = run_block(tmp_path, lines)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert 'ACCEPTED: pd_desired_gravity' in proc.stdout
    laws = Path(proc.stdout.splitlines()[-1])
    assert laws.resolve() == (home / 'ros2_ws' / 'src' / PACKAGE / 'controllers' / 'laws.py')


def installed_paths_named(text: str) -> set[str]:
    """Return the paths under share/planar_arm_sim that a page names.

    Written out, or as $VAR/... of a variable set to
    ``$(ros2 pkg prefix planar_arm_sim)/share/planar_arm_sim[/...]``.
    """
    share = f'share/{PACKAGE}'
    found = set(re.findall(rf'(?<!\w){share}((?:/[\w.<>-]+)*)', text))
    for var, sub in re.findall(
            rf'^(\w+)=\$\(ros2 pkg prefix {PACKAGE}\)/{share}((?:/[\w.-]+)*)$', text, re.M):
        found |= {sub + rest for rest in re.findall(rf'\${var}((?:/[\w.-]+)+)', text)}
    return {p.lstrip('/') for p in found}


def test_installed_paths_named_are_found():
    text = ('CFG=$(ros2 pkg prefix planar_arm_sim)/share/planar_arm_sim/config\n'
            'x --params-file $CFG/paper/fig4.yaml; y share/planar_arm_sim/rviz/a.rviz')
    assert installed_paths_named(text) == {'config', 'config/paper/fig4.yaml', 'rviz/a.rviz'}


def test_every_installed_path_the_docs_name_is_installed(install_prefix):
    """What a stock-Jazzy user pastes from the README and docs/ exists in the install."""
    pages = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]
    named = {(page.name, path) for page in pages
             for path in installed_paths_named(page.read_text(encoding='utf-8'))
             if '<' not in path}  # a placeholder (<preset>) names no one file
    assert len(named) >= 8, named
    missing = [(page, path) for page, path in sorted(named)
               if not (install_prefix / 'share' / PACKAGE / path).exists()]
    assert not missing, missing
