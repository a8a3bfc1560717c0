"""The shipped files: config/arm.yaml (Table 1) and the paper's cases config/paper/figN.yaml."""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import sys

import numpy as np
import yaml

from planar_arm_sim.arm.model import joint_to_link
from planar_arm_sim.arm.paper import PRESETS
from planar_arm_sim.core.names import CONTROLLER_NODE, PLANT_NODE
from planar_arm_sim.limits import DEFAULT_DT

PACKAGE = 'planar_arm_sim'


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
    if name not in PRESETS:
        raise ValueError(f'unknown preset {name!r}; allowed: {", ".join(PRESETS)}')
    return share_dir() / 'config' / 'paper' / f'{name}.yaml'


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


def load_case(name: str) -> Case:
    with open(preset_path(name), encoding='utf-8') as stream:
        doc = yaml.safe_load(stream)
    plant = _node_params(doc, PLANT_NODE)
    ctrl = _node_params(doc, CONTROLLER_NODE)
    return Case(
        name=name, law=ctrl['control_law'], kp=tuple(ctrl['kp']), kv=tuple(ctrl['kv']),
        q_desired_joint=tuple(ctrl['q_desired']),
        initial_positions=tuple(plant.get('initial_positions', (0.0, 0.0))),
        initial_velocities=tuple(plant.get('initial_velocities', (0.0, 0.0))),
        dt=float(plant.get('dt', DEFAULT_DT)),
        enforce_conditions=bool(ctrl.get('enforce_conditions', True)))
