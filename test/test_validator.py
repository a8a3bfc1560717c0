"""The gain validator of contract §3: the paper's numbers, the verdicts, equilibria, input."""

import math

import numpy as np
import pytest
from scipy import optimize

from planar_arm_sim.controllers.conditions import (
    coriolis_bound, find_equilibria, GainError, gravity_lipschitz, parse_matrix, validate)
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.arm import paper
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.core.presets import load_case, PRESETS

Q_D = np.array(paper.QD_LINK)
TABLE_1 = ArmModel()
# The paper's gains, from its cases' params files (arm/paper.py names their equations).
KP_104A, KV_104B = list(load_case('fig2').kp), list(load_case('fig2').kv)
KP_105A, KV_105B = list(load_case('fig3').kp), list(load_case('fig3').kv)
KP_107A, KV_107B = list(load_case('fig4').kp), list(load_case('fig4').kv)
KP_108 = list(load_case('fig5').kp)
KP_114A, KV_114B = list(load_case('fig8').kp), list(load_case('fig8').kv)
# contract §4 / the paper: which cases the validator accepts.
VERDICTS = {name: case.accepted for name, case in paper.CASES.items()}
# The paper's q_inf of Fig. 5, deg (link angles).
Q_INF_DEG = np.array(paper.Q_INF_FIG5)


def sym_eigs(a, b, d):
    """Eigenvalues of [[a, b], [b, d]] in closed form, ascending."""
    mid, rad = 0.5 * (a + d), math.hypot(0.5 * (a - d), b)
    return mid - rad, mid + rad


def case_result(name, **kw):
    c = load_case(name)
    return validate(c.law, c.kp, c.kv, q_desired=c.q_desired_link, **kw)


def check(result, equation):
    matches = [c for c in result.checks if c.equation == equation and 'λmax' in c.condition]
    assert len(matches) == 1, [c.equation for c in result.checks]
    return matches[0]


# --- the numbers of contract §3 ----------------------------------------------------------------

def test_k_g_exact_and_eq_6():
    kg = gravity_lipschitz(TABLE_1)
    assert kg.value == pytest.approx(paper.K_G, abs=1e-12)   # g (m1 a1 + m2 l1) = 9.81 * 1.25
    assert kg.alternative == pytest.approx(24.525, abs=1e-12)  # n times that, eq. (6)
    assert 'eq. (7)' in kg.method
    r = validate('pd_desired_gravity', KP_107A, KV_107B)
    assert (r.k_g, r.k_g_eq6) == (kg.value, kg.alternative)
    assert 'eq. (7)' in r.k_g_method


def test_k_g_is_the_lipschitz_constant_of_g():
    """Return max over q of ||dG/dq||_2 by finite differences of G: the exact constant (7)."""
    h = 1e-6
    worst = 0.0
    for q1 in np.linspace(-np.pi, np.pi, 73):
        for q2 in np.linspace(-np.pi, np.pi, 73):
            q = np.array([q1, q2])
            jac = np.column_stack([(TABLE_1.gravity(q + h * e) - TABLE_1.gravity(q - h * e))
                                   / (2 * h) for e in np.eye(2)])
            worst = max(worst, np.linalg.norm(jac, 2))
    assert worst == pytest.approx(gravity_lipschitz(TABLE_1).value, abs=1e-4)
    # And it is a Lipschitz constant: |G(x) - G(y)| <= k_g |x - y| at random pairs.
    rng = np.random.default_rng(3)
    kg = gravity_lipschitz(TABLE_1).value
    for _ in range(200):
        x, y = rng.uniform(-4, 4, 2), rng.uniform(-4, 4, 2)
        assert np.linalg.norm(TABLE_1.gravity(x) - TABLE_1.gravity(y)) <= \
            kg * np.linalg.norm(x - y) + 1e-12


def test_k_g_follows_the_model():
    heavy = ArmModel(m2=2.0)
    assert gravity_lipschitz(heavy).value == pytest.approx(9.81 * (0.75 + 1.0), abs=1e-12)
    # (107a) has lambda_max = -14.8074: enough for Table 1's 12.2625, not for 17.1675.
    assert validate('pd_desired_gravity', KP_107A, KV_107B).accepted
    r = validate('pd_desired_gravity', KP_107A, KV_107B, heavy)
    assert not r.accepted and '17.1675' in r.reason


