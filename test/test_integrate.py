"""RK4 with the command held over each step (contract §6) against scipy's DOP853 doing the same."""

import math
import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.arm import integrate
from planar_arm_sim.arm.integrate import reference_solution, rk4_step, simulate, SimulationError
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.core.presets import load_case

DT = 1e-3
DURATION = 20.0
PLANT = ArmModel()
held_rhs = integrate.held_rhs(PLANT)  # eq. (1) under a held command, for solve_ivp


def case_law(name, model=PLANT):
    c = load_case(name)
    return c, ControlLaw(c.law, c.kp, c.kv, c.q_desired_link, model)


@pytest.fixture(scope='module', params=['fig4', 'fig2'])
def runs(request):
    c, law = case_law(request.param)
    x0 = np.concatenate([c.q0_link, c.dq0_link])
    t0 = time.perf_counter()
    traj = simulate(PLANT, law, c.q0_link, c.dq0_link, DURATION, DT)
    t1 = time.perf_counter()
    ref = reference_solution(PLANT, law, x0, len(traj.t) - 1, DT)  # DOP853, same hold
    t2 = time.perf_counter()
    print(f'\n{request.param}: RK4 {t1 - t0:.2f} s, DOP853 reference {t2 - t1:.2f} s '
          f'for {DURATION:g} s at dt = {DT:g} s')
    return request.param, law, traj, ref


def test_rk4_matches_dop853_with_the_same_hold(runs):
    name, _, traj, ref = runs
    assert traj.t[-1] == pytest.approx(DURATION, abs=1e-12)
    assert len(traj.t) == int(round(DURATION / DT)) + 1
    dq_err = np.abs(traj.q - ref[:, :2]).max()
    dw_err = np.abs(traj.dq - ref[:, 2:]).max()
    print(f"{name}: max |dq| = {dq_err:.3g} rad, max |dq'| = {dw_err:.3g} rad/s")
    assert dq_err <= 1e-6
    assert dw_err <= 1e-4
    # The run went somewhere: from q0 = 0 to q_d, so the comparison is not trivial.
    assert np.abs(traj.q[-1] - [math.pi / 2, -math.pi / 4]).max() < 1e-3


def test_reference_agrees_with_solve_ivp(runs):
    """The reference stepper itself, against scipy's Python DOP853 on the first 300 steps."""
    _, law, traj, ref = runs
    x = ref[0].copy()
    for k in range(300):
        u = law(x[:2], x[2:])
        sol = solve_ivp(held_rhs, (k * DT, (k + 1) * DT), x, method='DOP853', rtol=1e-13,
                        atol=1e-13, args=(float(u[0]), float(u[1])))
        x = sol.y[:, -1]
        assert np.abs(x - ref[k + 1]).max() < 1e-11


def test_the_hold_is_what_is_compared(runs):
    """Check that a continuous-time loop differs from the sampled one by far more than 1e-6.

    So the 1e-6 rad agreement above is only possible because both sides hold the command
    (contract §6).
    """
    name, law, traj, _ = runs

    def continuous(_t, x):
        u = law(x[:2], x[2:])
        return held_rhs(_t, x, float(u[0]), float(u[1]))

    n = 2000  # the first 2 s hold the transients
    sol = solve_ivp(continuous, (0.0, n * DT), traj.q[0].tolist() + traj.dq[0].tolist(),
                    method='DOP853', rtol=1e-11, atol=1e-11, t_eval=traj.t[:n + 1])
    gap = np.abs(sol.y[:2].T - traj.q[:n + 1]).max()
    print(f'{name}: continuous-time vs zero-order hold, max |dq| = {gap:.3g} rad over 2 s')
    assert gap > 1e-5


