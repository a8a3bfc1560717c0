"""Every rest point of the closed loop, with a proof that none is missed (beyond the paper).

At rest (q' = q'' = 0) each law's torque is D U = A(q) Kp phi + (gravity terms), because
H(q, 0) = 0, so eq. (1) becomes, with q = q_d + phi,

    F(phi) = A(q) Kp phi - b(q) = 0,      b_i(q) = alpha_i cos q_i + beta_i,

with A = I for eq. (11), (22), (71) and A = M_c(q) (the controller's inertia) for eq. (55), and

    pd_desired_gravity (22):  b = G_plant(q) - G_ctrl(q_d)   (alpha = g_plant, beta = -G_ctrl(q_d))
    the other three:          b = G_plant(q) - G_ctrl(q)     (alpha = g_plant - g_ctrl, beta = 0).

* b = 0 (the three laws with an exact model): F = A Kp phi with A invertible, so the rest points
  are ker Kp: exactly one, q_d, for a nonsingular Kp (theory, no search), a line through q_d for
  a singular Kp != 0, every q for Kp = 0.
* Otherwise, with Kp nonsingular, the search runs in y = Kp phi: y = A(q)^-1 b(q) is bounded
  (for A = I exactly y_i in [beta_i - |alpha_i|, beta_i + |alpha_i|]; for A = M,
  |y|_2 <= |b|max / min_q lambda_min(M)), so every rest point lies in the parallelogram
  phi = Kp^-1 y over that box - a region in R^2 around q_d (angles are not wrapped: phi and
  phi + 2 pi are different states of the loop unless Kp's term repeats, which it does not).
  This is |Kp phi| <= |G(q_d)| + |G(q)|, i.e. |phi| <= 2 |G|max / sigma_min(Kp), made tight.
* The box is covered by cells; a cell is excluded when some |F_i(center)| exceeds a rigorous
  bound on how much F_i can change over the cell (sup |dF_i/dz_j| times the half-widths: the mean
  value theorem). Survivors are split and tested again; Newton's method (analytic Jacobian,
  vectorized over all cells) runs from the centers of the survivors. A root is accepted when
  Kantorovich's test proves a true root within 2 |J^-1 F| of it, and it owns a ball of radius
  2 / (|J^-1| gamma) (gamma bounds the second derivatives of F) in which it is the only root. A
  surviving cell inside such a ball is accounted for; the others are split again, to a depth
  limit. So the list is complete when every surviving cell is accounted for; otherwise (a
  degenerate root, a region too large to cover) the search says so instead of claiming all.
* Stability is classified from the analytic linearization of the closed loop at each rest point
  (no finite differences) by the Routh-Hurwitz test, which keeps its accuracy at any gain scale.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
import math
from typing import Any

import numpy as np

from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.controllers.laws import ControlLaw

# Relative rank tolerance for Kp (sigma_min <= RANK_TOL sigma_max: singular).
RANK_TOL = 1e-12
# The largest number of cells one level of the search may hold; beyond it the region is too
# large to cover and the search says so.
MAX_CELLS = 400_000
# Where the rest points are not bounded (singular Kp), the part of R^2 searched: |phi_i| <= this.
FALLBACK_HALF_WIDTH = 3 * math.pi
# Initial cells: at most this wide in phi (rad), so that cos varies little over one.
CELL_PHI = 0.5
MAX_LEVELS = 40
# The most cells one search may test in all (a singular Kp's line of roots would go on).
MAX_TESTED = 500_000
NEWTON_STEPS = 40
EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class Equilibrium:
    q_link: list[float]
    q_link_deg: list[float]
    q_link_deg_wrapped: list[float]
    q_joint_deg: list[float]
    is_desired: bool
    stable: bool
    max_real_eigenvalue: float


@dataclass
class EquilibriumSearch:
    """How the list was obtained, over which region, and whether it is provably all of them."""

    method: str  # 'theory', 'cells+newton'
    complete: bool
    region: str
    continuum: str | None = None  # the set of rest points when they are not isolated
    notes: list[str] = field(default_factory=list)
    cells_tested: int = 0

    def summary(self) -> str:
        text = f'{self.region}'
        if self.continuum:
            text += f'; {self.continuum}'
        if not self.complete:
            text += '; NOT proven complete'
        return text

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class _Static:
    """F(z) = A(q) P z - b(q), q = q_d + T z, with A = [[m11, C cos d], [C cos d, m22]]."""

    qd: np.ndarray
    T: np.ndarray
    P: np.ndarray
    m11: float
    m22: float
    C: float
    alpha: np.ndarray
    beta: np.ndarray

    def residual(self, z: np.ndarray) -> np.ndarray:
        q = self.qd + z @ self.T.T
        y = z @ self.P.T
        cd = self.C * np.cos(q[:, 0] - q[:, 1])
        b = self.alpha * np.cos(q) + self.beta
        return np.column_stack([self.m11 * y[:, 0] + cd * y[:, 1] - b[:, 0],
                                cd * y[:, 0] + self.m22 * y[:, 1] - b[:, 1]])

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        q = self.qd + z @ self.T.T
        y = z @ self.P.T
        d = q[:, 0] - q[:, 1]
        cd, sd = self.C * np.cos(d), self.C * np.sin(d)
        u = self.T[0] - self.T[1]  # dd/dz
        sq = self.alpha * np.sin(q)
        P, T = self.P, self.T
        j = np.empty((len(z), 2, 2))
        for k in range(2):
            j[:, 0, k] = (self.m11 * P[0, k] + cd * P[1, k] - sd * u[k] * y[:, 1]
                          + sq[:, 0] * T[0, k])
            j[:, 1, k] = (cd * P[0, k] + self.m22 * P[1, k] - sd * u[k] * y[:, 0]
                          + sq[:, 1] * T[1, k])
        return j

    def cell_change(self, centers: np.ndarray, half: np.ndarray) -> np.ndarray:
        """Bound |F_i(z) - F_i(center)| over each cell (centers, half-widths ``half``).

        The bound is sum_j sup_cell |dF_i/dz_j| half_j (the mean value theorem), with |y|
        bounded on the cell itself (the only term of dF/dz that varies with z).
        """
        aP, aT, a = np.abs(self.P), np.abs(self.T), np.abs(self.alpha)
        C = abs(self.C)
        u = np.abs(self.T[0] - self.T[1])
        ycell = np.abs(centers @ self.P.T) + aP @ half  # sup |y_i| over each cell
        const = np.array([self.m11 * aP[0] + C * aP[1] + a[0] * aT[0],
                          C * aP[0] + self.m22 * aP[1] + a[1] * aT[1]]) @ half
        uh = C * float(u @ half)
        return const[None, :] + uh * ycell[:, ::-1]

    def bounds(self, zlo: np.ndarray, zhi: np.ndarray) -> tuple[np.ndarray, float]:
        """L[i, j] >= sup |dF_i/dz_j| and gamma >= sup_i sum_jk |d2F_i/dz_j dz_k| on the box."""
        zmax = np.maximum(np.abs(zlo), np.abs(zhi))
        ymax = np.abs(self.P) @ zmax
        u = np.abs(self.T[0] - self.T[1])
        aP, aT, a = np.abs(self.P), np.abs(self.T), np.abs(self.alpha)
        C = abs(self.C)
        L = np.empty((2, 2))
        L[0] = self.m11 * aP[0] + C * aP[1] + C * u * ymax[1] + a[0] * aT[0]
        L[1] = C * aP[0] + self.m22 * aP[1] + C * u * ymax[0] + a[1] * aT[1]
        u1 = u.sum()
        h1 = 2 * C * u1 * aP[1].sum() + C * u1 ** 2 * ymax[1] + a[0] * aT[0].sum() ** 2
        h2 = 2 * C * u1 * aP[0].sum() + C * u1 ** 2 * ymax[0] + a[1] * aT[1].sum() ** 2
        return L, float(max(h1, h2))


def rest_point_form(law: ControlLaw, plant: ArmModel
                    ) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    """Return alpha, beta and A's (m11, m22, C) of the rest-point equation A(q) Kp phi = b(q).

    b_i(q) = alpha_i cos q_i + beta_i; A = [[m11, C cos(q1 - q2)], [C cos(q1 - q2), m22]] (the
    controller's inertia for eq. (55), else the identity: (1, 1, 0)). See the module docstring.
    """
    ctrl = law.model
    gp = np.array([plant.g1, plant.g2])
    gc = np.array([ctrl.g1, ctrl.g2])
    if law.name == 'pd_desired_gravity':
        alpha, beta = gp, -gc * np.cos(law.q_desired)
    else:
        alpha, beta = gp - gc, np.zeros(2)
    a_form = (ctrl.m11, ctrl.m22, ctrl.c) if law.name == 'computed_torque' else (1.0, 1.0, 0.0)
    return alpha, beta, a_form


def linearization(law: ControlLaw, plant: ArmModel, q: np.ndarray) -> np.ndarray:
    """Return the closed loop's 4x4 matrix of x' = A x at the rest point q (exact, analytic).

    M_p(q) dq'' = (dDU/dq - dG_p/dq) dq + dDU/dq' dq' (H q' is quadratic in q': it drops).
    """
    ctrl, kp, kv = law.model, law.kp, law.kv
    phi = q - law.q_desired
    gc_jac = np.diag([-ctrl.g1 * math.sin(q[0]), -ctrl.g2 * math.sin(q[1])])
    if law.name == 'pd_gravity':  # eq. (11)
        jq, jv = gc_jac + kp, kv
    elif law.name == 'pd_desired_gravity':  # eq. (22)
        jq, jv = kp, kv
    elif law.name == 'computed_torque':  # eq. (55): M(q) (Kp phi + Kv q') + H q' + G(q)
        y = kp @ phi
        s = ctrl.c * math.sin(q[0] - q[1])
        dmy = np.array([[-s * y[1], s * y[1]], [-s * y[0], s * y[0]]])  # d(M y)/dq
        m = ctrl.inertia(q)
        jq, jv = dmy + m @ kp + gc_jac, m @ kv
    else:  # eq. (71): G + Kp phi + Kv q' - M Omega q' - H(q, q') Omega phi
        omega = law.omega
        w = omega @ phi
        s = ctrl.c * math.sin(q[0] - q[1])
        jq = gc_jac + kp
        jv = kv - ctrl.inertia(q) @ omega - np.array([[0.0, s * w[1]], [-s * w[0], 0.0]])
    gp_jac = plant.gravity_jacobian(q)
    minv = np.linalg.inv(plant.inertia(q))
    return np.block([[np.zeros((2, 2)), np.eye(2)], [minv @ (jq - gp_jac), minv @ jv]])


def classify(law: ControlLaw, plant: ArmModel, q: np.ndarray) -> tuple[bool, float]:
    """(locally asymptotically stable, max Re lambda) from the analytic linearization.

    The class comes from the Routh-Hurwitz test on det(l^2 I - l V - K) (K, V the lower blocks
    of the linearization), whose coefficients are sums of products of the gains' own size: it
    stays exact for gains of 1e-12 where the eigenvalues' absolute rounding (~eps |A|) would not.
    """
    a = linearization(law, plant, q)
    top = float(np.linalg.eigvals(a).real.max())
    return _hurwitz(a[2:, :2], a[2:, 2:]), top


def _hurwitz(k: np.ndarray, v: np.ndarray) -> bool:
    """All roots of det(l^2 I - l v - k) = l^4 + a3 l^3 + a2 l^2 + a1 l + a0 in Re l < 0."""
    (k11, k12), (k21, k22) = k
    (v11, v12), (v21, v22) = v
    a3 = -(v11 + v22)
    a2 = v11 * v22 - v12 * v21 - k11 - k22
    a1 = v11 * k22 + k11 * v22 - v12 * k21 - k12 * v21
    a0 = k11 * k22 - k12 * k21
    return bool(a3 > 0 and a2 > 0 and a1 > 0 and a0 > 0 and a3 * a2 > a1
                and a3 * a2 * a1 > a1 * a1 + a3 * a3 * a0)


def equilibrium_at(law: ControlLaw, plant: ArmModel, q: np.ndarray, desired_tol: float
                   ) -> Equilibrium:
    """Return the rest point ``q`` (link, rad) as an Equilibrium: its coordinates and class.

    ``is_desired``: within ``desired_tol`` rad of the law's q_d.
    """
    stable, top = classify(law, plant, q)
    deg = np.degrees(q)
    wrapped = (deg + 180.0) % 360.0 - 180.0
    return Equilibrium(
        q_link=[float(x) for x in q], q_link_deg=[float(x) for x in deg],
        q_link_deg_wrapped=[float(x) for x in wrapped],
        q_joint_deg=[float(deg[0]), float(deg[1] - deg[0])],
        is_desired=bool(np.abs(q - law.q_desired).max() <= desired_tol),
        stable=stable, max_real_eigenvalue=top)


def search_equilibria(law: ControlLaw, plant: ArmModel | None = None
                      ) -> tuple[list[Equilibrium], EquilibriumSearch]:
    """Every rest point of the closed loop (q' = 0), and how that is known (module docstring)."""
    plant = plant or law.model
    alpha, beta, a_form = rest_point_form(law, plant)
    kp = law.kp
    sv = np.linalg.svd(kp, compute_uv=False)
    singular = sv[-1] <= RANK_TOL * sv[0] or sv[0] == 0.0
    if not alpha.any() and not beta.any():
        return _kernel_of_kp(law, plant, sv, singular)
    notes: list[str] = []
    with np.errstate(over='ignore', divide='ignore', invalid='ignore'):
        kinv = np.linalg.inv(kp) if not singular else None
    if kinv is not None and not np.all(np.isfinite(kinv)):
        singular = True  # numerically: Kp^-1 does not exist in floating point
    if not singular:
        if a_form[2] == 0.0:  # A = I: y = b(q), exactly
            ylo, yhi = beta - np.abs(alpha), beta + np.abs(alpha)
        else:
            m11, m22, c = a_form
            mu = 0.5 * (m11 + m22 - math.hypot(m11 - m22, 2 * c))  # min_q lambda_min(M)
            r = math.hypot(*(np.abs(alpha) + np.abs(beta))) / mu
            ylo, yhi = -np.full(2, r), np.full(2, r)
        # a y-cell of widths w spans at most CELL_PHI in each phi_i
        with np.errstate(over='ignore', divide='ignore', invalid='ignore'):
            w = CELL_PHI / np.maximum(np.abs(kinv).max(axis=0), 1e-300)
            n = np.maximum(1, np.ceil((yhi - ylo) / w))
            phi_box = np.abs(kinv) @ np.maximum(np.abs(ylo), np.abs(yhi))
        cells = math.prod(float(x) for x in n)  # Python floats: inf, not a warning
        region = (f'all of R^2 that can hold a rest point: phi = Kp^-1 y, y = Kp phi in '
                  f'[{ylo[0]:.6g}, {yhi[0]:.6g}] x [{ylo[1]:.6g}, {yhi[1]:.6g}] N m '
                  f'(|phi1| <= {phi_box[0]:.4g}, |phi2| <= {phi_box[1]:.4g} rad around q_d)')
        if cells <= MAX_CELLS:
            form = _Static(law.q_desired, kinv, np.eye(2), *a_form, alpha, beta)
            roots, complete, tested, why = _search(form, ylo, yhi, n.astype(int))
            notes += why
            return _finish(law, plant, form, roots, EquilibriumSearch(
                'cells+newton', complete, region, notes=notes, cells_tested=tested))
        notes.append(f'the region that holds every rest point ({region}) needs '
                     f'{cells:.3g} cells, more than {MAX_CELLS}: only '
                     f'|phi_i| <= {FALLBACK_HALF_WIDTH:.4g} rad was searched')
    else:
        notes.append('Kp is singular: nothing bounds the rest points along ker Kp (they repeat '
                     f'without end); only |phi_i| <= {FALLBACK_HALF_WIDTH:.4g} rad was searched')
    h = np.full(2, FALLBACK_HALF_WIDTH)
    form = _Static(law.q_desired, np.eye(2), kp, *a_form, alpha, beta)
    n = np.full(2, int(math.ceil(2 * FALLBACK_HALF_WIDTH / CELL_PHI)))
    roots, _, tested, why = _search(form, -h, h, n)
    notes += why
    region = f'|phi_i| <= {FALLBACK_HALF_WIDTH:.4g} rad around q_d (part of R^2)'
    return _finish(law, plant, form, roots, EquilibriumSearch(
        'cells+newton', False, region, notes=notes, cells_tested=tested))


def _kernel_of_kp(law: ControlLaw, plant: ArmModel, sv: np.ndarray, singular: bool
                  ) -> tuple[list[Equilibrium], EquilibriumSearch]:
    eq = [equilibrium_at(law, plant, law.q_desired.copy(), 0.0)]
    why = ('at rest this law with the exact model gives A(q) Kp (q - q_d) = 0 with A '
           f'{"= M(q) > 0" if law.name == "computed_torque" else "= I"}')
    if not singular:
        return eq, EquilibriumSearch(
            'theory', True, f'all of R^2: {why}, and Kp is nonsingular '
            f'(sigma_min = {sv[-1]:.4g}): q_d is the only rest point')
    # a point of a continuum of rest points is never asymptotically stable (theory)
    eq = [replace(eq[0], stable=False)]
    if sv[0] == 0.0:
        cont = 'Kp = 0: every q is a rest point'
    else:
        _, _, vt = np.linalg.svd(law.kp)
        n = vt[-1] / np.abs(vt[-1]).max() + 0.0  # + 0.0: no '-0'
        cont = (f'Kp is singular (sigma = {sv[0]:.4g}, {sv[-1]:.3g}): every q = q_d + t '
                f'[{n[0]:.6g}, {n[1]:.6g}] (ker Kp, t real) is a rest point - a line, not '
                'isolated points; q_d is listed as its representative')
    return eq, EquilibriumSearch('theory', True, f'all of R^2: {why}', continuum=cont)


def _search(form: _Static, zlo: np.ndarray, zhi: np.ndarray, n: np.ndarray
            ) -> tuple[np.ndarray, bool, int, list[str]]:
    """Cell exclusion + Newton over the box [zlo, zhi] (module docstring)."""
    _, gamma = form.bounds(zlo, zhi)
    half = (zhi - zlo) / (2 * n)
    ii, jj = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing='ij')
    centers = np.column_stack([zlo[0] + (2 * ii.ravel() + 1) * half[0],
                               zlo[1] + (2 * jj.ravel() + 1) * half[1]])
    roots, radii = np.empty((0, 2)), np.empty(0)
    tested = 0
    notes: list[str] = []
    for level in range(MAX_LEVELS):
        tested += len(centers)
        f = form.residual(centers)
        keep = np.all(np.abs(f) <= form.cell_change(centers, half), axis=1)
        centers = centers[keep]
        if not len(centers):
            break
        z, rho, proven = _newton(form, centers, gamma)
        roots, radii, owner = _merge(roots, radii, z, rho, proven)
        # a cell inside the uniqueness ball of the root Newton reached from it holds no other
        # root (checked against that root only: linear in the number of cells)
        mine = owner >= 0
        inside = np.zeros(len(centers), dtype=bool)
        if np.any(mine):
            d = np.abs(centers[mine] - roots[owner[mine]]).max(axis=1) + half.max()
            inside[mine] = d < radii[owner[mine]]
        centers = centers[~inside]
        if not len(centers):
            break
        if 4 * len(centers) > MAX_CELLS or tested + 4 * len(centers) > MAX_TESTED:
            notes.append(f'{len(centers)} cells could not be resolved within the limits of the '
                         f'search ({MAX_CELLS} cells a level, {MAX_TESTED} in all)')
            return roots, False, tested, notes
        half = half / 2
        centers = np.concatenate([centers + half * s for s in
                                  ([-1, -1], [-1, 1], [1, -1], [1, 1])])
    else:
        notes.append(f'{len(centers)} cells near {np.round(centers.mean(axis=0), 6).tolist()} '
                     '(search coordinates) were not resolved: a degenerate (non-simple) rest '
                     'point is likely there')
        return roots, False, tested, notes
    return roots, True, tested, notes


def _merge(roots: np.ndarray, radii: np.ndarray, z: np.ndarray, rho: np.ndarray,
           proven: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Add the proven roots among ``z`` that are not already known.

    Two proven roots within each other's uniqueness ball are the same root. Also returns, for
    each start, the index of its root (-1: none).
    """
    owner = np.full(len(z), -1)
    idx = np.flatnonzero(proven)
    if not len(idx):
        return roots, radii, owner
    # many starts land on the same root: one per quantized position first
    quantum = 1e-7 * max(1.0, float(np.abs(z[idx]).max()))
    _, first, inverse = np.unique(np.round(z[idx] / quantum), axis=0, return_index=True,
                                  return_inverse=True)
    rep_owner = np.empty(len(first), dtype=int)
    for k, i in enumerate(idx[first]):
        zk, rk = z[i], rho[i]
        if len(roots):
            hit = np.flatnonzero(np.abs(roots - zk).max(axis=1) < np.minimum(radii, rk))
            if len(hit):
                rep_owner[k] = hit[0]
                continue
        roots = np.vstack([roots, zk])
        radii = np.append(radii, rk)
        rep_owner[k] = len(roots) - 1
    owner[idx] = rep_owner[np.ravel(inverse)]
    return roots, radii, owner


def _newton(form: _Static, z: np.ndarray, gamma: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run vectorized Newton from each start ``z``.

    Returns where it ends, the radius in which that point is the only root, and whether
    Kantorovich's test proves a root there.
    """
    z = z.copy()
    with np.errstate(all='ignore'):  # starts that run off are dropped below, not warned about
        active = np.arange(len(z))  # the starts still moving
        for _ in range(NEWTON_STEPS):
            za = z[active]
            f = form.residual(za)
            j = form.jacobian(za)
            det = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]
            step = np.column_stack([(j[:, 1, 1] * f[:, 0] - j[:, 0, 1] * f[:, 1]) / det,
                                    (j[:, 0, 0] * f[:, 1] - j[:, 1, 0] * f[:, 0]) / det])
            za = za - step
            z[active] = za
            moving = np.all(np.isfinite(za), axis=1) & np.any(
                np.abs(step) > 4 * EPS * (1 + np.abs(za)), axis=1)
            active = active[moving]
            if not len(active):
                break
        f = form.residual(z)
        j = form.jacobian(z)
        det = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]
        # ||J^-1||_inf of a 2x2 in closed form
        beta = np.maximum(np.abs(j[:, 1, 1]) + np.abs(j[:, 0, 1]),
                          np.abs(j[:, 1, 0]) + np.abs(j[:, 0, 0])) / np.abs(det)
        eta = beta * np.abs(f).max(axis=1)
        h = beta * gamma * eta
        # Kantorovich: a root within 2 eta, and the only one in the open ball of radius rho
        proven = (np.all(np.isfinite(z), axis=1) & np.isfinite(h) & (h <= 0.5)
                  & (eta <= 1e-9 * (1 + np.abs(z).max(axis=1))))
        rho = np.full(len(z), math.inf) if gamma == 0 else \
            (1 - 1e-9) * (1 + np.sqrt(np.clip(1 - 2 * h, 0, None))) / (beta * gamma)
    return z, rho, proven


def _finish(law: ControlLaw, plant: ArmModel, form: _Static, roots: np.ndarray,
            search: EquilibriumSearch) -> tuple[list[Equilibrium], EquilibriumSearch]:
    qs = [law.q_desired + form.T @ z for z in roots]
    # q_d is exactly a rest point when b(q_d) = 0; Newton lands on it to rounding
    tol = 1e-9 * (1 + float(np.abs(law.q_desired).max()))
    if qs:
        # snap Newton's answer to q_d itself when q_d is the rest point it found
        if not np.any(form.residual(np.zeros((1, 2)))):
            k = int(np.argmin([np.abs(q - law.q_desired).max() for q in qs]))
            if np.abs(qs[k] - law.q_desired).max() <= tol:
                qs[k] = law.q_desired.copy()
    qs.sort(key=lambda v: float(np.abs(v - law.q_desired).max()))
    return [equilibrium_at(law, plant, q, tol) for q in qs], search