@pytest.mark.parametrize('bound, k_c', [(1.0, 0.5), (2.0, 1.0), (0.3, 0.15)])
def test_k_c_scales_with_the_velocity_bound(bound, k_c):
    # n^2 m2 l1 a2 |q'|max = 4 * 0.125 * bound.
    assert coriolis_bound(TABLE_1, bound).value == pytest.approx(k_c, abs=1e-12)
    r = validate('augmented_pd', KP_104A, KV_104B, velocity_bound=bound)
    assert r.k_c == pytest.approx(k_c, abs=1e-12)
    assert r.velocity_bound == bound
    assert f'{bound:g} rad/s' in r.k_c_method
    # The bound of (99)/(100b) scales with it.
    assert r.kv_bound == pytest.approx(-k_c * (15 + 50 ** 0.5) / (15 - 50 ** 0.5), abs=1e-12)


def test_k_c_bounds_the_coriolis_entries():
    """Every |H_ij| for |q'| <= 1 rad/s is at most c, reached; n^2 c is k_c (eq. 94)."""
    rng = np.random.default_rng(4)
    samples = [(rng.uniform(-4, 4, 2), rng.uniform(-1, 1, 2)) for _ in range(500)]
    # The extremes: sin(q1 - q2) = +-1 with a velocity at its bound.
    samples += [(np.array([a, 0.0]), np.array(v)) for a in (math.pi / 2, -math.pi / 2)
                for v in ([1.0, 1.0], [-1.0, 1.0], [1.0, -1.0])]
    worst = max(np.abs(TABLE_1.coriolis(q, dq)).max() for q, dq in samples)
    assert worst == pytest.approx(TABLE_1.c, abs=1e-15)
    assert coriolis_bound(TABLE_1, 1.0).value == pytest.approx(4 * worst, abs=1e-12)


def test_eigenvalues_of_104a_and_bound_112():
    r = validate('augmented_pd', KP_104A, KV_104B)
    np.testing.assert_allclose(r.kp_eigenvalues, [-22.0711, -7.9289], atol=1e-4)
    np.testing.assert_allclose(r.kp_eigenvalues, sym_eigs(-20, 5, -10), atol=1e-12)
    np.testing.assert_allclose(r.kv_eigenvalues, [-22.0711, -7.9289], atol=1e-4)
    assert r.kv_bound == pytest.approx(-1.3918, abs=1e-4)
    c = check(r, '100b')
    assert c.holds and c.bound == r.kv_bound and c.value == pytest.approx(-7.9289, abs=1e-4)
    assert c.margin == pytest.approx(c.bound - c.value, abs=1e-12)
    assert r.accepted


def test_bound_115_for_114a():
    r = validate('augmented_pd', KP_114A, KV_114B)
    lo, hi = sym_eigs(-3, 1, -2)
    np.testing.assert_allclose(r.kp_eigenvalues, [lo, hi], atol=1e-12)
    assert r.kv_bound == pytest.approx(-1.3090, abs=1e-4)
    assert r.kv_bound == pytest.approx(-0.5 * lo / hi, abs=1e-12)
    assert r.accepted


def test_eigenvalues_of_107a_and_108():
    r = validate('pd_desired_gravity', KP_107A, KV_107B)
    np.testing.assert_allclose(r.kp_eigenvalues, [-20.1926, -14.8074], atol=1e-4)
    c = check(r, '54a')
    assert c.holds and c.bound == pytest.approx(-paper.K_G, abs=1e-12)
    r = validate('pd_desired_gravity', KP_108, KV_107B)
    assert r.kp_eigenvalues[1] == pytest.approx(-9.9010, abs=1e-4)
    assert r.kp_eigenvalues[1] == pytest.approx(sym_eigs(-10, -1, -20)[1], abs=1e-12)


# --- the verdicts of contract §4 ---------------------------------------------------------------

@pytest.mark.parametrize('name', PRESETS)
def test_paper_case_verdict(name):
    r = case_result(name)
    assert r.accepted is VERDICTS[name], r.reason
    assert r.law == load_case(name).law
    assert all(c.holds for c in r.checks) is VERDICTS[name]
    if r.accepted:
        assert 'meet every condition' in r.reason


def test_fig5_refused_on_54a_with_value_and_bound():
    r = case_result('fig5')
    assert not r.accepted
    assert [c.equation for c in r.failed()] == ['54a']
    c = r.failed()[0]
    assert c.value == pytest.approx(-9.9010, abs=1e-4)
    assert c.bound == pytest.approx(-paper.K_G, abs=1e-12)
    assert c.margin == pytest.approx(-paper.K_G + 9.9010, abs=1e-4)
    assert '54a' in r.reason and '9.9010' in r.reason and str(paper.K_G) in r.reason
    assert 'k_g' in r.reason


