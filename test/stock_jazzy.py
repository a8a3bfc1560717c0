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
import subprocess
import sys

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


STAND_INS = r'''
set -e
git() {
    [ "$1" = clone ] && [ $# -eq 3 ] || { echo "git stand-in: only 'git clone REPO DIR'" >&2; return 2; }
    "$PYTHON" "$COPY_TREE" "$2" "$3"
}
rosdep() {
    [ "$1" = install ] || { echo "rosdep stand-in: only 'rosdep install'" >&2; return 2; }
    shift
    local from='' ignore='' yes=''
    while [ $# -gt 0 ]; do
        case "$1" in
            --from-paths) from="$2"; shift 2 ;;
            --ignore-src) ignore=1; shift ;;
            -y) yes=1; shift ;;
            *) echo "rosdep stand-in: unexpected argument $1" >&2; return 2 ;;
        esac
    done
    [ "$from" = src ] && [ -n "$ignore" ] && [ -n "$yes" ] || {
        echo "rosdep stand-in: needs --from-paths src --ignore-src -y" >&2; return 2; }
    "$PYTHON" -c 'import sys, pathlib, xml.etree.ElementTree as ET
found = [ET.parse(p).getroot().findtext("name") for p in pathlib.Path("src").rglob("package.xml")]
sys.exit(0 if found else "rosdep stand-in: no package.xml under src")'
}
ros2() {
    [ "$1" = launch ] && [ $# -ge 3 ] || { echo "ros2 stand-in: only 'ros2 launch PKG FILE'" >&2; return 2; }
    "$PYTHON" -c 'import sys, pathlib
from ament_index_python.packages import get_package_share_directory
path = pathlib.Path(get_package_share_directory(sys.argv[1])) / "launch" / sys.argv[2]
sys.exit(f"ros2 launch: no {path}") if not path.is_file() else print(sys.argv[3] + str(path))' \
        "$2" "$3" "$DONE"
}
'''

COPY_TREE = r'''
import os, shutil, subprocess, sys
from pathlib import Path
src, dst = Path(sys.argv[1]), Path(sys.argv[2]).resolve()
names = subprocess.run(['git', '-C', str(src), 'ls-files', '-z', '--cached', '--others',
                        '--exclude-standard'], check=True, capture_output=True).stdout
for name in filter(None, names.decode().split('\0')):
    (dst / name).parent.mkdir(parents=True, exist_ok=True)
    if (src / name).is_symlink():  # as git checks one out
        os.symlink(os.readlink(src / name), dst / name)
    elif (src / name).is_file():
        shutil.copy2(src / name, dst / name)
'''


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
    (tmp / 'copy_tree.py').write_text(COPY_TREE)
    script = STAND_INS + '\n'.join(
        line.replace(UNDERLAY, str(underlay)).replace(CLONE, f'git clone {REPO}')
        for line in lines) + '\n'
    env = {k: v for k, v in os.environ.items()
           if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH')}
    env.update(HOME=str(home), PYTHON=sys.executable, COPY_TREE=str(tmp / 'copy_tree.py'),
               DONE=DONE, PATH=os.pathsep.join(p for p in env.get('PATH', '').split(os.pathsep)
                                               if not p.startswith(str(VENV))))
    proc = subprocess.run(['bash', '-c', script], cwd=home, env=env, capture_output=True,
                          text=True, timeout=600)
    return proc, home
