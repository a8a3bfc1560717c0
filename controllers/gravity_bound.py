"""A certified upper bound of k_g = max_q ||dG/dq||_2 (Property 3, eq. 7) for a revolute arm.

For the paper's arm dG/dq is diagonal and ``conditions.gravity_lipschitz`` is exact. For a
general chain of revolute joints there is no closed form, so a branch and bound over the joint
box gives a certified upper bound and the best value it found (a lower bound); the gap between
them is part of the answer.

The bound on a box with centre c and half-widths h (proof: docs/gravity_bound.md):

    V(q) = -sum_i m_i g . p_i(q)                  (p_i the CoM of link i, g the gravity vector)
    J = dG/dq = d2V/dq2,   |d3V/dq_j dq_k dq_l| <= T[j, k, l]   (``third_derivative_bounds``)
    |J_jk(q) - J_jk(c)| <= E_jk = sum_l T[j, k, l] h_l          (mean value theorem)
    ||J(q)||_2 <= ||J(c)||_2 + ||E||_2  (<= ||J(c)||_2 + ||E||_F)

||A||_2 <= ||E||_2 holds for any A with |A_jk| <= E_jk (a nonnegative matrix's spectral norm
is monotone in its entries). The search trisects the box whose bound is largest, along the
joint that contributes most to ||E||, so the middle child reuses its parent's centre; it stops
at the gap target or at a budget of evaluations (never of time: the result depends only on the
input and the budget).
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
import itertools
import math
from typing import Any, Callable, Sequence

import numpy as np
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.errors import exact, ModelError
from planar_arm_sim.limits import DEFAULT_BOUND_EVALUATIONS, DEFAULT_GAP_TARGET

# Rounding allowance: J(c) and its 2-norm are computed in double precision (relative error a
# few 1e-16 times n); every box's bound is raised by this fraction of the whole box's bound.
ROUNDING = 1e-12

GravityJacobian = Callable[[np.ndarray], np.ndarray]


# --- the chain and its third-derivative bounds -------------------------------------------------

@dataclass(frozen=True)
class Chain:
    """The geometry gravity sees, per revolute joint i (0-based, parents before children).

    ``parents[i]`` is the parent joint (-1: fixed to the world); ``offsets[i]`` the origin of
    joint i in its parent joint's frame (in the world for a root joint); ``axes[i]`` the unit
    axis of joint i in its own frame (it passes through the frame's origin); ``root_axes[i]``
    that axis in the world for a root joint (its direction never moves), else None;
    ``masses[i]`` and ``levers[i]`` the mass of body i and its CoM in joint i's frame.
    """

    parents: tuple[int, ...]
    offsets: tuple[tuple[float, float, float], ...]
    axes: tuple[tuple[float, float, float], ...]
    root_axes: tuple[tuple[float, float, float] | None, ...]
    masses: tuple[float, ...]
    levers: tuple[tuple[float, float, float], ...]
    gravity: tuple[float, float, float]

    def __post_init__(self) -> None:
        n = len(self.parents)
        for name in ('offsets', 'axes', 'root_axes', 'masses', 'levers'):
            if len(getattr(self, name)) != n:
                raise ModelError(f'chain: {name} has {len(getattr(self, name))} entries for '
                                 f'{n} joints')
        for i, parent in enumerate(self.parents):
            if not -1 <= parent < i:
                raise ModelError(f'chain: joint {i} has parent {parent}; a parent must come '
                                 f'before its child (-1 <= parent < {i})')
            if (parent == -1) != (self.root_axes[i] is not None):
                raise ModelError(f'chain: joint {i} needs a world axis exactly when it is a '
                                 'root joint (parent -1)')
            if not (math.isfinite(self.masses[i]) and self.masses[i] >= 0):
                raise ModelError(f'chain: mass of link {i} must be finite and >= 0; got '
                                 f'{exact(self.masses[i])}')
            axes = [self.axes[i]] + ([self.root_axes[i]] if parent == -1 else [])
            for axis in axes:
                if abs(float(np.linalg.norm(axis)) - 1.0) > 1e-9:
                    raise ModelError(f'chain: axis of joint {i} must be a unit vector; got '
                                     f'{axis}')
        vectors = np.array([*self.offsets, *self.levers, self.gravity], dtype=float)
        if not np.isfinite(vectors).all():
            raise ModelError('chain: every offset, lever and the gravity vector must be finite')

    @property
    def n(self) -> int:
        return len(self.parents)


def chain_path(chain: Chain, top: int, bottom: int) -> list[int] | None:
    """Joints from ``top`` down to ``bottom`` (both included), or None if top is not above."""
    path = [bottom]
    while path[-1] != top:
        if path[-1] == -1:
            return None
        path.append(chain.parents[path[-1]])
    return path[::-1]


def distance_bounds(chain: Chain) -> np.ndarray:
    """R[L, i] >= |axis_L x (p_i - o_L)| over every q for each CoM i that joint L moves, else 0.

    The first segment (joint L to the next joint on the way, or to CoM L) is fixed in frame L,
    so its distance from the axis counts; every further segment counts at full length (triangle
    inequality).
    """
    n = chain.n
    axes = np.array(chain.axes, dtype=float)
    offsets = np.array(chain.offsets, dtype=float)
    levers = np.array(chain.levers, dtype=float)
    r = np.zeros((n, n))
    for top in range(n):
        for i in range(top, n):
            path = chain_path(chain, top, i)
            if path is None:
                continue
            if len(path) == 1:
                r[top, i] = float(np.linalg.norm(np.cross(axes[top], levers[i])))
            else:
                r[top, i] = (float(np.linalg.norm(np.cross(axes[top], offsets[path[1]])))
                             + sum(float(np.linalg.norm(offsets[k])) for k in path[2:])
                             + float(np.linalg.norm(levers[i])))
    return r


def lever_bounds(chain: Chain) -> np.ndarray:
    """S[L] >= |axis_L x sum_i m_i (p_i - o_L)| over every q: i over the links joint L moves."""
    return distance_bounds(chain) @ np.array(chain.masses, dtype=float)


def _on_one_path(chain: Chain, indices: Sequence[int]) -> bool:
    ordered = sorted(set(indices))
    return all(chain_path(chain, u, v) is not None for u, v in zip(ordered, ordered[1:]))


def _path_amplitudes(chain: Chain, order: int) -> np.ndarray:
    n = chain.n
    g = np.array(chain.gravity, dtype=float)
    a = np.array([float(np.linalg.norm(np.cross(g, axis))) if axis is not None
                  else float(np.linalg.norm(g)) for axis in chain.root_axes])
    s = lever_bounds(chain)
    t = np.zeros((n,) * order)
    for index in itertools.product(range(n), repeat=order):
        if _on_one_path(chain, index):
            t[index] = a[min(index)] * s[max(index)]
    return t


def third_derivative_bounds(chain: Chain) -> np.ndarray:
    """T[j, k, l] >= max_q |d3V / dq_j dq_k dq_l| in the chain's joint angles, (n, n, n).

    Zero unless j, k, l lie on one path from the root; then, with s the shallowest and L the
    deepest of them, d3V = -g . (w_s x (w_m x (w_L x v))), v = sum_i m_i (p_i - o_L), so
    |d3V| <= a_s S[L]: a_s = |g x w_s| for a root joint (w_s fixed), |g| otherwise.
    """
    return _path_amplitudes(chain, 3)


def fourth_derivative_bounds(chain: Chain) -> np.ndarray:
    """Q[j, k, l, m] >= max_q |d4V / dq_j dq_k dq_l dq_m|, (n, n, n, n).

    One more cross product with a unit axis: d4V = -g . (w_s x (w_. x (w_. x (w_L x v)))),
    so the same a_s S[L] bounds it, on one path from the root (docs/gravity_bound.md).
    """
    return _path_amplitudes(chain, 4)


def change_coordinates(t: np.ndarray, to_joint: np.ndarray) -> np.ndarray:
    """Bounds T in joint angles theta -> bounds in x, where theta = to_joint @ x (constant).

    A derivative of any order d in x is the sum of the theta-derivatives times one factor
    to_joint[j, a] per index; the triangle inequality bounds it with |to_joint| (any d).
    """
    t = np.asarray(t, dtype=float)
    p = np.abs(np.asarray(to_joint, dtype=float))
    for axis in range(t.ndim):
        t = np.moveaxis(np.tensordot(t, p, axes=([axis], [0])), -1, axis)
    return t


def change_value_coordinates(t: np.ndarray, to_joint: np.ndarray, axes: int) -> np.ndarray:
    """Bounds T of a tensor in theta -> bounds of the tensor in x on its first ``axes`` indices.

    For a tensor whose first ``axes`` indices transform with ``to_joint`` (theta = to_joint @ x)
    while the rest stay derivatives in the search variable: |P| on those indices only.
    """
    t = np.asarray(t, dtype=float)
    p = np.abs(np.asarray(to_joint, dtype=float))
    for axis in range(axes):
        t = np.moveaxis(np.tensordot(t, p, axes=([axis], [0])), -1, axis)
    return t


def transform_tensor(t: np.ndarray, to_joint: np.ndarray) -> np.ndarray:
    """Map a tensor of derivatives in theta to x, theta = to_joint @ x (every index)."""
    t = np.asarray(t, dtype=float)
    p = np.asarray(to_joint, dtype=float)
    for axis in range(t.ndim):
        t = np.moveaxis(np.tensordot(t, p, axes=([axis], [0])), -1, axis)
    return t


# --- the branch and bound ----------------------------------------------------------------------

@dataclass(frozen=True)
class CertifiedBound:
    """A maximum over ``box`` (k_g or k_c): certified ``upper``, best sampled ``lower``.

    ``lower`` is a value reached at ``argmax``; ``method`` says what was bounded and how.
    """

    upper: float
    lower: float
    gap: float  # upper / lower - 1 (inf when lower is 0 and upper is not)
    evaluations: int  # of dG/dq: the budget counts these
    boxes: int  # boxes bounded (a middle child reuses its parent's centre)
    box: tuple[tuple[float, ...], tuple[float, ...]]  # (low, high) per coordinate
    argmax: tuple[float, ...]
    target_gap: float
    reached: bool  # gap <= target_gap
    order: int = 1  # 1: first-order box bound; 2: the second-order one as well
    method: str = ''


def check_number(value: Any, name: str, low: float, strict: bool = True) -> float:
    """Return ``value`` as a finite float > ``low`` (>= unless ``strict``), else ModelError."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ModelError(f'{name} must be a number; got {value!r}')
    value = float(value)
    if not math.isfinite(value) or value < low or (strict and value == low):
        relation = '>' if strict else '>='
        raise ModelError(f'{name} must be finite and {relation} {exact(low)}; got {exact(value)}')
    return value


def _amplitudes(amplitudes: Any, n: int | None, order: int = 3) -> np.ndarray:
    t = np.asarray(amplitudes, dtype=float)
    what = {3: 'third', 4: 'fourth'}.get(order, f'order-{order}')
    shape = ', '.join('n' * order)
    if t.ndim == 0:
        if n is None:
            raise ModelError(f'a scalar {what}-derivative bound needs the box (its dimension)')
        t = np.full((n,) * order, float(t))
    if t.ndim != order or len(set(t.shape)) != 1 or (n is not None and t.shape[0] != n):
        raise ModelError(f'{what}-derivative bounds must be ({shape}); got shape {t.shape}')
    if not np.isfinite(t).all() or (t < 0).any():
        raise ModelError(f'{what}-derivative bounds must be finite and >= 0; got '
                         f'{exact(float(np.nanmin(t)) if not np.isnan(t).all() else math.nan)}'
                         ' among them')
    return t


def check_box(box: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (low, high) of ``box`` (default [-pi, pi]^n), each n finite values, low <= high."""
    if box is None:
        return np.full(n, -math.pi), np.full(n, math.pi)
    low, high = (np.asarray(b, dtype=float) for b in box)
    if low.shape != (n,) or high.shape != (n,):
        raise ModelError(f'box must be (low, high), {n} values each; got shapes '
                         f'{low.shape}, {high.shape}')
    if not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise ModelError('box bounds must be finite')
    if (high < low).any():
        i = int(np.argmax(high < low))
        raise ModelError(f'box: coordinate {i} has high {exact(high[i])} < low {exact(low[i])}')
    return low, high


def check_budget(max_evaluations: Any) -> int:
    """Return the budget of evaluations, an integer >= 1, else ModelError naming the value."""
    if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, (int, np.integer)) \
            or max_evaluations < 1:
        raise ModelError(f'max_evaluations must be an integer >= 1; got {max_evaluations!r}')
    return int(max_evaluations)


Evaluate = Callable[[np.ndarray], tuple[float, Any]]
BoxBound = Callable[[Any, np.ndarray], float]
Split = Callable[[Any, np.ndarray], int]


def branch_and_bound(evaluate: Evaluate, bound: BoxBound, split: Split, low: np.ndarray,
                     high: np.ndarray, target: float, max_evaluations: int,
                     order: int = 1, method: str = '') -> CertifiedBound:
    """Bracket max_{q in [low, high]} f(q) by trisecting the box whose bound is largest.

    ``evaluate(c) -> (value, data)``: a value f certainly reaches (f(c) or a lower bound of
    it) and what ``bound(data, h)`` needs: an upper bound of f on the box of centre c and
    half-widths h. ``split(data, h)`` names the coordinate to split (deterministic); the
    middle child reuses its parent's evaluation.
    """
    evaluations = 0

    def at(centre: np.ndarray) -> tuple[float, Any]:
        nonlocal evaluations
        evaluations += 1
        return evaluate(centre)

    centre, half = (low + high) / 2, (high - low) / 2
    f0, data0 = at(centre)
    slack = ROUNDING * bound(data0, half)
    lower, argmax, boxes, count = f0, centre, 1, 0
    # (-upper bound, insertion order, value, data, centre, half-widths): a max-heap, ties
    # broken by order, so the search is the same every time.
    heap = [(-(bound(data0, half) + slack), count, f0, data0, centre, half)]
    # Each round's largest box bound is a certified upper bound: keep the least of them.
    upper = -heap[0][0]
    while upper > lower * (1 + target) and evaluations + 2 <= max_evaluations:
        _, _, f_c, data_c, c, h = heapq.heappop(heap)
        m = split(data_c, h)
        child = h.copy()
        child[m] = h[m] / 3
        for shift in (-2, 0, 2):
            cc = c.copy()
            cc[m] = c[m] + shift * child[m]
            f, data = (f_c, data_c) if shift == 0 else at(cc)
            boxes += 1
            if f > lower:
                lower, argmax = f, cc
            box_bound = bound(data, child) + slack
            if box_bound > lower:  # a box that cannot beat the best value found never matters
                count += 1
                heapq.heappush(heap, (-box_bound, count, f, data, cc, child))
        upper = min(upper, max(-heap[0][0], lower) if heap else lower)
    if lower > 0:
        gap = upper / lower - 1
    else:
        gap = 0.0 if upper == 0 else math.inf
    return CertifiedBound(upper=upper, lower=lower, gap=gap, evaluations=evaluations,
                          boxes=boxes, box=(tuple(low.tolist()), tuple(high.tolist())),
                          argmax=tuple(argmax.tolist()), target_gap=target,
                          reached=gap <= target, order=order, method=method)


def _finite(value: Any, shape: tuple[int, ...], name: str, centre: np.ndarray) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape or not np.isfinite(array).all():
        raise ModelError(f'{name} must return a finite {shape} array; got shape {array.shape} '
                         f'at q = {centre.tolist()}')
    return array


def gravity_jacobian_bound(gravity_jacobian: GravityJacobian, amplitudes: Any,
                           box: Sequence[Sequence[float]] | None = None,
                           target_gap: float = DEFAULT_GAP_TARGET,
                           max_evaluations: int = DEFAULT_BOUND_EVALUATIONS,
                           third_derivatives: Callable[[np.ndarray], np.ndarray] | None = None,
                           fourth_amplitudes: Any = None) -> CertifiedBound:
    """Bound max ||J(q)||_2 over ``box`` (default [-pi, pi] per coordinate: a full turn).

    ``amplitudes``: T[j, k, l] >= |d3V/dq_j dq_k dq_l| in the coordinates ``gravity_jacobian``
    takes (``third_derivative_bounds``, ``change_coordinates``), or one scalar for every entry.
    With ``third_derivatives`` (q -> dJ_jk/dq_l, exact) and ``fourth_amplitudes``
    (Q >= |d4V|, ``fourth_derivative_bounds``) every box also gets the second-order bound
    and keeps the smaller of the two; an evaluation then computes J and dJ at one point.
    """
    if (third_derivatives is None) != (fourth_amplitudes is None):
        raise ModelError('the second-order bound needs both third_derivatives and '
                         'fourth_amplitudes (or neither: the first-order bound)')
    n = None if np.ndim(amplitudes) else (None if box is None else len(box[0]))
    t = _amplitudes(amplitudes, n)
    n = t.shape[0]
    low, high = check_box(box, n)
    target = check_number(target_gap, 'target_gap', 0.0)
    budget = check_budget(max_evaluations)
    # The weight of joint l in ||E||: its slice's norm, so the split shrinks E the most.
    weights = np.array([np.linalg.norm(t[:, :, m], 2) for m in range(n)])
    if third_derivatives is None:
        def evaluate(centre: np.ndarray) -> tuple[float, Any]:
            jac = _finite(gravity_jacobian(centre), (n, n), 'gravity_jacobian', centre)
            f = float(np.linalg.norm(jac, 2))
            return f, f

        def bound(f: float, half: np.ndarray) -> float:
            return f + float(np.linalg.norm(t @ half, 2))

        return branch_and_bound(evaluate, bound, lambda _, h: int(np.argmax(weights * h)), low,
                                high, target, budget,
                                method='k_g = max ||dG/dq||_2, first-order box bound')
    q4 = _amplitudes(fourth_amplitudes, n, order=4)

    def evaluate2(centre: np.ndarray) -> tuple[float, Any]:
        jac = _finite(gravity_jacobian(centre), (n, n), 'gravity_jacobian', centre)
        djac = _finite(third_derivatives(centre), (n, n, n), 'third_derivatives', centre)
        jac = (jac + jac.T) / 2  # a Hessian: symmetric up to rounding
        values, vectors = np.linalg.eigh(jac)
        # What eigh leaves over counts in full (Weyl): ||J - U diag U^T||_F.
        residual = float(np.linalg.norm(jac - (vectors * values) @ vectors.T))
        d_norms = np.array([np.linalg.norm(djac[:, :, m], 2) for m in range(n)])
        sides = []
        for sign, top, second in ((1.0, n - 1, n - 2), (-1.0, 0, 1)):
            u = vectors[:, top]
            du = sign * np.einsum('jkm,k->jm', djac, u)  # column m: (sign dJ/dq_m) u
            along = u @ du
            across = np.linalg.norm(du - np.outer(u, along), axis=0)
            sides.append((sign * values[top], sign * values[second] if n > 1 else -math.inf,
                          np.abs(along), across))
        f = float(np.abs(values).max())
        return f, (f, residual, d_norms, sides)

    q4_rows = q4.reshape(n ** 3, n)
    steps = np.tril(np.ones((n + 1, n)), -1)  # row k: the k narrowest coordinates

    def bound2(data: Any, half: np.ndarray) -> float:
        # Second order in the coordinates A (row k: the k narrowest), first order in the rest
        # B: J(q) = J(c) + sum_A dJ/dq_m(c) delta_m + R, |R| <= T h_B + 1/2 Q h_A h_A
        # (k = 0: the first-order bound). Every k is certified; keep the least.
        f, residual, d_norms, sides = data
        narrow = np.zeros((n + 1, n))
        narrow[:, np.argsort(half, kind='stable')] = steps * half[np.argsort(half,
                                                                             kind='stable')]
        wide = half - narrow
        excess = np.einsum('jkm,pm->pjk', t, wide) + 0.5 * np.einsum(
            'pjkl,pl->pjk', (q4_rows @ narrow.T).reshape(n, n, n, n + 1).transpose(3, 0, 1, 2),
            narrow)
        remainder = np.linalg.eigvalsh(excess)[:, -1]  # nonnegative, symmetric: ||E||_2
        # Per side (J and -J): x = a u + b w, w orthogonal to u, gives x^T (A + B) x <= the top
        # eigenvalue of [[l1 + u^T B u, |B u - (u^T B u) u|], [., l2 + ||B||]].
        linear = np.full(n + 1, -math.inf)
        for top, second, along, across in sides:
            a_, b_ = top + narrow @ along, narrow @ across
            if math.isfinite(second):
                d_ = second + narrow @ d_norms
                linear = np.maximum(linear, (a_ + d_) / 2 + np.hypot((a_ - d_) / 2, b_))
            else:
                linear = np.maximum(linear, a_)
        linear[0] = f
        residuals = np.full(n + 1, residual)
        residuals[0] = 0.0
        return float((linear + remainder + residuals).min())

    def split2(data: Any, half: np.ndarray) -> int:
        # What coordinate m adds to the bound: first order w_m h_m, or second order
        # (|dJ/dq_m u| h_m + w_m h_m^2 / 2), whichever is less.
        slope = np.max([along + across for _, _, along, across in data[3]], axis=0)
        return int(np.argmax(np.minimum(weights * half, slope * half + 0.5 * weights * half ** 2)))

    return branch_and_bound(evaluate2, bound2, split2, low, high, target, budget, order=2,
                            method='k_g = max ||dG/dq||_2, second-order box bound')


# --- adapters: the paper's arm, a Pinocchio model ----------------------------------------------

def paper_arm_chain(model: ArmModel) -> Chain:
    """Return the paper's arm as a chain in joint angles theta = [q1, q2 - q1] (contract §5)."""
    y, zero = (0.0, 1.0, 0.0), (0.0, 0.0, 0.0)
    return Chain(parents=(-1, 0), offsets=(zero, (model.l1, 0.0, 0.0)), axes=(y, y),
                 root_axes=(y, None), masses=(model.m1, model.m2),
                 levers=((model.a1, 0.0, 0.0), (model.a2, 0.0, 0.0)),
                 gravity=(0.0, 0.0, -model.g))


# Pinocchio's joints that turn about one axis through their frame's origin.
REVOLUTE_JOINTS = ('JointModelRX', 'JointModelRY', 'JointModelRZ', 'JointModelRUBX',
                   'JointModelRUBY', 'JointModelRUBZ', 'JointModelRevoluteUnaligned',
                   'JointModelRevoluteUnboundedUnaligned')


def chain_from_pinocchio(model: Any) -> Chain:
    """Build the chain from a ``pinocchio.Model`` whose joints are all revolute (one dof each).

    Joint i of the chain is Pinocchio's joint i + 1 (0 is the universe); its angle is
    ``v[i]``. The axis is read from the joint's motion subspace.
    """
    import pinocchio as pin

    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    parents, offsets, axes, root_axes, masses, levers = [], [], [], [], [], []
    for i in range(1, model.njoints):
        joint = model.joints[i]
        if joint.shortname() not in REVOLUTE_JOINTS or joint.nv != 1 or joint.idx_v != i - 1:
            raise ModelError(f'joint {model.names[i]!r} is {joint.shortname()}: only revolute '
                             f'joints ({", ".join(REVOLUTE_JOINTS)}), one dof each, are bounded')
        motion = np.asarray(data.joints[i].S, dtype=float).ravel()
        axis = motion[3:] / np.linalg.norm(motion[3:])
        placement = model.jointPlacements[i]
        parents.append(int(model.parents[i]) - 1)
        offsets.append(tuple(np.asarray(placement.translation, dtype=float).tolist()))
        axes.append(tuple(axis.tolist()))
        root_axes.append(tuple((np.asarray(placement.rotation) @ axis).tolist())
                         if parents[-1] == -1 else None)
        masses.append(float(model.inertias[i].mass))
        levers.append(tuple(np.asarray(model.inertias[i].lever, dtype=float).tolist()))
    return Chain(tuple(parents), tuple(offsets), tuple(axes), tuple(root_axes), tuple(masses),
                 tuple(levers), tuple(np.asarray(model.gravity.linear, dtype=float).tolist()))


def configuration(model: Any, theta: np.ndarray) -> np.ndarray:
    """Return Pinocchio's configuration vector for joint angles theta (revolute joints)."""
    import pinocchio as pin

    x = pin.neutral(model)
    for i, angle in enumerate(theta, start=1):
        joint = model.joints[i]
        if joint.nq == 2:  # an unbounded (continuous) joint stores (cos, sin)
            x[joint.idx_q:joint.idx_q + 2] = math.cos(angle), math.sin(angle)
        else:
            x[joint.idx_q] = angle
    return x


def pinocchio_gravity_jacobian(model: Any) -> GravityJacobian:
    """Return theta -> dG/dtheta (n, n) of a revolute ``pinocchio.Model`` (joint angles)."""
    import pinocchio as pin

    chain_from_pinocchio(model)  # the same check of the joints
    data = model.createData()

    def jacobian(theta: np.ndarray) -> np.ndarray:
        return np.array(pin.computeGeneralizedGravityDerivatives(
            model, data, configuration(model, theta)))

    return jacobian


def pinocchio_gravity_third_derivatives(model: Any) -> Callable[[np.ndarray], np.ndarray]:
    """Return theta -> dJ_jk/dtheta_l (n, n, n), exactly: the formula of the proof.

    d3V = -g . (w_s x (w_m x (w_L x v_L))) with s <= m <= L the sorted indices (on one path,
    else 0) and v_L = sum over the links after L of m_i (p_i - o_L); the axes w, the joint
    origins o and the CoMs p come from Pinocchio's forward kinematics.
    """
    import pinocchio as pin

    chain = chain_from_pinocchio(model)
    n = chain.n
    data = model.createData()
    g = np.array(chain.gravity, dtype=float)
    masses = np.array(chain.masses, dtype=float)
    local_axes = np.array(chain.axes, dtype=float)
    levers = np.array(chain.levers, dtype=float)
    # after[L, i]: link i moves with joint L; (s, m, L) per (j, k, l), and whether they lie
    # on one path.
    after = np.array([[chain_path(chain, top, i) is not None for i in range(n)]
                      for top in range(n)])
    index = np.array(list(itertools.product(range(n), repeat=3)))
    ordered = np.sort(index, axis=1)
    mask = np.array([_on_one_path(chain, row) for row in index])

    def third(theta: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(model, data, configuration(model, theta))
        rotations = np.array([np.asarray(data.oMi[i].rotation) for i in range(1, n + 1)])
        origins = np.array([np.asarray(data.oMi[i].translation) for i in range(1, n + 1)])
        axes = np.einsum('iab,ib->ia', rotations, local_axes)
        coms = origins + np.einsum('iab,ib->ia', rotations, levers)
        moments = (after * masses) @ coms - (after @ masses)[:, None] * origins  # v_L
        one = np.cross(axes, moments)  # [L]
        two = np.cross(axes[:, None, :], one[None, :, :])  # [m, L]
        three = np.cross(axes[:, None, None, :], two[None, :, :, :])  # [s, m, L]
        values = -three @ g
        out = np.where(mask, values[ordered[:, 0], ordered[:, 1], ordered[:, 2]], 0.0)
        return out.reshape(n, n, n)

    return third


def coordinate_map(to_joint: np.ndarray | None, n: int) -> tuple[np.ndarray, bool]:
    """Return (P, whether P = I) of theta = P q for n joints; ModelError if it is no such map."""
    p = np.eye(n) if to_joint is None else np.asarray(to_joint, dtype=float)
    if p.shape != (n, n) or not np.isfinite(p).all():
        raise ModelError(f'to_joint must be a finite ({n}, {n}) matrix; got shape {p.shape}')
    return p, to_joint is None or bool(np.array_equal(p, np.eye(n)))


def pinocchio_k_g(model: Any, to_joint: np.ndarray | None = None,
                  target_gap: float = DEFAULT_GAP_TARGET,
                  max_evaluations: int = DEFAULT_BOUND_EVALUATIONS) -> CertifiedBound:
    """Bracket k_g of a revolute ``pinocchio.Model`` in coordinates q, theta = to_joint @ q.

    The search runs over the joint angles theta in [-pi, pi]^n (every configuration: the
    dynamics are 2 pi periodic in each joint angle) on J_q(theta) = P^T (dG/dtheta) P,
    P = to_joint, the Jacobian in q: its amplitudes are those in theta with |P| on the two
    matrix indices, second order (``third_derivatives``, ``fourth_amplitudes``).
    """
    chain = chain_from_pinocchio(model)
    n = chain.n
    p, identity = coordinate_map(to_joint, n)
    jacobian = pinocchio_gravity_jacobian(model)
    third = pinocchio_gravity_third_derivatives(model)
    t3 = change_value_coordinates(third_derivative_bounds(chain), p, 2)
    t4 = change_value_coordinates(fourth_derivative_bounds(chain), p, 2)

    def in_q(theta: np.ndarray) -> np.ndarray:
        j = jacobian(theta)
        return j if identity else p.T @ j @ p

    def third_in_q(theta: np.ndarray) -> np.ndarray:
        d = third(theta)
        return d if identity else np.einsum('ja,kb,jkl->abl', p, p, d)

    return gravity_jacobian_bound(in_q, t3, target_gap=target_gap,
                                  max_evaluations=max_evaluations, third_derivatives=third_in_q,
                                  fourth_amplitudes=t4)
