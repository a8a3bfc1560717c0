"""The closed loop's rest points (controllers/equilibria.py).

Complete, nothing spurious, the stability class from the analytic linearization; against
independent methods.
"""

import math

import numpy as np
import pytest
from scipy import optimize

from planar_arm_sim.controllers.conditions import closed_loop_rhs, validate
from planar_arm_sim.controllers.equilibria import classify, linearization, search_equilibria
from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES
from planar_arm_sim.arm.model import ArmModel, D
from planar_arm_sim.arm.paper import QD_LINK
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.tools.bench.equilibria import find_equilibria_multistart

pytestmark = pytest.mark.filterwarnings('error')

Q_D = np.array(QD_LINK)
TABLE_1 = ArmModel()
G1, G2 = 9.81 * 1.25, 9.81 * 0.25
KV_107B = np.reshape(load_case('fig4').kv, (2, 2)).tolist()


def static_residual(law, plant, q):
    """D U(q, 0) - G_plant(q) from the law's own torque (independent of the search's form)."""
    return D @ law(q, np.zeros(2)) - plant.gravity(q)


def roots_1d(f, lo, hi, n=200_001):
    """Every root of a scalar f on [lo, hi]: sign changes on a dense grid, then brentq."""
    x = np.linspace(lo, hi, n)
    y = f(x)
    out = [x[i] for i in np.flatnonzero(y == 0)]
    for i in np.flatnonzero(y[:-1] * y[1:] < 0):
        out.append(optimize.brentq(f, x[i], x[i + 1], xtol=1e-15, rtol=1e-15))
    return sorted(out)


def test_diagonal_kp_far_reaching_case_has_all_79():
    """Kp = diag(-0.1, -20): the two rows decouple, and there are 79 rest points.

    kp_i phi_i = g_i (cos q_i - cos qd_i), so the rest points are the product of two 1-D root
    sets (found by bracketing): 79 of them, |phi1| up to ~120 rad. The multi-start (capped at
    6 pi) finds 61.
    """
    kp = np.diag([-0.1, -20.0])
    law = ControlLaw('pd_desired_gravity', kp, KV_107B, Q_D)
    eqs, search = search_equilibria(law)
    assert search.complete and search.method == 'cells+newton'
    g = (G1, G2)
    sets = []
    for i in range(2):
        bound = 2 * g[i] / abs(kp[i, i]) + 1  # |kp_i phi_i| <= 2 g_i

        def f(p, i=i):
            return kp[i, i] * p - g[i] * (np.cos(Q_D[i] + p) - math.cos(Q_D[i]))
        sets.append(roots_1d(f, -bound, bound))
    expected = [Q_D + [a, b] for a in sets[0] for b in sets[1]]
    assert len(expected) == len(eqs) == 79
    got = np.array([e.q_link for e in eqs])
    for q in expected:
        assert np.abs(got - q).max(axis=1).min() < 1e-10
    # each class agrees with an eigen-decomposition of the textbook linearization
    m_inv = lambda q: np.linalg.inv(TABLE_1.inertia(q))  # noqa: E731
    for e in eqs:
        q = np.array(e.q_link)
        dg = np.diag([-G1 * math.sin(q[0]), -G2 * math.sin(q[1])])
        a = np.block([[np.zeros((2, 2)), np.eye(2)], [m_inv(q) @ (kp - dg), m_inv(q) @ KV_107B]])
        assert bool(np.linalg.eigvals(a).real.max() < 0) is e.stable
    assert sum(e.stable for e in eqs) == 40
    multistart = find_equilibria_multistart(law)
    assert len(multistart) == 61  # what it misses is beyond its cap


@pytest.mark.parametrize('kp', [
    [[-10.0, -1.0], [-1.0, -20.0]],   # Fig. 5: q_d unstable, two wrong stable ones
    [[-3.0, 1.0], [1.0, -2.0]],
    [[-6.0, 2.0], [2.0, -1.5]],
    [[-2.0, 0.0], [0.0, -0.5]],
])
def test_agrees_with_the_multistart_where_it_is_complete(kp):
    """Agree with the multi-start where its region covers every rest point.

    Same count, locations to 1e-10 rad, same stability class.
    """
    law = ControlLaw('pd_desired_gravity', kp, KV_107B, Q_D)
    eqs, search = search_equilibria(law)
    multistart = find_equilibria_multistart(law)
    assert search.complete
    assert len(eqs) == len(multistart)
    for o in multistart:
        d = [np.abs(np.array(o.q_link) - e.q_link).max() for e in eqs]
        k = int(np.argmin(d))
        assert d[k] < 1e-10 and eqs[k].stable is o.stable and eqs[k].is_desired is o.is_desired
    for e in eqs:
        assert np.abs(static_residual(law, TABLE_1, np.array(e.q_link))).max() < 1e-10


