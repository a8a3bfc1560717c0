"""The four set-point laws of the paper (SPEC §2), in the paper's absolute link coordinates.

Sign convention: the gains are NEGATIVE definite; phi = q - q_d, phi' = q'.
Every law returns the joint motor torques U = [u1, u2] (N m).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Callable

import numpy as np

from planar_arm_sim.model import ArmModel, D_INV

LAW_NAMES = ('pd_gravity', 'pd_desired_gravity', 'computed_torque', 'augmented_pd')


class LawError(ValueError):
    """A law cannot be built from the given name or gains."""


def pd_gravity(m: ArmModel, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray,
               q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """U = D^-1 (G(q) + Kp phi + Kv phi'), eq. (11)."""
    return D_INV @ (m.gravity(q) + kp @ (q - q_d) + kv @ dq)


def pd_desired_gravity(m: ArmModel, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray,
                       q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """U = D^-1 (G(q_d) + Kp phi + Kv phi'), eq. (22)."""
    return D_INV @ (m.gravity(q_d) + kp @ (q - q_d) + kv @ dq)


def computed_torque(m: ArmModel, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray,
                    q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """U = D^-1 (M(q) v + H(q, phi') phi' + G(q)), v = Kp phi + Kv phi', eq. (55)-(56)."""
    v = kp @ (q - q_d) + kv @ dq
    return D_INV @ (m.inertia(q) @ v + m.coriolis(q, dq) @ dq + m.gravity(q))


def augmented_pd(m: ArmModel, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray,
                 q: np.ndarray, dq: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """U = D^-1 (G + Kp phi + Kv phi') - D^-1 (M Omega phi' + H(q, phi') Omega phi), eq. (71)."""
    phi = q - q_d
    pd = m.gravity(q) + kp @ phi + kv @ dq
    return D_INV @ (pd - m.inertia(q) @ (omega @ dq) - m.coriolis(q, dq) @ (omega @ phi))


def augmented_omega(kp: np.ndarray, kv: np.ndarray) -> np.ndarray:
    """Omega = Kv^-1 Kp, eq. (72)."""
    if abs(np.linalg.det(kv)) < 1e-12 * max(1.0, float(np.abs(kv).max())) ** 2:
        raise LawError('augmented_pd needs an invertible Kv: Omega = Kv^-1 Kp (eq. 72); '
                       f'got det(Kv) = {np.linalg.det(kv):.4g}')
    return np.linalg.solve(kv, kp)


_LAWS: dict[str, Callable[..., np.ndarray]] = {
    'pd_gravity': pd_gravity,
    'pd_desired_gravity': pd_desired_gravity,
    'computed_torque': computed_torque,
    'augmented_pd': augmented_pd,
}


def check_law_name(name: object) -> str:
    if not isinstance(name, str) or name not in _LAWS:
        raise LawError(f'unknown control law {name!r}; allowed: {", ".join(LAW_NAMES)}')
    return str(name)


def _as_array(value: object, label: str, shape: tuple[int, ...], what: str) -> np.ndarray:
    # numpy's own errors (cannot reshape, could not convert) do not say which input was wrong.
    try:
        out = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise LawError(f'{label} must be {what}; got {value!r}') from None
    if out.size != math.prod(shape):
        raise LawError(f'{label} must be {what}; got {value!r}')
    return out.reshape(shape)


@dataclass(frozen=True)
class ControlLaw:
    """A law bound to its gains, set-point (link coordinates, rad) and the controller's model.

    The model is the controller's own: it may differ from the plant's (model mismatch).
    """

    name: str
    kp: np.ndarray
    kv: np.ndarray
    q_desired: np.ndarray
    model: ArmModel = field(default_factory=ArmModel)

    def __post_init__(self) -> None:
        check_law_name(self.name)
        for label in ('kp', 'kv'):
            value = _as_array(getattr(self, label), label, (2, 2),
                              '4 numbers (a 2x2 matrix, row-major)')
            if not np.all(np.isfinite(value)):
                raise LawError(f'{label} must be finite; got {value.ravel().tolist()}')
            object.__setattr__(self, label, value)
        q_d = _as_array(self.q_desired, 'q_desired', (2,), '2 numbers (link angles, rad)')
        if not np.all(np.isfinite(q_d)):
            raise LawError(f'q_desired must be finite; got {q_d.tolist()}')
        object.__setattr__(self, 'q_desired', q_d)
        extra = {}
        if self.name == 'augmented_pd':
            extra['omega'] = augmented_omega(self.kp, self.kv)
        object.__setattr__(self, '_extra', extra)
        object.__setattr__(self, '_fn', _LAWS[self.name])

    def __call__(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return self._fn(self.model, self.kp, self.kv, self.q_desired, q, dq, **self._extra)
