"""ament_flake8 style (99 columns, single quotes) over the package, the control math, the tests."""

from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parent.parent


def test_flake8_is_clean():
    proc = subprocess.run(
        [sys.executable, '-m', 'flake8', 'planar_arm_sim', 'controllers', 'test', 'setup.py'],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f'flake8 found problems:\n{proc.stdout}{proc.stderr}'
