"""One closed loop offline, from the inputs a user gives: joint coordinates, a law, gains.

``run_case`` runs the paper's arm; ``run_urdf_case`` an arm of n joints (a URDF arm).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planar_arm_sim.arm.integrate import DEFAULT_DT, simulate
from planar_arm_sim.arm.metrics import frame_metrics, run_metrics
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.controllers.laws_n import ControlLawN


def run_case(law: str, kp: np.ndarray, kv: np.ndarray, q0_joint: np.ndarray,
             qd_joint: np.ndarray, duration: float, dt: float = DEFAULT_DT,
             plant: ArmModel | None = None, controller_model: ArmModel | None = None,
             dq0_joint: np.ndarray | None = None):
    """Run the closed loop from joint-coordinate inputs (rad); return (trajectory, metrics)."""
    plant = plant or ArmModel()
    q_d = joint_to_link(qd_joint)
    ctrl = ControlLaw(law, kp, kv, q_d, controller_model or plant)
    dq0 = joint_to_link(dq0_joint if dq0_joint is not None else np.zeros(2))
    traj = simulate(plant, ctrl, joint_to_link(q0_joint), dq0, duration, dt)
    return traj, run_metrics(traj.t, traj.q, traj.dq, traj.u, q_d)


def run_urdf_case(law: str, kp: np.ndarray, kv: np.ndarray, q0: np.ndarray, q_d: np.ndarray,
                  duration: float, dt: float, arm: Any, dq0: np.ndarray | None = None,
                  effort_limit: np.ndarray | None = None):
    """Run the closed loop of an n-joint arm (its own coordinates, rad); (trajectory, metrics).

    The controller's model is the plant (``arm``): no mismatch. The plant applies U clipped to
    ``effort_limit`` (N m per joint; default the URDF's, ``effort_saturation``), as the plant
    node does; the trajectory's ``u`` is what was applied. ``dq0``: the initial rates (default
    zero), in the arm's coordinates.
    """
    ctrl = ControlLawN(law, kp, kv, q_d, arm)
    limit = arm.effort_saturation() if effort_limit is None else np.asarray(effort_limit,
                                                                            dtype=float)

    def applied(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return np.clip(ctrl(q, dq), -limit, limit)

    rates = np.zeros(arm.n) if dq0 is None else np.asarray(dq0, dtype=float)
    traj = simulate(arm, applied, np.asarray(q0, dtype=float), rates, duration, dt)
    return traj, joint_metrics(traj.t, traj.q, traj.dq, traj.u, ctrl.q_desired)


def joint_metrics(t: np.ndarray, q: np.ndarray, dq: np.ndarray, u: np.ndarray,
                  q_d: np.ndarray) -> dict[str, Any]:
    """Return the metrics of ``run_metrics`` for n joints, in the arm's joint angles (deg)."""
    return frame_metrics(t, q, dq, u, q_d, 'joint')
