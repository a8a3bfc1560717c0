"""ament_flake8 style over the package, the control math, the launch file and the tests.

99 columns, single quotes (flake8-quotes); docstrings: test_pep257.py.
"""

from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.linter

REPO = Path(__file__).resolve().parent.parent


def test_flake8_is_clean():
    proc = subprocess.run(
        [sys.executable, '-m', 'flake8', 'planar_arm_sim', 'controllers', 'launch', 'test',
         'setup.py'],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f'flake8 found problems:\n{proc.stdout}{proc.stderr}'


def test_the_style_plugins_are_active():
    # without them the check above would pass silently
    proc = subprocess.run([sys.executable, '-m', 'flake8', '--version'], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'flake8-quotes' in proc.stdout, proc.stdout
