"""The rest points of the closed loop for an arm of n joints (a URDF arm), beyond the paper.

At rest (q' = q'' = 0, C(q, 0) = 0) the loop of each law with the exact model is, with
phi = q - q_d, in the arm's coordinates q:

* pd_gravity (11), augmented_pd (71):   Kp phi = 0;
* computed_torque (55):                 M(q) Kp phi = 0, M(q) > 0, so Kp phi = 0;
* pd_desired_gravity (22):              F(q) = Kp phi - (G(q) - G(q_d)) = 0.

So for the first three q_d is the only rest point when Kp is nonsingular (a negative definite
Kp is), and q_d + ker Kp otherwise (theory, no search). For pd_desired_gravity, with Kp
nonsingular, phi = Kp^-1 (G(q_d + phi) - G(q_d)) and ||Kp^-1 (G(a) - G(b))|| <= k_g / sigma_min
||a - b||: when sigma_min(Kp) > k_g (eq. 54a for a symmetric Kp: sigma_min = -lambda_max) the map
is a contraction of R^n and q_d its only fixed point (Banach). Otherwise the rest points are
searched: root finding (scipy's hybrid Powell method, analytic Jacobian Kp - dG/dq) from a
deterministic set of starts over the joint angles [-pi, pi]^n. Unlike the two-link search
(controllers/equilibria.py) nothing bounds what the starts miss, so the list is never claimed
complete. Each rest point is classified from the analytic linearization of the loop.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Any

import numpy as np

from planar_arm_sim.controllers.equilibria import EquilibriumSearch, RANK_TOL
from planar_arm_sim.controllers.laws_n import augmented_omega_n
from planar_arm_sim.errors import LawError

# Starts of the root finding per joint (a Halton sequence over [-pi, pi]^n, deterministic).
STARTS_PER_JOINT = 64
# A start's end point is a rest point when max |F| is at most this times the torque scale.
RESIDUAL_TOL = 1e-9
# Two rest points closer than this (rad, max norm, relative to 1 + |q|) are one.
SAME_POINT = 1e-6


@dataclass(frozen=True)
class EquilibriumN:
    """A rest point: in the arm's coordinates q and in the URDF's joint angles theta."""

    q: list[float]  # rad
    q_deg: list[float]
    joint_deg: list[float]  # theta = T^-1 q
    is_desired: bool
    stable: bool  # locally asymptotically stable (linearization)
    max_real_eigenvalue: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _linearization(law: str, kp: np.ndarray, kv: np.ndarray, arm: Any,
                   q: np.ndarray) -> np.ndarray:
    """Return the loop's 2n x 2n matrix at the rest point q (analytic; H q' drops)."""
    n = len(q)
    m = arm.inertia(q)
    if law == 'pd_desired_gravity':  # D U = G(q_d) + Kp phi + Kv q': minus the plant's dG/dq
        jq, jv = kp - arm.gravity_jacobian(q), kv
    elif law == 'computed_torque':  # M (Kp phi + Kv q') at phi = 0, q' = 0
        jq, jv = m @ kp, m @ kv
    elif law == 'augmented_pd':  # C(q, q') Omega phi has no first-order term at phi = 0
        jq, jv = kp, kv - m @ augmented_omega_n(kp, kv)
    else:  # pd_gravity: the law's G(q) cancels the plant's
        jq, jv = kp, kv
    minv = np.linalg.inv(m)
    return np.block([[np.zeros((n, n)), np.eye(n)], [minv @ jq, minv @ jv]])


def rest_point(law: str, kp: np.ndarray, kv: np.ndarray, arm: Any, q: np.ndarray,
               q_d: np.ndarray, desired: bool | None = None) -> EquilibriumN:
    """Return the rest point ``q`` with its coordinates and its class (linearization)."""
    top = float(np.linalg.eigvals(_linearization(law, kp, kv, arm, q)).real.max())
    deg = np.degrees(q)
    if desired is None:
        desired = bool(np.abs(q - q_d).max() <= SAME_POINT * (1 + float(np.abs(q_d).max())))
    return EquilibriumN(q=[float(x) for x in q], q_deg=[float(x) for x in deg],
                        joint_deg=[float(x) for x in np.degrees(arm.to_joint(q))],
                        is_desired=desired, stable=bool(top < 0), max_real_eigenvalue=top)


_WHY = {
    'pd_gravity': 'at rest eq. (11) gives Kp (q - q_d) = 0 (the law cancels G)',
    'computed_torque': 'at rest eq. (55) gives M(q) Kp (q - q_d) = 0 with M(q) > 0',
    'augmented_pd': 'at rest eq. (71) gives Kp (q - q_d) = 0 (C(q, 0) = 0, the law cancels G)',
}


def search_equilibria_n(law: str, kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray, arm: Any,
                        k_g_upper: float) -> tuple[list[EquilibriumN], EquilibriumSearch]:
    """Every rest point that can be found, and how that is known (module docstring)."""
    n = len(q_d)
    sv = np.linalg.svd(kp, compute_uv=False)
    singular = sv[0] == 0.0 or sv[-1] <= RANK_TOL * sv[0]
    try:
        desired = rest_point(law, kp, kv, arm, q_d, q_d, True)
    except (LawError, np.linalg.LinAlgError) as err:
        return [], EquilibriumSearch('theory', False, f'not classified: {err}')
    if law != 'pd_desired_gravity':
        if not singular:
            return [desired], EquilibriumSearch(
                'theory', True, f'all of R^{n}: {_WHY[law]}, and Kp is nonsingular '
                f'(sigma_min = {sv[-1]:.4g}): q_d is the only rest point')
        rank = int(np.sum(sv > RANK_TOL * sv[0])) if sv[0] > 0 else 0
        return [EquilibriumN(**{**desired.to_dict(), 'stable': False})], EquilibriumSearch(
            'theory', True, f'all of R^{n}: {_WHY[law]}',
            continuum=f'Kp is singular (rank {rank} of {n}): every q in q_d + ker Kp is a rest '
                      'point, not isolated points; q_d is listed as its representative')
    if not singular and sv[-1] > k_g_upper:
        return [desired], EquilibriumSearch(
            'theory', True, f'all of R^{n}: q - q_d = Kp^-1 (G(q) - G(q_d)) is a contraction, '
            f'sigma_min(Kp) = {sv[-1]:.6g} > k_g <= {k_g_upper:.6g} (eq. 54a): q_d is the only '
            'rest point')
    return _search(kp, kv, q_d, arm)


def _search(kp: np.ndarray, kv: np.ndarray, q_d: np.ndarray,
            arm: Any) -> tuple[list[EquilibriumN], EquilibriumSearch]:
    from scipy.optimize import root
    from scipy.stats import qmc

    n = len(q_d)
    g_d = arm.gravity(q_d)

    def residual(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return kp @ (q - q_d) - (arm.gravity(q) - g_d), kp - arm.gravity_jacobian(q)

    count = STARTS_PER_JOINT * n
    thetas = -math.pi + 2 * math.pi * qmc.Halton(d=n, scramble=False).random(count + 1)[1:]
    starts = [arm.from_joint(theta) for theta in thetas]
    found = [np.array(q_d, dtype=float)]
    failed = 0
    for start in starts:
        with np.errstate(all='ignore'):
            sol = root(residual, start, jac=True, method='hybr')
        q = sol.x
        if not np.all(np.isfinite(q)):
            failed += 1
            continue
        f, _ = residual(q)
        scale = 1.0 + float(np.abs(g_d).max()) + float(np.abs(kp).max() * np.abs(q - q_d).max())
        if not float(np.abs(f).max()) <= RESIDUAL_TOL * scale:
            failed += 1
            continue
        if any(np.abs(q - p).max() <= SAME_POINT * (1 + float(np.abs(p).max())) for p in found):
            continue
        found.append(q)
    found[1:] = sorted(found[1:], key=lambda p: float(np.abs(p - q_d).max()))
    points = [rest_point('pd_desired_gravity', kp, kv, arm, q, q_d, i == 0)
              for i, q in enumerate(found)]
    region = (f'root finding from {count} starts (a Halton sequence) over the joint angles '
              f'[-pi, pi]^{n} and from q_d, rest points kept wherever they lie')
    notes = [f'n = {n} > 2: no region is covered cell by cell as for the two-link arm, so a '
             'rest point no start reaches is missed']
    if failed:
        notes.append(f'{failed} of {count} starts did not converge to a rest point')
    return points, EquilibriumSearch('roots', False, region, notes=notes,
                                     cells_tested=count)
