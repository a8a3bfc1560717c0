"""The nearest gains that pass (beyond the paper): what to use instead of refused gains.

"Nearest" is the Frobenius distance sqrt(|Kp' - Kp|_F^2 + |Kv' - Kv|_F^2) in the paper's link
coordinates, over symmetric Kp', Kv' that meet every condition of the law with a margin:

* a bound -B != 0 (eq. 54a: lambda_max(Kp) < -k_g; eq. 100b: lambda_max(Kv) < -k_c kappa):
  lambda_max <= -(1 + margin) B (margin = 5 % of the bound by default);
* the bound 0 (negative definiteness, eq. 21, 54b, 64, 100a): lambda_max <= -margin s, with s
  the matrix's own scale (its largest |eigenvalue|; 1 if it is 0), as 0 has no 5 % of its own.

Why eigenvalues suffice. Every condition depends on the eigenvalues only, and for symmetric A, B
||A - B||_F >= ||lambda(A) - lambda(B)||_2 with both spectra sorted (Hoffman-Wielandt / Mirsky),
with equality when B shares A's eigenvectors in the same order. The distance splits orthogonally
into the input's antisymmetric part (fixed) and the distance from its symmetric part. So the
nearest gains keep the eigenvectors of the input's symmetric parts and only move eigenvalues:

* eq. (21), (54), (64): the two matrices are independent; each eigenvalue is clipped to its
  target (the projection onto {K = K^T, K <= t I}).
* eq. (100): the bound on Kv moves with Kp's condition number kappa = lambda_min/lambda_max. For
  a fixed kappa >= 1 both parts are closed form: Kp' = V diag(kappa b, b) V^T with
  b = min((kappa p1 + p2) / (kappa^2 + 1), -m_p) (the nearest point of a ray, clamped), and Kv'
  clipped at t(kappa) = -(1 + margin) k_c kappa. The cost f(kappa) is continuous and, between
  the breakpoints (a clip or the clamp switching on), a rational function whose stationary points
  are the real roots of a polynomial of degree <= 5. The minimum over [1, kappa_max] (beyond
  kappa_max the Kv part alone costs more than f(1)) is therefore at an end, a breakpoint or one of
  those roots: all of them are evaluated and the least is taken. Exact, no iteration.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Any

import numpy as np

DEFAULT_MARGIN = 0.05


@dataclass(frozen=True)
class Suggestion:
    """The nearest passing gains (row-major, link coordinates, paper sign)."""

    kp: list[float]
    kv: list[float]
    distance: float  # Frobenius, both matrices together
    margin: float
    unchanged: bool  # the input passes: it is its own nearest
    targets: dict[str, float]  # the eigenvalue bounds the suggestion meets

    def paste(self) -> str:
        """``kp=[...], kv=[...]`` as doubles for ``ros2 param set`` / ``--kp=``."""
        return f'kp={paste_list(self.kp)}, kv={paste_list(self.kv)}'

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out['paste'] = self.paste()
        return out


def paste_list(values: list[float]) -> str:
    # 10 significant digits: a double that reads well and stays far inside the margin
    return '[' + ', '.join(repr(float(f'{x:.10g}')) for x in values) + ']'


def _sym_eig(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lam, vec = np.linalg.eigh(0.5 * (k + k.T))
    return lam, vec


def _compose(vec: np.ndarray, lam: np.ndarray) -> np.ndarray:
    k = (vec * lam) @ vec.T
    return 0.5 * (k + k.T)  # exactly symmetric


def _zero_bound_margin(lam: np.ndarray, margin: float, floor: float = 0.0) -> float:
    scale = float(np.abs(lam).max())
    return max(margin * (scale if scale > 0 else 1.0), floor)


def nearest_passing(law: str, kp: np.ndarray, kv: np.ndarray, k_g: float, k_c: float,
                    margin: float = DEFAULT_MARGIN, passes: bool = False) -> Suggestion:
    """Return the nearest symmetric gains meeting ``law``'s conditions with ``margin``.

    See the module doc. ``passes``: the input already meets the conditions; it is then returned
    as it is. A bound of 0 ("negative definite") is also kept clear of the validator's
    definiteness tolerance (relative to the gains' scale), with the same margin: that scale is
    the suggestion's own, so a second pass uses it if the first moved it.
    """
    from planar_arm_sim.controllers.conditions import definiteness_tolerance
    if not (math.isfinite(margin) and 0 < margin < 1):
        raise ValueError(f'margin must lie in (0, 1); got {margin}')
    kp, kv = np.asarray(kp, dtype=float).reshape(2, 2), np.asarray(kv, dtype=float).reshape(2, 2)
    if passes:
        return Suggestion(kp.ravel().tolist(), kv.ravel().tolist(), 0.0, margin, True, {})
    floor = (1 + margin) * definiteness_tolerance(kp, kv)
    best = _nearest(law, kp, kv, k_g, k_c, margin, floor)
    again = (1 + margin) * definiteness_tolerance(np.array(best.kp), np.array(best.kv))
    return _nearest(law, kp, kv, k_g, k_c, margin, again) if again > floor else best


def _nearest(law: str, kp: np.ndarray, kv: np.ndarray, k_g: float, k_c: float, margin: float,
             floor: float) -> Suggestion:
    lp, vp = _sym_eig(kp)
    lv, vv = _sym_eig(kv)
    targets: dict[str, float] = {}
    if law == 'augmented_pd':
        mp = _zero_bound_margin(lp, margin, floor)
        c = (1 + margin) * k_c
        if c > 0:
            kappa, b = _best_kappa(lp, lv, mp, c)
            new_p = np.array([kappa * b, b])
            tv = -c * kappa
        else:  # k_c = 0 (no coupling): (100b) is plain negative definiteness
            new_p = np.minimum(lp, -mp)
            tv = -_zero_bound_margin(lv, margin, floor)
        new_v = np.minimum(lv, tv)
        targets = {'lambda_max(Kp) <=': -mp, 'lambda_max(Kv) <=': float(tv)}
    else:
        tp = -(1 + margin) * k_g if law == 'pd_desired_gravity' else -_zero_bound_margin(
            lp, margin, floor)
        if law == 'pd_desired_gravity' and k_g == 0:
            tp = -_zero_bound_margin(lp, margin, floor)
        tv = -_zero_bound_margin(lv, margin, floor)
        new_p, new_v = np.minimum(lp, tp), np.minimum(lv, tv)
        targets = {'lambda_max(Kp) <=': float(tp), 'lambda_max(Kv) <=': float(tv)}
    # a matrix whose eigenvalues need no change keeps its symmetric part exactly
    kp_new = _compose(vp, new_p) if np.any(new_p != lp) else 0.5 * (kp + kp.T)
    kv_new = _compose(vv, new_v) if np.any(new_v != lv) else 0.5 * (kv + kv.T)
    dist = math.sqrt(float(np.sum((kp_new - kp) ** 2) + np.sum((kv_new - kv) ** 2)))
    return Suggestion(kp_new.ravel().tolist(), kv_new.ravel().tolist(), dist, margin, False,
                      targets)


def nearest_passing_n(law: str, kp: np.ndarray, kv: np.ndarray, k_g: float, k_c: float,
                      margin: float = DEFAULT_MARGIN, passes: bool = False) -> Suggestion:
    """Return symmetric n x n gains meeting ``law``'s conditions with ``margin``.

    ``k_g`` and ``k_c`` are the certified upper bounds, so the suggestion is decided. For n = 2
    it is :func:`nearest_passing` (exact). For n > 2 the eigenvalues of the symmetric parts
    move, the eigenvectors stay: a clip for (21), (54), (64), the nearest for them; for (100)
    Kp's eigenvalues are clipped first and Kv's then clipped at the bound that Kp's ratio
    λmin/λmax sets (it passes; it is the nearest for that Kp, not over every Kp).
    """
    from planar_arm_sim.controllers.conditions import definiteness_tolerance
    kp, kv = np.asarray(kp, dtype=float), np.asarray(kv, dtype=float)
    n = kp.shape[0]
    if n == 2:
        return nearest_passing(law, kp, kv, k_g, k_c, margin, passes)
    if not (math.isfinite(margin) and 0 < margin < 1):
        raise ValueError(f'margin must lie in (0, 1); got {margin}')
    if passes:
        return Suggestion(kp.ravel().tolist(), kv.ravel().tolist(), 0.0, margin, True, {})
    floor = (1 + margin) * definiteness_tolerance(kp, kv)
    best = _nearest_n(law, kp, kv, k_g, k_c, margin, floor)
    again = (1 + margin) * definiteness_tolerance(np.array(best.kp).reshape(n, n),
                                                  np.array(best.kv).reshape(n, n))
    return _nearest_n(law, kp, kv, k_g, k_c, margin, again) if again > floor else best


def _nearest_n(law: str, kp: np.ndarray, kv: np.ndarray, k_g: float, k_c: float,
               margin: float, floor: float) -> Suggestion:
    if law != 'augmented_pd':
        return _nearest(law, kp, kv, k_g, k_c, margin, floor)
    lp, vp = _sym_eig(kp)
    lv, vv = _sym_eig(kv)
    new_p = np.minimum(lp, -_zero_bound_margin(lp, margin, floor))
    tv = -(1 + margin) * k_c * float(new_p[0] / new_p[-1])
    if k_c == 0:
        tv = -_zero_bound_margin(lv, margin, floor)
    new_v = np.minimum(lv, tv)
    kp_new = _compose(vp, new_p) if np.any(new_p != lp) else 0.5 * (kp + kp.T)
    kv_new = _compose(vv, new_v) if np.any(new_v != lv) else 0.5 * (kv + kv.T)
    dist = math.sqrt(float(np.sum((kp_new - kp) ** 2) + np.sum((kv_new - kv) ** 2)))
    return Suggestion(kp_new.ravel().tolist(), kv_new.ravel().tolist(), dist, margin, False,
                      {'lambda_max(Kp) <=': float(new_p[-1]), 'lambda_max(Kv) <=': float(tv)})


def _kp_part(kappa: np.ndarray, p1: float, p2: float, mp: float) -> tuple[np.ndarray, np.ndarray]:
    """For each kappa: b (lambda_max of the nearest Kp' with lambda_min = kappa b) and the cost."""
    b = np.minimum((kappa * p1 + p2) / (kappa ** 2 + 1), -mp)
    return b, (kappa * b - p1) ** 2 + (b - p2) ** 2


def _cost(kappa: np.ndarray, lp: np.ndarray, lv: np.ndarray, mp: float, c: float) -> np.ndarray:
    _, cp = _kp_part(kappa, lp[0], lp[1], mp)
    t = -c * kappa
    cv = sum(np.clip(v - t, 0, None) ** 2 for v in lv)
    return cp + cv


def _real_roots(poly: np.polynomial.Polynomial, imag_tol: float) -> list[float]:
    """Return the real roots of ``poly``, as finite floats.

    A leading coefficient that is tiny against the others (denormal gains) puts roots out
    near infinity, where the companion matrix overflows: those roots lie beyond any
    candidate interval, so the polynomial is trimmed of such coefficients instead.
    """
    coef = np.trim_zeros(np.asarray(poly.coef, dtype=float), 'b')
    scale = float(np.abs(coef).max()) if coef.size else 0.0
    while coef.size > 1 and abs(coef[-1]) <= 1e-250 * scale:
        coef = coef[:-1]
    if coef.size < 2:
        return []
    with np.errstate(all='ignore'):
        roots = np.atleast_1d(np.polynomial.Polynomial(coef).roots())
    return [float(r.real) for r in roots
            if np.isfinite(r) and abs(r.imag) <= imag_tol * max(1.0, abs(r))]


def _best_kappa(lp: np.ndarray, lv: np.ndarray, mp: float, c: float) -> tuple[float, float]:
    """Return argmin over kappa >= 1 of the cost of eq. (100) (module docstring), and its b."""
    p1, p2 = float(lp[0]), float(lp[1])
    f1 = float(_cost(np.array([1.0]), lp, lv, mp, c)[0])
    # beyond this the Kv part alone, (lambda_max(Kv) + c kappa)^2, exceeds f(1)
    kmax = max(1.0, (math.sqrt(f1) - float(lv[1])) / c)
    cands = [1.0, kmax]
    # breakpoints: a Kv eigenvalue starts being clipped; the clamp b = -mp switches
    cands += [-v / c for v in lv]
    cands += _real_roots(np.polynomial.Polynomial([p2 + mp, p1, mp]), 1e-12)
    # stationary points of each smooth piece (active clip set x clamp state)
    # g' (k^2 + 1)^2 / 2 of the unclamped piece
    ray = np.polynomial.Polynomial([-p1, p2]) * np.polynomial.Polynomial([p2, p1])
    sq = np.polynomial.Polynomial([1.0, 0.0, 1.0]) ** 2
    for active in ([], [1], [0, 1]):
        hv = np.polynomial.Polynomial([sum(float(lv[i]) for i in active), c * len(active)]) * c
        for poly in (ray + hv * sq,  # unclamped: (kp2 - p1)(p2 + k p1) + c sum(v + ck)(k^2+1)^2
                     np.polynomial.Polynomial([mp * p1, mp * mp]) + hv):  # clamped at -mp
            if np.any(poly.coef != 0):
                cands += _real_roots(poly, 1e-9)
    k = np.array([x for x in cands if math.isfinite(x) and 1.0 <= x <= kmax] or [1.0])
    costs = _cost(k, lp, lv, mp, c)
    best = float(k[int(np.argmin(costs))])
    b, _ = _kp_part(np.array([best]), p1, p2, mp)
    return best, float(b[0])
