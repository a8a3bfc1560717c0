"""`colcon build` of the repo into a temp directory, and `ros2 run`-style use of the result."""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parent.parent
VENV_BIN = REPO / '.venv' / 'bin'
COLCON = VENV_BIN / 'colcon'
PACKAGE = 'planar_arm_sim'
PY = f'python{sys.version_info.major}.{sys.version_info.minor}'
EXECUTABLES = ('planar_arm', 'plant', 'controller')
SHARE_FILES = ['package.xml', 'config/arm.yaml', 'urdf/planar_arm.urdf'] + [
    f'config/paper/fig{n}.yaml' for n in range(2, 9)]


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.pop('PYTHONPATH', None)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID='173',
               PYTHONDONTWRITEBYTECODE='1', **extra)
    return env


@pytest.fixture(scope='module')
def install_prefix(tmp_path_factory) -> Path:
    if not COLCON.is_file():
        pytest.fail(f'{COLCON} missing: run `make venv` first')
    tmp = tmp_path_factory.mktemp('colcon')
    before = {d: (REPO / d).exists() for d in ('build', 'install', 'log')}
    # --log-base is a global option (before the verb); cwd=tmp catches anything colcon drops there.
    cmd = [str(COLCON), '--log-base', str(tmp / 'log'), 'build', '--base-paths', str(REPO),
           '--build-base', str(tmp / 'build'), '--install-base', str(tmp / 'install')]
    proc = subprocess.run(cmd, cwd=tmp, env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f'colcon build failed:\n{proc.stdout}\n{proc.stderr}'
    assert f'Finished <<< {PACKAGE}' in proc.stdout, proc.stdout
    # The build must not litter the source tree.
    for d, existed in before.items():
        assert existed or not (REPO / d).exists(), f'colcon created {REPO / d}'
    return tmp / 'install' / PACKAGE


def _run_env(prefix: Path) -> dict[str, str]:
    """What sourcing install/setup.bash provides (the hooks PYTHONPATH and AMENT_PREFIX_PATH)."""
    ament = os.pathsep.join(p for p in (str(prefix), str(REPO / '.venv'),
                                        os.environ.get('AMENT_PREFIX_PATH', '')) if p)
    return _env(PYTHONPATH=str(prefix / 'lib' / PY / 'site-packages'), AMENT_PREFIX_PATH=ament)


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


def test_installed_package_is_the_one_used(install_prefix):
    # Otherwise the run below would silently exercise the editable source install in .venv.
    code = ('import planar_arm_sim, planar_arm_sim.presets as p; '
            'print(planar_arm_sim.__file__); print(p.share_dir())')
    proc = subprocess.run([str(VENV_BIN / 'python'), '-c', code], cwd=install_prefix,
                          env=_run_env(install_prefix), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    module_file, share = proc.stdout.split()
    assert Path(module_file).is_relative_to(install_prefix / 'lib'), module_file
    assert Path(share) == install_prefix / 'share' / PACKAGE


def test_installed_planar_arm_validates_fig4(install_prefix):
    script = install_prefix / 'lib' / PACKAGE / 'planar_arm'
    # ros2 run executes the file itself: its interpreter must be the venv's python.
    assert script.read_text(encoding='utf-8').splitlines()[0] == f'#!{VENV_BIN / "python"}'
    proc = subprocess.run([str(script), 'validate', '--preset', 'fig4', '--json'],
                          cwd=install_prefix, env=_run_env(install_prefix),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f'{proc.stdout}\n{proc.stderr}'
    result = json.loads(proc.stdout)
    assert result['accepted'] is True
    assert result['law'] == 'pd_desired_gravity'
