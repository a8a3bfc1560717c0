"""``planar_arm validate --urdf FILE``: n x n gains against the conditions known for a URDF arm.

Offline, in-process, on the 3-link arm: eq. (54a) against the certified k_g in [lower, upper]
(accepted below -upper, refused at or above -lower, not proven in between), definiteness and
symmetry for the other laws, and eq. (100b) reported as not supported, never decided.
"""

import json

import numpy as np
import pytest

from planar_arm_sim.core.presets import share_dir
from test.in_process import run_cli as run

ARM3 = str(share_dir() / 'urdf' / 'planar_3link.urdf')
pytestmark = pytest.mark.filterwarnings('error')


def matrix(m) -> str:
    return ','.join(repr(float(x)) for x in np.asarray(m).ravel())


def validate(capsys, law, kp, kv, expect, *extra):
    code, out, err = run(['validate', '--urdf', ARM3, '--law', law, f'--kp={matrix(kp)}',
                          f'--kv={matrix(kv)}', '--json', *extra], capsys)
    assert code == expect, (out, err)
    return json.loads(out)


@pytest.fixture(scope='module')
def k_g():
    from planar_arm_sim.arm.urdf_model import UrdfArm
    from planar_arm_sim.tools.validate import urdf_gravity_bound
    return urdf_gravity_bound(ARM3, UrdfArm(ARM3))


def test_eq54a_against_the_certified_bound(capsys, k_g):
    kv = -5.0 * np.eye(3)
    assert 0 < k_g.lower < k_g.upper
    above = validate(capsys, 'pd_desired_gravity', -1.01 * k_g.upper * np.eye(3), kv, 0)
    assert above['accepted'] and above['decided']
    assert above['k_g'] == k_g.upper and above['k_g_lower'] == k_g.lower
    assert above['joint_names'] == ['joint1', 'joint2', 'joint3']
    gap = validate(capsys, 'pd_desired_gravity', -0.5 * (k_g.lower + k_g.upper) * np.eye(3),
                   kv, 1)
    assert not gap['accepted'] and not gap['decided']
    assert 'not proven' in gap['reason'] and 'gap' in gap['reason']
    below = validate(capsys, 'pd_desired_gravity', -0.99 * k_g.lower * np.eye(3), kv, 1)
    assert not below['accepted'] and below['decided']
    assert 'not proven' not in below['reason'] and '54a' in below['reason']


def test_eq54a_reads_the_largest_eigenvalue(capsys, k_g):
    # One weak joint is enough to refuse: λmax, not the mean.
    kp = np.diag([-3.0 * k_g.upper, -3.0 * k_g.upper, -0.5 * k_g.lower])
    res = validate(capsys, 'pd_desired_gravity', kp, -np.eye(3), 1)
    assert res['decided'] and not res['accepted']


@pytest.mark.parametrize('law', ['pd_gravity', 'computed_torque'])
def test_definiteness_and_symmetry(capsys, law):
    good = validate(capsys, law, -np.eye(3), -2 * np.eye(3), 0)
    assert good['accepted'] and good['k_g'] is None
    res = validate(capsys, law, np.diag([-1.0, -1.0, 0.5]), -np.eye(3), 1)
    assert res['decided'] and 'λmax(Kp)' in res['reason']
    asym = -np.eye(3)
    asym[0, 2] = 0.3
    res = validate(capsys, law, -np.eye(3), asym, 1)
    assert 'Kv = Kv^T' in res['reason']


def test_augmented_pd_is_not_decided(capsys):
    res = validate(capsys, 'augmented_pd', -30 * np.eye(3), -5 * np.eye(3), 1)
    assert not res['accepted'] and not res['decided']
    assert 'not yet supported for URDF arms' in res['reason']
    assert res['not_checked'] and res['undecided']
    # A condition that certainly fails is a decided refusal.
    res = validate(capsys, 'augmented_pd', np.eye(3), -5 * np.eye(3), 1)
    assert res['decided'] and '100a' in res['reason']


def test_text_output(capsys, k_g):
    code, out, err = run(['validate', '--urdf', ARM3, '--law', 'pd_desired_gravity',
                          f'--kp={matrix(-0.5 * (k_g.lower + k_g.upper) * np.eye(3))}',
                          f'--kv={matrix(-np.eye(3))}'], capsys)
    assert code == 1, err
    assert out.startswith('REFUSED (not proven): ')
    assert '[open] eq. (54a)' in out


@pytest.mark.parametrize('change, message', [
    (['--kp=-1,0,0,-1'], 'kp must have exactly 9 numbers (a 3x3 matrix, row-major, for the 3 '
     'joints of planar_3link); got 4'),
    (['--qd-deg=1,2'], '--qd-deg must have exactly 3 numbers'),
    (['--suggest'], '--suggest does not apply with --urdf'),
    (['--model-range', 'm2=1:2'], '--model-range does not apply with --urdf'),
    (['--urdf', '/nonexistent.urdf'], '--urdf /nonexistent.urdf: cannot read'),
])
def test_bad_input_is_one_line_exit_2(capsys, change, message):
    argv = ['validate', '--urdf', ARM3, '--law', 'pd_gravity', f'--kp={matrix(-np.eye(3))}',
            f'--kv={matrix(-np.eye(3))}', *change]
    code, out, err = run(argv, capsys)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert 'Traceback' not in err and len(lines) == 1, err
    assert lines[0].startswith('planar_arm validate: error: ') and message in lines[0]
