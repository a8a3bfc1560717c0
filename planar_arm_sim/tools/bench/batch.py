"""Section 5: trajectory-seconds per wall-second of closed_loop.batch at N = 1, 100, 10 000."""

from __future__ import annotations

import cProfile
import pstats
from typing import Any

import numpy as np

from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.limits import DEFAULT_DT
from planar_arm_sim.tools.bench.common import best_time, case_law

BLOCK = 10000  # the largest N: where the profile is taken and a numpy pass is timed


def numpy_pass_ns(n: int = BLOCK) -> float:
    """Ns per element of one numpy pass over ``n`` floats (``c = a * b``), best of repeats.

    The unit a batch loop-step is made of: each numpy operation streams the block once.
    """
    a, b, c = np.linspace(0.5, 2.0, n), np.linspace(2.0, 0.5, n), np.empty(n)
    return 1e9 * best_time(lambda: np.multiply(a, b, out=c), 2000, 5) / n


def bench_batch(quick: bool) -> dict[str, Any]:
    from planar_arm_sim.arm.integrate import simulate
    from planar_arm_sim.closed_loop.batch import GainBatch, simulate_batch
    case, law = case_law('fig2')
    m = ArmModel()
    kp0, kv0 = np.array(case.kp).reshape(2, 2), np.array(case.kv).reshape(2, 2)
    durations = {1: 1.0, 100: 1.0, BLOCK: 0.5} if quick else {1: 2.0, 100: 2.0, BLOCK: 2.0}
    out: dict[str, Any] = {'law': case.law, 'dt': DEFAULT_DT, 'runs': {}}
    for n, duration in durations.items():
        scale = np.linspace(0.5, 2.0, n)[:, None, None]  # n gain sets around the paper's
        gains = GainBatch.build(case.law, kp0 * scale, kv0 * scale, case.q_desired_link, m)
        wall = best_time(lambda: simulate_batch(m, gains, case.q0_link, case.dq0_link, duration),
                         1, 1 if n == BLOCK else 2)
        out['runs'][str(n)] = {'duration_s': duration, 'wall_s': wall,
                               'trajectory_s_per_wall_s': n * duration / wall,
                               'ns_per_loop_step': 1e9 * wall / (n * round(duration / DEFAULT_DT))}
    duration = durations[1]
    wall = best_time(lambda: simulate(m, law, case.q0_link, case.dq0_link, duration), 1, 3)
    out['scalar_simulate_trajectory_s_per_wall_s'] = duration / wall
    out['profile_n10000'] = profile_batch(0.1 if quick else 0.3)
    out['numpy_pass_ns_per_element'] = numpy_pass_ns()
    return out


def profile_batch(duration: float) -> dict[str, float]:
    """Where a batch step's time goes at N = 10 000 (cProfile, own time per function)."""
    from planar_arm_sim.closed_loop import batch
    case = load_case('fig2')
    kp0, kv0 = np.array(case.kp).reshape(2, 2), np.array(case.kv).reshape(2, 2)
    scale = np.linspace(0.5, 2.0, BLOCK)[:, None, None]
    gains = batch.GainBatch.build(case.law, kp0 * scale, kv0 * scale, case.q_desired_link)
    prof = cProfile.Profile()
    prof.runcall(batch.simulate_batch, ArmModel(), gains, case.q0_link, case.dq0_link, duration)
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())
    share: dict[str, float] = {}
    for (_file, _line, func), v in stats.items():
        key = {'trig': 'trigonometry (half-angle tan)', 'accel': 'dynamics (accel)',
               'kernel': 'control law kernel', '_run_block': 'RK4 combination and checks'
               }.get(func)
        if key:
            share[key] = share.get(key, 0.0) + v[2] / total
    share['other'] = max(0.0, 1.0 - sum(share.values()))
    return share
