"""Certified bounds of k_c (eq. 94), the Coriolis/centripetal constant, for a revolute arm.

H(q, x) = C(q, x) of eq. (1) is built from the Christoffel symbols of M(q) (Property 2 holds
for this choice):

    c_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i),   [C(q, x) y]_i = sum_jk c_ijk y_j x_k.

Two constants, each bracketed by a branch and bound over q (proof: docs/gravity_bound.md):

- ``'eq94'``: the paper's k_c = n^2 max_{q, i, j, |x_k| <= v} |C_ij(q, x)|
  = n^2 v max_q max_ij sum_k |c_ijk(q)| (0.5 for Table 1 with v = 1 rad/s);
- ``'bilinear'``: k_c = v max_q max_{|x| = |y| = 1} ||C(q, x) y||, the least constant with
  ||H(q, q') y|| <= k_c ||y|| for every |q'| <= v: v times the spectral norm of the 3-tensor
  c(q) (eq. 94's value bounds it with a factor n to spare).

The inner maximum over x, y at one q is nonconvex: the lower side uses unit vectors from an
alternating power iteration (a value the tensor reaches), the upper side the least spectral
norm of its unfoldings (every unit y x^T is a unit vector of the unfolding).
"""

from __future__ import annotations

from dataclasses import replace
import itertools
import math
from typing import Any, Callable, Sequence

import numpy as np
from planar_arm_sim.controllers.gravity_bound import (
    branch_and_bound, CertifiedBound, Chain, chain_from_pinocchio, chain_path,
    change_value_coordinates, check_box, check_budget, check_number, configuration,
    coordinate_map, distance_bounds, transform_tensor)
from planar_arm_sim.errors import exact, ModelError
from planar_arm_sim.limits import DEFAULT_BOUND_EVALUATIONS, DEFAULT_GAP_TARGET, \
    DEFAULT_VELOCITY_BOUND, MAX_TRIGONOMETRIC_SAMPLES

NORMS = ('eq94', 'bilinear')
# Fixed number of alternating power steps for the inner lower bound: deterministic.
POWER_STEPS = 10

Christoffel = Callable[[np.ndarray], np.ndarray]


# --- amplitudes from the geometry --------------------------------------------------------------

def inertia_second_derivative_bounds(chain: Chain, spins: Sequence[float]) -> np.ndarray:
    """B[i, j, k, l] >= max_q |d2M_ij / dq_k dq_l| in the chain's joint angles, (n, n, n, n).

    ``spins[b]``: the largest principal moment of inertia of link b about its CoM. With
    i above j (M_ij = 0 unless one is), the links b after j, and k, l after i on b's path:
    M_ij = sum_b m_b a_b . c_b + w_i^T I_b w_j, a_b = w_i x (p_b - o_i), c_b = w_j x (p_b - o_j);
    each derivative is a nested cross product bounded by a distance bound R (``distance_bounds``)
    of the deepest axis involved, and the rotational term by 5 spins[b].
    """
    n = chain.n
    if len(spins) != n:
        raise ModelError(f'spins: {len(spins)} entries for {n} joints')
    for b, spin in enumerate(spins):
        check_number(spin, f'spin of link {b}', 0.0, strict=False)
    r = distance_bounds(chain)
    masses = np.array(chain.masses, dtype=float)
    out = np.zeros((n, n, n, n))
    for i, j in itertools.product(range(n), repeat=2):
        if j < i or chain_path(chain, i, j) is None:
            continue
        for b in range(j, n):
            path = chain_path(chain, j, b)
            if path is None:
                continue
            # the joints after i on b's path
            movers = [k for k in chain_path(chain, i, b) if k != i]
            for k, m in itertools.product(movers, repeat=2):
                term = masses[b] * (r[max(k, m), b] * r[j, b] + r[k, b] * r[max(j, m), b]
                                    + r[m, b] * r[max(j, k), b] + r[i, b] * r[max(j, k, m), b])
                out[i, j, k, m] += term + 5.0 * float(spins[b])
        out[j, i] = out[i, j]
    return out


