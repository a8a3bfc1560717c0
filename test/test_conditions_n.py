"""The validator for n joints (controllers/conditions_n.py): certified k_g and k_c, rest points.

The paper's arm read from its URDF in absolute link angles gives the verdicts of the two-link
validator (controllers/conditions.py) on a grid of gains for all four laws, wherever the
brackets of k_g and k_c decide; eq. (100b) is accepted, refused and left open on the 3-link
arm; the rest-point search finds a rest point built into the gains; a suggestion passes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.urdf_model import link_angles_map, UrdfArm
from planar_arm_sim.controllers.conditions import coriolis_bound, gravity_lipschitz, validate
from planar_arm_sim.controllers.conditions_n import arm_bounds, ArmBounds, validate_n
from planar_arm_sim.controllers.gravity_bound import CertifiedBound
from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.controllers.suggest import nearest_passing_n
from planar_arm_sim.core.presets import share_dir
from planar_arm_sim.errors import GainError

URDF = share_dir() / 'urdf'


@pytest.fixture(scope='module')
def paper():
    arm = UrdfArm(URDF / 'planar_arm.urdf', link_angles_map(2))
    return arm, arm_bounds(arm)


@pytest.fixture(scope='module')
def arm3():
    arm = UrdfArm(URDF / 'planar_3link.urdf')
    return arm, arm_bounds(arm)


def rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def symmetric(eigenvalues, angle: float) -> np.ndarray:
    r = rotation(angle)
    k = r @ np.diag(eigenvalues) @ r.T
    return 0.5 * (k + k.T)


# --- the paper's arm through both paths --------------------------------------------------------

def test_the_brackets_hold_the_exact_two_link_constants(paper):
    _, bounds = paper
    k_g, k_c = gravity_lipschitz(ArmModel()).value, coriolis_bound(ArmModel(), 1.0).value
    assert (k_g, k_c) == pytest.approx((12.2625, 0.5), rel=1e-12)
    # The URDF writes Table 1 to ~1e-9: the brackets hold the exact values to that.
    assert bounds.k_g.lower <= k_g * (1 + 1e-8) and k_g <= bounds.k_g.upper * (1 + 1e-8)
    assert bounds.k_c.lower <= k_c * (1 + 1e-8) and k_c <= bounds.k_c.upper * (1 + 1e-8)
    assert bounds.k_g.gap <= 0.05 and bounds.k_c.gap <= 0.05
    assert isinstance(bounds.k_g, CertifiedBound) and isinstance(bounds.k_c, CertifiedBound)
    assert 'eq. (94)' in bounds.k_c.method and bounds.velocity_bound == 1.0 and bounds.n == 2


KP_GRID = [symmetric(e, a) for e in ([-5.0, -14.0], [-12.0, -13.0], [-12.5, -30.0],
                                     [-13.0, -13.5], [-20.0, -40.0], [-6.0, 1.0])
           for a in (0.0, 0.6)]
KV_GRID = [symmetric(e, a) for e in ([-0.3, -0.4], [-0.49, -2.0], [-0.51, -0.6], [-0.6, -0.7],
                                     [-1.2, -3.0], [-2.5, -2.6], [-8.0, -9.0], [-1.0, 0.2])
           for a in (0.0, 1.1)]


@pytest.mark.parametrize('law', LAW_NAMES)
def test_the_paper_arm_gives_the_two_link_verdicts(paper, law):
    arm, bounds = paper
    decided = {True: 0, False: 0}
    for kp in KP_GRID:
        for kv in KV_GRID:
            two = validate(law, kp, kv)
            n = validate_n(law, kp, kv, bounds)
            if n.decided:
                assert n.accepted == two.accepted, (kp, kv, two.reason, n.reason)
                decided[two.accepted] += 1
            else:
                # open only inside a gap: the two-link value lies between the bounds
                assert law in ('pd_desired_gravity', 'augmented_pd') and not n.accepted
            for c2, cn in zip(two.checks, n.checks):
                assert c2.equation == cn.equation and c2.condition.startswith(cn.condition)
                if cn.condition not in n.undecided:
                    assert c2.holds == cn.holds, (kp, kv, c2, cn)
    assert decided[True] and decided[False], decided


def test_outside_the_gaps_54a_and_100b_are_decided(paper):
    _, bounds = paper
    for law, kp, kv in [('pd_desired_gravity', -13.0 * np.eye(2), -np.eye(2)),
                        ('pd_desired_gravity', -12.0 * np.eye(2), -np.eye(2)),
                        ('augmented_pd', symmetric([-10, -20], 0.3), -1.1 * np.eye(2)),
                        ('augmented_pd', symmetric([-10, -20], 0.3), -0.9 * np.eye(2))]:
        lp = np.linalg.eigvalsh(kp)
        # the 2-link value is outside [lower, upper] here: the bracket decides
        if law == 'pd_desired_gravity':
            outside = not -bounds.k_g.upper <= lp[-1] < -bounds.k_g.lower
        else:
            ratio, value = lp[0] / lp[-1], np.linalg.eigvalsh(kv)[-1]
            outside = not -bounds.k_c.upper * ratio <= value < -bounds.k_c.lower * ratio
        n = validate_n(law, kp, kv, bounds)
        assert outside and n.decided and n.accepted == validate(law, kp, kv).accepted


# --- eq. (100b) on the 3-link arm --------------------------------------------------------------

def test_eq100b_accepted_refused_and_not_proven(arm3):
    _, bounds = arm3
    k_c = bounds.k_c
    assert 0 < k_c.lower < k_c.upper
    kp = -30.0 * np.eye(3)
    ok = validate_n('augmented_pd', kp, -1.01 * k_c.upper * np.eye(3), bounds)
    assert ok.accepted and ok.decided and ok.kv_bound == pytest.approx(-k_c.upper)
    assert (ok.k_c, ok.k_c_lower) == (k_c.upper, k_c.lower)
    no = validate_n('augmented_pd', kp, -0.99 * k_c.lower * np.eye(3), bounds)
    assert not no.accepted and no.decided and '100b' in no.reason
    assert 'not proven' not in no.reason
    gap = validate_n('augmented_pd', kp, -0.5 * (k_c.lower + k_c.upper) * np.eye(3), bounds)
    assert not gap.accepted and not gap.decided
    assert 'not proven' in gap.reason and 'gap' in gap.reason and gap.undecided
    assert 'not yet supported' not in gap.reason


def test_eq100b_scales_with_the_ratio_of_kp(arm3):
    _, bounds = arm3
    kp = np.diag([-10.0, -20.0, -20.0])  # λmin/λmax = 2
    res = validate_n('augmented_pd', kp, -1.01 * bounds.k_c.upper * np.eye(3), bounds)
    assert res.decided and not res.accepted
    res = validate_n('augmented_pd', kp, -2.02 * bounds.k_c.upper * np.eye(3), bounds)
    assert res.decided and res.accepted
    res = validate_n('augmented_pd', np.diag([-1.0, -1.0, 0.5]), -90 * np.eye(3), bounds)
    assert res.decided and not res.accepted and '100a' in res.reason


def test_a_velocity_bound_scales_k_c(arm3):
    arm, bounds = arm3
    twice = arm_bounds(arm, 2.0)
    assert twice.k_c.upper == pytest.approx(2 * bounds.k_c.upper, rel=1e-12)
    assert twice.k_g == bounds.k_g and twice.velocity_bound == 2.0


# --- rest points -------------------------------------------------------------------------------

def built_rest_point(arm):
    """(Kp, q_d, q*): Kp symmetric negative definite with q* a rest point of eq. (22)'s loop.

    Kp = -a I + u u^T / (u . d), u = r + a d, d = q* - q_d, r = G(q*) - G(q_d): Kp d = r, and
    with u . d < 0 every eigenvalue is below -a.
    """
    q_d = np.radians([20.0, -30.0, 10.0])
    q_star = np.radians([150.0, -60.0, 40.0])
    d, r = q_star - q_d, arm.gravity(q_star) - arm.gravity(q_d)
    a = 0.5 * -(r @ d) / (d @ d)
    assert a > 0
    u = r + a * d
    kp = -a * np.eye(3) + np.outer(u, u) / (u @ d)
    np.testing.assert_allclose(kp @ d, r, atol=1e-12)
    assert np.linalg.eigvalsh(kp)[-1] < 0
    return kp, q_d, q_star


def test_the_search_finds_a_second_rest_point_and_refuses(arm3):
    arm, bounds = arm3
    kp, q_d, q_star = built_rest_point(arm)
    res = validate_n('pd_desired_gravity', kp, -np.eye(3), bounds, arm=arm, q_desired=q_d,
                     equilibria=True)
    assert not res.accepted and res.decided
    found = [e for e in res.equilibria if np.abs(np.array(e.q) - q_star).max() < 1e-6]
    assert len(found) == 1 and not found[0].is_desired
    assert res.equilibria[0].is_desired and res.equilibria[0].q == pytest.approx(q_d.tolist())
    assert 'besides q_d' in res.reason
    search = res.equilibria_search
    assert not search.complete and 'NOT proven complete' in search.summary()
    assert '[-pi, pi]^3' in search.summary()


def test_without_equilibria_there_is_no_search(arm3):
    arm, bounds = arm3
    kp, q_d, _ = built_rest_point(arm)
    plain = validate_n('pd_desired_gravity', kp, -np.eye(3), bounds)
    assert plain.decided and not plain.accepted  # weak: 54a fails outright
    assert plain.equilibria is None and plain.equilibria_search is None


def test_54a_proves_q_d_the_only_rest_point(arm3):
    arm, bounds = arm3
    q_d = np.radians([20.0, -30.0, 10.0])
    res = validate_n('pd_desired_gravity', -1.1 * bounds.k_g.upper * np.eye(3), -np.eye(3),
                     bounds, arm=arm, q_desired=q_d, equilibria=True)
    assert res.accepted and res.decided and len(res.equilibria) == 1
    search = res.equilibria_search
    assert search.complete and search.method == 'theory' and 'contraction' in search.region
    assert res.equilibria[0].stable


@pytest.mark.parametrize('law', ['pd_gravity', 'computed_torque', 'augmented_pd'])
def test_the_other_laws_have_q_d_as_their_only_rest_point(arm3, law):
    arm, bounds = arm3
    q_d = np.radians([20.0, -30.0, 10.0])
    kv = -1.5 * bounds.k_c.upper * np.eye(3)
    res = validate_n(law, -30 * np.eye(3), kv, bounds, arm=arm, q_desired=q_d, equilibria=True)
    assert res.accepted and [e.is_desired for e in res.equilibria] == [True]
    assert res.equilibria_search.complete and 'only rest point' in res.equilibria_search.region
    assert res.equilibria[0].stable
    singular = validate_n(law, np.diag([-30.0, -30.0, 0.0]), kv, bounds, arm=arm,
                          q_desired=q_d, equilibria=True)
    assert not singular.accepted and 'ker Kp' in singular.equilibria_search.continuum


# --- the suggestion ----------------------------------------------------------------------------

@pytest.mark.parametrize('law, kp, kv', [
    ('pd_gravity', np.diag([-1.0, 2.0, -3.0]), -np.eye(3)),
    ('pd_desired_gravity', -5.0 * np.eye(3) + 0.5, -np.eye(3)),
    ('computed_torque', -np.eye(3), np.diag([-1.0, -1.0, 0.1])),
    ('augmented_pd', np.diag([-10.0, -20.0, -35.0]), -np.eye(3)),
])
def test_the_suggestion_passes_when_fed_back(arm3, law, kp, kv):
    arm, bounds = arm3
    q_d = np.radians([20.0, -30.0, 10.0])
    res = validate_n(law, kp, kv, bounds)
    assert not res.accepted
    s = nearest_passing_n(law, kp, kv, bounds.k_g.upper, bounds.k_c.upper)
    again = validate_n(law, s.kp, s.kv, bounds, arm=arm, q_desired=q_d, equilibria=True)
    assert again.accepted and again.decided, again.reason
    assert s.distance > 0 and not s.unchanged


# --- bad input ---------------------------------------------------------------------------------

def test_bad_input_is_a_gain_error_naming_it(arm3):
    arm, bounds = arm3
    with pytest.raises(GainError, match='kp must have exactly 9 numbers'):
        validate_n('pd_gravity', [-1.0, 0.0, 0.0, -1.0], -np.eye(3), bounds)
    with pytest.raises(GainError, match='bounds must be the ArmBounds'):
        validate_n('pd_gravity', -np.eye(3), -np.eye(3), 3)
    with pytest.raises(GainError, match='need the arm and q_desired'):
        validate_n('pd_gravity', -np.eye(3), -np.eye(3), bounds, equilibria=True)
    with pytest.raises(GainError, match='velocity_bound must be a positive finite number'):
        arm_bounds(arm, -1.0)
    assert isinstance(bounds, ArmBounds)


def test_the_brackets_are_computed_once_per_arm_and_velocity_bound(monkeypatch):
    import planar_arm_sim.controllers.conditions_n as cn
    cn.forget_bounds()
    calls = []
    real = cn._remembered

    def counting(key, compute):
        return real(key, lambda: calls.append(key[0]) or compute())
    monkeypatch.setattr(cn, '_remembered', counting)
    text = (URDF / 'planar_arm.urdf').read_text()
    first = arm_bounds(UrdfArm(text), 1.0)
    again = arm_bounds(UrdfArm(URDF / 'planar_arm.urdf'), 1.0)  # the same URDF text
    assert again == first and calls == ['k_g', 'k_c']
    slower = arm_bounds(UrdfArm(text), 0.5)  # k_c depends on the velocity bound, k_g not
    assert calls == ['k_g', 'k_c', 'k_c'] and slower.k_g == first.k_g
    assert slower.k_c.upper == pytest.approx(0.5 * first.k_c.upper, rel=0.06)
    heavier = text.replace('<mass value="1.0"/>', '<mass value="1.5"/>', 1)
    assert heavier != text
    other = arm_bounds(UrdfArm(heavier), 1.0)  # another arm: its own brackets
    assert calls[-2:] == ['k_g', 'k_c'] and other.k_g.upper > first.k_g.upper
    linked = arm_bounds(UrdfArm(text, link_angles_map(2)), 1.0)  # other coordinates
    assert calls[-2:] == ['k_g', 'k_c'] and len(calls) == 7
    assert linked.k_g.upper != first.k_g.upper
    cn.forget_bounds()
    arm_bounds(UrdfArm(text), 1.0)
    assert len(calls) == 9
