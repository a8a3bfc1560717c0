"""The planar two-link arm of the paper: eq. (1) with the matrices of eq. (101), Table 1.

Coordinates (contract §1, §5): ``q = [q1, q2]`` are the paper's **absolute link angles** from the
horizontal; the wire and URDF use **relative joint angles** ``theta = [q1, q2 - q1]``.
``U = [u1, u2]`` are the joint motor torques, mapped to generalized forces on ``q`` by ``D``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from planar_arm_sim.errors import ModelError

# Input matrix of eq. (101d): the elbow motor acts on both links.
D = np.array([[1.0, -1.0], [0.0, 1.0]])
D_INV = np.array([[1.0, 1.0], [0.0, 1.0]])
# theta -> q (q = T theta); constant, so it maps velocities and accelerations too.
JOINT_TO_LINK = np.array([[1.0, 0.0], [1.0, 1.0]])
LINK_TO_JOINT = np.array([[1.0, 0.0], [-1.0, 1.0]])

JOINT_NAMES = ('joint1', 'joint2')

# name: (description, may be zero)
PARAMETER_DOC = {
    'm1': ('mass of link 1 [kg]', False),
    'a1': ('distance from joint 1 to the CoM of link 1 [m]', True),
    'm2': ('mass of link 2 [kg]', False),
    'a2': ('distance from joint 2 to the CoM of link 2 [m]', True),
    'l1': ('length of link 1 [m]', False),
    'I1': ('moment of inertia of link 1 about its CoM [kg m^2]', False),
    'l2': ('length of link 2 [m] (kinematics only)', False),
    'I2': ('moment of inertia of link 2 about its CoM [kg m^2]', False),
    'g': ('gravitational acceleration [m/s^2]', True),
}


@dataclass(frozen=True)
class ArmModel:
    """Table 1 parameters and the dynamics of eq. (101). Arrays in, arrays out."""

    m1: float = 2.0
    a1: float = 0.375
    m2: float = 1.0
    a2: float = 0.25
    l1: float = 0.5
    I1: float = 0.02
    l2: float = 0.4
    I2: float = 0.01
    g: float = 9.81

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ModelError(f'model parameter {f.name} must be a number; got {value!r}')
            if not math.isfinite(value):
                raise ModelError(f'model parameter {f.name} must be finite; got {value}')
            may_be_zero = PARAMETER_DOC[f.name][1]
            if value < 0 or (value == 0 and not may_be_zero):
                limit = '>= 0' if may_be_zero else '> 0'
                raise ModelError(f'model parameter {f.name} must be {limit}; got {value}')
            object.__setattr__(self, f.name, float(value))
        # Constants of eq. (101), public for the laws' and the batch's closed forms:
        # M = [[m11, c cos(q1 - q2)], [c cos(q1 - q2), m22]], G = [g1 cos q1, g2 cos q2].
        object.__setattr__(self, 'm11', self.m1 * self.a1 ** 2 + self.m2 * self.l1 ** 2 + self.I1)
        object.__setattr__(self, 'm22', self.m2 * self.a2 ** 2 + self.I2)
        object.__setattr__(self, 'g1', self.g * (self.m1 * self.a1 + self.m2 * self.l1))
        object.__setattr__(self, 'g2', self.g * self.m2 * self.a2)

    @property
    def c(self) -> float:
        """The coupling constant m2 l1 a2 of eq. (101a, b)."""
        return self.m2 * self.l1 * self.a2

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'ArmModel':
        unknown = sorted(set(values) - set(PARAMETER_DOC))
        if unknown:
            raise ModelError(
                f'unknown model parameter(s) {unknown}; allowed: {sorted(PARAMETER_DOC)}')
        return cls(**dict(values))

    @classmethod
    def from_yaml(cls, path: str | Path) -> 'ArmModel':
        """Read a ROS 2 params file (``/**: ros__parameters: model: {...}``) or a plain mapping."""
        with open(path, encoding='utf-8') as stream:
            doc = yaml.safe_load(stream) or {}
        return cls.from_mapping(extract_model_mapping(doc))

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    # --- dynamics, eq. (101) ---------------------------------------------------------------

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """M(q) of eq. (101a)."""
        m12 = self.c * math.cos(q[0] - q[1])
        return np.array([[self.m11, m12], [m12, self.m22]])

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """H(q, q') of eq. (101b); H(q, q') q' is the centrifugal/Coriolis vector."""
        s = self.c * math.sin(q[0] - q[1])
        return np.array([[0.0, s * dq[1]], [-s * dq[0], 0.0]])

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) of eq. (101c)."""
        return np.array([self.g1 * math.cos(q[0]), self.g2 * math.cos(q[1])])

    def gravity_jacobian(self, q: np.ndarray) -> np.ndarray:
        """dG/dq: diagonal for this arm (Property 3, eq. 5-7)."""
        return np.diag([-self.g1 * math.sin(q[0]), -self.g2 * math.sin(q[1])])

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return q'' from eq. (1): M q'' = D U - H q' - G."""
        rhs = D @ np.asarray(u, dtype=float) - self.coriolis(q, dq) @ dq - self.gravity(q)
        return np.linalg.solve(self.inertia(q), rhs)

    def accel(self, q1: float, q2: float, w1: float, w2: float,
              u1: float, u2: float) -> tuple[float, float]:
        """forward_dynamics on floats, the 2x2 solve in closed form (the integrator's hot path)."""
        delta = q1 - q2
        s = self.c * math.sin(delta)
        m12 = self.c * math.cos(delta)
        r1 = (u1 - u2) - s * w2 * w2 - self.g1 * math.cos(q1)
        r2 = u2 + s * w1 * w1 - self.g2 * math.cos(q2)
        det = self.m11 * self.m22 - m12 * m12
        return (self.m22 * r1 - m12 * r2) / det, (self.m11 * r2 - m12 * r1) / det

    def holding_torque(self, q: np.ndarray) -> np.ndarray:
        """U = D^-1 G(q): the effort that holds the arm still at q (contract §2)."""
        return D_INV @ self.gravity(q)

    def energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Return kinetic plus potential energy; the potential is P_e of eq. 25, zero at q = 0."""
        kinetic = 0.5 * dq @ self.inertia(q) @ dq
        potential = self.g1 * math.sin(q[0]) + self.g2 * math.sin(q[1])
        return float(kinetic + potential)

    # --- kinematics ------------------------------------------------------------------------

    def elbow(self, q: np.ndarray) -> np.ndarray:
        return self.l1 * np.array([math.cos(q[0]), math.sin(q[0])])

    def tip(self, q: np.ndarray) -> np.ndarray:
        return np.array(self.tip2(float(q[0]), float(q[1])))

    def tip2(self, q1: float, q2: float) -> tuple[float, float]:
        """Return the tip (x, z) at link angles q1, q2, on floats (the plant's per-step point)."""
        return (self.l1 * math.cos(q1) + self.l2 * math.cos(q2),
                self.l1 * math.sin(q1) + self.l2 * math.sin(q2))


def extract_model_mapping(doc: Any) -> dict[str, Any]:
    """Return the ``model`` mapping of a params file: under any node key, or at the top."""
    if not isinstance(doc, dict):
        raise ModelError('a model file must be a YAML mapping')
    if 'model' in doc and isinstance(doc['model'], dict):
        return doc['model']
    for value in doc.values():
        if isinstance(value, dict):
            params = value.get('ros__parameters', value)
            if isinstance(params, dict) and isinstance(params.get('model'), dict):
                return params['model']
    if set(doc) <= set(PARAMETER_DOC):
        return doc
    raise ModelError('no "model" mapping found in the file')


def joint_to_link(theta: np.ndarray) -> np.ndarray:
    """Joint (URDF) angles or rates -> the paper's absolute link angles or rates."""
    return JOINT_TO_LINK @ np.asarray(theta, dtype=float)


def link_to_joint(q: np.ndarray) -> np.ndarray:
    """Map the paper's absolute link angles or rates to joint (URDF) angles or rates."""
    return LINK_TO_JOINT @ np.asarray(q, dtype=float)


# The same two maps on two floats, for the loop's hot path (a 2x2 numpy product costs ~2 us).
def joint_to_link2(a: float, b: float) -> tuple[float, float]:
    """(theta1, theta2) -> (q1, q2) = (theta1, theta1 + theta2): ``JOINT_TO_LINK`` on scalars."""
    return a, a + b


def link_to_joint2(a: float, b: float) -> tuple[float, float]:
    """(q1, q2) -> (theta1, theta2) = (q1, q2 - q1): ``LINK_TO_JOINT`` on scalars."""
    return a, b - a
