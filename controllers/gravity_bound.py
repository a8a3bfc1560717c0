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


def _path(chain: Chain, top: int, bottom: int) -> list[int] | None:
    """Joints from ``top`` down to ``bottom`` (both included), or None if top is not above."""
    path = [bottom]
    while path[-1] != top:
        if path[-1] == -1:
            return None
        path.append(chain.parents[path[-1]])
    return path[::-1]


def lever_bounds(chain: Chain) -> np.ndarray:
    """S[L] >= |axis_L x sum_i m_i (p_i - o_L)| over every q: i over the links joint L moves.

    R[L, i] bounds the distance of CoM i from axis L: the first segment (joint L to the next
    joint on the way, or to CoM L) is fixed in frame L, so its distance from the axis counts;
    every further segment counts at full length (triangle inequality).
    """
    n = chain.n
    axes = np.array(chain.axes, dtype=float)
    offsets = np.array(chain.offsets, dtype=float)
    levers = np.array(chain.levers, dtype=float)
    s = np.zeros(n)
    for top in range(n):
        for i in range(top, n):
            path = _path(chain, top, i)
            if path is None:
                continue
            if len(path) == 1:
                r = float(np.linalg.norm(np.cross(axes[top], levers[i])))
            else:
                r = float(np.linalg.norm(np.cross(axes[top], offsets[path[1]])))
                r += sum(float(np.linalg.norm(offsets[k])) for k in path[2:])
                r += float(np.linalg.norm(levers[i]))
            s[top] += chain.masses[i] * r
    return s


def third_derivative_bounds(chain: Chain) -> np.ndarray:
    """T[j, k, l] >= max_q |d3V / dq_j dq_k dq_l| in the chain's joint angles, (n, n, n).

    Zero unless j, k, l lie on one path from the root; then, with s the shallowest and L the
    deepest of them, d3V = -g . (w_s x (w_m x (w_L x v))), v = sum_i m_i (p_i - o_L), so
    |d3V| <= a_s S[L]: a_s = |g x w_s| for a root joint (w_s fixed), |g| otherwise.
    """
    n = chain.n
    g = np.array(chain.gravity, dtype=float)
    a = np.array([float(np.linalg.norm(np.cross(g, axis))) if axis is not None
                  else float(np.linalg.norm(g)) for axis in chain.root_axes])
    s = lever_bounds(chain)
    t = np.zeros((n, n, n))
    for j in range(n):
        for k in range(n):
            for m in range(n):
                ordered = sorted({j, k, m})
                if all(_path(chain, u, v) is not None for u, v in zip(ordered, ordered[1:])):
                    t[j, k, m] = a[ordered[0]] * s[ordered[-1]]
    return t


def change_coordinates(t: np.ndarray, to_joint: np.ndarray) -> np.ndarray:
    """Bounds T in joint angles theta -> bounds in x, where theta = to_joint @ x (constant).

    d3V/dx_a dx_b dx_c = sum T-terms times to_joint[j, a] to_joint[k, b] to_joint[l, c]; the
    triangle inequality bounds it with |to_joint|.
    """
    p = np.abs(np.asarray(to_joint, dtype=float))
    return np.einsum('jkl,ja,kb,lc->abc', np.asarray(t, dtype=float), p, p, p)


# --- the branch and bound ----------------------------------------------------------------------

@dataclass(frozen=True)
class GravityBound:
    """k_g over ``box``: certified ``upper``, best sampled ``lower`` (at ``argmax``)."""

    upper: float
    lower: float
    gap: float  # upper / lower - 1 (inf when lower is 0 and upper is not)
    evaluations: int  # of dG/dq: the budget counts these
    boxes: int  # boxes bounded (a middle child reuses its parent's centre)
    box: tuple[tuple[float, ...], tuple[float, ...]]  # (low, high) per coordinate
    argmax: tuple[float, ...]
    target_gap: float
    reached: bool  # gap <= target_gap


