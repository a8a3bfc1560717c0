"""The README's "Build on a stock Jazzy" block, run as written in a temporary home.

Each line runs in bash, in order, unchanged. What a stock Jazzy machine has and this one does
not is stood in for, and each stand-in checks what it was asked:

- ``/opt/ros/jazzy/setup.bash``: the venv's ROS 2 wheels (rclpy, the messages, the ament
  index), colcon and Python on the PATH;
- ``git clone <this repo> DIR``: a copy of this working tree's files (tracked and untracked,
  not ignored): the tree under test, committed or not;
- ``rosdep install``: the arguments must be the ones rosdep needs for a workspace
  (``--from-paths src``, ``--ignore-src``, ``-y``) and every package.xml under src parse;
  test_requirements_venv.py checks that each import has its key;
- ``ros2 launch PACKAGE FILE``: the launch file must be where ros2 launch looks for it, through
  the ament index the sourced workspace set up (test_launch.py runs the file itself against
  this install).

``colcon build`` and ``source install/setup.bash`` are the real ones.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

REPO = Path(__file__).resolve().parent.parent
VENV = Path(sys.executable).parent.parent
SECTION = '## Build on a stock Jazzy'
UNDERLAY = '/opt/ros/jazzy/setup.bash'
CLONE = 'git clone <this repo>'
DONE = 'stock-jazzy: launch file found at '


def readme_block(text: str | None = None) -> list[str]:
    """Return the command lines of the README's stock-Jazzy block (comments stripped)."""
    text = (REPO / 'README.md').read_text(encoding='utf-8') if text is None else text
    section = text.split(SECTION, 1)[1].split('\n## ', 1)[0]
    block = re.search(r'```sh\n(.*?)```', section, re.S).group(1)
    return [line.split('  #', 1)[0].rstrip() for line in block.splitlines() if line.strip()]


STAND_INS = Path(__file__).with_name('stock_jazzy_stand_ins.sh')


def clone(source: str, target: str) -> None:
    """``git clone``'s stand-in: this working tree's files, symlinks as links."""
    src, dst = Path(source), Path(target).resolve()
    names = subprocess.run(['git', '-C', str(src), 'ls-files', '-z', '--cached', '--others',
                            '--exclude-standard'], check=True, capture_output=True).stdout
    for name in filter(None, names.decode().split('\0')):
        (dst / name).parent.mkdir(parents=True, exist_ok=True)
        if (src / name).is_symlink():  # as git checks one out
            os.symlink(os.readlink(src / name), dst / name)
        elif (src / name).is_file():
            shutil.copy2(src / name, dst / name)


def rosdep(paths: str) -> None:
    """``rosdep install``'s stand-in, past its arguments: every package.xml must parse."""
    found = [ET.parse(p).getroot().findtext('name') for p in Path(paths).rglob('package.xml')]
    if not found:
        sys.exit(f'rosdep stand-in: no package.xml under {paths}')


def launch(package: str, name: str) -> None:
    """``ros2 launch``'s stand-in: find the file where ros2 launch looks, through the index."""
    from ament_index_python.packages import get_package_share_directory
    path = Path(get_package_share_directory(package)) / 'launch' / name
    if not path.is_file():
        sys.exit(f'ros2 launch: no {path}')
    print(f'{DONE}{path}')


def run_block(tmp: Path, lines: list[str] | None = None) -> tuple[subprocess.CompletedProcess,
                                                                  Path]:
    """Run the block in a home of its own under ``tmp``; return the result and the home."""
    lines = readme_block() if lines is None else lines
    home = tmp / 'home'
    home.mkdir()
    underlay = tmp / 'opt-ros-jazzy' / 'setup.bash'
    underlay.parent.mkdir()
    underlay.write_text(f'export PATH={VENV / "bin"}:$PATH\n'
                        f'export AMENT_PREFIX_PATH={VENV}\nexport ROS_DISTRO=jazzy\n')
    script = STAND_INS.read_text(encoding='utf-8') + '\n'.join(
        line.replace(UNDERLAY, str(underlay)).replace(CLONE, f'git clone {REPO}')
        for line in lines) + '\n'
    env = {k: v for k, v in os.environ.items()
           if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH')}
    path = [p for p in env.get('PATH', '').split(os.pathsep) if not p.startswith(str(VENV))]
    env.update(HOME=str(home), PYTHON=sys.executable, STOCK_JAZZY=__file__,
               PATH=os.pathsep.join(path))  # the venv comes in with the underlay
    proc = subprocess.run(['bash', '-c', script], cwd=home, env=env, capture_output=True,
                          text=True, timeout=600)
    return proc, home


if __name__ == '__main__':
    {'clone': clone, 'rosdep': rosdep, 'launch': launch}[sys.argv[1]](*sys.argv[2:])
