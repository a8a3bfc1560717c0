"""The four laws for n joints (controllers/laws_n.py) on URDF arms.

On the paper's arm read from its URDF in absolute link angles they equal ControlLaw's; on the
3-link arm they are finite and the laws that hold G(q_d) at rest give exactly it at q_d.
"""

import math
import re

import numpy as np
import pytest

from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.urdf_model import link_angles_map, UrdfArm
from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES
from planar_arm_sim.controllers.laws_n import ControlLawN
from planar_arm_sim.core.presets import share_dir
from planar_arm_sim.errors import LawError, ModelError
from test.in_process import without_tip_mass

URDF = share_dir() / 'urdf'
N_STATES = 50


@pytest.fixture(scope='module')
def paper_arm() -> UrdfArm:
    xml = (URDF / 'planar_arm.urdf').read_text(encoding='utf-8')
    return UrdfArm(without_tip_mass(xml), coordinates=link_angles_map(2))


@pytest.fixture(scope='module')
def arm3() -> UrdfArm:
    return UrdfArm(URDF / 'planar_3link.urdf')


def random_gains(rng, n):
    """Negative definite, not symmetric on purpose (the law takes any matrix)."""
    a = rng.uniform(-1.0, 1.0, (n, n))
    return -(a @ a.T + n * np.eye(n)) * rng.uniform(1.0, 30.0) + 0.3 * rng.uniform(-1, 1, (n, n))


def states(rng, n):
    return [(rng.uniform(-2 * math.pi, 2 * math.pi, n), rng.uniform(-5.0, 5.0, n))
            for _ in range(N_STATES)]


@pytest.mark.parametrize('name', LAW_NAMES)
def test_equals_the_paper_laws_on_the_paper_urdf(paper_arm, name):
    rng = np.random.default_rng(7)
    model = ArmModel()
    for _ in range(5):
        kp, kv, q_d = random_gains(rng, 2), random_gains(rng, 2), rng.uniform(-3, 3, 2)
        paper = ControlLaw(name, kp, kv, q_d, model)
        law = ControlLawN(name, kp, kv, q_d, paper_arm)
        for q, dq in states(rng, 2):
            expected = paper.matrix_form(q, dq)
            scale = max(1.0, float(np.abs(expected).max()))
            assert np.abs(law(q, dq) - expected).max() <= 1e-10 * scale
            assert np.abs(law(q, dq) - paper(q, dq)).max() <= 1e-10 * scale


@pytest.mark.parametrize('name', LAW_NAMES)
def test_a_wrong_model_is_seen(paper_arm, name):
    rng = np.random.default_rng(8)
    kp, kv, q_d = random_gains(rng, 2), random_gains(rng, 2), rng.uniform(-3, 3, 2)
    paper = ControlLaw(name, kp, kv, q_d, ArmModel(m2=1.01))
    law = ControlLawN(name, kp, kv, q_d, paper_arm)
    worst = max(float(np.abs(law(q, dq) - paper.matrix_form(q, dq)).max())
                for q, dq in states(rng, 2))
    assert worst > 1e-4


@pytest.mark.parametrize('name', LAW_NAMES)
def test_three_link_laws_are_finite(arm3, name):
    rng = np.random.default_rng(9)
    law = ControlLawN(name, random_gains(rng, 3), random_gains(rng, 3), rng.uniform(-3, 3, 3),
                      arm3)
    for q, dq in states(rng, 3):
        u = law(q, dq)
        assert u.shape == (3,) and np.all(np.isfinite(u))


@pytest.mark.parametrize('name', ['pd_desired_gravity', 'computed_torque'])
def test_three_link_fixed_point_is_gravity_at_q_d(arm3, name):
    q_d = np.array([0.4, -0.7, 1.1])
    kp, kv = -25.0 * np.eye(3), -10.0 * np.eye(3)
    u = ControlLawN(name, kp, kv, q_d, arm3)(q_d, np.zeros(3))
    g = arm3.gravity(q_d)
    assert np.abs(g).max() > 1.0  # the arm does feel gravity there
    assert np.array_equal(u, g)


def test_absolute_coordinates_apply_d_inverse():
    arm = UrdfArm(URDF / 'planar_3link.urdf', coordinates=link_angles_map(3))
    q_d = np.array([0.4, -0.3, 0.8])
    u = ControlLawN('pd_desired_gravity', -np.eye(3), -np.eye(3), q_d, arm)(q_d, np.zeros(3))
    # U = D^-1 G_q = T^T T^-T G_theta: the joint torques that hold the arm
    joint = UrdfArm(URDF / 'planar_3link.urdf')
    assert np.abs(u - joint.gravity(arm.to_joint(q_d))).max() <= 1e-12


