"""The gain conditions of contract §3 (stability, uniqueness of q_d); the closed-loop rest points.

The validator refuses on the paper's (sufficient) conditions only. Beyond the paper it also finds
every equilibrium of the closed loop (controllers/equilibria.py: over a region that provably holds
them all, or it says it could not) and classifies each from the analytic linearization; that is
reported, never a reason to refuse.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import math
from typing import Any, Sequence

import numpy as np
from planar_arm_sim.arm.model import ArmModel, D
from planar_arm_sim.arm.paper import QD_LINK
from planar_arm_sim.controllers.equilibria import Equilibrium, EquilibriumSearch, \
    search_equilibria
from planar_arm_sim.controllers.laws import (
    augmented_omega, check_law_name, ControlLaw, LawError, LAW_NAMES)
from planar_arm_sim.controllers.numbers import N_DOF, parse_matrix, parse_vector
from planar_arm_sim.errors import exact, GainError
from planar_arm_sim.limits import DEFAULT_VELOCITY_BOUND

SYMMETRY_TOL = 1e-9

# law -> (equation of the Kp condition, equation of the Kv condition)
EQUATIONS = {
    'pd_gravity': ('21a', '21b'),
    'pd_desired_gravity': ('54a', '54b'),
    'computed_torque': ('64a', '64b'),
    'augmented_pd': ('100a', '100b'),
}


# --- the constants of Property 3 and eq. (93)-(94) ------------------------------------------

@dataclass(frozen=True)
class Constant:
    value: float
    method: str
    alternative: float | None = None  # the looser bound the paper states, for reference


def gravity_lipschitz(model: ArmModel) -> Constant:
    """k_g = max_q ||dG/dq||_2 (eq. 7; exact: dG/dq is diagonal), with eq. (6) for reference."""
    # dG/dq = diag(-g1 sin q1, -g2 sin q2) (the model's gravity_jacobian): a diagonal matrix's
    # 2-norm is its largest |entry|, and that peaks at |sin q_i| = 1.
    exact = float(np.abs(np.diag(model.gravity_jacobian(np.full(N_DOF, math.pi / 2)))).max())
    eq6 = N_DOF * exact  # n max_ij |dG_i/dq_j|, eq. (6): what the paper states, twice too large
    return Constant(exact, 'eq. (7): max over q of the spectral norm of dG/dq (exact)', eq6)


def coriolis_bound(model: ArmModel, velocity_bound: float) -> Constant:
    """k_c = n^2 max |H_ij| for |q'| <= velocity_bound, eq. (94)."""
    if not (math.isfinite(velocity_bound) and velocity_bound > 0):
        raise GainError(f'velocity_bound must be a positive finite number of rad/s; '
                        f'got {velocity_bound}')
    value = N_DOF ** 2 * model.c * velocity_bound
    return Constant(value, f"eq. (94): n^2 m2 l1 a2 |q'|max with |q'| <= {exact(velocity_bound)} "
                           'rad/s (the paper leaves the velocity bound implicit)')


# --- checks ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Check:
    """One condition: ``value < bound`` (or ``<=`` for symmetry) must hold."""

    equation: str
    condition: str
    holds: bool
    value: float | None
    bound: float | None
    margin: float | None  # bound - value: > 0 where it holds
    reason: str


@dataclass
class ValidationResult:
    accepted: bool
    law: str
    reason: str
    checks: list[Check]
    k_g: float
    k_g_method: str
    k_g_eq6: float
    k_c: float
    k_c_method: str
    velocity_bound: float
    kp_eigenvalues: list[float]
    kv_eigenvalues: list[float]
    kv_bound: float | None
    equilibria: list[Equilibrium] | None = None
    notes: list[str] = field(default_factory=list)
    sampling: 'SamplingCheck | None' = None
    equilibria_search: EquilibriumSearch | None = None

    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.holds]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def fmt(x: float) -> str:
    """Return ``x`` with 4 decimals and the paper's typographic minus."""
    return f'{x:.4f}'.replace('-', '\u2212')


def symmetry_check(k: np.ndarray, label: str, eq: str, law: str, tol: float) -> Check:
    """Return the check |K - K^T|max <= ``tol`` of eq. ``eq`` for the matrix ``label``."""
    asym = float(np.abs(k - k.T).max())
    holds = asym <= tol
    reason = '' if holds else (
        f'{law} needs {label} = {label}^T (eq. {eq}); got |{label} - {label}^T|max = '
        f'{exact(asym)} > tolerance {exact(tol)}')
    return Check(eq, f'{label} = {label}^T', holds, asym, tol, tol - asym, reason)


def definiteness_tolerance(*gains: np.ndarray) -> float:
    """Return how far below 0 λmax must be for "negative definite".

    SYMMETRY_TOL times the gains' scale (largest |entry| of Kp and Kv, at least 1 N m/rad).
    Without it Kv = −1e-300·I "meets every condition": an undamped arm.
    """
    scale = max([1.0] + [float(np.abs(k).max()) for k in gains])
    return SYMMETRY_TOL * scale


