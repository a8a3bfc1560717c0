"""The arm model of eq. (1)/(101), Table 1: closed forms, Property 2, energy, maps, FK, input."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from planar_arm_sim.arm.model import (
    ArmModel, D, D_INV, joint_to_link, link_to_joint, ModelError)
from planar_arm_sim.arm.paper import K_G

REPO = Path(__file__).resolve().parent.parent
TABLE_1 = {'m1': 2.0, 'a1': 0.375, 'm2': 1.0, 'a2': 0.25, 'l1': 0.5, 'I1': 0.02,
           'l2': 0.4, 'I2': 0.01, 'g': 9.81}
# Table 1 by hand: m1 a1^2 + m2 l1^2 + I1 = 2 * 0.140625 + 0.25 + 0.02,
# m2 a2^2 + I2 = 0.0625 + 0.01, c = m2 l1 a2, and the gravity coefficients
# g (m1 a1 + m2 l1) = 9.81 * 1.25 (the paper's k_g, eq. 106), g m2 a2 = 9.81 * 0.25.
M11, M22, C = 0.55125, 0.0725, 0.125
G1, G2 = K_G, 2.4525


@pytest.fixture(scope='module')
def model():
    return ArmModel()


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-2 * np.pi, 2 * np.pi, 2), rng.uniform(-5, 5, 2), rng.uniform(-30, 30, 2)


# --- closed forms at hand-computed states --------------------------------------------------

def test_table_1_defaults(model):
    assert model.to_dict() == TABLE_1
    assert model.c == pytest.approx(C, abs=1e-15)


@pytest.mark.parametrize('q, m12', [
    ([0.0, 0.0], C),                             # cos 0 = 1
    ([math.pi / 2, -math.pi / 4], -C / math.sqrt(2)),  # the paper's q_d: cos 135 deg
    ([math.pi / 2, 0.0], 0.0),                   # cos 90 deg
    ([1.0, 1.0 + math.pi], -C),                  # links folded back
])
def test_inertia_closed_form(model, q, m12):
    np.testing.assert_allclose(model.inertia(np.array(q)), [[M11, m12], [m12, M22]],
                               rtol=0, atol=1e-15)


def test_coriolis_closed_form(model):
    # sin(q1 - q2) = sin(90 deg) = 1: H = [[0, c q2'], [-c q1', 0]].
    q, dq = np.array([math.pi / 2, 0.0]), np.array([1.0, 2.0])
    np.testing.assert_allclose(model.coriolis(q, dq), [[0.0, 0.25], [-0.125, 0.0]], atol=1e-15)
    # sin(-30 deg) = -1/2, and H q' is the centrifugal vector c sin(q1 - q2) [q2'^2, -q1'^2].
    q, dq = np.array([0.0, math.pi / 6]), np.array([3.0, -4.0])
    np.testing.assert_allclose(model.coriolis(q, dq), [[0.0, 0.25], [0.1875, 0.0]], atol=1e-15)
    np.testing.assert_allclose(model.coriolis(q, dq) @ dq, [-1.0, 0.5625], atol=1e-15)
    # At rest there is no Coriolis term at all.
    np.testing.assert_array_equal(model.coriolis(q, np.zeros(2)), np.zeros((2, 2)))


@pytest.mark.parametrize('q, g', [
    ([0.0, 0.0], [G1, G2]),                     # both links horizontal: full gravity torque
    ([math.pi / 2, math.pi / 2], [0.0, 0.0]),   # straight up
    ([math.pi / 2, -math.pi / 4], [0.0, G2 / math.sqrt(2)]),
    ([math.pi, -math.pi / 3], [-G1, G2 / 2]),
])
def test_gravity_closed_form(model, q, g):
    np.testing.assert_allclose(model.gravity(np.array(q)), g, rtol=0, atol=1e-14)


def test_holding_torque_at_the_paper_set_point(model):
    # U = D^-1 G(q_d) = [G1 cos 90 + G2 cos 45, G2 cos 45] = 9.81 * 0.25 / sqrt(2) twice.
    u = model.holding_torque(np.array([math.pi / 2, -math.pi / 4]))
    expected = 9.81 * 0.25 / math.sqrt(2)
    np.testing.assert_allclose(u, [expected, expected], rtol=1e-15)
    assert [round(x, 4) for x in u] == [1.7342, 1.7342]


def test_input_matrix():
    np.testing.assert_array_equal(D, [[1.0, -1.0], [0.0, 1.0]])
    np.testing.assert_allclose(D @ D_INV, np.eye(2), atol=0)


def test_forward_dynamics_at_rest_under_gravity(model):
    # q = 0, q' = 0, U = 0: M q'' = -G with M, G in closed form.
    acc = model.forward_dynamics(np.zeros(2), np.zeros(2), np.zeros(2))
    expected = np.linalg.solve([[M11, C], [C, M22]], [-G1, -G2])
    np.testing.assert_allclose(acc, expected, rtol=1e-14)
    # The holding torque holds: q'' = 0.
    q_d = np.array([math.pi / 2, -math.pi / 4])
    np.testing.assert_allclose(
        model.forward_dynamics(q_d, np.zeros(2), model.holding_torque(q_d)), 0.0, atol=1e-14)


def test_forward_dynamics_satisfies_eq_1(model):
    for q, dq, u in random_states(50, seed=1):
        acc = model.forward_dynamics(q, dq, u)
        residual = model.inertia(q) @ acc + model.coriolis(q, dq) @ dq + model.gravity(q) - D @ u
        assert np.abs(residual).max() < 1e-11


def test_accel_equals_forward_dynamics(model):
    for q, dq, u in random_states(200, seed=2):
        ref = model.forward_dynamics(q, dq, u)
        fast = np.array(model.accel(q[0], q[1], dq[0], dq[1], u[0], u[1]))
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)


def test_inertia_symmetric_positive_definite(model):
    for q, _, _ in random_states(200, seed=3):
        m = model.inertia(q)
        assert np.array_equal(m, m.T)
        lam = np.linalg.eigvalsh(m)
        # Worst case |cos| = 1: det = M11 M22 - c^2 > 0.
        assert lam.min() >= 0.5 * (M11 + M22 - math.hypot(M11 - M22, 2 * C)) - 1e-12
        assert lam.min() > 0.04


def test_property_2_skew_symmetry(model):
    """Mdot - 2H is skew-symmetric (Property 2), Mdot by central differences along q'."""
    h = 1e-6
    rng = np.random.default_rng(40)
    for q, dq, _ in random_states(100, seed=4):
        m_dot = (model.inertia(q + h * dq) - model.inertia(q - h * dq)) / (2 * h)
        n = m_dot - 2 * model.coriolis(q, dq)
        scale = 1.0 + np.abs(n).max()
        assert np.abs(n + n.T).max() < 1e-7 * scale
        # x^T (Mdot - 2H) x = 0 for every x.
        x = rng.normal(size=2)
        assert abs(x @ n @ x) < 1e-7 * scale * (x @ x)
        # Analytically: Mdot - 2H = c sin(q1 - q2) (q1' + q2') [[0, -1], [1, 0]].
        s = C * math.sin(q[0] - q[1]) * (dq[0] + dq[1])
        np.testing.assert_allclose(n, [[0.0, -s], [s, 0.0]], atol=1e-7 * scale)


