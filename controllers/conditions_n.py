"""The gain conditions for an arm of n joints (a URDF arm), with certified k_g and k_c.

The checks of :func:`planar_arm_sim.controllers.conditions.validate` on n x n gains, in the
arm's coordinates q (``UrdfArm``: the URDF's joint angles, or q = T theta): symmetry and
negative definiteness of Kp and Kv (eq. 21, 54b, 64, 100a); for pd_desired_gravity eq. (54a),
λmax(Kp) < −k_g, and for augmented_pd eq. (100b), λmax(Kv) < −k_c·λmin(Kp)/λmax(Kp), each
against a certified bracket [lower, upper] of its constant (:func:`arm_bounds`): a condition
holds when it holds for the upper bound, fails when it fails for the lower, and is not proven
in between (the gap). k_c is eq. (94)'s constant, as the two-link validator uses it.

With ``equilibria`` the rest points of the closed loop (controllers/equilibria_n.py): a second
rest point found makes the verdict a decided refusal naming it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import math
from typing import Any, Sequence

import numpy as np

from planar_arm_sim.controllers.conditions import (
    Check, definiteness_tolerance, EQUATIONS, fmt, symmetry_check, SYMMETRY_TOL, upper_check)
from planar_arm_sim.controllers.equilibria import EquilibriumSearch
from planar_arm_sim.controllers.equilibria_n import EquilibriumN, search_equilibria_n
from planar_arm_sim.controllers.gravity_bound import CertifiedBound
from planar_arm_sim.controllers.laws import check_law_name
from planar_arm_sim.controllers.numbers import parse_numbers
from planar_arm_sim.errors import exact, GainError, LawError
from planar_arm_sim.limits import ARM_BOUND_EVALUATIONS, DEFAULT_VELOCITY_BOUND


@dataclass(frozen=True)
class ArmBounds:
    """The certified constants of one arm; they do not depend on the gains: compute them once.

    ``k_g`` brackets max ||dG/dq||_2 and ``k_c`` eq. (94)'s n^2 max |H_ij(q, q')| for
    |q'_k| <= ``velocity_bound`` (rad/s), both in the arm's coordinates q, searched over the
    joint angles [-pi, pi]^n (every configuration).
    """

    k_g: CertifiedBound | None  # None: not computed (the law in ``needs`` does not use it)
    k_c: CertifiedBound | None
    velocity_bound: float
    size: int = 0  # the number of joints

    @property
    def n(self) -> int:
        """The number of joints."""
        bound = self.k_g or self.k_c
        return len(bound.box[0]) if bound is not None else self.size

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# The constants each law's conditions use (eq. 54a: k_g; eq. 100b: k_c).
NEEDS = {'pd_gravity': (), 'pd_desired_gravity': ('k_g',), 'computed_torque': (),
         'augmented_pd': ('k_c',)}


def arm_bounds(arm: Any, velocity_bound: float = DEFAULT_VELOCITY_BOUND,
               needs: Sequence[str] = ('k_g', 'k_c')) -> ArmBounds:
    """Bracket k_g and k_c (eq. 94) of a ``UrdfArm`` in its coordinates, each within a budget.

    The budget is ``ARM_BOUND_EVALUATIONS`` evaluations each (work, never time); the gaps
    they reach are part of the result (``upper``, ``lower``, ``gap``, ``reached``). ``needs``:
    the constants to compute (``NEEDS[law]`` for one law); the others are None. Each bracket
    is computed once per arm (its URDF text and coordinates) and velocity bound in a process.
    """
    if isinstance(velocity_bound, bool) or not isinstance(velocity_bound, (int, float)) \
            or not (math.isfinite(velocity_bound) and velocity_bound > 0):
        raise GainError(f'velocity_bound must be a positive finite number of rad/s; got '
                        f'{velocity_bound!r}')
    unknown = sorted(set(needs) - {'k_g', 'k_c'})
    if unknown:
        raise GainError(f'needs names k_g and k_c only; got {unknown}')
    p = None if arm.identity_coordinates else arm.coordinates_to_joint
    # the arm (its URDF text and coordinates) and the velocity bound decide the brackets
    key = (getattr(arm, 'source_digest', None) or id(arm),
           None if p is None else p.tobytes(), int(arm.n))
    k_g = _k_g(key, arm) if 'k_g' in needs else None
    k_c = _k_c(key, float(velocity_bound), arm) if 'k_c' in needs else None
    return ArmBounds(k_g, k_c, float(velocity_bound), int(arm.n))


# The brackets are a pure function of the arm and the velocity bound: one branch and bound per
# arm and process (the nodes re-check gains on every change, a CLI run validates once).
_BOUNDS: dict[tuple, CertifiedBound] = {}
_KEEP_BOUNDS = 16


def _remembered(key: tuple, compute: Any) -> CertifiedBound:
    if key not in _BOUNDS:
        while len(_BOUNDS) >= _KEEP_BOUNDS:
            _BOUNDS.pop(next(iter(_BOUNDS)))
        _BOUNDS[key] = compute()
    return _BOUNDS[key]


def _k_g(key: tuple, arm: Any) -> CertifiedBound:
    from planar_arm_sim.controllers.gravity_bound import pinocchio_k_g
    p = None if arm.identity_coordinates else arm.coordinates_to_joint
    return _remembered(('k_g', *key), lambda: pinocchio_k_g(
        arm.pinocchio_model, p, max_evaluations=ARM_BOUND_EVALUATIONS))


def _k_c(key: tuple, velocity_bound: float, arm: Any) -> CertifiedBound:
    from planar_arm_sim.controllers.coriolis_bound import pinocchio_k_c
    p = None if arm.identity_coordinates else arm.coordinates_to_joint
    return _remembered(('k_c', velocity_bound, *key), lambda: pinocchio_k_c(
        arm.pinocchio_model, p, velocity_bound, 'eq94', max_evaluations=ARM_BOUND_EVALUATIONS))


def forget_bounds() -> None:
    """Forget the remembered brackets (the bench times their computation)."""
    _BOUNDS.clear()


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
    k_g: float  # the certified upper bound
    k_g_lower: float  # a value k_g reaches
    k_g_gap: float
    k_c: float  # eq. (94), for |q'| <= velocity_bound: the certified upper bound
    k_c_lower: float
    k_c_gap: float
    velocity_bound: float
    kv_bound: float | None = None  # eq. (100b) with the upper bound of k_c
    undecided: list[str] = field(default_factory=list)  # the conditions of the open checks
    notes: list[str] = field(default_factory=list)
    equilibria: list[EquilibriumN] | None = None
    equilibria_search: EquilibriumSearch | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _square(value: Any, label: str, n: int) -> np.ndarray:
    return parse_numbers(value, label, n * n, rows=n, text=False, error=GainError,
                         what=f'{n * n} numbers (a {n}x{n} matrix, row-major)').reshape(n, n)


def _bracket_check(law: str, eq: str, condition: str, value: float, scale: float,
                   bound: CertifiedBound, constant: str, bound_text: str) -> tuple[Check, bool]:
    """``value < −scale·k`` against k in [lower, upper]: (the check, whether it is decided)."""
    upper, lower = -scale * bound.upper, -scale * bound.lower
    if value < upper:
        return Check(eq, condition, True, value, upper, upper - value, ''), True
    if value >= lower:
        reason = (f'{law} needs {condition} (eq. {eq}), and {constant} ≥ {fmt(bound.lower)} '
                  f'(reached at a joint configuration){bound_text}; got {fmt(value)}')
        return Check(eq, condition, False, value, lower, lower - value, reason), True
    reason = (f'{law} needs {condition} (eq. {eq}); got {fmt(value)}, inside the gap of the '
              f'certified {constant} in [{fmt(bound.lower)}, {fmt(bound.upper)}] (gap '
              f'{bound.gap:.2%}): not proven ({fmt(value)} < {fmt(upper)} is)')
    return Check(eq, condition, False, value, upper, upper - value, reason), False


def _kv_check(law: str, lp: np.ndarray, lv: np.ndarray, k_c: CertifiedBound
              ) -> tuple[Check, bool, float | None]:
    """Eq. (100b): (the check, whether it is decided, the bound for the upper k_c)."""
    eq_p, eq_v = EQUATIONS[law]
    condition = 'λmax(Kv) < −k_c·λmin(Kp)/λmax(Kp)'
    if not lp[-1] < 0:
        return Check(eq_v, condition, False, float(lv[-1]), None, None,
                     f'{law}: the bound of eq. {eq_v} on Kv is undefined because Kp is not '
                     f'negative definite (eq. {eq_p}); got λmax(Kp) = {fmt(lp[-1])}'), True, None
    ratio = float(lp[0] / lp[-1])
    check, decided = _bracket_check(law, eq_v, condition, float(lv[-1]), ratio, k_c, 'k_c',
                                    f', λmin(Kp)/λmax(Kp) = {fmt(ratio)}')
    return check, decided, -k_c.upper * ratio


def validate_n(law: str, kp: Any, kv: Any, bounds: ArmBounds, *, arm: Any = None,
               q_desired: Sequence[float] | None = None,
               equilibria: bool = False) -> ValidationN:
    """Check n x n gains for ``law`` against the arm's certified ``bounds`` (``arm_bounds``).

    ``equilibria`` also lists the closed loop's rest points; it needs ``arm`` and ``q_desired``
    (n angles in the arm's coordinates, rad). Raises GainError for malformed input.
    """
    try:
        law = check_law_name(law)
    except LawError as err:
        raise GainError(str(err)) from None
    if not isinstance(bounds, ArmBounds):
        raise GainError(f'bounds must be the ArmBounds of the arm (arm_bounds(arm)); got '
                        f'{type(bounds).__name__}')
    missing = [name for name in NEEDS[law] if getattr(bounds, name) is None]
    if missing:
        raise GainError(f'{law} needs the bound of {", ".join(missing)} (arm_bounds(arm, '
                        f'needs=NEEDS[{law!r}]))')
    n = bounds.n
    kp_m, kv_m = _square(kp, 'kp', n), _square(kv, 'kv', n)
    eq_p, eq_v = EQUATIONS[law]
    lp = np.linalg.eigvalsh(0.5 * (kp_m + kp_m.T))
    lv = np.linalg.eigvalsh(0.5 * (kv_m + kv_m.T))
    tol = definiteness_tolerance(kp_m, kv_m)
    zero = f'0 − {tol:.3g} (definiteness tolerance)'
    open_checks = []  # the conditions the gaps leave open
    kv_bound = None
    if law == 'pd_desired_gravity':
        kp_check, decided = _bracket_check(law, eq_p, 'λmax(Kp) < −k_g', float(lp[-1]), 1.0,
                                           bounds.k_g, 'k_g', '')
        if not decided:
            open_checks.append(kp_check)
    else:
        kp_check = upper_check(lp[-1], -tol, 'λmax(Kp)', zero, eq_p, law, 'λmax(Kp) < 0')
    if law == 'augmented_pd':
        kv_check, decided, kv_bound = _kv_check(law, lp, lv, bounds.k_c)
        if not decided:
            open_checks.append(kv_check)
    else:
        kv_check = upper_check(lv[-1], -tol, 'λmax(Kv)', zero, eq_v, law, 'λmax(Kv) < 0')
    checks = [symmetry_check(kp_m, 'Kp', eq_p, law, SYMMETRY_TOL), kp_check,
              symmetry_check(kv_m, 'Kv', eq_v, law, SYMMETRY_TOL), kv_check]
    found, search = None, None
    if equilibria:
        if arm is None or q_desired is None:
            raise GainError('the rest points (equilibria=True) need the arm and q_desired')
        q_d = parse_numbers(q_desired, 'q_desired', n, text=False, error=GainError,
                            what=f'{n} numbers (angles, rad)')
        found, search = search_equilibria_n(law, kp_m, kv_m, q_d, arm, _upper(bounds.k_g))
        others = [e for e in found if not e.is_desired]
        if others and not search.continuum:
            first = others[0]
            checks.append(Check(
                eq_p, 'q_d is the only rest point', False, None, None, None,
                f'{law}: the closed loop has {len(others)} rest point(s) besides q_d, e.g. q = '
                f'{[round(x, 4) for x in first.q_deg]} deg (joint angles '
                f'{[round(x, 4) for x in first.joint_deg]} deg, '
                f'{"locally stable" if first.stable else "not stable"}): q_d is not the only '
                f'rest point the gains are meant to make it'))
    # A condition that certainly fails decides the verdict, whatever else is open.
    failed = [c for c in checks if not c.holds and c not in open_checks]
    decided = bool(failed) or not open_checks
    if failed or open_checks:
        reason = '; '.join(c.reason for c in (failed or open_checks))
    else:
        eqs = ', '.join(sorted({c.equation for c in checks}, key=lambda e: (len(e), e)))
        reason = f'{law}: the gains meet every condition (eq. {eqs})'
    return ValidationN(
        accepted=not (failed or open_checks), decided=decided, law=law, reason=reason,
        checks=checks, kp_eigenvalues=[float(x) for x in lp],
        kv_eigenvalues=[float(x) for x in lv], k_g=_upper(bounds.k_g),
        k_g_lower=_field(bounds.k_g, 'lower'), k_g_gap=_field(bounds.k_g, 'gap'),
        k_c=_upper(bounds.k_c), k_c_lower=_field(bounds.k_c, 'lower'),
        k_c_gap=_field(bounds.k_c, 'gap'),
        velocity_bound=bounds.velocity_bound, kv_bound=kv_bound,
        undecided=[c.condition for c in open_checks], notes=_notes(law, bounds),
        equilibria=found, equilibria_search=search)


def _field(bound: CertifiedBound | None, name: str) -> float | None:
    return None if bound is None else getattr(bound, name)


def _upper(bound: CertifiedBound | None) -> float | None:
    return _field(bound, 'upper')


def _notes(law: str, bounds: ArmBounds) -> list[str]:
    if law == 'augmented_pd':
        return [f"k_c is eq. (94)'s constant for |q'| <= {exact(bounds.velocity_bound)} rad/s; "
                'at rest H(q, 0) = 0, so eq. (84) reduces to Kp phi = 0: the uniqueness '
                'condition (100b) is sufficient but not needed']
    return []