def upper_check(value: float, bound: float, what: str, bound_text: str, eq: str,
                law: str, condition: str = '') -> Check:
    """Return the check ``value < bound`` of eq. ``eq``, its refusal naming the value."""
    holds = value < bound
    got = fmt(value) if value == 0 or abs(value) >= 1e-4 else \
        f'{value:.4g}'.replace('-', '\u2212', 1)  # tiny: 4 digits, not -0.0000
    reason = '' if holds else f'{law} needs {what} < {bound_text} (eq. {eq}); got {got}'
    return Check(eq, condition or f'{what} < {bound_text}', holds, value, bound, bound - value,
                 reason)


def validate(law: str, kp: Any, kv: Any, model: ArmModel | None = None,
             velocity_bound: float = DEFAULT_VELOCITY_BOUND, symmetry_tol: float = SYMMETRY_TOL,
             q_desired: Sequence[float] | None = None, equilibria: bool = False,
             plant: ArmModel | None = None, dt: float | None = None) -> ValidationResult:
    """Check the conditions of contract §3 for ``law`` with gains ``kp``, ``kv`` (paper sign).

    Raises :class:`GainError` for malformed input (not a refusal). ``q_desired`` (link
    coordinates, rad; default the paper's eq. 102) is used when ``equilibria`` is true or ``dt``
    is given; with ``dt`` the result also carries the zero-order-hold check (reported, never a
    reason to refuse: the paper's conditions are for the continuous-time loop).
    """
    try:
        law = check_law_name(law)
    except LawError as err:
        raise GainError(str(err)) from None
    model = model or ArmModel()
    kp_m = parse_matrix(kp, 'kp')
    kv_m = parse_matrix(kv, 'kv')
    if not (isinstance(velocity_bound, (int, float)) and not isinstance(velocity_bound, bool)):
        raise GainError(f'velocity_bound must be a number; got {velocity_bound!r}')
    kg = gravity_lipschitz(model)
    kc = coriolis_bound(model, float(velocity_bound))
    eq_p, eq_v = EQUATIONS[law]
    kp_s = 0.5 * (kp_m + kp_m.T)
    kv_s = 0.5 * (kv_m + kv_m.T)
    lp = np.linalg.eigvalsh(kp_s)  # ascending: lp[0] = lambda_min, lp[-1] = lambda_max
    lv = np.linalg.eigvalsh(kv_s)
    tol = definiteness_tolerance(kp_m, kv_m)
    kv_check, kv_bound = _kv_condition(law, lp, lv, kc.value, tol)
    checks = [symmetry_check(kp_m, 'Kp', eq_p, law, symmetry_tol),
              _kp_condition(law, lp, kg.value, tol),
              symmetry_check(kv_m, 'Kv', eq_v, law, symmetry_tol),
              kv_check]
    failed = [c for c in checks if not c.holds]
    if failed:
        reason = '; '.join(c.reason for c in failed)
    else:
        eqs = ', '.join(sorted({c.equation for c in checks}, key=lambda e: (len(e), e)))
        reason = f'{law}: the gains meet every condition (eq. {eqs})'
    result = ValidationResult(
        accepted=not failed, law=law, reason=reason, checks=checks,
        k_g=kg.value, k_g_method=kg.method, k_g_eq6=float(kg.alternative),
        k_c=kc.value, k_c_method=kc.method, velocity_bound=float(velocity_bound),
        kp_eigenvalues=[float(x) for x in lp], kv_eigenvalues=[float(x) for x in lv],
        kv_bound=kv_bound)
    result.notes.extend(_law_notes(law, kp_m, kv_m))
    if equilibria or dt is not None:
        q_d = np.array(QD_LINK) if q_desired is None else np.asarray(
            q_desired, dtype=float)
        _add_loop_checks(result, kp_m, kv_m, q_d, model, plant or model, equilibria, dt)
    return result


def _below_zero(tol: float) -> str:
    return f'0 − {tol:.3g} (definiteness tolerance)'


def _kp_condition(law: str, lp: np.ndarray, kg: float, tol: float) -> Check:
    """λmax(Kp) < −k_g for eq. (54a); λmax(Kp) < 0 for eq. (21a), (64a), (100a)."""
    eq_p = EQUATIONS[law][0]
    if law == 'pd_desired_gravity':
        return upper_check(lp[-1], -kg, 'λmax(Kp)', f'−k_g = {fmt(-kg)}', eq_p, law)
    return upper_check(lp[-1], -tol, 'λmax(Kp)', _below_zero(tol), eq_p, law, 'λmax(Kp) < 0')