def test_energy_conserved_without_input(model):
    """With U = 0 the total energy is a constant of the motion (high-accuracy reference run)."""
    def rhs(_t, x):
        return np.concatenate([x[2:], model.forward_dynamics(x[:2], x[2:], np.zeros(2))])

    for q, dq, _ in random_states(3, seed=5):
        x0 = np.concatenate([q, dq])
        sol = solve_ivp(rhs, (0.0, 2.0), x0, method='DOP853', rtol=1e-12, atol=1e-12,
                        dense_output=True)
        assert sol.success
        e = [model.energy(x[:2], x[2:]) for x in sol.sol(np.linspace(0, 2, 201)).T]
        e0 = model.energy(q, dq)
        # The motion is real (energy moves between kinetic and potential) and the sum stays.
        kinetic = [0.5 * x[2:] @ model.inertia(x[:2]) @ x[2:]
                   for x in sol.sol(np.linspace(0, 2, 201)).T]
        assert max(kinetic) - min(kinetic) > 1.0
        assert np.abs(np.array(e) - e0).max() < 1e-8 * max(1.0, abs(e0))


def test_power_balance_with_input(model):
    """dE/dt = q'^T D U: the potential in energy() is the one whose gradient is G."""
    h = 1e-6
    for q, dq, u in random_states(30, seed=6):
        acc = model.forward_dynamics(q, dq, u)
        # Central difference of E along the motion, to second order.
        plus = model.energy(q + h * dq + 0.5 * h * h * acc, dq + h * acc)
        minus = model.energy(q - h * dq + 0.5 * h * h * acc, dq - h * acc)
        power = (plus - minus) / (2 * h)
        assert power == pytest.approx(dq @ D @ u, rel=1e-6, abs=1e-5)


def test_energy_closed_form(model):
    # Potential zero at q = 0 rises by g (m1 a1 + m2 l1) and g m2 a2 with sin q.
    assert model.energy(np.zeros(2), np.zeros(2)) == 0.0
    assert model.energy(np.array([math.pi / 2, math.pi / 2]), np.zeros(2)) == pytest.approx(
        G1 + G2, abs=1e-12)
    # Kinetic: 1/2 q'^T M q' at q1 - q2 = 0 with q' = [1, 0] is M11 / 2.
    assert model.energy(np.zeros(2), np.array([1.0, 0.0])) == pytest.approx(0.5 * M11, abs=1e-15)


# --- coordinates and kinematics ------------------------------------------------------------

