from glob import glob

from setuptools import setup

PACKAGE = 'planar_arm_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    # controllers/ sits at the top of the repo (ROS-free control math) and installs as
    # planar_arm_sim.controllers.
    packages=[PACKAGE, f'{PACKAGE}.controllers'],
    package_dir={PACKAGE: PACKAGE, f'{PACKAGE}.controllers': 'controllers'},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/paper', glob('config/paper/*.yaml')),
        (f'share/{PACKAGE}/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'pyyaml'],
    extras_require={'figures': ['matplotlib']},
    zip_safe=True,
    maintainer='planar_arm_sim maintainers',
    maintainer_email='maintainers@planar-arm-sim.invalid',
    description='Planar two-link arm and four nonlinear set-point controllers as ROS 2 nodes',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'planar_arm = planar_arm_sim.cli:main',
            'plant = planar_arm_sim.plant_node:main',
            'controller = planar_arm_sim.controller_node:main',
            'recorder = planar_arm_sim.recorder:main',
        ],
    },
)
