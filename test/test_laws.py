"""The four laws of contract §2: the holding torque, the formulas, the closed loops (58), (76)."""

import math
import re

import numpy as np
import pytest
from scipy import optimize
from scipy.integrate import solve_ivp

from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES, LawError
from planar_arm_sim.arm.integrate import simulate
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.core.presets import load_case

Q_D = np.array([math.pi / 2, -math.pi / 4])  # eq. (102), link angles
PLANT = ArmModel()
KP_104 = np.reshape(load_case('fig2').kp, (2, 2)).tolist()
KV_104 = np.reshape(load_case('fig2').kv, (2, 2)).tolist()
PAPER_GAINS = {  # a case of contract §4 for each law
    'pd_gravity': (KP_104, KV_104),
    'pd_desired_gravity': (np.reshape(load_case('fig4').kp, (2, 2)).tolist(),
                           np.reshape(load_case('fig4').kv, (2, 2)).tolist()),
    'computed_torque': (-4 * np.eye(2), -4 * np.eye(2)),
    'augmented_pd': (KP_104, KV_104),
}


# --- contract §1 and §2 written out again, independently of the package ------------------------

def spec_terms(p, q, dq):
    """M, H, G of contract §1 for parameters p (a dict of Table 1 names)."""
    c = p['m2'] * p['l1'] * p['a2']
    m = np.array([[p['m1'] * p['a1'] ** 2 + p['m2'] * p['l1'] ** 2 + p['I1'],
                   c * np.cos(q[0] - q[1])],
                  [c * np.cos(q[0] - q[1]), p['m2'] * p['a2'] ** 2 + p['I2']]])
    h = np.sin(q[0] - q[1]) * np.array([[0.0, c * dq[1]], [-c * dq[0], 0.0]])
    g = p['g'] * np.array([(p['m1'] * p['a1'] + p['m2'] * p['l1']) * np.cos(q[0]),
                           p['m2'] * p['a2'] * np.cos(q[1])])
    return m, h, g


def spec_law(name, p, kp, kv, q_d, q, dq):
    """U of contract §2 (paper eq. 11, 22, 55-56, 71-72)."""
    d = np.array([[1.0, -1.0], [0.0, 1.0]])
    m, h, g = spec_terms(p, q, dq)
    phi, dphi = q - q_d, dq
    if name == 'pd_gravity':
        tau = g + kp @ phi + kv @ dphi
    elif name == 'pd_desired_gravity':
        tau = spec_terms(p, q_d, dq)[2] + kp @ phi + kv @ dphi
    elif name == 'computed_torque':
        tau = m @ (kp @ phi + kv @ dphi) + h @ dphi + g
    else:
        omega = np.linalg.inv(kv) @ kp
        tau = g + kp @ phi + kv @ dphi - (m @ omega @ dphi + h @ omega @ phi)
    return np.linalg.solve(d, tau)


def random_symmetric_nd(rng, lo=-40.0, hi=-0.5):
    lam = rng.uniform(lo, hi, 2)
    th = rng.uniform(0, np.pi)
    r = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return r @ np.diag(lam) @ r.T


def random_state(rng):
    return rng.uniform(-2 * np.pi, 2 * np.pi, 2), rng.uniform(-5, 5, 2)


def accel(law, q, dq, plant=PLANT):
    return plant.forward_dynamics(q, dq, law(q, dq))


# --- holding at q_d ------------------------------------------------------------------------

def holding_closed_form(p=PLANT.to_dict(), q_d=Q_D):
    # D^-1 G(q_d) = [G1 + G2, G2] with G of eq. (101c).
    g1 = p['g'] * (p['m1'] * p['a1'] + p['m2'] * p['l1']) * math.cos(q_d[0])
    g2 = p['g'] * p['m2'] * p['a2'] * math.cos(q_d[1])
    return np.array([g1 + g2, g2])


