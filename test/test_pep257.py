"""Docstrings, pep257 style: what ament_flake8's flake8-docstrings checks in a ROS workspace.

pydocstyle with the pep257 convention and ament's ignore list (D100-D107, D203, D212, D404).
ament_pep257 itself also selects D213 (a multi-line summary on the second line); that layout is
not this repository's.
"""

from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.linter

REPO = Path(__file__).resolve().parent.parent
AMENT_IGNORE = 'D100,D101,D102,D103,D104,D105,D106,D107,D203,D212,D404'
PATHS = ['planar_arm_sim', 'controllers', 'launch', 'test', 'setup.py']


def test_docstrings_follow_pep257():
    proc = subprocess.run(
        [sys.executable, '-m', 'pydocstyle', '--convention=pep257', f'--add-ignore={AMENT_IGNORE}',
         r'--match=.*\.py', *PATHS], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f'pydocstyle found problems:\n{proc.stdout}{proc.stderr}'


def test_a_bad_docstring_is_found(tmp_path):
    # the check has power: a summary without a period, not in the imperative mood
    bad = tmp_path / 'bad.py'
    bad.write_text('def f():\n    """The thing"""\n')
    proc = subprocess.run(
        [sys.executable, '-m', 'pydocstyle', '--convention=pep257', f'--add-ignore={AMENT_IGNORE}',
         str(bad)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and 'D400' in proc.stdout and 'D401' in proc.stdout, proc.stdout