def _kv_condition(law: str, lp: np.ndarray, lv: np.ndarray, kc: float,
                  tol: float) -> tuple[Check, float | None]:
    """λmax(Kv) < −k_c·λmin(Kp)/λmax(Kp) for eq. (100b), < 0 for the others; and that bound."""
    eq_p, eq_v = EQUATIONS[law]
    if law != 'augmented_pd':
        return upper_check(lv[-1], -tol, 'λmax(Kv)', _below_zero(tol), eq_v, law,
                           'λmax(Kv) < 0'), None
    if not lp[-1] < 0:
        return Check(
            eq_v, 'λmax(Kv) < −k_c·λmin(Kp)/λmax(Kp)', False, float(lv[-1]), None, None,
            f'{law}: the bound of eq. {eq_v} on Kv is undefined because Kp is not negative '
            f'definite (eq. {eq_p}); got λmax(Kp) = {fmt(lp[-1])}'), None
    kv_bound = -kc * lp[0] / lp[-1]
    return upper_check(lv[-1], kv_bound, 'λmax(Kv)',
                       f'−k_c·λmin(Kp)/λmax(Kp) = {fmt(kv_bound)}', eq_v, law), kv_bound


def _add_loop_checks(result: ValidationResult, kp_m: np.ndarray, kv_m: np.ndarray,
                     q_d: np.ndarray, model: ArmModel, plant: ArmModel, equilibria: bool,
                     dt: float | None) -> None:
    """Add the loop's rest points and its zero-order-hold check (``dt``) to ``result``."""
    try:
        ctrl = ControlLaw(result.law, kp_m, kv_m, q_d, model)
    except LawError as err:
        result.notes.append(f'equilibria and sampling not computed: {err}')
        return
    if equilibria:
        result.equilibria, result.equilibria_search = search_equilibria(ctrl, plant)
    if dt is not None:
        result.sampling = sampling_check(ctrl, dt, plant)


def _law_notes(law: str, kp_m: np.ndarray, kv_m: np.ndarray) -> list[str]:
    """Return the notes beyond the conditions: eq. (84) at rest, the pole design of eq. (70)."""
    if law == 'augmented_pd':
        return ['at rest H(q, 0) = 0, so eq. (84) reduces to Kp phi = 0: the uniqueness '
                'condition (100b) is sufficient but not needed for this arm']
    if law == 'computed_torque':
        diag = all(np.allclose(k, np.diag(np.diag(k))) for k in (kp_m, kv_m))
        w = np.sqrt(np.clip(-np.diag(kp_m), 0, None))
        if diag and np.all(w > 0) and np.allclose(-np.diag(kv_m), 2 * w):
            return [f'the gains follow the pole design of eq. (70) with w = '
                    f'{[round(float(x), 6) for x in w]}']
    return []


# --- the zero-order hold (beyond the paper) -----------------------------------------------------

@dataclass(frozen=True)
class SamplingCheck:
    """Check that the velocity loop survives holding U over a step of ``dt``.

    Near rest q'' ~ A(q) q' with A = M^-1 D dU/dq' (H q' is quadratic in q'). With U held over
    a step, q'_{k+1} ~ (I + dt A) q'_k, so every eigenvalue of I + dt A must lie inside the unit
    circle: ``rho`` = the largest modulus over the arm's configurations must be < 1.
    """

    dt: float
    rho: float
    holds: bool
    reason: str


def sampling_check(law: ControlLaw, dt: float, plant: ArmModel | None = None) -> SamplingCheck:
    plant = plant or law.model
    if not (math.isfinite(dt) and dt > 0):
        raise GainError(f'dt must be a positive finite number of seconds; got {dt}')
    rho = 0.0
    h = 1e-6
    # M depends on q1 - q2 only: sweep that difference around the set-point.
    for delta in np.linspace(-math.pi, math.pi, 73):
        q = np.array([law.q_desired[1] + delta, law.q_desired[1]])
        dudv = np.column_stack([
            (law(q, h * e) - law(q, -h * e)) / (2 * h) for e in np.eye(2)])
        a = np.linalg.solve(plant.inertia(q), D @ dudv)
        rho = max(rho, float(np.abs(np.linalg.eigvals(np.eye(2) + dt * a)).max()))
    holds = rho < 1.0
    reason = (f'zero-order hold at dt = {dt:g} s: velocity loop factor {rho:.4f} < 1' if holds
              else f'zero-order hold at dt = {dt:g} s: the velocity loop is unstable (factor '
                   f'{rho:.4f} >= 1): the sampled loop can diverge although the conditions '
                   'of the paper hold; reduce |Kv| or dt')
    return SamplingCheck(float(dt), rho, holds, reason)


# --- equilibria (beyond the paper): controllers/equilibria.py ---------------------------------

def closed_loop_rhs(law: ControlLaw, plant: ArmModel, x: np.ndarray) -> np.ndarray:
    q, dq = x[:2], x[2:]
    return np.concatenate([dq, plant.forward_dynamics(q, dq, law(q, dq))])


def find_equilibria(law: ControlLaw, plant: ArmModel | None = None) -> list[Equilibrium]:
    """Return every rest point of the closed loop (q' = 0).

    :func:`search_equilibria` also says how that is known (the region, whether the list is
    provably complete).
    """
    return search_equilibria(law, plant)[0]


__all__ = ['Check', 'Constant', 'coriolis_bound', 'Equilibrium', 'EquilibriumSearch',
           'find_equilibria', 'GainError', 'search_equilibria',
           'gravity_lipschitz', 'LAW_NAMES', 'parse_matrix', 'parse_vector', 'validate',
           'ValidationResult', 'augmented_omega']