@pytest.mark.parametrize('name', LAW_NAMES)
def test_every_law_holds_the_arm_at_q_d(name):
    law = ControlLaw(name, *PAPER_GAINS[name], Q_D, PLANT)
    u = law(Q_D, np.zeros(2))
    # Exactly the closed form, and the paper's 1.7342 N m to its 4 decimals.
    np.testing.assert_allclose(u, holding_closed_form(), rtol=0, atol=1e-14)
    np.testing.assert_allclose(u, [9.81 * 0.25 * math.cos(math.pi / 4)] * 2, atol=1e-14)
    assert [round(float(x), 4) for x in u] == [1.7342, 1.7342]
    # And it holds: no acceleration at rest at q_d.
    assert np.abs(accel(law, Q_D, np.zeros(2))).max() < 1e-13


@pytest.mark.parametrize('name', LAW_NAMES)
def test_every_law_holds_at_random_set_points_and_gains(name):
    rng = np.random.default_rng(11)
    for _ in range(20):
        q_d = rng.uniform(-np.pi, np.pi, 2)
        law = ControlLaw(name, random_symmetric_nd(rng), random_symmetric_nd(rng), q_d, PLANT)
        np.testing.assert_allclose(law(q_d, np.zeros(2)), holding_closed_form(q_d=q_d),
                                   atol=1e-12)


# --- formulas against the independent evaluation -------------------------------------------

@pytest.mark.parametrize('name', LAW_NAMES)
def test_law_formula_matches_spec(name):
    rng = np.random.default_rng(12)
    p = PLANT.to_dict()
    for _ in range(100):
        kp, kv = random_symmetric_nd(rng), random_symmetric_nd(rng)
        q_d = rng.uniform(-np.pi, np.pi, 2)
        q, dq = random_state(rng)
        u = ControlLaw(name, kp, kv, q_d, PLANT)(q, dq)
        expected = spec_law(name, p, kp, kv, q_d, q, dq)
        np.testing.assert_allclose(u, expected, rtol=1e-11, atol=1e-10)


@pytest.mark.parametrize('name', LAW_NAMES)
def test_law_uses_the_controller_model(name):
    """The controller's model is its own: the formula with its parameters, not the plant's."""
    rng = np.random.default_rng(13)
    ctrl = ArmModel(m1=2.4, a1=0.35, m2=1.3, a2=0.27, l1=0.52, I1=0.03, I2=0.015, g=9.7)
    for _ in range(30):
        kp, kv = random_symmetric_nd(rng), random_symmetric_nd(rng)
        q, dq = random_state(rng)
        mismatched = ControlLaw(name, kp, kv, Q_D, ctrl)(q, dq)
        matched = ControlLaw(name, kp, kv, Q_D, PLANT)(q, dq)
        np.testing.assert_allclose(
            mismatched, spec_law(name, ctrl.to_dict(), kp, kv, Q_D, q, dq), rtol=1e-11,
            atol=1e-10)
        assert np.abs(mismatched - matched).max() > 1e-3


@pytest.mark.parametrize('name', ['pd_gravity', 'pd_desired_gravity'])
def test_mismatched_gravity_model_moves_the_rest_point(name):
    """Check that with a wrong G in the controller, the pd laws settle off q_d.

    At the rest point of the mismatched loop (D U(q, 0) = G_plant(q), solved here
    independently).
    """
    ctrl = ArmModel(m2=1.3)
    kp, kv = PAPER_GAINS[name]
    law = ControlLaw(name, kp, kv, Q_D, ctrl)
    # At q_d the controller pushes with D^-1 G_ctrl(q_d), which the plant does not need.
    assert np.abs(accel(law, Q_D, np.zeros(2))).max() > 1.0
    d = np.array([[1.0, -1.0], [0.0, 1.0]])
    rest = optimize.fsolve(lambda q: d @ law(q, np.zeros(2)) - PLANT.gravity(q), Q_D,
                           xtol=1e-12)
    assert np.abs(d @ law(rest, np.zeros(2)) - PLANT.gravity(rest)).max() < 1e-10
    assert np.degrees(np.abs(rest - Q_D)).max() > 1.0
    # 30 s: pd_gravity's slowest mode with (104) decays at 0.48 1/s.
    traj = simulate(PLANT, law, np.zeros(2), np.zeros(2), 30.0)
    assert np.degrees(np.abs(traj.q[-1] - rest)).max() < 1e-3


