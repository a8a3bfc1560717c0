"""The runs of ``planar_arm reproduce``: each paper case, sampled and continuous.

* **sampled**: this project's loop, RK4 with the command held over each step (zero-order hold),
  the same loop ``planar_arm simulate`` and the ROS nodes run (contract §6);
* **continuous**: the law evaluated inside the ODE (scipy ``solve_ivp``, DOP853, rtol = atol =
  1e-10), the loop the paper simulated. Their difference is the hold's effect.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from planar_arm_sim.arm.integrate import simulate, SimulationError, Trajectory
from planar_arm_sim.arm.metrics import run_metrics, settle_time
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.paper import CASES, DURATION, PaperCase
from planar_arm_sim.core.presets import Case, load_case
from planar_arm_sim.controllers.conditions import validate, ValidationResult
from planar_arm_sim.controllers.laws import ControlLaw

ODE_METHOD = 'DOP853'
ODE_TOL = 1e-10
# What the continuous results can be trusted to, absolute (in N m and deg at 20 s):
# runs on two machines differed by up to 8e-10 (fig2's u2 at 20 s), since the adaptive step
# follows the rounding of each CPU's math kernels; tenfold that, rounded up.
REFERENCE_ACCURACY = 1e-8
# The continuous reference is read on a grid no coarser than this (peaks, settle times).
REFERENCE_GRID = 1e-3
SETTLE_BANDS_DEG = (2.0, 1.0, 0.5, 0.1)


@dataclass
class CaseRun:
    case: Case
    paper: PaperCase
    validation: ValidationResult
    sampled: Trajectory
    continuous: Trajectory
    sampled_metrics: dict[str, Any]
    continuous_metrics: dict[str, Any]
    hold_effect: dict[str, float]
    settle_by_band: dict[str, dict[str, float | None]]
    continuous_nfev: int


def gains(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """Return the case's Kp, Kv as 2x2 matrices."""
    return np.array(case.kp).reshape(2, 2), np.array(case.kv).reshape(2, 2)


def continuous_run(plant: ArmModel, law: ControlLaw, q0: np.ndarray, dq0: np.ndarray,
                   duration: float, t_eval: np.ndarray) -> tuple[Trajectory, Any]:
    """Run the law inside the ODE (no hold): DOP853, rtol = atol = 1e-10, read at ``t_eval``."""
    def rhs(_t: float, x: np.ndarray) -> tuple[float, float, float, float]:
        u = law(x[:2], x[2:])
        a1, a2 = plant.accel(x[0], x[1], x[2], x[3], float(u[0]), float(u[1]))
        return x[2], x[3], a1, a2

    x0 = np.concatenate([q0, dq0]).astype(float)
    sol = solve_ivp(rhs, (0.0, duration), x0, method=ODE_METHOD, rtol=ODE_TOL, atol=ODE_TOL,
                    t_eval=t_eval, dense_output=True)
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        raise SimulationError(f'the continuous-time reference failed: {sol.message}')
    q, dq = sol.y[:2].T.copy(), sol.y[2:].T.copy()
    u = np.array([law(a, b) for a, b in zip(q, dq)])
    return Trajectory(t=sol.t.copy(), q=q, dq=dq, u=u), sol


def hold_effect(sampled: Trajectory, continuous: Trajectory, grid: np.ndarray, sol: Any,
                law: ControlLaw) -> dict[str, float]:
    """Return max |sampled - continuous| of q, q' (deg, deg/s) and u at the sampled instants.

    ``continuous`` was read at ``grid``; where that is not the sampled loop's grid, the dense
    output ``sol`` is.
    """
    if len(grid) == len(sampled.t) and np.allclose(grid, sampled.t, rtol=0, atol=1e-12):
        x_ref, u_ref = np.hstack([continuous.q, continuous.dq]), continuous.u
    else:
        x_ref = sol.sol(sampled.t).T
        u_ref = np.array([law(x[:2], x[2:]) for x in x_ref])
    return {
        'q_deg': float(np.degrees(np.abs(sampled.q - x_ref[:, :2])).max()),
        'dq_deg_s': float(np.degrees(np.abs(sampled.dq - x_ref[:, 2:])).max()),
        'u_Nm': float(np.abs(sampled.u - u_ref).max()),
    }


def run_one(name: str, dt: float, duration: float = DURATION,
            plant: ArmModel | None = None) -> CaseRun:
    """Validate case ``name`` and run it both ways (the refused fig5 included)."""
    plant = plant or ArmModel()
    case = load_case(name)
    kp, kv = gains(case)
    q_d = case.q_desired_link
    validation = validate(case.law, kp, kv, plant, q_desired=q_d, equilibria=(name == 'fig5'))
    law = ControlLaw(case.law, kp, kv, q_d, plant)
    # Every case runs, the refused fig5 included (its preset turns enforcement off on purpose).
    sampled = simulate(plant, law, case.q0_link, case.dq0_link, duration, dt)
    # Same span as the sampled run (its last instant is round(duration / dt) * dt).
    t_end = float(sampled.t[-1])
    step = min(dt, REFERENCE_GRID)
    grid = np.minimum(np.arange(int(round(t_end / step)) + 1) * step, t_end)
    continuous, sol = continuous_run(plant, law, case.q0_link, case.dq0_link, t_end, grid)
    bands = {label: {f'{b:g}': settle_time(traj.t, traj.q, q_d, b) for b in SETTLE_BANDS_DEG}
             for label, traj in (('sampled', sampled), ('continuous', continuous))}
    return CaseRun(
        case=case, paper=CASES[name], validation=validation, sampled=sampled,
        continuous=continuous,
        sampled_metrics=run_metrics(sampled.t, sampled.q, sampled.dq, sampled.u, q_d),
        continuous_metrics=run_metrics(continuous.t, continuous.q, continuous.dq,
                                       continuous.u, q_d),
        hold_effect=hold_effect(sampled, continuous, grid, sol, law), settle_by_band=bands,
        continuous_nfev=int(sol.nfev))
