"""The four set-point laws for an arm of n joints, in the model's own coordinates.

The textbook matrix forms of eq. (11), (22), (55)-(56) and (71)-(72) on numpy arrays of size
``n``, for any model with ``inertia(q)``, ``coriolis(q, dq)``, ``gravity(q)`` and the input
matrix ``D`` of ``M q'' + C q' + G = D U`` (``input_matrix``; the identity when the model has
none). The sign convention is the paper's: the gains are negative definite, phi = q - q_d.
Every law returns the joint motor torques ``U = D^-1 (...)`` (N m, joint order).

With the paper's arm in absolute link angles (``D^-1 = [[1, 1], [0, 1]]``) these are the laws
of :mod:`planar_arm_sim.controllers.laws`; that module keeps the paper's 2-link closed forms.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from planar_arm_sim.controllers.laws import check_law_name
from planar_arm_sim.controllers.numbers import parse_numbers
from planar_arm_sim.errors import LawError

# Omega = Kv^-1 Kp needs Kv well conditioned: beyond this condition number it is refused.
MAX_KV_CONDITION = 1e12


def _pd(kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray, q: np.ndarray,
        dq: np.ndarray) -> np.ndarray:
    return kp @ (q - q_d) + kv @ dq


def pd_gravity(m: Any, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray, q: np.ndarray,
               dq: np.ndarray) -> np.ndarray:
    """Return eq. (11)'s bracket (U = D^-1 times it): G(q) + Kp phi + Kv phi'."""
    return m.gravity(q) + _pd(kp, kv, q_d, q, dq)


def pd_desired_gravity(m: Any, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray, q: np.ndarray,
                       dq: np.ndarray) -> np.ndarray:
    """Return eq. (22)'s bracket: G(q_d) + Kp phi + Kv phi'."""
    return m.gravity(q_d) + _pd(kp, kv, q_d, q, dq)


def computed_torque(m: Any, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray, q: np.ndarray,
                    dq: np.ndarray) -> np.ndarray:
    """Return eq. (55)-(56)'s bracket: M(q) v + C(q, q') q' + G(q), v = Kp phi + Kv phi'."""
    v = _pd(kp, kv, q_d, q, dq)
    return m.inertia(q) @ v + m.coriolis(q, dq) @ dq + m.gravity(q)


def augmented_pd(m: Any, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray, q: np.ndarray,
                 dq: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Return eq. (71)'s bracket: G + Kp phi + Kv phi' - M Omega phi' - C(q, q') Omega phi."""
    phi = q - q_d
    pd = m.gravity(q) + kp @ phi + kv @ dq
    return pd - m.inertia(q) @ (omega @ dq) - m.coriolis(q, dq) @ (omega @ phi)


_LAWS: dict[str, Callable[..., np.ndarray]] = {
    'pd_gravity': pd_gravity,
    'pd_desired_gravity': pd_desired_gravity,
    'computed_torque': computed_torque,
    'augmented_pd': augmented_pd,
}


def augmented_omega_n(kp: np.ndarray, kv: np.ndarray) -> np.ndarray:
    """Omega = Kv^-1 Kp, eq. (72), for n x n gains; LawError when Kv is (nearly) singular."""
    cond = float(np.linalg.cond(kv))
    if not cond <= MAX_KV_CONDITION:
        raise LawError('augmented_pd needs an invertible Kv: Omega = Kv^-1 Kp (eq. 72); got '
                       f'Kv = {kv.tolist()} with condition number {cond:.4g} (at most '
                       f'{MAX_KV_CONDITION:g})')
    return np.linalg.solve(kv, kp)


def input_inverse(model: Any, n: int) -> np.ndarray:
    """D^-1 of the model (``input_matrix``), the identity when it has none."""
    d = getattr(model, 'input_matrix', None)
    return np.eye(n) if d is None else np.linalg.inv(np.asarray(d, dtype=float))


def _square(value: Any, label: str, n: int) -> np.ndarray:
    return parse_numbers(value, label, n * n, rows=n, text=False, error=LawError,
                         what=f'{n * n} numbers (a {n}x{n} matrix, row-major)').reshape(n, n)


