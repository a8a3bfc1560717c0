from glob import glob

import os
import shlex
import sys

from setuptools import find_packages, setup
from setuptools.command.develop import develop
# setuptools' own distutils (it provides the module on Python 3.12, which has none)
from distutils.command.build_scripts import build_scripts  # noqa: I100

PACKAGE = 'planar_arm_sim'
# the executables (scripts/; planar_arm_sim/tools/entry.py runs each)
EXECUTABLES = ('planar_arm', 'plant', 'controller', 'recorder', 'arm')
INTERPRETER_LINE = 'python="${0%/*}/python3"\n'


class BuildScripts(build_scripts):
    """Write the building interpreter into the sh starters, as setuptools does into shebangs.

    A wheel's build names no absolute interpreter ('python'): the starter then keeps the
    python3 beside it (the environment's bin/ the wheel installs into).
    """

    def copy_scripts(self):
        outfiles, updated = super().copy_scripts()
        if os.path.isabs(self.executable):
            for path in outfiles:
                with open(path, encoding='utf-8') as f:
                    text = f.read()
                with open(path, 'w', encoding='utf-8') as f:
                    f.write(text.replace(INTERPRETER_LINE,
                                         f'python={shlex.quote(self.executable)}\n', 1))
        return outfiles, updated


class Develop(develop):
    """`colcon build --symlink-install` (setup.py develop): the sh starters as they are.

    The starter also parses as Python, so develop would write a pkg_resources wrapper that runs
    it as Python, without the blocked signals, and stops where pkg_resources cannot resolve
    every installed requirement. Here each is written with the building interpreter instead.
    """

    def install_script(self, dist, script_name, script_text, dev_path=None):
        text = script_text.replace(INTERPRETER_LINE, f'python={shlex.quote(sys.executable)}\n', 1)
        self.write_script(script_name, text.encode('utf-8'), 'b')


setup(
    name=PACKAGE,
    version='0.1.0',
    # One sub-package per layer (tools -> ros -> core -> closed_loop -> controllers -> arm).
    # controllers/ sits at the top of the repo (ROS-free control math) and installs as
    # planar_arm_sim.controllers through the symlink planar_arm_sim/controllers: one tree,
    # which `colcon build --symlink-install` links as it is (find_packages follows the link).
    packages=[PACKAGE] + [f'{PACKAGE}.{sub}' for sub in find_packages(PACKAGE)],
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        # the docs ship with the code: the README (interfaces), docs/ (the contract and the
        # other pages) and their pictures, beside package.xml
        (f'share/{PACKAGE}', ['package.xml', 'README.md']),
        (f'share/{PACKAGE}/docs', sorted(glob('docs/*.md')) + ['docs/node_graph.png']),
        (f'share/{PACKAGE}/docs/reproduce',
         sorted(glob('docs/reproduce/*.png')) + ['docs/reproduce/reproduce.md']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/paper', glob('config/paper/*.yaml')),
        (f'share/{PACKAGE}/config/urdf', glob('config/urdf/*.yaml')),
        (f'share/{PACKAGE}/urdf', glob('urdf/*.urdf')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        (f'share/{PACKAGE}/rviz', glob('rviz/*.rviz')),
    ],
    # What runs: the math, the recorder and analyze (rosbags), the check of MCAP bags and
    # reindex (mcap), the figures (matplotlib), a URDF arm's dynamics (pin: Pinocchio). rclpy
    # and the message packages come from ROS (package.xml) or the ros-jazzy-* wheels
    # (requirements.txt); dask.distributed only for `planar_arm sweep --scheduler`.
    install_requires=['setuptools', 'numpy', 'scipy', 'pyyaml', 'matplotlib', 'rosbags',
                      'mcap', 'tqdm', 'pin'],
    extras_require={'distributed': ['dask[distributed]']},
    zip_safe=True,
    # No real maintainer address can be given here (see package.xml): a reserved .invalid
    # domain rather than an invented one.
    maintainer='planar_arm_sim maintainers',
    maintainer_email='maintainers@planar-arm-sim.invalid',
    description='Planar two-link arm and four nonlinear set-point controllers as ROS 2 nodes',
    license='Apache-2.0',
    tests_require=['pytest'],
    # The executables (lib/planar_arm_sim/ for ros2 run; bin/ in a venv): one sh starter under
    # five names, not console_scripts, whose python shebang lets a signal during start-up end in
    # a traceback (planar_arm_sim/tools/entry.py).
    scripts=[f'scripts/{name}' for name in EXECUTABLES],
    cmdclass={'build_scripts': BuildScripts, 'develop': Develop},
)
