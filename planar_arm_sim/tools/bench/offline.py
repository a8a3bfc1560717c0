"""Section 2: the offline simulation against real time, and against solve_ivp at equal accuracy.

The accuracy reference is :func:`planar_arm_sim.arm.integrate.reference_solution` (DOP853 per
held step, rtol = atol = 1e-13), the one the tests compare ``simulate`` with.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from planar_arm_sim.arm.integrate import held_rhs, reference_solution, simulate
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.limits import DEFAULT_PRESET
from planar_arm_sim.tools.bench.common import best_time, case_law

TOLERANCE_RAD = 1e-6
REFERENCE_TOL = 1e-13
# rtol = atol tried for each solve_ivp method, loosest first: the first to reach TOLERANCE_RAD
TOLERANCES = [10.0 ** -exp for exp in range(3, 13)]


def zoh_solve_ivp(model: ArmModel, law: ControlLaw, x0: np.ndarray, steps: int, dt: float,
                  method: str, tol: float) -> np.ndarray:
    """Do what a user writes instead of simulate: solve_ivp over each held step."""
    from scipy.integrate import solve_ivp
    rhs = held_rhs(model)
    xs = np.empty((steps + 1, 4))
    xs[0] = x = np.asarray(x0, dtype=float)
    for k in range(steps):
        u = law(x[:2], x[2:])
        sol = solve_ivp(rhs, (k * dt, (k + 1) * dt), x, method=method, rtol=tol, atol=tol,
                        args=(float(u[0]), float(u[1])))
        x = sol.y[:, -1]
        xs[k + 1] = x
    return xs


def continuous_rhs(model: ArmModel, law: ControlLaw):
    def rhs(_t, x):
        u1, u2 = law.evaluate(x[0], x[1], x[2], x[3])
        a, b = model.accel(x[0], x[1], x[2], x[3], u1, u2)
        return [x[2], x[3], a, b]
    return rhs


def bench_offline(quick: bool) -> dict[str, Any]:
    from scipy.integrate import solve_ivp
    from planar_arm_sim.closed_loop.run import run_case
    case, law = case_law(DEFAULT_PRESET)
    m, dt = ArmModel(), case.dt
    x0 = np.concatenate([case.q0_link, case.dq0_link])
    duration = 5.0 if quick else 20.0
    kp, kv = np.array(case.kp).reshape(2, 2), np.array(case.kv).reshape(2, 2)

    def run() -> None:  # the work of `planar_arm simulate --preset NAME`: the loop + metrics
        run_case(case.law, kp, kv, np.array(case.initial_positions),
                 np.array(case.q_desired_joint), duration, dt)
    wall = best_time(run, 1, 2 if quick else 3)
    out: dict[str, Any] = {'case': DEFAULT_PRESET, 'dt': dt, 'duration_s': duration,
                           'simulate_wall_s': wall, 'sim_s_per_wall_s': duration / wall}

    # Accuracy on the sampled loop (contract §6): every tool against one tight reference.
    horizon = 1.0 if quick else 3.0
    steps = int(round(horizon / dt))
    ref = reference_solution(m, law, x0, steps, dt, REFERENCE_TOL)
    traj = simulate(m, law, case.q0_link, case.dq0_link, horizon, dt)
    rk4_err = float(np.abs(traj.q - ref[:, :2]).max())
    rk4_wall = best_time(lambda: simulate(m, law, case.q0_link, case.dq0_link, horizon, dt),
                         1, 3)
    acc: dict[str, Any] = {'horizon_s': horizon, 'tolerance_rad': TOLERANCE_RAD,
                           'tolerances_tried': [TOLERANCES[0], TOLERANCES[-1]],
                           'reference': f'DOP853 (scipy ode) rtol = atol = {REFERENCE_TOL:g} '
                                        'per held step',
                           'simulate': {'error_rad': rk4_err, 'wall_s': rk4_wall}}
    for method in ('DOP853', 'RK45'):
        found = None
        for tol in TOLERANCES:
            t0 = time.perf_counter()
            xs = zoh_solve_ivp(m, law, x0, steps, dt, method, tol)
            t1 = time.perf_counter()
            err = float(np.abs(xs[:, :2] - ref[:, :2]).max())
            if err <= TOLERANCE_RAD:
                found = {'rtol_atol': tol, 'error_rad': err, 'wall_s': t1 - t0}
                break
        acc[f'solve_ivp_{method}'] = found
        if found:
            found['times_slower_than_simulate'] = found['wall_s'] / rk4_wall
    out['accuracy_zoh'] = acc

    # The continuous-time loop (no hold): one solve_ivp call, what a user might write first.
    # A different problem (contract §6), reported for scale: its distance from the sampled loop.
    rhs = continuous_rhs(m, law)
    t_eval = np.arange(steps + 1) * dt
    cref = solve_ivp(rhs, (0.0, horizon), x0, method='DOP853', rtol=1e-12, atol=1e-12,
                     t_eval=t_eval).y.T
    cont: dict[str, Any] = {'zoh_effect_rad': float(np.abs(cref[:, :2] - ref[:, :2]).max())}
    for method in ('DOP853', 'RK45'):
        for tol in TOLERANCES:
            t0 = time.perf_counter()
            sol = solve_ivp(rhs, (0.0, horizon), x0, method=method, rtol=tol, atol=tol,
                            t_eval=t_eval)
            t1 = time.perf_counter()
            err = float(np.abs(sol.y.T[:, :2] - cref[:, :2]).max())
            if err <= TOLERANCE_RAD:
                cont[method] = {'rtol_atol': tol, 'error_rad': err, 'wall_s': t1 - t0,
                                'rhs_evaluations': int(sol.nfev)}
                break
    out['continuous_solve_ivp'] = cont
    return out