class ControlLawN:
    """A law bound to n x n gains, a set-point of n angles (rad) and the controller's model.

    ``model.n`` is the number of joints; q, q' and q_d are in the model's coordinates.
    Calling it at (q, q') returns the n joint torques U.

    A model with ``checked`` and ``unchecked`` (a UrdfArm) has (q, q') checked once per call
    and its dynamics evaluated without further checks; computed torque is then one inverse
    dynamics, U = D^-1 (M v + C q' + G) = ``inverse_dynamics(q, q', v)`` (Pinocchio's RNEA),
    equal to the textbook form to round-off, and augmented_pd three (``_augmented_by_rnea``).
    The constant G(q_d) of pd_desired_gravity is evaluated once.
    """

    def __init__(self, name: str, kp: Any, kv: Any, q_desired: Any, model: Any) -> None:
        self.name = check_law_name(name)
        n = int(model.n)
        self.n = n
        self.model = model
        self.kp = _square(kp, 'kp', n)
        self.kv = _square(kv, 'kv', n)
        self.q_desired = parse_numbers(q_desired, 'q_desired', n, text=False, error=LawError,
                                       what=f'{n} numbers (angles, rad)')
        self.omega = augmented_omega_n(self.kp, self.kv) if name == 'augmented_pd' else None
        self._extra = {} if self.omega is None else {'omega': self.omega}
        self._fn = _LAWS[name]
        self.d_inv = input_inverse(model, n)
        # D^-1 = I (joint coordinates): the product is the bracket itself, exactly
        self._d_inv_identity = bool(np.array_equal(self.d_inv, np.eye(n)))
        fast = getattr(model, 'unchecked', None)
        self._check = getattr(model, 'checked', None) if fast is not None else None
        self._dynamics = fast if self._check is not None else model
        self._inverse_dynamics = getattr(self._dynamics, 'inverse_dynamics', None) \
            if name in ('computed_torque', 'augmented_pd') and self._check is not None else None
        self._zero = np.zeros(n)
        self._gravity_desired = model.gravity(self.q_desired) \
            if name == 'pd_desired_gravity' else None

    def __call__(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """U at (q, q'), n joint torques (N m)."""
        if self._check is not None:
            q, dq = self._check(q, 'q'), self._check(dq, 'dq')
        else:
            q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
        if self._inverse_dynamics is not None:
            if self.omega is None:
                return self._inverse_dynamics(q, dq, _pd(self.kp, self.kv, self.q_desired, q,
                                                         dq))
            return self._augmented_by_rnea(q, dq)
        if self._gravity_desired is not None:
            bracket = self._gravity_desired + _pd(self.kp, self.kv, self.q_desired, q, dq)
        else:
            bracket = self._fn(self._dynamics, self.kp, self.kv, self.q_desired, q, dq,
                               **self._extra)
        return bracket if self._d_inv_identity else self.d_inv @ bracket

    def _augmented_by_rnea(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Return eq. (71)'s U from three inverse dynamics instead of M and C.

        ID(q, v, a) = D^-1 (M a + C(q, v) v + G). C(q, x) y is symmetric in x and y (its
        entries are Christoffel symbols, sum c_ijk y_j x_k with c_ijk = c_ikj), so with
        Q(v) = C(q, v) v: C(q, q') w = (Q(q' + w) - Q(q' - w)) / 4, G cancelling in the
        difference. Then D^-1 (G - M Omega q') = ID(q, 0, -Omega q') and the bracket's
        C(q, q') Omega phi is that difference for w = Omega phi.
        """
        phi = q - self.q_desired
        w = self.omega @ phi
        inverse, zero = self._inverse_dynamics, self._zero
        pd = self.kp @ phi + self.kv @ dq
        return ((pd if self._d_inv_identity else self.d_inv @ pd)
                + inverse(q, zero, -(self.omega @ dq))
                - 0.25 * (inverse(q, dq + w, zero) - inverse(q, dq - w, zero)))