# Frequencies of a trigonometric polynomial of degree <= 2 per joint, on 5 samples per joint.
SAMPLES_PER_JOINT = 5
# Rounding allowance for the sampled coefficients, relative to the largest sample.
COEFFICIENT_ROUNDING = 1e-12


def christoffel_amplitudes(christoffel_at: Christoffel, n: int,
                           to_joint: np.ndarray | None = None) -> np.ndarray:
    """D[i, j, k, l] >= max |dc_ijk / dx_l| from the exact trigonometric form of c.

    Every entry of M(theta), so every c_ijk, is a trigonometric polynomial of degree <= 2 in
    each joint angle (docs/gravity_bound.md): 5 samples per joint give its coefficients a_nu
    exactly (a discrete Fourier transform without aliasing), and dc/dtheta_l has amplitude
    <= sum_nu |nu_l| |a_nu|. ``christoffel_at`` takes joint angles theta; with
    ``to_joint`` (theta = to_joint @ x) the tensor and the frequencies are those of x.
    ``5**n`` evaluations: meant for a few joints.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 8:
        raise ModelError(f'n must be an integer in [1, 8] (5**n samples); got {n!r}')
    p = np.eye(n) if to_joint is None else np.asarray(to_joint, dtype=float)
    if p.shape != (n, n) or not np.isfinite(p).all():
        raise ModelError(f'to_joint must be a finite ({n}, {n}) matrix; got shape {p.shape}')
    grid = 2 * math.pi * np.arange(SAMPLES_PER_JOINT) / SAMPLES_PER_JOINT
    samples = np.empty((SAMPLES_PER_JOINT,) * n + (n, n, n))
    for index in itertools.product(range(SAMPLES_PER_JOINT), repeat=n):
        c = np.asarray(christoffel_at(grid[list(index)]), dtype=float)
        if c.shape != (n, n, n) or not np.isfinite(c).all():
            raise ModelError(f'christoffel must return a finite ({n}, {n}, {n}) array; got '
                             f'shape {c.shape} at theta = {grid[list(index)].tolist()}')
        samples[index] = c
    coefficients = np.fft.fftn(samples, axes=tuple(range(n))) / SAMPLES_PER_JOINT ** n
    # In x: the tensor transforms with to_joint, frequency nu becomes to_joint^T nu.
    for axis in range(3):
        coefficients = np.moveaxis(np.tensordot(coefficients, p, axes=([n + axis], [0])), -1,
                                   n + axis)
    magnitudes = np.abs(coefficients) + COEFFICIENT_ROUNDING * float(np.abs(samples).max())
    frequencies = np.fft.fftfreq(SAMPLES_PER_JOINT, 1 / SAMPLES_PER_JOINT)
    nus = np.array(list(itertools.product(frequencies, repeat=n)))  # the order fftn uses
    weights = np.abs(nus @ p)  # |(to_joint^T nu)_l|
    return np.einsum('pl,pijk->ijkl', weights, magnitudes.reshape(-1, n, n, n))


def christoffel_derivative_bounds(inertia_bounds: np.ndarray) -> np.ndarray:
    """D[i, j, k, l] >= max_q |dc_ijk / dq_l| from B >= |d2M| (any coordinates)."""
    b = np.asarray(inertia_bounds, dtype=float)
    return 0.5 * (b + np.einsum('ikjl->ijkl', b) + np.einsum('jkil->ijkl', b))


def christoffel(inertia_derivatives: np.ndarray) -> np.ndarray:
    """c_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) from dM[i, j, k] = dM_ij/dq_k."""
    dm = np.asarray(inertia_derivatives, dtype=float)
    return 0.5 * (dm + dm.transpose(0, 2, 1) - np.einsum('jki->ijk', dm))


# --- the inner norms at one q ------------------------------------------------------------------

def eq94_norm(c: np.ndarray) -> float:
    """max_ij sum_k |c_ijk|: max |C_ij(q, x)| over |x_k| <= 1."""
    return float(np.abs(c).sum(axis=2).max())


def bilinear_norm_upper(c: np.ndarray) -> float:
    """Bound the tensor's 2-norm from above: the least 2-norm of its unfoldings."""
    c = np.asarray(c, dtype=float)
    n = c.shape[0]
    # c_ijk is symmetric in j, k: the unfoldings along j and along k are the same matrix.
    return min(float(np.linalg.norm(np.moveaxis(c, axis, 0).reshape(n, n * n), 2))
               for axis in range(2))


