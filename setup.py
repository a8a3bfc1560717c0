from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'planar_arm_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    # One sub-package per layer (tools -> nodes -> closed_loop -> controllers -> arm).
    # controllers/ sits at the top of the repo (ROS-free control math) and installs as
    # planar_arm_sim.controllers. find_packages: the layers and their sub-packages.
    packages=[PACKAGE] + [f'{PACKAGE}.{sub}' for sub in find_packages(PACKAGE)]
    + [f'{PACKAGE}.controllers'],
    package_dir={PACKAGE: PACKAGE, f'{PACKAGE}.controllers': 'controllers'},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        # the contract ships with the code: README (model, conventions, topics, parameters,
        # launch arguments) and its pictures, beside package.xml
        (f'share/{PACKAGE}', ['package.xml', 'README.md']),
        (f'share/{PACKAGE}/docs', ['docs/node_graph.png']),
        (f'share/{PACKAGE}/docs/reproduce',
         sorted(glob('docs/reproduce/*.png')) + ['docs/reproduce/reproduce.md']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/paper', glob('config/paper/*.yaml')),
        (f'share/{PACKAGE}/urdf', glob('urdf/*.urdf')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        (f'share/{PACKAGE}/rviz', glob('rviz/*.rviz')),
    ],
    # What runs: the math, the recorder and analyze (rosbags), the check of MCAP bags and
    # reindex (mcap), the figures (matplotlib). rclpy and the message packages come from ROS
    # (package.xml) or the ros-jazzy-* wheels (requirements.txt); dask.distributed only for
    # `planar_arm sweep --scheduler`.
    install_requires=['setuptools', 'numpy', 'scipy', 'pyyaml', 'matplotlib', 'rosbags',
                      'mcap'],
    extras_require={'distributed': ['dask[distributed]']},
    zip_safe=True,
    # No real maintainer address can be given here (see package.xml): a reserved .invalid
    # domain rather than an invented one.
    maintainer='planar_arm_sim maintainers',
    maintainer_email='maintainers@planar-arm-sim.invalid',
    description='Planar two-link arm and four nonlinear set-point controllers as ROS 2 nodes',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'planar_arm = planar_arm_sim.tools.cli:main',
            'plant = planar_arm_sim.nodes.plant_node:main',
            'controller = planar_arm_sim.nodes.controller_node:main',
            'recorder = planar_arm_sim.nodes.recorder:main',
            'arm = planar_arm_sim.nodes.composed:main',
        ],
    },
)
