"""Gains that pass for an uncertain arm (controllers/uncertainty.py).

The worst case over a box of model parameters, the steady-state error when the plant differs
from the controller's model.
"""

import math
import re

import numpy as np
import pytest
from scipy import optimize

from planar_arm_sim.core.controller import decide
from planar_arm_sim.controllers.conditions import coriolis_bound, gravity_lipschitz, validate
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.controllers.uncertainty import (
    corners, first_order_offset, parse_model_ranges, RangeError, robust_validation, samples,
    worst_case_arm)
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.paper import QD_LINK
from planar_arm_sim.core.presets import load_case

pytestmark = pytest.mark.filterwarnings('error')

Q_D = np.array(QD_LINK)
KP_107A = np.reshape(load_case('fig4').kp, (2, 2))
KV_107B = np.reshape(load_case('fig4').kv, (2, 2))
NOMINAL = ArmModel()


def test_parse_ranges():
    expected = {'m2': (1.0, 1.5), 'a2': (0.25, 0.3)}
    assert parse_model_ranges(['m2=1:1.5', 'a2=0.25:0.3']) == expected
    assert parse_model_ranges('m2=1:1.5, a2=0.25:0.3') == parse_model_ranges(
        'm2=1:1.5 a2=0.25:0.3')
    assert parse_model_ranges('') == {}


@pytest.mark.parametrize('text, message', [
    ('m2=1', 'is not NAME=LOW:HIGH'),
    ('m3=1:2', "unknown model parameter 'm3'"),
    ('m2=2:1', 'LOW must be <= HIGH; got 2 > 1'),
    ('m2=0:1', 'm2 must be > 0; got 0'),
    ('a2=-1:1', 'a2 must be >= 0; got -1'),
    ('m2=1:nan', 'the bounds must be finite'),
    ('m2=1:x', 'the bounds must be numbers'),
    ('m2=1:2e6', 'm2 must be <= 1e+06'),
    ('m2=1:2 m2=1:3', 'm2 is given twice'),
])
def test_bad_ranges(text, message):
    with pytest.raises(RangeError, match=re.escape(message)):
        parse_model_ranges(text)


def test_worst_case_corner_by_hand():
    """A 0.5 kg payload on link 2 (m2 = 1 ... 1.5 kg) and a2 = 0.25 ... 0.3 m.

    By hand, k_g = g max(m1 a1 + m2 l1, m2 a2) = 9.81 (0.75 + 1.5 * 0.5) = 14.715 and
    k_c = 4 m2 l1 a2 = 4 * 1.5 * 0.5 * 0.3 = 0.9 at the upper corner.
    """
    ranges = parse_model_ranges('m2=1:1.5 a2=0.25:0.3')
    worst = worst_case_arm(NOMINAL, ranges)
    assert (worst.m2, worst.a2) == (1.5, 0.3)
    assert gravity_lipschitz(worst).value == pytest.approx(14.715, abs=1e-12)
    assert coriolis_bound(worst, 1.0).value == pytest.approx(0.9, abs=1e-12)
    by_hand = {(m2, a2): (9.81 * max(0.75 + 0.5 * m2, m2 * a2), 4 * m2 * 0.5 * a2)
               for m2 in (1.0, 1.5) for a2 in (0.25, 0.3)}
    for arm in corners(NOMINAL, ranges):
        kg, kc = by_hand[(arm.m2, arm.a2)]
        assert gravity_lipschitz(arm).value == pytest.approx(kg, abs=1e-12)
        assert coriolis_bound(arm, 1.0).value == pytest.approx(kc, abs=1e-12)
    # Fig. 4's gains pass for the whole box (lambda_max(Kp) = -14.8074 < -14.715) ...
    result, report = robust_validation('pd_desired_gravity', KP_107A, KV_107B, NOMINAL, NOMINAL,
                                       ranges, equilibria=False)
    assert result.accepted and report.k_g_worst == pytest.approx(14.715)
    assert report.worst_case_arm == {'m2': 1.5, 'a2': 0.3}
    # ... not for m2 up to 1.6 kg: k_g = 9.81 * 1.55 = 15.2055
    result, _ = robust_validation('pd_desired_gravity', KP_107A, KV_107B, NOMINAL, NOMINAL,
                                  parse_model_ranges('m2=1:1.6'), equilibria=False)
    assert not result.accepted and '15.2055' in result.reason and 'm2 = 1.6' in result.reason


