"""The zero-order-hold check (beyond the paper).

Gains the conditions accept can still make the sampled loop diverge; the validator reports it
(never refuses on it) and the CLI warns.
"""

import numpy as np
import pytest

from planar_arm_sim.closed_loop.run import run_case
from planar_arm_sim.tools.cli import main
from planar_arm_sim.controllers.conditions import validate
from planar_arm_sim.arm.integrate import SimulationError

KP = [-20.0, 0.0, 0.0, -20.0]
Q0, QD = np.zeros(2), np.radians([90.0, -135.0])


def stays_bounded(kv: float, dt: float) -> bool:
    """Heavily damped (slow) but well behaved: speeds stay physical and keep falling."""
    try:
        traj, _ = run_case('pd_gravity', np.reshape(KP, (2, 2)), kv * np.eye(2), Q0, QD, 5.0, dt)
    except SimulationError:
        return False
    speed = np.abs(traj.dq).max(axis=1)
    return speed.max() < 20.0 and speed[-1] < speed[len(speed) // 2]


@pytest.mark.parametrize('kv', [-80.0, -100.0])
def test_the_check_predicts_what_the_sampled_loop_does(kv):
    result = validate('pd_gravity', KP, [kv, 0.0, 0.0, kv], dt=1e-3)
    assert result.accepted  # the paper's (21) holds either way
    assert result.sampling.holds == stays_bounded(kv, 1e-3)
    # a shorter step makes the same gains work, and the check agrees
    assert validate('pd_gravity', KP, [kv, 0.0, 0.0, kv], dt=2.5e-4).sampling.holds
    assert stays_bounded(kv, 2.5e-4)


def test_computed_torque_cancels_the_inertia():
    # v = Kv q' is applied through M(q): the velocity loop is I + dt Kv whatever the arm.
    s = validate('computed_torque', KP, [-100.0, 0.0, 0.0, -100.0], dt=1e-3).sampling
    assert s.rho == pytest.approx(0.9, abs=1e-6)


def test_paper_cases_pass_the_check_at_1_ms():
    from planar_arm_sim.core.presets import load_case, PRESETS
    for name in PRESETS:
        case = load_case(name)
        s = validate(case.law, case.kp, case.kv, q_desired=case.q_desired_link, dt=1e-3).sampling
        assert s.holds, (name, s.reason)


def test_cli_warns_but_does_not_refuse(capsys):
    code = main(['simulate', '--law', 'pd_gravity', '--kp=-20,0,0,-20', '--kv=-100,0,0,-100',
                 '--duration', '0.5', '--json'])
    err = capsys.readouterr().err
    assert 'velocity loop is unstable' in err
    assert code in (0, 3)  # it runs; it may then stop on a non-finite state
    code = main(['validate', '--law', 'pd_gravity', '--kp=-20,0,0,-20', '--kv=-100,0,0,-100'])
    out = capsys.readouterr().out
    assert code == 0 and 'WARNING: zero-order hold' in out
