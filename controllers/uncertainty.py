"""Gains that pass for an uncertain arm (beyond the paper): a box of model parameters.

The user gives ranges for the plant's parameters (a payload: ``m2=1:1.5``; ``a2=0.25:0.3``); the
controller keeps its own (nominal) model. The verdict holds for every arm in the box:

* The paper's conditions depend on the arm only through k_g (eq. 54a) and k_c (eq. 100b):
  k_g = g max(m1 a1 + m2 l1, m2 a2) (eq. 7) and k_c = n^2 m2 l1 a2 |q'|max (eq. 94). Every
  parameter is >= 0 and each is a sum of products of parameters with coefficients >= 0, so both
  are nondecreasing in every parameter (the max of nondecreasing functions is nondecreasing): over
  a box, both attain their maximum at the upper corner (every ranged parameter at its upper end).
  The conditions checked with that corner's constants therefore hold for every arm in the box;
  that corner is the worst-case arm of eq. (54a) and (100b). Eq. (21) and (64) do not involve
  the arm at all.
* With a plant that differs from the controller's model, the rest point moves off q_d (or new
  ones appear). The equilibria are computed (controllers/equilibria.py) at every corner and at a
  sample inside the box, each with the rest point nearest q_d: the steady-state error, also in
  closed form to first order, phi ~ (A(q_d) Kp - db/dq(q_d))^-1 b(q_d) (the equilibrium
  equation F(phi) = A Kp phi - b(q) = 0 linearized at phi = 0; for PD + desired gravity
  phi ~ (Kp - dG_p/dq(q_d))^-1 (G_p(q_d) - G_c(q_d))).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
import itertools
import math
import re
from typing import Any, Sequence

import numpy as np

from planar_arm_sim.arm.model import ArmModel, ModelError, PARAMETER_DOC
from planar_arm_sim.arm.paper import QD_LINK
from planar_arm_sim.controllers.equilibria import rest_point_form, search_equilibria
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.controllers.numbers import ASCII_ONLY, parse_float
from planar_arm_sim.errors import exact, RangeError
from planar_arm_sim.limits import DEFAULT_VELOCITY_BOUND, MAX_MODEL_VALUE

_ITEM = re.compile(r'^\s*([A-Za-z0-9_]+)\s*=\s*([^:]+?)\s*:\s*(.+?)\s*$')


def parse_model_ranges(items: str | Sequence[str], label: str = 'model_ranges'
                       ) -> dict[str, tuple[float, float]]:
    """``'m2=1:1.5'`` items (a list, or one string separated by commas or spaces) -> ranges."""
    if isinstance(items, str):
        items = [x for x in re.split(r'[\s,]+', items.strip()) if x]
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        if not isinstance(item, str):
            raise RangeError(f'{label}: each range must be a string NAME=LOW:HIGH; got {item!r}')
        m = _ITEM.match(item)
        if not m:
            raise RangeError(f'{label}: {item!r} is not NAME=LOW:HIGH (e.g. m2=1:1.5)')
        name, low_text, high_text = m.groups()
        if name not in PARAMETER_DOC:
            raise RangeError(f'{label}: unknown model parameter {name!r} in {item!r}; allowed: '
                             f'{", ".join(PARAMETER_DOC)}')
        if name in out:
            raise RangeError(f'{label}: {name} is given twice')
        bounds = []
        for text in (low_text, high_text):
            try:
                bounds.append(parse_float(text, 'a bound', ValueError))
            except ValueError:
                raise RangeError(f'{label}: {item!r}: the bounds must be numbers; got {text!r} '
                                 f'(numbers are {ASCII_ONLY})') from None
        low, high = bounds
        may_be_zero = PARAMETER_DOC[name][1]
        if not (math.isfinite(low) and math.isfinite(high)):
            raise RangeError(f'{label}: {item!r}: the bounds must be finite')
        if low > high:
            raise RangeError(f'{label}: {item!r}: LOW must be <= HIGH; got {exact(low)} > '
                             f'{exact(high)}')
        if low < 0 or (low == 0 and not may_be_zero):
            raise RangeError(f'{label}: {item!r}: {name} must be {">=" if may_be_zero else ">"} '
                             f'0; got {exact(low)}')
        if high > MAX_MODEL_VALUE:
            raise RangeError(f'{label}: {item!r}: {name} must be <= {exact(MAX_MODEL_VALUE)}; '
                             f'got {exact(high)}')
        out[name] = (low, high)
    return out


def ranges_text(ranges: dict[str, tuple[float, float]]) -> str:
    return ' '.join(f'{k}={exact(lo)}:{exact(hi)}' for k, (lo, hi) in ranges.items())


def _arm(nominal: ArmModel, values: dict[str, float]) -> ArmModel:
    try:
        return replace(nominal, **values)
    except ModelError as err:  # parse_model_ranges keeps every value valid
        raise RangeError(str(err)) from None


def worst_case_arm(nominal: ArmModel, ranges: dict[str, tuple[float, float]]) -> ArmModel:
    """Return the arm with the largest k_g and k_c in the box.

    Every ranged parameter at its upper end (both constants are nondecreasing in every
    parameter: module docstring).
    """
    return _arm(nominal, {k: hi for k, (_, hi) in ranges.items()})


def corners(nominal: ArmModel, ranges: dict[str, tuple[float, float]]) -> list[ArmModel]:
    names = list(ranges)
    return [_arm(nominal, dict(zip(names, pick)))
            for pick in itertools.product(*(sorted(set(ranges[n])) for n in names))]


def samples(nominal: ArmModel, ranges: dict[str, tuple[float, float]], count: int,
            seed: int = 0) -> list[ArmModel]:
    """``count`` arms drawn uniformly inside the box (a fixed seed: the report is repeatable)."""
    rng = np.random.default_rng(seed)
    names = list(ranges)
    lo = np.array([ranges[n][0] for n in names])
    hi = np.array([ranges[n][1] for n in names])
    return [_arm(nominal, dict(zip(names, (lo + (hi - lo) * u).tolist())))
            for u in rng.random((count, len(names)))]


def arm_text(arm: ArmModel, ranges: dict[str, tuple[float, float]]) -> str:
    return ', '.join(f'{k} = {exact(getattr(arm, k))}' for k in ranges)


# --- the steady state when the plant differs from the controller's model ----------------------

def first_order_offset(law: ControlLaw, plant: ArmModel) -> np.ndarray:
    """Return the rest point's offset from q_d, first order in the model error.

    phi ~ (A(q_d) Kp - db/dq(q_d))^-1 b(q_d) (module docstring); link coordinates, rad.
    """
    alpha, beta, (m11, m22, c) = rest_point_form(law, plant)
    qd = law.q_desired
    b = alpha * np.cos(qd) + beta
    a = np.array([[m11, c * math.cos(qd[0] - qd[1])], [c * math.cos(qd[0] - qd[1]), m22]])
    jac = a @ law.kp + np.diag(alpha * np.sin(qd))  # d/dphi of A Kp phi - b at phi = 0
    return np.linalg.solve(jac, b)


@dataclass
class ArmCheck:
    """One arm of the box: its constants, its rest points, the steady-state error."""

    arm: dict[str, float]
    kind: str  # 'corner' or 'sample'
    k_g: float
    k_c: float
    equilibria: int
    stable_equilibria: int
    complete: bool
    rest_point_deg: list[float] | None  # the rest point nearest q_d (link, deg)
    rest_point_stable: bool | None
    offset_deg: list[float] | None  # rest point - q_d (link, deg): the steady-state error
    offset_first_order_deg: list[float] | None


@dataclass
class RobustReport:
    ranges: dict[str, list[float]]
    worst_case_arm: dict[str, float]
    k_g_worst: float
    k_c_worst: float
    accepted: bool
    reason: str
    worst_offset_arm: dict[str, float] | None = None
    worst_offset_deg: float | None = None
    arms: list[ArmCheck] = field(default_factory=list)
    simulated: dict[str, Any] | None = None
    proof: str = ('k_g (eq. 7) and k_c (eq. 94) are nondecreasing in every model parameter '
                  '(sums of products of nonnegative parameters), so their maximum over the box '
                  'is at the corner with every ranged parameter at its upper end')

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def check_arm(law: ControlLaw, plant: ArmModel, ranges: dict[str, tuple[float, float]],
              kind: str, velocity_bound: float) -> ArmCheck:
    from planar_arm_sim.controllers.conditions import coriolis_bound, gravity_lipschitz
    eqs, search = search_equilibria(law, plant)
    near = min(eqs, key=lambda e: float(np.abs(np.array(e.q_link) - law.q_desired).max()),
               default=None)
    try:
        first = np.degrees(first_order_offset(law, plant)).tolist()
    except np.linalg.LinAlgError:
        first = None
    offset = None if near is None else (np.array(near.q_link_deg)
                                        - np.degrees(law.q_desired)).tolist()
    return ArmCheck(
        arm={k: getattr(plant, k) for k in ranges}, kind=kind,
        k_g=gravity_lipschitz(plant).value, k_c=coriolis_bound(plant, velocity_bound).value,
        equilibria=len(eqs), stable_equilibria=sum(e.stable for e in eqs),
        complete=search.complete and search.continuum is None,
        rest_point_deg=None if near is None else near.q_link_deg,
        rest_point_stable=None if near is None else near.stable,
        offset_deg=offset, offset_first_order_deg=first)


def robust_validation(law_name: str, kp: Any, kv: Any, controller_model: ArmModel,
                      plant: ArmModel, ranges: dict[str, tuple[float, float]],
                      velocity_bound: float = DEFAULT_VELOCITY_BOUND,
                      q_desired: Sequence[float] | None = None, equilibria: bool = True,
                      n_samples: int = 8) -> tuple[Any, RobustReport]:
    """Give the verdict for every arm in the box around ``plant``, and the report.

    See the module docstring. Returns (the ValidationResult with the worst-case arm's
    constants, the report).
    """
    from planar_arm_sim.controllers.conditions import validate
    worst = worst_case_arm(plant, ranges)
    result = validate(law_name, kp, kv, worst, velocity_bound)
    where = (f' [for every arm with {ranges_text(ranges)}: worst case {arm_text(worst, ranges)}'
             f', k_g = {result.k_g:.4f}, k_c = {result.k_c:.4f}]')
    result.reason += where
    report = RobustReport(
        ranges={k: list(v) for k, v in ranges.items()},
        worst_case_arm={k: getattr(worst, k) for k in ranges}, k_g_worst=result.k_g,
        k_c_worst=result.k_c, accepted=result.accepted, reason=result.reason)
    if not equilibria:
        return result, report
    q_d = np.array(QD_LINK) if q_desired is None else np.asarray(
        q_desired, dtype=float)
    try:
        law = ControlLaw(law_name, kp, kv, q_d, controller_model)
    except ValueError:
        return result, report
    arms = [(a, 'corner') for a in corners(plant, ranges)]
    arms += [(a, 'sample') for a in samples(plant, ranges, n_samples)]
    report.arms = [check_arm(law, a, ranges, kind, velocity_bound) for a, kind in arms]
    with_offset = [c for c in report.arms if c.offset_deg is not None]
    if with_offset:
        top = max(with_offset, key=lambda c: float(np.abs(c.offset_deg).max()))
        report.worst_offset_arm = top.arm
        report.worst_offset_deg = float(np.abs(top.offset_deg).max())
    return result, report