def test_dense_sampling_never_beats_the_corner():
    """Every arm of a six-parameter box has k_g, k_c <= the corner's.

    The verdict for the corner is the verdict for each of them.
    """
    ranges = parse_model_ranges('m1=1.5:2.5 a1=0.3:0.4 m2=0.8:1.5 a2=0.2:0.3 l1=0.45:0.55 '
                                'g=9.7:9.9')
    worst = worst_case_arm(NOMINAL, ranges)
    kg, kc = gravity_lipschitz(worst).value, coriolis_bound(worst, 1.0).value
    kp = np.array([[-19.0, -1.0], [-1.0, -22.0]])
    robust, _ = robust_validation('pd_desired_gravity', kp, KV_107B, NOMINAL, NOMINAL, ranges,
                                  equilibria=False)
    aug_kv = np.array([[-4.0, 1.0], [1.0, -5.0]])
    aug_kp = np.array([[-3.0, 1.0], [1.0, -2.0]])
    robust_aug, _ = robust_validation('augmented_pd', aug_kp, aug_kv, NOMINAL, NOMINAL, ranges,
                                      equilibria=False)
    arms = samples(NOMINAL, ranges, 3000, seed=7) + corners(NOMINAL, ranges)
    assert len(corners(NOMINAL, ranges)) == 64
    for arm in arms:
        assert gravity_lipschitz(arm).value <= kg + 1e-12
        assert coriolis_bound(arm, 1.0).value <= kc + 1e-12
        if robust.accepted:
            assert validate('pd_desired_gravity', kp, KV_107B, arm).accepted
        if robust_aug.accepted:
            assert validate('augmented_pd', aug_kp, aug_kv, arm).accepted
    assert robust.accepted and robust_aug.accepted  # the gains were chosen to pass


def test_steady_state_error_closed_form_and_exact():
    """PD + desired gravity, the plant carrying a payload the controller does not know.

    The rest point solves G_c(q_d) + Kp phi = G_p(q_d + phi) (checked with fsolve); the
    first-order closed form agrees to second order in the mismatch.
    """
    law = ControlLaw('pd_desired_gravity', KP_107A, KV_107B, Q_D, NOMINAL)
    errors = []
    for dm in (0.01, 0.02, 0.04):
        plant = ArmModel(m2=1.0 + dm)
        eq = lambda phi: NOMINAL.gravity(Q_D) + KP_107A @ phi - plant.gravity(Q_D + phi)  # noqa
        exact = optimize.fsolve(eq, np.zeros(2), xtol=1e-14)
        first = first_order_offset(law, plant)
        errors.append(np.abs(first - exact).max())
        _, report = robust_validation('pd_desired_gravity', KP_107A, KV_107B, NOMINAL, NOMINAL,
                                      {'m2': (1.0 + dm, 1.0 + dm)}, n_samples=0)
        (arm,) = report.arms
        np.testing.assert_allclose(arm.offset_deg, np.degrees(exact), atol=1e-9)
        np.testing.assert_allclose(arm.offset_first_order_deg, np.degrees(first), atol=1e-12)
    # the first-order error shrinks like the square of the mismatch
    assert errors[1] / errors[0] == pytest.approx(4, rel=0.15)
    assert errors[2] / errors[1] == pytest.approx(4, rel=0.15)


def test_report_checks_the_equilibria_at_corners_and_samples():
    ranges = parse_model_ranges('m2=1:1.5')
    _, report = robust_validation('pd_desired_gravity', KP_107A, KV_107B, NOMINAL, NOMINAL,
                                  ranges, n_samples=5)
    assert [c.kind for c in report.arms] == ['corner'] * 2 + ['sample'] * 5
    nominal = [c for c in report.arms if c.arm == {'m2': 1.0}][0]
    assert nominal.offset_deg == [0.0, 0.0] and nominal.equilibria == 1
    assert report.worst_offset_arm == {'m2': 1.5}
    for c in report.arms:
        assert c.complete and c.rest_point_stable


def test_controller_parameter_model_ranges():
    values = {'control_law': 'pd_desired_gravity', 'kp': KP_107A.ravel().tolist(),
              'kv': KV_107B.ravel().tolist(), 'q_desired': [math.pi / 2, -3 * math.pi / 4],
              'enforce_conditions': True, 'velocity_bound': 1.0, 'model_ranges': 'm2=1:1.5'}
    assert decide(values).successful
    values['model_ranges'] = 'm2=1:1.6'
    d = decide(values)
    assert not d.successful and 'worst case m2 = 1.6' in d.reason
    assert d.reason.split('nearest accepted: ')[1].startswith('kp=[')
    kp = eval(d.reason.split('kp=')[1].split(', kv=')[0])
    kv = eval(d.reason.split('kv=')[1])
    assert decide({**values, 'kp': kp, 'kv': kv}).successful
    values['model_ranges'] = 'm2=1.5:1'
    d = decide(values)
    assert not d.successful and d.reason.startswith('model_ranges: ')