@pytest.mark.parametrize('law_name', ['pd_gravity', 'computed_torque', 'augmented_pd'])
@pytest.mark.parametrize('scale', [1e-12, 1e-6, 1.0, 1e5])
def test_unique_rest_point_from_theory_at_any_scale(law_name, scale):
    """Exact model, nonsingular Kp: q_d and nothing else, at any scale.

    (The multi-start lists 322 for 1e-12.) q_d is stable from the analytic linearization even
    for tiny gains.
    """
    kp = scale * np.array([[-2.0, 0.5], [0.5, -1.0]])
    kv = np.array([[-3.0, 0.0], [0.0, -2.0]]) * (1.0 if law_name == 'augmented_pd' else scale)
    law = ControlLaw(law_name, kp, kv, Q_D)
    eqs, search = search_equilibria(law)
    assert search.method == 'theory' and search.complete and search.continuum is None
    assert len(eqs) == 1 and eqs[0].is_desired and eqs[0].q_link == Q_D.tolist()
    if validate(law_name, kp, kv).accepted:
        assert eqs[0].stable, eqs[0].max_real_eigenvalue


def test_issue_case_tiny_pd_gravity_is_one_stable_point():
    r = validate('pd_gravity', [-1e-12, 0, 0, -1e-12], [-1, 0, 0, -1], equilibria=True)
    # refused by the definiteness tolerance (no stiffness to speak of), yet rest points right
    assert not r.accepted and 'definiteness tolerance' in r.reason
    assert len(r.equilibria) == 1
    assert r.equilibria[0].is_desired and r.equilibria[0].stable


@pytest.mark.parametrize('law_name', ['pd_gravity', 'computed_torque', 'augmented_pd'])
def test_singular_kp_is_a_continuum(law_name):
    kp = [[-1.0, 1.0], [1.0, -1.0]]  # ker Kp = [1, 1]
    law = ControlLaw(law_name, kp, [[-3.0, 0.0], [0.0, -2.0]], Q_D)
    eqs, search = search_equilibria(law)
    assert search.continuum and 't [1, 1]' in search.continuum
    assert len(eqs) == 1 and not eqs[0].stable
    for t in (-2.0, 0.3, 5.0):  # every point of the line is a rest point
        assert np.abs(static_residual(law, TABLE_1, Q_D + t * np.ones(2))).max() < 1e-12
    zero = ControlLaw(law_name, np.zeros((2, 2)), [[-3.0, 0.0], [0.0, -2.0]], Q_D)
    assert 'every q' in search_equilibria(zero)[1].continuum


def test_unbounded_cases_say_they_are_not_complete():
    for kp in ([[-1.0, 1.0], [1.0, -1.0]], [[-1e-12, 0.0], [0.0, -1e-12]]):
        law = ControlLaw('pd_desired_gravity', kp, KV_107B, Q_D)
        eqs, search = search_equilibria(law)
        assert not search.complete and search.notes
        for e in eqs:
            assert np.abs(static_residual(law, TABLE_1, np.array(e.q_link))).max() < 1e-9


PLANT = ArmModel(m2=1.4, a2=0.28, m1=2.2)


@pytest.mark.parametrize('law_name', LAW_NAMES)
def test_model_mismatch_rest_points_are_rest_points(law_name):
    """Plant != controller model: every listed point is a rest point of the true loop.

    The list holds every root a dense multi-start finds in its region, and the classes agree
    with finite differences of the full closed loop.
    """
    case = load_case('fig4' if law_name != 'augmented_pd' else 'fig8')
    kp, kv = np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2))
    law = ControlLaw(law_name, kp, kv, Q_D)
    eqs, search = search_equilibria(law, PLANT)
    assert search.complete and eqs
    got = np.array([e.q_link for e in eqs])
    for e in eqs:
        q = np.array(e.q_link)
        assert np.abs(static_residual(law, PLANT, q)).max() < 1e-9
    for a in np.linspace(-1.5, 1.5, 9):
        for b in np.linspace(-1.5, 1.5, 9):
            x, _, ok, _ = optimize.fsolve(lambda q: static_residual(law, PLANT, q),
                                          Q_D + [a, b], full_output=True, xtol=1e-13)
            if ok == 1 and np.abs(static_residual(law, PLANT, x)).max() < 1e-10:
                assert np.abs(got - x).max(axis=1).min() < 1e-8, x


@pytest.mark.parametrize('law_name', LAW_NAMES)
def test_analytic_linearization_matches_finite_differences(law_name):
    """At each rest point of a mismatched loop (where the formula applies: q' = q'' = 0)."""
    kp = np.array([[-6.0, 1.0], [1.0, -4.0]])
    kv = np.array([[-2.0, 0.5], [0.5, -3.0]])
    law = ControlLaw(law_name, kp, kv, Q_D)
    eqs, _ = search_equilibria(law, PLANT)
    assert eqs
    h = 1e-6
    for e in eqs:
        x0 = np.concatenate([e.q_link, np.zeros(2)])
        jac = np.column_stack([(closed_loop_rhs(law, PLANT, x0 + h * u)
                                - closed_loop_rhs(law, PLANT, x0 - h * u)) / (2 * h)
                               for u in np.eye(4)])
        a = linearization(law, PLANT, np.array(e.q_link))
        np.testing.assert_allclose(a, jac, atol=1e-6, rtol=1e-7)
        assert e.stable is bool(np.linalg.eigvals(a).real.max() < 0)


def test_classify_tolerance_scales_with_the_gains():
    # eigenvalues ~ -1e-13: still stable, not "NOT stable" from a finite-difference error
    law = ControlLaw('pd_gravity', -1e-12 * np.eye(2), -1e-12 * np.eye(2), Q_D)
    stable, top = classify(law, TABLE_1, Q_D)
    assert stable and -1e-11 < top < 0
