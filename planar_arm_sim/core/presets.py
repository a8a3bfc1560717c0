"""The shipped files: config/arm.yaml (Table 1), the presets and the URDFs they name.

Two kinds of preset, one registry (``NAMES``): the paper's cases config/paper/figN.yaml
(``PRESETS``, loaded by ``load_case``) and the example URDF arms' cases
config/urdf/<arm>_<law>.yaml (``URDF_PRESETS``, loaded by ``load_urdf_case``), every one a
params file of both nodes.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import sys

import numpy as np
import yaml

from planar_arm_sim.arm.model import joint_to_link
from planar_arm_sim.arm.paper import PRESETS
from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.core.names import CONTROLLER_NODE, PLANT_NODE
from planar_arm_sim.limits import DEFAULT_DT

PACKAGE = 'planar_arm_sim'
# The example arms, urdf/<arm>.urdf (docs/urdf_arms.md), and one preset per arm and law.
URDF_ARMS = ('planar_3link', 'arm_6dof')
URDF_PRESETS = tuple(f'{arm}_{law}' for arm in URDF_ARMS for law in LAW_NAMES)
NAMES = PRESETS + URDF_PRESETS  # every name --preset takes


def share_dir() -> Path:
    """Where config/ and urdf/ live: the source tree, the ament index, or <prefix>/share."""
    source = Path(__file__).resolve().parents[2]  # planar_arm_sim/core/presets.py -> repo
    if (source / 'config' / 'arm.yaml').is_file():
        return source
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(PACKAGE)))
    except Exception:  # not on an ament index: fall back to the install prefix
        pass
    candidates += [Path(p) / 'share' / PACKAGE
                   for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE)
    for c in candidates:
        if (c / 'config' / 'arm.yaml').is_file():
            return c
    raise FileNotFoundError(f'cannot find the {PACKAGE} share directory (config/arm.yaml); '
                            f'looked in {[str(c) for c in [source, *candidates]]}')


PACKAGE_URI = 'package://'
FILE_URI = 'file://'


def urdf_path(text: str) -> Path:
    """Return the file a ``urdf`` parameter names.

    A path, ``file://PATH`` or ROS's ``package://PACKAGE/PATH`` (PATH inside the package's
    share directory, as resource_retriever reads it); ValueError naming the text when the
    package is not found.
    """
    if text.startswith(FILE_URI):
        return Path(text[len(FILE_URI):])
    if not text.startswith(PACKAGE_URI):
        return Path(text)
    package, _, inside = text[len(PACKAGE_URI):].partition('/')
    if not package or not inside:
        raise ValueError(f'{text!r} is not package://PACKAGE/PATH')
    if package == PACKAGE:
        return share_dir() / inside
    try:
        from ament_index_python.packages import get_package_share_directory, \
            PackageNotFoundError
    except ImportError:
        raise ValueError(f'{text!r}: package {package!r} cannot be looked up without '
                         'ament_index_python') from None
    try:
        return Path(get_package_share_directory(package)) / inside
    except (PackageNotFoundError, OSError):  # OSError: no AMENT_PREFIX_PATH at all
        raise ValueError(f'{text!r}: package {package!r} is not on the ament index '
                         '(AMENT_PREFIX_PATH); source its workspace') from None


def preset_path(name: str) -> Path:
    """Return the params file of a preset: config/paper/NAME.yaml or config/urdf/NAME.yaml."""
    if name not in NAMES:
        raise ValueError(f'unknown preset {name!r}; allowed: {", ".join(NAMES)}')
    return share_dir() / 'config' / ('urdf' if name in URDF_PRESETS else 'paper') / f'{name}.yaml'


@dataclass(frozen=True)
class Case:
    """One paper case, in the units of the params file (joint coordinates, rad)."""

    name: str
    law: str
    kp: tuple[float, ...]
    kv: tuple[float, ...]
    q_desired_joint: tuple[float, float]
    initial_positions: tuple[float, float]
    initial_velocities: tuple[float, float]
    dt: float
    enforce_conditions: bool

    @property
    def q_desired_link(self) -> np.ndarray:
        return joint_to_link(self.q_desired_joint)

    @property
    def q0_link(self) -> np.ndarray:
        return joint_to_link(self.initial_positions)

    @property
    def dq0_link(self) -> np.ndarray:
        return joint_to_link(self.initial_velocities)


def _node_params(doc: dict, node: str) -> dict:
    # '/**/<node>' (what the presets use: any namespace, e.g. -r __ns:=/arm2) or '<node>'
    for key in (f'/**/{node}', node, f'/{node}'):
        if key in doc:
            return doc[key]['ros__parameters']
    raise KeyError(f'no {node} section')


def _read(name: str) -> tuple[dict, dict]:
    """Return the plant's and the controller's parameters of a preset's file."""
    with open(preset_path(name), encoding='utf-8') as stream:
        doc = yaml.safe_load(stream)
    return _node_params(doc, PLANT_NODE), _node_params(doc, CONTROLLER_NODE)