def test_105_gains_refused_for_augmented_pd_on_100b():
    r = validate('augmented_pd', KP_105A, KV_105B)
    assert not r.accepted
    assert [c.equation for c in r.failed()] == ['100b']
    # eig(105a) = -3, -1: the bound is -0.5 * 3 = -1.5, and lambda_max(Kv) = -1 misses it.
    np.testing.assert_allclose(r.kp_eigenvalues, [-3.0, -1.0], atol=1e-12)
    assert r.kv_bound == pytest.approx(-1.5, abs=1e-12)
    assert '100b' in r.reason and '1.5000' in r.reason and '1.0000' in r.reason
    # The same gains are fine for pd_gravity (Fig. 3).
    assert validate('pd_gravity', KP_105A, KV_105B).accepted


@pytest.mark.parametrize('law, eq', [('pd_gravity', '21a'), ('pd_desired_gravity', '54a'),
                                     ('computed_torque', '64a'), ('augmented_pd', '100a')])
def test_asymmetric_kp_refused(law, eq):
    kp = [-30.0, 2.0, 0.0, -30.0]
    r = validate(law, kp, [-5.0, 0.0, 0.0, -5.0])
    assert not r.accepted
    failed = r.failed()
    assert len(failed) == 1 and failed[0].equation == eq
    assert failed[0].condition == 'Kp = Kp^T'
    assert failed[0].value == pytest.approx(2.0) and failed[0].bound == 1e-9
    assert 'Kp = Kp^T' in r.reason and f'eq. {eq}' in r.reason and 'tolerance' in r.reason


def test_asymmetric_kv_refused_and_tolerance():
    r = validate('pd_gravity', KP_104A, [-10.0, 5.0, 5.0 + 1e-6, -20.0])
    assert not r.accepted and 'Kv = Kv^T' in r.reason and '21b' in r.reason
    # Within the stated tolerance it is symmetric.
    assert validate('pd_gravity', KP_104A, [-10.0, 5.0, 5.0 + 1e-12, -20.0]).accepted
    assert validate('pd_gravity', KP_104A, [-10.0, 5.0, 5.0 + 1e-6, -20.0],
                    symmetry_tol=1e-5).accepted


@pytest.mark.parametrize('law', ['pd_gravity', 'computed_torque', 'augmented_pd',
                                 'pd_desired_gravity'])
def test_positive_definite_refused(law):
    r = validate(law, [20.0, 0.0, 0.0, 10.0], [-5.0, 0.0, 0.0, -5.0])
    assert not r.accepted
    kp_check = r.failed()[0]
    assert kp_check.equation.endswith('a') and kp_check.value == pytest.approx(20.0)
    assert 'λmax(Kp)' in r.reason
    r = validate(law, [-30.0, 0.0, 0.0, -30.0], [5.0, 0.0, 0.0, -5.0])
    assert not r.accepted and 'λmax(Kv)' in r.reason
    assert r.failed()[0].equation.endswith('b')


def test_indefinite_and_semidefinite_refused():
    assert not validate('pd_gravity', [-20.0, 0.0, 0.0, 1.0], KV_104B).accepted
    assert not validate('pd_gravity', [-20.0, 0.0, 0.0, 0.0], KV_104B).accepted
    assert not validate('pd_gravity', KP_104A, [-1.0, 1.0, 1.0, -1.0]).accepted  # singular


def test_augmented_bound_undefined_without_negative_definite_kp():
    r = validate('augmented_pd', [1.0, 0.0, 0.0, -1.0], KV_104B)
    assert not r.accepted
    assert {c.equation for c in r.failed()} == {'100a', '100b'}
    assert r.kv_bound is None and 'undefined' in r.reason


def test_computed_torque_pole_design_note():
    r = validate('computed_torque', [-4.0, 0.0, 0.0, -9.0], [-4.0, 0.0, 0.0, -6.0])
    assert r.accepted and any('eq. (70) with w = [2.0, 3.0]' in n for n in r.notes)


# --- the equilibria (beyond the paper) -----------------------------------------------------

def spec_static_residual(kp, q):
    """pd_desired_gravity at rest (contract §1-2): G(q_d) + Kp (q - q_d) - G(q) = 0."""
    g = lambda x: 9.81 * np.array([1.25 * np.cos(x[0]), 0.25 * np.cos(x[1])])  # noqa: E731
    return g(Q_D) + kp @ (q - Q_D) - g(q)