@pytest.mark.parametrize('kp, kv, q_d, message', [
    (-np.eye(2), -np.eye(3), np.zeros(3), 'kp as nested rows must be 3 rows of 3 numbers'),
    (-np.eye(3), [-1.0] * 4, np.zeros(3), 'kv must have exactly 9 numbers'),
    (-np.eye(3), -np.eye(3), np.zeros(2), 'q_desired must have exactly 3 numbers'),
    (-np.eye(3), -np.eye(3), [0.0, math.nan, 0.0], 'q_desired[1] must be finite'),
])
def test_wrong_sizes_name_the_value(arm3, kp, kv, q_d, message):
    with pytest.raises(LawError, match=re.escape(message)):
        ControlLawN('pd_gravity', kp, kv, q_d, arm3)


def test_augmented_pd_by_three_inverse_dynamics_is_the_textbook_form_to_round_off():
    """Eq. (71) by RNEA and C's polarization against the textbook form, with M and C."""
    rng = np.random.default_rng(11)
    for name, coordinates in (('arm_6dof.urdf', None), ('planar_3link.urdf', 'absolute'),
                              ('planar_3link.urdf', None)):
        arm = UrdfArm(URDF / name, None if coordinates is None else link_angles_map(3))
        n = arm.n
        law = ControlLawN('augmented_pd', random_gains(rng, n), random_gains(rng, n),
                          rng.uniform(-3, 3, n), arm)
        for q, dq in states(rng, n):
            phi = q - law.q_desired
            textbook = law.d_inv @ (arm.gravity(q) + law.kp @ phi + law.kv @ dq
                                    - arm.inertia(q) @ (law.omega @ dq)
                                    - arm.coriolis(q, dq) @ (law.omega @ phi))
            scale = max(1.0, float(np.abs(textbook).max()))
            assert np.abs(law(q, dq) - textbook).max() <= 1e-12 * scale


def test_computed_torque_is_the_textbook_form_to_round_off():
    """One RNEA (U = inverse_dynamics(q, q', v)) against D^-1 (M v + C q' + G), both arms."""
    rng = np.random.default_rng(10)
    for name, coordinates in (('arm_6dof.urdf', None), ('planar_3link.urdf', 'absolute')):
        arm = UrdfArm(URDF / name, None if coordinates is None else link_angles_map(3))
        n = arm.n
        law = ControlLawN('computed_torque', random_gains(rng, n), random_gains(rng, n),
                          rng.uniform(-3, 3, n), arm)
        for q, dq in states(rng, n):
            v = law.kp @ (q - law.q_desired) + law.kv @ dq
            textbook = law.d_inv @ (arm.inertia(q) @ v + arm.coriolis(q, dq) @ dq
                                    + arm.gravity(q))
            scale = max(1.0, float(np.abs(textbook).max()))
            assert np.abs(law(q, dq) - textbook).max() <= 1e-12 * scale


@pytest.mark.parametrize('name', LAW_NAMES)
@pytest.mark.parametrize('q, dq, says', [
    (np.zeros(2), np.zeros(3), 'q must be 3 numbers (the joints of planar_3link); got shape'),
    (np.zeros(3), [0.0, math.inf, 0.0], 'dq must be finite; got [0.0, inf, 0.0]'),
])
def test_a_bad_state_is_refused_naming_it(arm3, name, q, dq, says):
    law = ControlLawN(name, -np.eye(3), -np.eye(3), np.zeros(3), arm3)
    with pytest.raises(ModelError) as err:
        law(q, dq)
    assert str(err.value).startswith(says) and '\n' not in str(err.value), str(err.value)


def test_augmented_pd_needs_invertible_kv(arm3):
    kv = -np.diag([1.0, 1.0, 0.0])
    with pytest.raises(LawError, match='invertible Kv'):
        ControlLawN('augmented_pd', -np.eye(3), kv, np.zeros(3), arm3)
    law = ControlLawN('augmented_pd', -4.0 * np.eye(3), -2.0 * np.eye(3), np.zeros(3), arm3)
    assert np.allclose(law.omega, 2.0 * np.eye(3))