def load_case(name: str) -> Case:
    """Return a paper case (``PRESETS``); a URDF preset is ``load_urdf_case``'s."""
    if name in URDF_PRESETS:
        raise ValueError(f"preset {name!r} is a URDF arm's (load_urdf_case); the paper's "
                         f'are {", ".join(PRESETS)}')
    plant, ctrl = _read(name)
    return Case(
        name=name, law=ctrl['control_law'], kp=tuple(ctrl['kp']), kv=tuple(ctrl['kv']),
        q_desired_joint=tuple(ctrl['q_desired']),
        initial_positions=tuple(plant.get('initial_positions', (0.0, 0.0))),
        initial_velocities=tuple(plant.get('initial_velocities', (0.0, 0.0))),
        dt=float(plant.get('dt', DEFAULT_DT)),
        enforce_conditions=bool(ctrl.get('enforce_conditions', True)))


@dataclass(frozen=True)
class UrdfCase:
    """One example arm's case: n joints, every quantity in the URDF's joint angles (rad)."""

    name: str
    urdf: str  # the ``urdf`` parameter as the file gives it (package://...)
    law: str
    kp: np.ndarray  # (n, n), negative definite (paper sign), on the joint-angle error
    kv: np.ndarray  # (n, n)
    q_desired: np.ndarray  # (n,)
    initial_positions: np.ndarray  # (n,)
    initial_velocities: np.ndarray  # (n,)
    dt: float
    enforce_conditions: bool

    @property
    def n(self) -> int:
        return len(self.q_desired)

    @property
    def urdf_file(self) -> Path:
        return urdf_path(self.urdf)


def is_urdf_preset(name: str | None) -> bool:
    return name in URDF_PRESETS


def load_urdf_case(name: str) -> UrdfCase:
    """Return a URDF preset (``URDF_PRESETS``); ValueError naming the file and what is wrong."""
    if name not in URDF_PRESETS:
        raise ValueError(f"preset {name!r} is not a URDF arm's; allowed: "
                         f'{", ".join(URDF_PRESETS)}')
    path = preset_path(name)
    plant, ctrl = _read(name)
    if plant.get('urdf') != ctrl.get('urdf'):
        raise ValueError(f'{path}: the plant\'s urdf {plant.get("urdf")!r} and the '
                         f'controller\'s {ctrl.get("urdf")!r} must be the same arm')
    n = len(ctrl['q_desired'])
    sizes = {'kp': n * n, 'kv': n * n, 'initial_positions': n, 'initial_velocities': n}
    values = {**{k: ctrl[k] for k in ('kp', 'kv')},
              **{k: plant[k] for k in ('initial_positions', 'initial_velocities')}}
    for key, size in sizes.items():
        if len(values[key]) != size:
            raise ValueError(f'{path}: {key} must have {size} numbers for the {n} joints of '
                             f'q_desired; got {len(values[key])}')

    def array(v: list) -> np.ndarray:
        a = np.array(v, dtype=float)
        a.setflags(write=False)
        return a

    return UrdfCase(
        name=name, urdf=str(plant['urdf']), law=ctrl['control_law'],
        kp=array(ctrl['kp']).reshape(n, n), kv=array(ctrl['kv']).reshape(n, n),
        q_desired=array(ctrl['q_desired']),
        initial_positions=array(plant['initial_positions']),
        initial_velocities=array(plant['initial_velocities']), dt=float(plant['dt']),
        enforce_conditions=bool(ctrl['enforce_conditions']))