def spec_linearization(kp, kv, q):
    """Return A of x' = A x at a rest point of pd_desired_gravity.

    M phi'' = (Kp - dG/dq) phi + Kv phi' (H q' is quadratic in q', so it drops).
    """
    m = TABLE_1.inertia(q)
    dg = np.diag([-9.81 * 1.25 * np.sin(q[0]), -9.81 * 0.25 * np.sin(q[1])])
    mi = np.linalg.inv(m)
    return np.block([[np.zeros((2, 2)), np.eye(2)], [mi @ (kp - dg), mi @ kv]])


def test_fig5_equilibria():
    r = case_result('fig5', equilibria=True)
    eqs = r.equilibria
    kp, kv = np.reshape(KP_108, (2, 2)), np.reshape(KV_107B, (2, 2))
    # The paper's q_inf is in the list, marked stable, to 0.01 deg.
    near = [e for e in eqs if np.abs(np.array(e.q_link_deg) - Q_INF_DEG).max() < 0.01]
    assert len(near) == 1 and near[0].stable and not near[0].is_desired
    # q_d is there too: Kp(q - q_d) = 0 there, so it is always a rest point. With (108) it is
    # not stable (that is why the arm leaves it).
    desired = [e for e in eqs if e.is_desired]
    assert len(desired) == 1
    np.testing.assert_allclose(desired[0].q_link, Q_D, atol=1e-9)
    # Each listed point is a rest point and its stability agrees with an independent
    # linearization.
    for e in eqs:
        q = np.array(e.q_link)
        assert np.abs(spec_static_residual(kp, q)).max() < 1e-9
        lam = np.linalg.eigvals(spec_linearization(kp, kv, q))
        assert bool(lam.real.max() < 0) is e.stable
        assert e.max_real_eigenvalue == pytest.approx(lam.real.max(), abs=1e-5)
    assert not desired[0].stable


def test_fig5_equilibria_are_all_of_them():
    """Check that an independent multi-start search finds the same set.

    |Kp phi| <= |G(q) - G(q_d)| bounds every rest point to |phi| <= 2 |G|max / sigma_min(Kp)
    < 3 rad.
    """
    kp = np.reshape(KP_108, (2, 2))
    roots = []
    for a in np.linspace(-3.0, 3.0, 25):
        for b in np.linspace(-3.0, 3.0, 25):
            x, _, ok, _ = optimize.fsolve(lambda q: spec_static_residual(kp, q),
                                          Q_D + [a, b], full_output=True, xtol=1e-13)
            if ok == 1 and np.abs(spec_static_residual(kp, x)).max() < 1e-9 and \
                    not any(np.abs(x - y).max() < 1e-6 for y in roots):
                roots.append(x)
    listed = [np.array(e.q_link) for e in case_result('fig5', equilibria=True).equilibria]
    assert len(roots) == len(listed) == 3
    for x in roots:
        assert min(np.abs(x - y).max() for y in listed) < 1e-8


@pytest.mark.parametrize('name', [n for n in PRESETS if VERDICTS[n]])
def test_accepted_case_has_q_d_as_its_only_equilibrium(name):
    r = case_result(name, equilibria=True)
    assert len(r.equilibria) == 1
    e = r.equilibria[0]
    assert e.is_desired and e.stable and e.max_real_eigenvalue < 0
    np.testing.assert_allclose(e.q_link_deg, [90.0, -45.0], atol=1e-9)
    np.testing.assert_allclose(e.q_joint_deg, [90.0, -135.0], atol=1e-9)


def test_equilibria_follow_the_set_point():
    q_d = np.array([0.3, -1.0])
    law = ControlLaw('pd_gravity', np.reshape(KP_104A, (2, 2)), np.reshape(KV_104B, (2, 2)), q_d)
    eqs = find_equilibria(law)
    assert len(eqs) == 1 and eqs[0].is_desired
    np.testing.assert_allclose(eqs[0].q_link, q_d, atol=1e-9)


def test_equilibria_only_on_request():
    assert validate('pd_gravity', KP_104A, KV_104B).equilibria is None


# --- bad input -----------------------------------------------------------------------------

