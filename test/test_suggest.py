"""The nearest gains that pass (controllers/suggest.py).

They pass, nothing passing with the same margin is nearer, and gains that pass are their own
suggestion.
"""

import math

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from planar_arm_sim.controllers.conditions import validate
from planar_arm_sim.controllers.suggest import nearest_passing, paste_list
from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.arm.paper import K_G
from planar_arm_sim.core.presets import load_case

pytestmark = pytest.mark.filterwarnings('error')

MARGIN = 0.05
entries = st.floats(-40.0, 40.0, allow_nan=False, allow_infinity=False)
matrices = st.lists(entries, min_size=4, max_size=4).map(lambda x: np.reshape(x, (2, 2)))


def rotation(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def meets_with_margin(law, kp, kv, k_g, k_c, scale_p, scale_v, margin=MARGIN):
    """Check the conditions tightened by the margin, in the suggestion's own terms.

    See the module docstring.
    """
    lp, lv = np.linalg.eigvalsh(kp), np.linalg.eigvalsh(kv)
    zero_p, zero_v = -margin * (scale_p or 1.0), -margin * (scale_v or 1.0)
    if law == 'pd_desired_gravity':
        ok_p = lp[-1] <= -(1 + margin) * k_g + 1e-12
    else:
        ok_p = lp[-1] <= zero_p + 1e-12
    if law == 'augmented_pd':
        ok_v = ok_p and lv[-1] <= -(1 + margin) * k_c * lp[0] / lp[-1] + 1e-12
    else:
        ok_v = lv[-1] <= zero_v + 1e-12
    return ok_p and ok_v


def random_passing(rng, law, k_g, k_c, scale_p, scale_v, center_p, center_v):
    """Draw gains that meet the law's conditions with the margin, near the input.

    Near the input so that the comparison is not trivially won; with random eigenvectors.
    """
    vp = rotation(rng.uniform(0, math.pi))
    vv = rotation(rng.uniform(0, math.pi))
    cp = np.linalg.eigvalsh(center_p)
    cv = np.linalg.eigvalsh(center_v)
    if law == 'pd_desired_gravity':
        tp = -(1 + MARGIN) * k_g
    else:
        tp = -MARGIN * (scale_p or 1.0)
    p = np.sort(np.minimum(cp + rng.normal(0, 3, 2), tp) - rng.exponential(2, 2))
    if law == 'augmented_pd':
        tv = -(1 + MARGIN) * k_c * p[0] / p[1]
    else:
        tv = -MARGIN * (scale_v or 1.0)
    v = np.sort(np.minimum(cv + rng.normal(0, 3, 2), tv) - rng.exponential(2, 2))
    return (vp * p) @ vp.T, (vv * v) @ vv.T


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(law=st.sampled_from(LAW_NAMES), kp=matrices, kv=matrices, seed=st.integers(0, 2 ** 32 - 1))
def test_suggestion_passes_and_nothing_passing_is_nearer(law, kp, kv, seed):
    r = validate(law, kp, kv)
    s = nearest_passing(law, kp, kv, r.k_g, r.k_c, MARGIN, passes=r.accepted)
    kp_s, kv_s = np.reshape(s.kp, (2, 2)), np.reshape(s.kv, (2, 2))
    assert validate(law, kp_s, kv_s).accepted
    # the pasted doubles pass too
    assert validate(law, eval(paste_list(s.kp)), eval(paste_list(s.kv))).accepted
    if r.accepted:
        assert s.unchanged and s.kp == kp.ravel().tolist() and s.kv == kv.ravel().tolist()
        assert s.distance == 0.0
        return
    scale_p = float(np.abs(np.linalg.eigvalsh(0.5 * (kp + kp.T))).max())
    scale_v = float(np.abs(np.linalg.eigvalsh(0.5 * (kv + kv.T))).max())
    assert meets_with_margin(law, kp_s, kv_s, r.k_g, r.k_c, scale_p, scale_v)
    dist = math.sqrt(np.sum((kp_s - kp) ** 2) + np.sum((kv_s - kv) ** 2))
    assert dist == pytest.approx(s.distance, rel=1e-12, abs=1e-12)
    rng = np.random.default_rng(seed)
    for _ in range(100):
        p, v = random_passing(rng, law, r.k_g, r.k_c, scale_p, scale_v,
                              0.5 * (kp + kp.T), 0.5 * (kv + kv.T))
        assert meets_with_margin(law, p, v, r.k_g, r.k_c, scale_p, scale_v)
        other = math.sqrt(np.sum((p - kp) ** 2) + np.sum((v - kv) ** 2))
        assert s.distance <= other * (1 + 1e-9) + 1e-12


def test_fig5_suggestion_by_hand():
    """(108) breaks (54a) only: the larger eigenvalue of Kp is clipped to -1.05 k_g.

    The eigenvectors and Kv stay.
    """
    kp, kv = np.reshape(load_case('fig5').kp, (2, 2)), np.reshape(load_case('fig5').kv, (2, 2))
    r = validate('pd_desired_gravity', kp, kv)
    s = nearest_passing('pd_desired_gravity', kp, kv, r.k_g, r.k_c)
    lam, vec = np.linalg.eigh(kp)
    expected = (vec * [lam[0], -1.05 * K_G]) @ vec.T
    np.testing.assert_allclose(np.reshape(s.kp, (2, 2)), expected, atol=1e-12)
    assert s.kv == kv.ravel().tolist()
    assert s.distance == pytest.approx(lam[1] + 1.05 * K_G, abs=1e-12)


def test_augmented_joint_problem_beats_any_kappa_on_a_fine_grid():
    """(100): the exact minimization over the condition number against a dense scan of it."""
    from planar_arm_sim.controllers.suggest import _cost
    kp = np.array([[-3.0, 1.0], [1.0, -2.0]])
    kv = np.array([[-2.0, 1.0], [1.0, -3.0]]) * 0.1  # breaks (100b)
    r = validate('augmented_pd', kp, kv)
    assert not r.accepted
    s = nearest_passing('augmented_pd', kp, kv, r.k_g, r.k_c)
    lp, lv = np.linalg.eigvalsh(kp), np.linalg.eigvalsh(kv)
    kappas = np.linspace(1.0, 20.0, 400_001)
    best = _cost(kappas, lp, lv, MARGIN * np.abs(lp).max(), 1.05 * r.k_c).min()
    assert s.distance ** 2 <= best + 1e-12
    assert validate('augmented_pd', s.kp, s.kv).accepted


def test_asymmetric_input_gets_a_symmetric_suggestion():
    kp = np.array([[-20.0, 4.0], [6.0, -10.0]])  # negative definite, not symmetric
    kv = np.array([[-10.0, 5.0], [5.0, -20.0]])
    r = validate('pd_gravity', kp, kv)
    assert not r.accepted
    s = nearest_passing('pd_gravity', kp, kv, r.k_g, r.k_c)
    np.testing.assert_allclose(s.kp, [-20.0, 5.0, 5.0, -10.0], atol=1e-12)  # its symmetric part
    assert s.distance == pytest.approx(math.sqrt(2), abs=1e-12)


def test_margin_is_a_parameter():
    kp, kv = np.diag([-1.0, -20.0]), np.diag([-2.0, -6.0])
    r = validate('pd_desired_gravity', kp, kv)
    for m in (0.01, 0.2):
        s = nearest_passing('pd_desired_gravity', kp, kv, r.k_g, r.k_c, m)
        assert np.linalg.eigvalsh(np.reshape(s.kp, (2, 2)))[-1] == pytest.approx(
            -(1 + m) * r.k_g, abs=1e-12)
    with pytest.raises(ValueError, match='margin must lie in'):
        nearest_passing('pd_gravity', kp, kv, r.k_g, r.k_c, 0.0)