def test_joint_link_maps():
    theta = np.array([0.3, -1.1])
    np.testing.assert_allclose(joint_to_link(theta), [0.3, 0.3 - 1.1], atol=1e-15)
    np.testing.assert_allclose(link_to_joint([math.pi / 2, -math.pi / 4]),
                               [math.pi / 2, -3 * math.pi / 4], atol=1e-15)
    rng = np.random.default_rng(7)
    for _ in range(100):
        x = rng.uniform(-10, 10, 2)
        np.testing.assert_allclose(link_to_joint(joint_to_link(x)), x, atol=1e-14)
        np.testing.assert_allclose(joint_to_link(link_to_joint(x)), x, atol=1e-14)


def test_forward_kinematics(model):
    q = np.array([math.pi / 2, 0.0])  # link 1 up, link 2 horizontal
    np.testing.assert_allclose(model.elbow(q), [0.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(model.tip(q), [0.4, 0.5], atol=1e-15)
    np.testing.assert_allclose(model.tip(np.zeros(2)), [0.9, 0.0], atol=1e-15)
    rng = np.random.default_rng(8)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 2)
        elbow, tip = model.elbow(q), model.tip(q)
        assert np.linalg.norm(elbow) == pytest.approx(0.5, abs=1e-15)
        assert np.linalg.norm(tip - elbow) == pytest.approx(0.4, abs=1e-15)
        # Absolute angles: each link's direction is its own q_i, from the horizontal.
        assert math.atan2(elbow[1], elbow[0]) == pytest.approx(q[0], abs=1e-12)
        d = tip - elbow
        assert math.atan2(d[1], d[0]) == pytest.approx(q[1], abs=1e-12)


# --- parameters ----------------------------------------------------------------------------

@pytest.mark.parametrize('name', sorted(TABLE_1))
def test_rejects_negative(name):
    limit = '>= 0' if name in ('a1', 'a2', 'g') else '> 0'
    with pytest.raises(ModelError) as err:
        ArmModel(**{name: -1.0})
    assert str(err.value) == f'model parameter {name} must be {limit}; got -1.0'


@pytest.mark.parametrize('name', ['m1', 'm2', 'l1', 'l2', 'I1', 'I2'])
def test_rejects_zero_where_it_must_be_positive(name):
    with pytest.raises(ModelError, match=rf'model parameter {name} must be > 0; got 0'):
        ArmModel(**{name: 0.0})


@pytest.mark.parametrize('name', ['a1', 'a2', 'g'])
def test_allows_zero_where_it_makes_sense(name):
    # A CoM on the joint axis or no gravity is a legal (if odd) arm.
    assert getattr(ArmModel(**{name: 0.0}), name) == 0.0


@pytest.mark.parametrize('value, text', [
    (float('nan'), 'must be finite; got nan'),
    (float('inf'), 'must be finite; got inf'),
    (True, 'must be a number; got True'),
    ('2.0', "must be a number; got '2.0'"),
    (None, 'must be a number; got None'),
])
@pytest.mark.parametrize('name', ['m1', 'I2', 'g'])
def test_rejects_non_numbers(name, value, text):
    with pytest.raises(ModelError) as err:
        ArmModel(**{name: value})
    assert str(err.value) == f'model parameter {name} {text}'


def test_rejects_unknown_parameter():
    with pytest.raises(ModelError, match=r"unknown model parameter\(s\) \['m3'\]"):
        ArmModel.from_mapping({'m1': 2.0, 'm3': 1.0})


def test_from_yaml_reads_table_1():
    m = ArmModel.from_yaml(REPO / 'config' / 'arm.yaml')
    assert m.to_dict() == TABLE_1
    assert m == ArmModel()


def test_from_yaml_plain_mapping_and_bad_files(tmp_path):
    plain = tmp_path / 'plain.yaml'
    plain.write_text('m1: 3.0\nI2: 0.5\n')
    m = ArmModel.from_yaml(plain)
    assert (m.m1, m.I2, m.m2) == (3.0, 0.5, 1.0)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    model:\n      m2: -1.0\n')
    with pytest.raises(ModelError, match='model parameter m2 must be > 0; got -1.0'):
        ArmModel.from_yaml(bad)
    listing = tmp_path / 'list.yaml'
    listing.write_text('- 1\n- 2\n')
    with pytest.raises(ModelError, match='must be a YAML mapping'):
        ArmModel.from_yaml(listing)
    other = tmp_path / 'other.yaml'
    other.write_text('node:\n  ros__parameters:\n    dt: 0.001\n')
    with pytest.raises(ModelError, match='no "model" mapping'):
        ArmModel.from_yaml(other)
    with pytest.raises(FileNotFoundError):
        ArmModel.from_yaml(tmp_path / 'missing.yaml')


def test_mismatched_model_changes_the_dynamics():
    q, dq, u = np.array([0.3, -0.2]), np.array([1.0, -2.0]), np.array([1.0, 0.5])
    heavy = ArmModel(m2=1.5)
    assert np.abs(heavy.forward_dynamics(q, dq, u) - ArmModel().forward_dynamics(q, dq, u)).max() \
        > 0.1