@pytest.mark.parametrize('kp, message', [
    ([-1.0, 0.0, 0.0], 'kp must have exactly 4 numbers (a 2x2 matrix, row-major); got 3'),
    ([-1.0] * 5, 'kp must have exactly 4 numbers (a 2x2 matrix, row-major); got 5'),
    ([], 'kp must have exactly 4 numbers (a 2x2 matrix, row-major); got 0'),
    ([-1.0, 0.0, 0.0, math.nan], 'kp[3] must be finite; got nan'),
    ([-1.0, math.inf, 0.0, -1.0], 'kp[1] must be finite; got inf'),
    ([-1.0, 0.0, 0.0, -math.inf], 'kp[3] must be finite; got -inf'),
    ([-1.0, 'x', 0.0, -1.0], "kp[1] is not a number: 'x'"),
    ([-1.0, None, 0.0, -1.0], 'kp[1] is not a number: None'),
    ([True, 0.0, 0.0, -1.0], 'kp[0] is not a number: True'),
    ([-1.0, 0.0, 0.0, False], 'kp[3] is not a number: False'),
    ([-1.0, 0.0, 0.0, 1j], 'kp[3] is not a number: 1j'),
    ('-1,0,0,abc', "kp[3] is not a number: 'abc'"),
    ('-1,0,0,nan', 'kp[3] must be finite; got nan'),
    ('[-1, 0, 0, Infinity]', 'kp[3] must be finite; got inf'),
    ('[-1, 0, 0', 'kp: not a JSON list of 4 numbers'),
    ('-1;0;0;-1', 'kp must have exactly 4 numbers (a 2x2 matrix, row-major); got 1'),
    ('', 'kp must have exactly 4 numbers'),
    (None, 'kp must be 4 numbers (a 2x2 matrix, row-major); got None'),
    (-1.0, 'kp must be 4 numbers (a 2x2 matrix, row-major); got -1.0'),
    ({'a': 1}, 'kp must be 4 numbers'),
    ([[-1.0, 0.0, 0.0], [-1.0]], 'kp as nested rows must be 2 rows of 2 numbers'),
    ([[-1.0, 0.0], [0.0, -1.0], []], 'kp as nested rows must be 2 rows of 2 numbers'),
    ([[-1.0, 0.0, 0.0, -1.0]], 'kp as nested rows must be 2 rows of 2 numbers'),
    ([-1.0, [0.0, 0.0], -1.0], 'kp as nested rows must be 2 rows of 2 numbers'),
    ([[-1.0, 0.0], [0.0, [-1.0]]], 'kp[3] is not a number: [-1.0]'),
    (np.ones((1, 4)), 'kp as nested rows must be 2 rows of 2 numbers'),
])
def test_bad_kp(kp, message):
    with pytest.raises(GainError) as err:
        validate('pd_gravity', kp, KV_104B)
    assert message in str(err.value)


def test_bad_kv_is_named_kv():
    with pytest.raises(GainError, match=r'kv\[0\] must be finite'):
        validate('pd_gravity', KP_104A, [math.nan, 0.0, 0.0, -1.0])


@pytest.mark.parametrize('law', ['pid', 'PD_GRAVITY', '', None, 3, ['pd_gravity']])
def test_unknown_law(law):
    with pytest.raises(GainError) as err:
        validate(law, KP_104A, KV_104B)
    assert str(err.value) == (f'unknown control law {law!r}; allowed: pd_gravity, '
                              'pd_desired_gravity, computed_torque, augmented_pd')


@pytest.mark.parametrize('bound, message', [
    (0.0, 'velocity_bound must be a positive finite number of rad/s; got 0.0'),
    (-1.0, 'velocity_bound must be a positive finite number of rad/s; got -1.0'),
    (math.nan, 'velocity_bound must be a positive finite number of rad/s; got nan'),
    (math.inf, 'velocity_bound must be a positive finite number of rad/s; got inf'),
    (True, 'velocity_bound must be a number; got True'),
    ('1.0', "velocity_bound must be a number; got '1.0'"),
])
def test_bad_velocity_bound(bound, message):
    with pytest.raises(GainError) as err:
        validate('augmented_pd', KP_104A, KV_104B, velocity_bound=bound)
    assert str(err.value) == message


@pytest.mark.parametrize('good', [
    KP_104A, tuple(KP_104A), [[-20, 5], [5, -10]], np.array(KP_104A), np.reshape(KP_104A, (2, 2)),
    '-20,5,5,-10', ' -20 , 5, 5 ,-10 ', '[-20, 5, 5, -10]', '[[-20, 5], [5, -10]]',
    [np.float32(-20), np.int64(5), 5, -10],
])
def test_well_formed_kp(good):
    np.testing.assert_array_equal(parse_matrix(good, 'kp'), [[-20.0, 5.0], [5.0, -10.0]])
