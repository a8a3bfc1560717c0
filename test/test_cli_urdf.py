"""``planar_arm simulate --urdf FILE``: the closed loop of an n-joint arm from its URDF.

Offline, in-process. The 3-link arm under computed torque with Kp = -25 I, Kv = -10 I: with the
controller's model equal to the plant the error obeys phi'' = Kp phi + Kv phi' exactly,
s^2 + 10 s + 25 = (s + 5)^2, critically damped with time constant 0.2 s: after 5 s the error is
below (1 + 25) e^-25 of the initial one, far inside the tolerance below.
"""

import json
import math

import numpy as np
import pytest

from planar_arm_sim.core.presets import share_dir
from test.in_process import run_cli as run

ARM3 = str(share_dir() / 'urdf' / 'planar_3link.urdf')
KP3 = '--kp=' + ','.join(str(x) for x in (-25.0 * np.eye(3)).ravel())
KV3 = '--kv=' + ','.join(str(x) for x in (-10.0 * np.eye(3)).ravel())
QD3 = [30.0, -45.0, 60.0]
GOOD = ['simulate', '--urdf', ARM3, '--law', 'computed_torque', KP3, KV3,
        '--qd-deg=' + ','.join(map(str, QD3))]
pytestmark = pytest.mark.filterwarnings('error')


def test_three_link_computed_torque_reaches_q_d(capsys):
    code, out, err = run(GOOD + ['--q0-deg=0,0,0', '--duration=5', '--json'], capsys)
    assert code == 0, err
    res = json.loads(out)
    assert res['law'] == 'computed_torque' and res['arm'] == 'planar_3link'
    assert len(res['joint_names']) == 3 and res['accepted'] is True
    assert res['samples'] == 5001 and res['t_final'] == pytest.approx(5.0)
    assert res['q_desired_joint_deg'] == pytest.approx(QD3)
    assert np.abs(res['final_error_joint_deg']).max() < 1e-4
    assert np.abs(res['dq_final_joint_deg_s']).max() < 1e-3
    assert res['settle_time_s'] is not None and 0 < res['settle_time_s'] < 5.0
    assert res['kp'] == pytest.approx((-25.0 * np.eye(3)).ravel().tolist())


def test_three_link_zero_gains_do_not_reach_q_d(capsys):
    # The same run with Kp = 0 holds the start: the convergence above is the gains' doing.
    code, out, err = run(GOOD + ['--kp=' + ','.join(['0'] * 9), '--duration=1', '--json',
                                 '--no-enforce'], capsys)
    assert code == 0, err
    assert err.strip() == 'note: the gains are not checked (--no-enforce)'
    res = json.loads(out)
    assert np.abs(np.array(res['final_error_joint_deg']) + QD3).max() < 1e-6
    assert res['settle_time_s'] is None


def test_text_summary(capsys):
    code, out, err = run(GOOD + ['--duration=0.5'], capsys)
    assert code == 0, err
    assert out.startswith('computed_torque on planar_3link (3 joints): accepted - '
                          'computed_torque: the gains meet every condition')
    assert 'settle time' in out
    assert err == ''


def test_gains_the_validator_refuses_are_not_run_unless_told(capsys):
    # pd_desired_gravity with Kp weaker than the certified k_g: refused (exit 1), the reason
    # naming eq. (54a); --no-enforce runs it with a warning
    weak = [('pd_desired_gravity' if a == 'computed_torque' else a) for a in GOOD]
    code, out, err = run(weak + ['--duration=0.2'], capsys)
    assert code == 1 and out == ''
    assert err.startswith('refused: pd_desired_gravity needs λmax(Kp) < −k_g (eq. 54a)'), err
    assert err.rstrip().endswith('(pass --no-enforce to run it anyway)')
    code, out, err = run(weak + ['--duration=0.2', '--no-enforce', '--json'], capsys)
    assert code == 0 and json.loads(out)['accepted'] is None
    assert 'not checked (--no-enforce)' in err


def one_line_error(err):
    assert 'Traceback' not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith('planar_arm simulate: error: ')
    return lines[0]


@pytest.mark.parametrize('change, message', [
    (['--kp=-25,0,0,-25'], 'kp must have exactly 9 numbers (a 3x3 matrix, row-major, for the 3 '
     'joints of planar_3link); got 4'),
    (['--kv=-1,0,0,0,-1,0,0,0,-1,0'], 'kv must have exactly 9 numbers'),
    (['--qd-deg=10,20'], '--qd-deg must have exactly 3 numbers (one angle per joint of '
     'planar_3link'),
    (['--q0-deg=1,2,3,4'], '--q0-deg must have exactly 3 numbers'),
    (['--qd-deg=10,nan,0'], '--qd-deg[1] must be finite'),
    (['--qd-deg=10,9000,0'], '--qd-deg entries must lie within'),
    (['--kp=' + ','.join(['-2e6'] * 9)], 'kp entries must lie within'),
    (['--law', 'pid'], "unknown law 'pid'"),
    (['--preset', 'fig4'], '--preset does not apply with --urdf'),
    (['--model', 'x.yaml'], '--model does not apply with --urdf'),
    (['--urdf', '/nonexistent/arm.urdf'], '--urdf /nonexistent/arm.urdf: cannot read'),
    (['--kv=' + ','.join(['-1', '0', '0', '0', '-1', '0', '0', '0', '0']), '--law',
      'augmented_pd', '--no-enforce'], 'augmented_pd needs an invertible Kv'),
    (['--dt=0'], '--dt must lie in'),
])
def test_bad_input_is_one_line_exit_2(capsys, change, message):
    code, out, err = run(GOOD + change + ['--duration=0.01'], capsys)
    assert code == 2, (out, err)
    assert message in one_line_error(err)


def test_required_gains(capsys):
    argv = ['simulate', '--urdf', ARM3, '--law', 'pd_gravity', KP3, '--qd-deg=0,0,0']
    code, _, err = run(argv, capsys)
    assert code == 2 and '--kv is required with --urdf' in one_line_error(err)


def test_the_paper_urdf_matches_the_paper_arm_at_rest(capsys):
    # pd_desired_gravity at q0 = q_d holds still on the paper's URDF: U = G(q_d), joint angles.
    urdf = str(share_dir() / 'urdf' / 'planar_arm.urdf')
    code, out, err = run(['simulate', '--urdf', urdf, '--law', 'pd_desired_gravity',
                          '--kp=-100,0,0,-100', '--kv=-20,0,0,-20', '--qd-deg=90,-135',
                          '--q0-deg=90,-135', '--duration=0.1', '--json'], capsys)
    assert code == 0, err
    res = json.loads(out)
    hold = 9.81 * 0.25 * math.cos(math.pi / 4)  # D^-1 G(q_d) of the paper's arm, both entries
    assert res['u_final'] == pytest.approx([hold, hold], rel=1e-6)
    assert np.abs(res['final_error_joint_deg']).max() < 1e-6