def _check_number(value: Any, name: str, low: float, strict: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ModelError(f'{name} must be a number; got {value!r}')
    value = float(value)
    if not math.isfinite(value) or value < low or (strict and value == low):
        relation = '>' if strict else '>='
        raise ModelError(f'{name} must be finite and {relation} {exact(low)}; got {exact(value)}')
    return value


def _amplitudes(amplitudes: Any, n: int | None) -> np.ndarray:
    t = np.asarray(amplitudes, dtype=float)
    if t.ndim == 0:
        if n is None:
            raise ModelError('a scalar third-derivative bound needs the box (its dimension)')
        t = np.full((n, n, n), float(t))
    if t.ndim != 3 or len(set(t.shape)) != 1:
        raise ModelError(f'third-derivative bounds must be (n, n, n); got shape {t.shape}')
    if not np.isfinite(t).all() or (t < 0).any():
        raise ModelError('third-derivative bounds must be finite and >= 0; got '
                         f'{exact(float(np.nanmin(t)) if not np.isnan(t).all() else math.nan)}'
                         ' among them')
    return t


def _box(box: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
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


def gravity_jacobian_bound(gravity_jacobian: GravityJacobian, amplitudes: Any,
                           box: Sequence[Sequence[float]] | None = None,
                           target_gap: float = DEFAULT_GAP_TARGET,
                           max_evaluations: int = DEFAULT_BOUND_EVALUATIONS) -> GravityBound:
    """Bound max ||J(q)||_2 over ``box`` (default [-pi, pi] per coordinate: a full turn).

    ``amplitudes``: T[j, k, l] >= |d3V/dq_j dq_k dq_l| in the coordinates ``gravity_jacobian``
    takes (``third_derivative_bounds``, ``change_coordinates``), or one scalar for every entry.
    """
    n = None if np.ndim(amplitudes) else (None if box is None else len(box[0]))
    t = _amplitudes(amplitudes, n)
    n = t.shape[0]
    low, high = _box(box, n)
    target = _check_number(target_gap, 'target_gap', 0.0)
    if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, (int, np.integer)) \
            or max_evaluations < 1:
        raise ModelError(f'max_evaluations must be an integer >= 1; got {max_evaluations!r}')
    # The weight of joint l in ||E||: its slice's norm, so the split shrinks E the most.
    weights = np.array([np.linalg.norm(t[:, :, m], 2) for m in range(n)])
    evaluations = 0

    def norm_at(centre: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        jac = np.asarray(gravity_jacobian(centre), dtype=float)
        if jac.shape != (n, n) or not np.isfinite(jac).all():
            raise ModelError(f'gravity_jacobian must return a finite ({n}, {n}) array; got '
                             f'shape {jac.shape} at q = {centre.tolist()}')
        return float(np.linalg.norm(jac, 2))

    def excess(half: np.ndarray) -> float:
        return float(np.linalg.norm(t @ half, 2))

    centre, half = (low + high) / 2, (high - low) / 2
    f0 = norm_at(centre)
    slack = ROUNDING * (f0 + excess(half))
    lower, argmax, boxes, order = f0, centre, 1, 0
    # (-upper bound, insertion order, f at the centre, centre, half-widths): a max-heap, ties
    # broken by order, so the search is the same every time.
    heap = [(-(f0 + excess(half) + slack), order, f0, centre, half)]
    # Each round's largest box bound is a certified upper bound: keep the least of them.
    upper = -heap[0][0]
    while upper > lower * (1 + target) and evaluations + 2 <= max_evaluations:
        _, _, f_c, c, h = heapq.heappop(heap)
        m = int(np.argmax(weights * h))
        child = h.copy()
        child[m] = h[m] / 3
        for shift in (-2, 0, 2):
            cc = c.copy()
            cc[m] = c[m] + shift * child[m]
            f = f_c if shift == 0 else norm_at(cc)
            boxes += 1
            if f > lower:
                lower, argmax = f, cc
            bound = f + excess(child) + slack
            if bound > lower:  # a box that cannot beat the best value found never matters
                order += 1
                heapq.heappush(heap, (-bound, order, f, cc, child))
        upper = min(upper, max(-heap[0][0], lower) if heap else lower)
    if lower > 0:
        gap = upper / lower - 1
    else:
        gap = 0.0 if upper == 0 else math.inf
    return GravityBound(upper=upper, lower=lower, gap=gap, evaluations=evaluations, boxes=boxes,
                        box=(tuple(low.tolist()), tuple(high.tolist())),
                        argmax=tuple(argmax.tolist()), target_gap=target,
                        reached=gap <= target)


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


def pinocchio_gravity_jacobian(model: Any) -> GravityJacobian:
    """Return theta -> dG/dtheta (n, n) of a revolute ``pinocchio.Model`` (joint angles)."""
    import pinocchio as pin

    chain_from_pinocchio(model)  # the same check of the joints
    data = model.createData()
    joints = [model.joints[i] for i in range(1, model.njoints)]

    def jacobian(theta: np.ndarray) -> np.ndarray:
        x = pin.neutral(model)
        for joint, angle in zip(joints, theta):
            if joint.nq == 2:  # an unbounded (continuous) joint stores (cos, sin)
                x[joint.idx_q:joint.idx_q + 2] = math.cos(angle), math.sin(angle)
            else:
                x[joint.idx_q] = angle
        return np.array(pin.computeGeneralizedGravityDerivatives(model, data, x))

    return jacobian
