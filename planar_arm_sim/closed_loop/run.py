"""One closed loop offline, from the inputs a user gives: joint coordinates, a law, gains."""

from __future__ import annotations

import numpy as np

from planar_arm_sim.arm.integrate import DEFAULT_DT, simulate
from planar_arm_sim.arm.metrics import run_metrics
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.controllers.laws import ControlLaw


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