def test_trajectory_samples_are_the_sampled_loop():
    c, law = case_law('fig6')
    traj = simulate(PLANT, law, c.q0_link, c.dq0_link, 0.05, DT)
    for k in range(len(traj.t) - 1):
        np.testing.assert_array_equal(traj.u[k], law(traj.q[k], traj.dq[k]))
        nxt = rk4_step(PLANT, (*traj.q[k], *traj.dq[k]), *traj.u[k], DT)
        np.testing.assert_array_equal(np.concatenate([traj.q[k + 1], traj.dq[k + 1]]), nxt)
    np.testing.assert_array_equal(traj.u[-1], law(traj.q[-1], traj.dq[-1]))
    np.testing.assert_allclose(np.diff(traj.t), DT, rtol=1e-9)


def test_rk4_is_fourth_order():
    """Global error of RK4 with a constant U over 1 s shrinks 16-fold per halving of dt.

    A swing near the hanging pose: smooth enough that dt = 20 ms .. 2.5 ms is in the asymptotic
    range (a violent, chaotic swing is not, and shows no clean order).
    """
    x0 = (-1.2, -1.9, 0.0, 0.0)
    u = (1.0, 0.5)
    exact = solve_ivp(held_rhs, (0.0, 1.0), x0, method='DOP853', rtol=1e-13, atol=1e-13,
                      args=u).y[:, -1]
    errors = []
    for n in (50, 100, 200, 400):
        x = x0
        for _ in range(n):
            x = rk4_step(PLANT, x, *u, 1.0 / n)
        errors.append(np.abs(np.array(x) - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    print(f'\nRK4 errors {np.array(errors)}, observed orders {orders}')
    assert errors[-1] < 1e-7
    assert np.all((orders > 3.8) & (orders < 4.2))


def test_rk4_holds_rest_exactly_at_equilibrium():
    q_d = (math.pi / 2, -math.pi / 4)
    u = PLANT.holding_torque(np.array(q_d))
    x = (*q_d, 0.0, 0.0)
    for _ in range(100):
        x = rk4_step(PLANT, x, u[0], u[1], DT)
    assert np.abs(np.array(x) - (*q_d, 0.0, 0.0)).max() < 1e-13


def test_non_finite_command_stops_with_a_clear_error():
    calls = []

    def law(q, dq):
        calls.append(1)
        return np.array([0.0, math.nan]) if len(calls) > 3 else np.zeros(2)

    with pytest.raises(SimulationError) as err:
        simulate(PLANT, law, np.zeros(2), np.zeros(2), 1.0, DT)
    msg = str(err.value)
    assert 'non-finite command' in msg and 'nan' in msg
    assert 't = 0.003 s (step 3)' in msg


def test_diverging_state_stops_with_a_clear_error():
    # Positive feedback of 1e6 N m/rad: the state explodes within a few steps.
    def law(q, dq):
        return 1e6 * q + 1e6 * dq

    with pytest.raises(SimulationError) as err:
        simulate(PLANT, law, np.array([0.1, 0.0]), np.zeros(2), 5.0, DT)
    msg = str(err.value)
    assert 'stopped being finite' in msg
    assert 'last finite state' in msg and 'after t = ' in msg


@pytest.mark.parametrize('q0, dq0', [([math.nan, 0.0], [0.0, 0.0]),
                                     ([0.0, 0.0], [math.inf, 0.0])])
def test_non_finite_initial_state(q0, dq0):
    with pytest.raises(SimulationError, match='initial state is not finite'):
        simulate(PLANT, lambda q, dq: np.zeros(2), np.array(q0), np.array(dq0), 1.0, DT)


@pytest.mark.parametrize('dt', [0.0, -1e-3, math.nan, math.inf])
def test_bad_dt(dt):
    with pytest.raises(SimulationError, match='dt must be a positive finite number'):
        simulate(PLANT, lambda q, dq: np.zeros(2), np.zeros(2), np.zeros(2), 1.0, dt)


@pytest.mark.parametrize('duration', [-1.0, math.nan, math.inf])
def test_bad_duration(duration):
    with pytest.raises(SimulationError, match='duration must be a finite number >= 0'):
        simulate(PLANT, lambda q, dq: np.zeros(2), np.zeros(2), np.zeros(2), duration, DT)