# --- the closed loops the proofs rest on ---------------------------------------------------

def test_computed_torque_closed_loop_is_linear_eq_58():
    """Check phi'' = Kp phi + Kv phi' exactly when the controller's model is the plant's."""
    rng = np.random.default_rng(14)
    for _ in range(100):
        kp, kv = random_symmetric_nd(rng), random_symmetric_nd(rng)
        q_d = rng.uniform(-np.pi, np.pi, 2)
        q, dq = random_state(rng)
        law = ControlLaw('computed_torque', kp, kv, q_d, PLANT)
        np.testing.assert_allclose(accel(law, q, dq), kp @ (q - q_d) + kv @ dq,
                                   rtol=1e-10, atol=1e-9)


def test_computed_torque_with_mismatch_is_not_linear():
    law = ControlLaw('computed_torque', -4 * np.eye(2), -4 * np.eye(2), Q_D, ArmModel(m2=1.5))
    q, dq = np.array([0.2, 0.4]), np.array([1.0, -1.0])
    lin = -4 * (q - Q_D) - 4 * dq
    assert np.abs(accel(law, q, dq) - lin).max() > 0.5


def test_computed_torque_trajectory_is_the_linear_solution():
    """Check that the fig6 run (w = 2, eq. 70) follows the critically damped solution of (58).

    phi(t) = phi0 (1 + w t) e^(-w t), up to the zero-order hold, whose effect is first order
    in dt: halving dt halves the gap.
    """
    law = ControlLaw('computed_torque', -4 * np.eye(2), -4 * np.eye(2), Q_D, PLANT)
    w = 2.0
    gaps = []
    for dt in (2e-3, 1e-3):
        traj = simulate(PLANT, law, np.zeros(2), np.zeros(2), 5.0, dt)
        expected = -Q_D * ((1 + w * traj.t) * np.exp(-w * traj.t))[:, None]
        gaps.append(np.abs(traj.q - Q_D - expected).max())
    assert gaps[1] < 2e-3
    assert gaps[0] / gaps[1] == pytest.approx(2.0, rel=0.05)


def test_augmented_closed_loop_eq_76_along_a_trajectory():
    """Check M psi' + (H(q, phi') - Kv) psi = 0 with psi = phi' + Omega phi (eq. 75-76).

    At the states of the fig7 run, with psi' from the accelerations the plant produces.
    """
    kp, kv = np.array(KP_104), np.array(KV_104)
    law = ControlLaw('augmented_pd', kp, kv, Q_D, PLANT)
    omega = np.linalg.solve(kv, kp)
    traj = simulate(PLANT, law, np.zeros(2), np.zeros(2), 10.0)
    worst = 0.0
    for q, dq in zip(traj.q[::50], traj.dq[::50]):
        phi = q - Q_D
        psi = dq + omega @ phi
        psi_dot = accel(law, q, dq) + omega @ dq
        m, h, _ = spec_terms(PLANT.to_dict(), q, dq)
        residual = m @ psi_dot + (h - kv) @ psi
        worst = max(worst, np.abs(residual).max() / (1.0 + np.abs(kv @ psi).max()))
    assert worst < 1e-11