def bilinear_norm_bounds(c: np.ndarray) -> tuple[float, float]:
    """(lower, upper) of max_{|x| = |y| = 1} ||sum_jk c_ijk y_j x_k||: the tensor's 2-norm."""
    c = np.asarray(c, dtype=float)
    n = c.shape[0]
    unfoldings = [np.moveaxis(c, axis, 0).reshape(n, n * n) for axis in range(3)]
    upper = min(float(np.linalg.norm(u, 2)) for u in unfoldings)
    if upper == 0.0:
        return 0.0, 0.0
    # Start at the top singular vectors of the first unfolding, then alternate: each step
    # maximizes over one unit vector with the other two fixed, so the value never drops.
    u, _, vt = np.linalg.svd(unfoldings[0])
    z = u[:, 0]
    yx, _, xt = np.linalg.svd(vt[0].reshape(n, n))
    y, x = yx[:, 0], xt[0]
    for _ in range(POWER_STEPS):
        for which in range(3):
            if which == 0:
                v = np.einsum('ijk,j,k->i', c, y, x)
            elif which == 1:
                v = np.einsum('ijk,i,k->j', c, z, x)
            else:
                v = np.einsum('ijk,i,j->k', c, z, y)
            norm = float(np.linalg.norm(v))
            if norm == 0.0:
                break
            z, y, x = (v / norm, y, x) if which == 0 else (z, v / norm, x) if which == 1 \
                else (z, y, v / norm)
    lower = abs(float(np.einsum('ijk,i,j,k->', c, z, y, x)))
    return min(lower, upper), upper


# --- the branch and bound ----------------------------------------------------------------------

def coriolis_bound(christoffel_at: Christoffel, amplitudes: Any,
                   box: Sequence[Sequence[float]] | None = None, norm: str = 'eq94',
                   velocity_bound: float = DEFAULT_VELOCITY_BOUND,
                   target_gap: float = DEFAULT_GAP_TARGET,
                   max_evaluations: int = DEFAULT_BOUND_EVALUATIONS) -> CertifiedBound:
    """Bracket k_c over ``box`` (default [-pi, pi] per coordinate) for |q'| <= velocity_bound.

    ``christoffel_at(q) -> c (n, n, n)`` and ``amplitudes`` D[i, j, k, l] >= |dc_ijk/dq_l|
    (``christoffel_derivative_bounds``) in the same coordinates. ``norm``: ``'eq94'``
    (n^2 v max_ij sum_k |c_ijk|) or ``'bilinear'`` (v max ||C(q, x) y|| over unit x, y).
    """
    if norm not in NORMS:
        raise ModelError(f'norm must be one of {", ".join(NORMS)}; got {norm!r}')
    d = np.asarray(amplitudes, dtype=float)
    if d.ndim != 4 or len(set(d.shape)) != 1:
        raise ModelError(f'Christoffel derivative bounds must be (n, n, n, n); got shape '
                         f'{d.shape}')
    if not np.isfinite(d).all() or (d < 0).any():
        raise ModelError('Christoffel derivative bounds must be finite and >= 0; got '
                         f'{exact(float(np.nanmin(d)) if not np.isnan(d).all() else math.nan)}'
                         ' among them')
    n = d.shape[0]
    low, high = check_box(box, n)
    v = check_number(velocity_bound, 'velocity_bound', 0.0)
    target = check_number(target_gap, 'target_gap', 0.0)
    budget = check_budget(max_evaluations)
    scale = n * n * v if norm == 'eq94' else v
    weights = np.array([np.linalg.norm(d[..., m]) for m in range(n)])

    def evaluate(centre: np.ndarray) -> tuple[float, Any]:
        c = np.asarray(christoffel_at(centre), dtype=float)
        if c.shape != (n, n, n) or not np.isfinite(c).all():
            raise ModelError(f'christoffel must return a finite ({n}, {n}, {n}) array; got '
                             f'shape {c.shape} at q = {centre.tolist()}')
        if norm == 'eq94':
            lower = upper = eq94_norm(c)
        else:
            lower, upper = bilinear_norm_bounds(c)
        return scale * lower, scale * upper

    def bound(upper: float, half: np.ndarray) -> float:
        e = d @ half  # |c_ijk(q) - c_ijk(centre)| <= e_ijk on the box
        return upper + scale * (eq94_norm(e) if norm == 'eq94' else bilinear_norm_upper(e))

    what = ('k_c of eq. (94): n^2 v max_q max_ij sum_k |c_ijk|' if norm == 'eq94' else
            'k_c, bilinear: v max_q max ||C(q, x) y|| over unit x, y')
    return branch_and_bound(evaluate, bound, lambda _, h: int(np.argmax(weights * h)), low,
                            high, target, budget, method=f"{what}, |q'| <= {exact(v)} rad/s")


