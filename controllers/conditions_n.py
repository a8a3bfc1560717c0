"""The gain conditions for an arm of n joints (a URDF arm), as far as they are known for it.

The checks of :func:`planar_arm_sim.controllers.conditions.validate` on n x n gains: symmetry
and negative definiteness of Kp and Kv (eq. 21, 54b, 64, 100a), and for pd_desired_gravity
eq. (54a), λmax(Kp) < −k_g, against a certified bound of k_g (``gravity_bound``): it holds when
λmax(Kp) < −upper, fails when λmax(Kp) ≥ −lower, and is not proven in between (the gap).
Eq. (100b) needs k_c (eq. 94) of the arm, which is not computed for a URDF arm: augmented_pd is
then not decided, never accepted on a guess.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from planar_arm_sim.controllers.conditions import (
    _fmt, _symmetry_check, _upper_check, Check, definiteness_tolerance, EQUATIONS, SYMMETRY_TOL)
from planar_arm_sim.controllers.gravity_bound import GravityBound
from planar_arm_sim.controllers.laws import check_law_name
from planar_arm_sim.controllers.numbers import parse_numbers
from planar_arm_sim.errors import GainError, LawError


@dataclass
class ValidationN:
    """The verdict on n x n gains: ``accepted``; ``decided`` is False when it is not proven."""

    accepted: bool
    decided: bool
    law: str
    reason: str
    checks: list[Check]
    kp_eigenvalues: list[float]
    kv_eigenvalues: list[float]
    k_g: float | None = None  # the certified upper bound, pd_desired_gravity only
    k_g_lower: float | None = None
    k_g_gap: float | None = None
    not_checked: list[str] = field(default_factory=list)
    undecided: list[str] = field(default_factory=list)  # the conditions of the open checks

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _square(value: Any, label: str, n: int) -> np.ndarray:
    return parse_numbers(value, label, n * n, rows=n, text=False, error=GainError,
                         what=f'{n * n} numbers (a {n}x{n} matrix, row-major)').reshape(n, n)


def _kg_check(law: str, lp_max: float, bound: GravityBound) -> tuple[Check, bool]:
    """Eq. (54a) against [lower, upper] of k_g: (the check, whether it is decided)."""
    eq = EQUATIONS[law][0]
    upper, lower = bound.upper, bound.lower
    condition = 'λmax(Kp) < −k_g'
    if lp_max < -upper:
        return Check(eq, condition, True, lp_max, -upper, -upper - lp_max, ''), True
    if lp_max >= -lower:
        reason = (f'{law} needs λmax(Kp) < −k_g (eq. {eq}), and k_g ≥ {_fmt(lower)} (reached '
                  f'at a joint configuration); got {_fmt(lp_max)}')
        return Check(eq, condition, False, lp_max, -lower, -lower - lp_max, reason), True
    reason = (f'{law} needs λmax(Kp) < −k_g (eq. {eq}); got {_fmt(lp_max)}, inside the gap of '
              f'the certified k_g in [{_fmt(lower)}, {_fmt(upper)}] (gap {bound.gap:.2%}): '
              f'not proven (λmax(Kp) < {_fmt(-upper)} is)')
    return Check(eq, condition, False, lp_max, -upper, -upper - lp_max, reason), False


@dataclass(frozen=True)
class ArmBounds:  # TEMPORARY SHIM (replaced by the validator branch)
    k_g: Any
    k_c: Any
    velocity_bound: float


def arm_bounds(arm: Any, velocity_bound: float = 1.0) -> ArmBounds:
    from planar_arm_sim.controllers.gravity_bound import (
        chain_from_pinocchio, gravity_jacobian_bound, third_derivative_bounds)
    return ArmBounds(gravity_jacobian_bound(arm.gravity_jacobian, third_derivative_bounds(
        chain_from_pinocchio(arm._model))), None, velocity_bound)


def validate_n(law: str, kp: Any, kv: Any, bounds: Any, *, arm: Any = None, q_desired: Any = None,
               equilibria: bool = False) -> ValidationN:
    n = arm.n
    r = _validate_n(law, kp, kv, n, bounds.k_g)
    r.k_c = None
    return r


def _validate_n(law: str, kp: Any, kv: Any, n: int, k_g: GravityBound | None = None,
                symmetry_tol: float = SYMMETRY_TOL) -> ValidationN:
    """Check n x n gains for ``law``; ``k_g`` (the certified bound) is needed for eq. (54a)."""
    try:
        law = check_law_name(law)
    except LawError as err:
        raise GainError(str(err)) from None
    kp_m, kv_m = _square(kp, 'kp', n), _square(kv, 'kv', n)
    eq_p, eq_v = EQUATIONS[law]
    lp = np.linalg.eigvalsh(0.5 * (kp_m + kp_m.T))
    lv = np.linalg.eigvalsh(0.5 * (kv_m + kv_m.T))
    tol = definiteness_tolerance(kp_m, kv_m)
    zero = f'0 − {tol:.3g} (definiteness tolerance)'
    open_checks, not_checked = [], []  # the conditions this module cannot decide
    if law == 'pd_desired_gravity':
        if k_g is None:
            raise GainError('pd_desired_gravity needs the bound of k_g for eq. (54a)')
        kp_check, kp_decided = _kg_check(law, float(lp[-1]), k_g)
        if not kp_decided:
            open_checks.append(kp_check)
    else:
        kp_check = _upper_check(lp[-1], -tol, 'λmax(Kp)', zero, eq_p, law, 'λmax(Kp) < 0')
    if law == 'augmented_pd':
        kv_check = Check(eq_v, 'λmax(Kv) < −k_c·λmin(Kp)/λmax(Kp)', False, float(lv[-1]), None,
                         None, f'{law}: eq. ({eq_v}) needs k_c (eq. 94) of the arm, which is '
                         'not yet supported for URDF arms: not decided')
        not_checked.append(f'eq. ({eq_v}): k_c (eq. 94) is not yet supported for URDF arms')
        open_checks.append(kv_check)
    else:
        kv_check = _upper_check(lv[-1], -tol, 'λmax(Kv)', zero, eq_v, law, 'λmax(Kv) < 0')
    checks = [_symmetry_check(kp_m, 'Kp', eq_p, law, symmetry_tol), kp_check,
              _symmetry_check(kv_m, 'Kv', eq_v, law, symmetry_tol), kv_check]
    # A condition that certainly fails decides the verdict, whatever else is open.
    failed = [c for c in checks if not c.holds and c not in open_checks]
    decided = bool(failed) or not open_checks
    if failed or open_checks:
        reason = '; '.join(c.reason for c in (failed or open_checks))
    else:
        eqs = ', '.join(sorted({c.equation for c in checks}, key=lambda e: (len(e), e)))
        reason = f'{law}: the gains meet every condition (eq. {eqs})'
    result = ValidationN(accepted=not (failed or open_checks), decided=decided, law=law,
                         reason=reason, checks=checks, kp_eigenvalues=[float(x) for x in lp],
                         kv_eigenvalues=[float(x) for x in lv], not_checked=not_checked,
                         undecided=[c.condition for c in open_checks])
    if k_g is not None:
        result.k_g, result.k_g_lower, result.k_g_gap = k_g.upper, k_g.lower, k_g.gap
    return result
