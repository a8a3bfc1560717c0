"""Section 8: the URDF arm path, ``planar_arm simulate --urdf`` and ``validate --urdf``.

The 6-DoF example arm (urdf/arm_6dof.urdf), each law's preset (config/urdf/arm_6dof_<law>.yaml):
the simulate command over DURATION_S of sim time at DT_S with --no-enforce (the real-time factor
is sim s per CPU s of the command: the URDF read, the loop, the metrics; the gains' check is the
validate figure), and the validate command (CPU s). Both run in this process, each through
its command module's own options and ``main``, as ``planar_arm`` runs them; CPU is this
process's (``time.process_time``), so other processes on the machine inflate it less than
the wall time. Beside them, what one step is made of: the forward dynamics an RK4 stage calls
(four a step) and the law's evaluation.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import time
from typing import Any

import numpy as np

from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.core.presets import share_dir
from planar_arm_sim.limits import DEFAULT_DT
from planar_arm_sim.tools.bench.common import best_time

ARM = 'arm_6dof'
ARM_FILE = f'{ARM}.urdf'
DURATION_S = 10.0
DT_S = DEFAULT_DT


def preset(law: str) -> str:
    """Return the arm's preset of ``law`` (config/urdf/): its gains converge at DT_S."""
    return f'{ARM}_{law}'


def law_case(law: str) -> Any:
    from planar_arm_sim.core.presets import load_urdf_case
    return load_urdf_case(preset(law))


def law_gains(law: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Return the diagonals of the preset's (Kp, Kv): the presets' gains are diagonal."""
    case = law_case(law)
    for k in (case.kp, case.kv):
        assert np.array_equal(k, np.diag(np.diag(k))), f'{preset(law)}: gains not diagonal'
    return tuple(map(float, np.diag(case.kp))), tuple(map(float, np.diag(case.kv)))


def arm_path() -> str:
    return str(share_dir() / 'urdf' / ARM_FILE)


def command_argv(command: str, law: str) -> list[str]:
    """Return the ``planar_arm`` arguments of ``command`` (simulate, validate) for ``law``."""
    argv = [command, '--preset', preset(law), '--json']
    if command == 'simulate':  # the loop: the gains' check is the validate figure
        argv += ['--duration', repr(DURATION_S), '--dt', repr(DT_S), '--no-enforce']
    return argv


def run_command(argv: list[str], fresh: bool = True) -> tuple[int, dict[str, Any], float]:
    """Run a planar_arm command in this process: (exit code, its JSON, CPU s of the call).

    ``argv[0]`` names the command; its module parses the rest with its own options and runs
    its ``main``, as ``planar_arm`` does (without the CLI's signal handlers: the bench's stay).
    """
    from planar_arm_sim.controllers.conditions_n import forget_bounds
    from planar_arm_sim.tools import simulate, validate
    if fresh:
        forget_bounds()  # each run computes its brackets, as a planar_arm process does
    command = {'simulate': simulate, 'validate': validate}[argv[0]]
    parser = argparse.ArgumentParser(prog=f'planar_arm {argv[0]}')
    command.add_arguments(parser)
    args = parser.parse_args(argv[1:])
    out = io.StringIO()
    t0 = time.process_time()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        code = command.main(args)
    cpu = time.process_time() - t0
    return code, json.loads(out.getvalue()), cpu


def _best_run(argv: list[str], repeat: int, fresh: bool = True
              ) -> tuple[int, dict[str, Any], float]:
    """Return the run of least CPU of ``repeat`` (other processes only ever add time)."""
    return min((run_command(argv, fresh) for _ in range(repeat)), key=lambda run: run[2])


def _step_parts(quick: bool) -> dict[str, Any]:
    """Return the µs of one forward dynamics of an RK4 stage and of each law's call."""
    from planar_arm_sim.arm.urdf_model import UrdfArm
    from planar_arm_sim.controllers.laws_n import ControlLawN
    number, repeat = (2000, 3) if quick else (20000, 5)
    arm = UrdfArm(arm_path())
    q, dq = np.radians(np.linspace(10.0, 60.0, arm.n)), np.linspace(0.5, -0.5, arm.n)
    u = arm.gravity(q)
    parts: dict[str, Any] = {
        'forward_dynamics_us': 1e6 * best_time(
            lambda: arm.unchecked.forward_dynamics(q, dq, u), number, repeat),
        'forward_dynamics_checked_us': 1e6 * best_time(
            lambda: arm.forward_dynamics(q, dq, u), number, repeat),
        'law_us': {}}
    for law in LAW_NAMES:
        case = law_case(law)
        ctrl = ControlLawN(law, case.kp, case.kv, case.q_desired, arm)
        parts['law_us'][law] = 1e6 * best_time(lambda: ctrl(q, dq), number, repeat)
    return parts


def bench_urdf(quick: bool) -> dict[str, Any]:
    repeat = 1 if quick else 3
    run_command(command_argv('validate', 'pd_gravity'))  # imports (Pinocchio, scipy) paid here
    case = law_case('computed_torque')  # one move for every law's preset
    out: dict[str, Any] = {'arm': ARM_FILE, 'duration_s': DURATION_S, 'dt': DT_S,
                           'q0_joint_deg': np.degrees(case.initial_positions).round(9).tolist(),
                           'qd_joint_deg': np.degrees(case.q_desired).round(9).tolist(),
                           'repeats': repeat, 'laws': {}}
    for law in LAW_NAMES:
        kp, kv = law_gains(law)
        code, sim, cpu = _best_run(command_argv('simulate', law), repeat)
        # --quick (the tests: the figures' structure) computes the brackets once for the laws
        v_code, _, v_cpu = _best_run(command_argv('validate', law), repeat, fresh=not quick)
        steps = int(round(DURATION_S / DT_S))
        out['laws'][law] = {
            'preset': preset(law), 'kp_diagonal': list(kp), 'kv_diagonal': list(kv),
            'simulate': {'exit_code': code, 'cpu_s': cpu, 'real_time_factor': DURATION_S / cpu,
                         'us_per_step': 1e6 * cpu / steps,
                         'final_error_deg': float(np.abs(sim['final_error_joint_deg']).max()),
                         'settle_time_s': sim['settle_time_s']},
            'validate': {'exit_code': v_code, 'cpu_s': v_cpu, 'accepted': v_code == 0}}
    out['step_parts'] = _step_parts(quick)
    return out
