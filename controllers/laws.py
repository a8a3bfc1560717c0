"""The four set-point laws of the paper (contract §2), in the paper's absolute link coordinates.

Sign convention: the gains are NEGATIVE definite; phi = q - q_d, phi' = q'.
Every law returns the joint motor torques U = [u1, u2] (N m).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Callable

import numpy as np

from planar_arm_sim.arm.model import ArmModel, D_INV
from planar_arm_sim.controllers.numbers import parse_matrix, parse_vector
from planar_arm_sim.errors import LawError

LAW_NAMES = ('pd_gravity', 'pd_desired_gravity', 'computed_torque', 'augmented_pd')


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


# --- the same four laws with the 2x2 algebra written out (the hot path) ----------------------
# Each kernel is a law above with its matrix products expanded and D^-1 = [[1, 1], [0, 1]]
# applied (u1 = tau1 + tau2, u2 = tau2). A kernel takes the state and cos q1, cos q2,
# sin(q1 - q2), cos(q1 - q2), and returns (u1, u2). Made of + - * only, it runs unchanged on
# floats (ControlLaw.evaluate) and on numpy arrays over a batch of loops whose gains are arrays
# too (planar_arm_sim.closed_loop.batch), and the trigonometry is computed once by the caller.
# Kernel(q1, q2, w1, w2, c1, c2, sd, cd) -> (u1, u2)
Kernel = Callable[..., tuple[Any, Any]]
# Which trigonometric terms a law reads: none (G(q_d) is a constant), G(q), or G, M and H.
TRIG_NONE, TRIG_GRAVITY, TRIG_ALL = 0, 1, 2
LAW_TRIG = {'pd_gravity': TRIG_GRAVITY, 'pd_desired_gravity': TRIG_NONE,
            'computed_torque': TRIG_ALL, 'augmented_pd': TRIG_ALL}


def law_kernel(name: str, m: ArmModel, kp: Any, kv: Any, q_d: Any,
               omega: Any = None) -> Kernel:
    """Return the closed-form kernel of law ``name``.

    ``kp[i][j]``, ``kv[i][j]``, ``q_d[i]`` (and ``omega[i][j]`` for augmented_pd) are floats,
    or arrays over a batch.
    """
    (p11, p12), (p21, p22) = kp
    (v11, v12), (v21, v22) = kv
    qd1, qd2 = q_d
    g1, g2, c, m11, m22 = m.g1, m.g2, m.c, m.m11, m.m22

    if name == 'pd_gravity':
        def kernel(q1, q2, w1, w2, c1, c2, sd, cd):  # eq. (11)
            e1, e2 = q1 - qd1, q2 - qd2
            t2 = g2 * c2 + p21 * e1 + p22 * e2 + v21 * w1 + v22 * w2
            return g1 * c1 + p11 * e1 + p12 * e2 + v11 * w1 + v12 * w2 + t2, t2
    elif name == 'pd_desired_gravity':
        # G(q_d) is constant: this law reads no trigonometry at all.
        gd1 = g1 * np.cos(qd1) if isinstance(qd1, np.ndarray) else g1 * math.cos(qd1)
        gd2 = g2 * np.cos(qd2) if isinstance(qd2, np.ndarray) else g2 * math.cos(qd2)

        def kernel(q1, q2, w1, w2, c1, c2, sd, cd):  # eq. (22)
            e1, e2 = q1 - qd1, q2 - qd2
            t2 = gd2 + p21 * e1 + p22 * e2 + v21 * w1 + v22 * w2
            return gd1 + p11 * e1 + p12 * e2 + v11 * w1 + v12 * w2 + t2, t2
    elif name == 'computed_torque':
        def kernel(q1, q2, w1, w2, c1, c2, sd, cd):  # eq. (55)-(56)
            e1, e2 = q1 - qd1, q2 - qd2
            a1 = p11 * e1 + p12 * e2 + v11 * w1 + v12 * w2  # v = Kp phi + Kv phi'
            a2 = p21 * e1 + p22 * e2 + v21 * w1 + v22 * w2
            m12, s = c * cd, c * sd
            t2 = m12 * a1 + m22 * a2 - s * w1 * w1 + g2 * c2  # (M v + H phi' + G)_2
            return m11 * a1 + m12 * a2 + s * w2 * w2 + g1 * c1 + t2, t2
    elif name == 'augmented_pd':
        (o11, o12), (o21, o22) = omega

        def kernel(q1, q2, w1, w2, c1, c2, sd, cd):  # eq. (71)-(72)
            e1, e2 = q1 - qd1, q2 - qd2
            a1, a2 = o11 * w1 + o12 * w2, o21 * w1 + o22 * w2  # Omega phi'
            b1, b2 = o11 * e1 + o12 * e2, o21 * e1 + o22 * e2  # Omega phi
            m12, s = c * cd, c * sd
            t1 = (g1 * c1 + p11 * e1 + p12 * e2 + v11 * w1 + v12 * w2
                  - (m11 * a1 + m12 * a2) - s * w2 * b2)
            t2 = (g2 * c2 + p21 * e1 + p22 * e2 + v21 * w1 + v22 * w2
                  - (m12 * a1 + m22 * a2) + s * w1 * b1)
            return t1 + t2, t2
    else:
        check_law_name(name)
    return kernel


def scalar_law(kernel: Kernel, trig: int) -> Callable[[float, float, float, float],
                                                      tuple[float, float]]:
    """(q1, q2, w1, w2) -> (u1, u2) on floats, computing only the trigonometry it needs."""
    cos, sin = math.cos, math.sin
    if trig == TRIG_NONE:
        return lambda q1, q2, w1, w2: kernel(q1, q2, w1, w2, 0.0, 0.0, 0.0, 0.0)
    if trig == TRIG_GRAVITY:
        return lambda q1, q2, w1, w2: kernel(q1, q2, w1, w2, cos(q1), cos(q2), 0.0, 0.0)

    def evaluate(q1: float, q2: float, w1: float, w2: float) -> tuple[float, float]:
        d = q1 - q2
        return kernel(q1, q2, w1, w2, cos(q1), cos(q2), sin(d), cos(d))
    return evaluate


def check_law_name(name: object) -> str:
    if not isinstance(name, str) or name not in _LAWS:
        raise LawError(f'unknown control law {name!r}; allowed: {", ".join(LAW_NAMES)}')
    return str(name)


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
        for label in ('kp', 'kv'):  # arrays or lists, not text: the CLI reads text
            object.__setattr__(self, label, parse_matrix(getattr(self, label), label, LawError,
                                                         text=False))
        q_d = parse_vector(self.q_desired, 'q_desired', error=LawError, text=False,
                           what='2 numbers (link angles, rad)')
        object.__setattr__(self, 'q_desired', q_d)
        extra = {}
        if self.name == 'augmented_pd':
            extra['omega'] = augmented_omega(self.kp, self.kv)
        object.__setattr__(self, '_extra', extra)
        object.__setattr__(self, 'omega', extra.get('omega'))  # eq. (72), augmented_pd only
        object.__setattr__(self, '_fn', _LAWS[self.name])
        kernel = law_kernel(self.name, self.model, self.kp.tolist(), self.kv.tolist(),
                            q_d.tolist(), extra['omega'].tolist() if extra else None)
        object.__setattr__(self, 'evaluate', scalar_law(kernel, LAW_TRIG[self.name]))

    def __call__(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """U = [u1, u2] at link angles q and rates dq (the closed-form kernel)."""
        return np.array(self.evaluate(float(q[0]), float(q[1]), float(dq[0]), float(dq[1])))

    def matrix_form(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Compute the same U from the textbook matrix expressions above (the reference)."""
        return self._fn(self.model, self.kp, self.kv, self.q_desired, q, dq, **self._extra)

    def __reduce__(self):
        # The kernel is a closure: rebuild it from the fields (multiprocessing pickles laws).
        return (type(self), (self.name, self.kp, self.kv, self.q_desired, self.model))