def test_augmented_lyapunov_derivative_eq_80():
    """Continuous-time: V = psi^T M psi / 2 has V' = psi^T Kv psi (eq. 80), by Property 2."""
    kp, kv = np.array([[-3.0, 1.0], [1.0, -2.0]]), np.array([[-2.0, 1.0], [1.0, -3.0]])
    law = ControlLaw('augmented_pd', kp, kv, Q_D, PLANT)
    omega = np.linalg.solve(kv, kp)

    def rhs(_t, x):
        return np.concatenate([x[2:], accel(law, x[:2], x[2:])])

    def lyapunov(x):
        psi = x[2:] + omega @ (x[:2] - Q_D)
        return 0.5 * psi @ PLANT.inertia(x[:2]) @ psi, psi @ kv @ psi

    sol = solve_ivp(rhs, (0.0, 3.0), [0.0, 0.0, 0.0, 0.0], method='DOP853', rtol=1e-11,
                    atol=1e-11, dense_output=True)
    h = 1e-5
    for t in np.linspace(0.1, 2.9, 15):
        v_dot = (lyapunov(sol.sol(t + h))[0] - lyapunov(sol.sol(t - h))[0]) / (2 * h)
        assert v_dot == pytest.approx(lyapunov(sol.sol(t))[1], rel=1e-5, abs=1e-7)
        assert v_dot < 0


def test_law_matrices_act_on_absolute_link_error():
    """Kp, Kv act on phi = q - q_d in link coordinates (contract §5), with the paper's sign."""
    law = ControlLaw('pd_desired_gravity', [[-15.0, 0.0], [0.0, -20.0]], -1e-3 * np.eye(2), Q_D,
                     PLANT)
    q = Q_D + np.array([0.1, 0.0])
    # D U = G(q_d) + Kp phi: a positive error on q1 gives a negative generalized force on q1.
    d = np.array([[1.0, -1.0], [0.0, 1.0]])
    np.testing.assert_allclose(d @ law(q, np.zeros(2)) - PLANT.gravity(Q_D), [-1.5, 0.0],
                               atol=1e-14)


# --- bad input -----------------------------------------------------------------------------

def test_unknown_law_name():
    with pytest.raises(LawError) as err:
        ControlLaw('pid', KP_104, KV_104, Q_D)
    assert str(err.value) == ("unknown control law 'pid'; allowed: pd_gravity, "
                              'pd_desired_gravity, computed_torque, augmented_pd')


@pytest.mark.parametrize('name', [None, 3, ['pd_gravity']])
def test_non_string_law_name(name):
    with pytest.raises(LawError, match='unknown control law'):
        ControlLaw(name, KP_104, KV_104, Q_D)


@pytest.mark.parametrize('kp, message', [
    ([[-1.0, 0.0], [0.0, math.nan]], 'kp[3] must be finite; got nan'),
    ([-1.0, 0.0, 0.0, math.inf], 'kp[3] must be finite; got inf'),
    ([-1.0, 0.0, 0.0], 'kp must have exactly 4 numbers (a 2x2 matrix, row-major); got 3'),
    ([-1.0, 0.0, 0.0, -1.0, 0.0], 'kp must have exactly 4 numbers'),
    ('abc', "kp must be 4 numbers (a 2x2 matrix, row-major); got 'abc'"),  # no text here
    ('-1,0,0,-1', 'kp must be 4 numbers'),
    ([['a', 'b'], ['c', 'd']], "kp[0] is not a number: 'a'"),
    (None, 'kp must be 4 numbers'),
])
def test_bad_gains(kp, message):
    with pytest.raises(LawError, match=re.escape(message)):
        ControlLaw('pd_gravity', kp, KV_104, Q_D)


@pytest.mark.parametrize('q_d, message', [
    ([math.nan, 0.0], 'q_desired[0] must be finite; got nan'),
    ([1.0, 2.0, 3.0], 'q_desired must have exactly 2 numbers (link angles, rad); got 3'),
])
def test_bad_set_point(q_d, message):
    with pytest.raises(LawError, match=re.escape(message)):
        ControlLaw('pd_gravity', KP_104, KV_104, q_d)


def test_augmented_needs_an_invertible_kv():
    with pytest.raises(LawError, match=r'invertible Kv: Omega = Kv\^-1 Kp \(eq. 72\)'):
        ControlLaw('augmented_pd', KP_104, [[-1.0, -1.0], [-1.0, -1.0]], Q_D)
    # The other laws do not invert Kv.
    ControlLaw('pd_gravity', KP_104, [[-1.0, -1.0], [-1.0, -1.0]], Q_D)