# --- adapters: a Pinocchio model ---------------------------------------------------------------

def spins_from_pinocchio(model: Any) -> tuple[float, ...]:
    """Return the largest principal moment of inertia about the CoM, per link of a model."""
    chain_from_pinocchio(model)  # the same check of the joints
    return tuple(float(np.linalg.eigvalsh(np.asarray(model.inertias[i].inertia)).max())
                 for i in range(1, model.njoints))


def pinocchio_christoffel(model: Any) -> Christoffel:
    """Return theta -> c_ijk (n, n, n) in joint angles, from Pinocchio's RNEA derivatives.

    With q' = 0 and q'' = e_j, tau = M e_j + G, so d tau/dq minus its value at q'' = 0 is
    column j of dM/dq: exact derivatives, no differences.
    """
    import pinocchio as pin

    chain_from_pinocchio(model)
    data = model.createData()
    n = model.nv

    def at(theta: np.ndarray) -> np.ndarray:
        x = configuration(model, theta)
        zero = np.zeros(n)
        base = np.array(pin.computeRNEADerivatives(model, data, x, zero, zero)[0])
        dm = np.empty((n, n, n))
        for j in range(n):
            dm[:, j, :] = np.array(pin.computeRNEADerivatives(model, data, x, zero,
                                                              np.eye(n)[j])[0]) - base
        return christoffel(dm)

    return at


def pinocchio_k_c(model: Any, to_joint: np.ndarray | None = None,
                  velocity_bound: float = DEFAULT_VELOCITY_BOUND, norm: str = 'eq94',
                  target_gap: float = DEFAULT_GAP_TARGET,
                  max_evaluations: int = DEFAULT_BOUND_EVALUATIONS) -> CertifiedBound:
    """Bracket k_c of a revolute ``pinocchio.Model`` in coordinates q, theta = to_joint @ q.

    The velocity bound is on q'. The search runs over the joint angles theta in [-pi, pi]^n on
    c_q(theta) = c(theta) with P = to_joint on each index (the Christoffel symbols in q). The
    amplitudes come from the exact trigonometric form (5**n evaluations, up to
    ``MAX_TRIGONOMETRIC_SAMPLES``) or else from the geometry with |P| on the three tensor
    indices.
    """
    chain = chain_from_pinocchio(model)
    n = chain.n
    p, identity = coordinate_map(to_joint, n)
    at = pinocchio_christoffel(model)

    def in_q(theta: np.ndarray) -> np.ndarray:
        c = at(theta)
        return c if identity else transform_tensor(c, p)

    if SAMPLES_PER_JOINT ** n <= MAX_TRIGONOMETRIC_SAMPLES:
        amplitudes = christoffel_amplitudes(in_q, n)
        source = 'trigonometric amplitudes'
    else:
        b = inertia_second_derivative_bounds(chain, spins_from_pinocchio(model))
        amplitudes = change_value_coordinates(christoffel_derivative_bounds(b), p, 3)
        source = 'geometric amplitudes'
    bound = coriolis_bound(in_q, amplitudes, norm=norm, velocity_bound=velocity_bound,
                           target_gap=target_gap, max_evaluations=max_evaluations)
    return replace(bound, method=f'{bound.method}; {source}')
