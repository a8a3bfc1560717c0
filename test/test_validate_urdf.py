"""``planar_arm validate --urdf FILE``: n x n gains against the conditions known for a URDF arm.

Offline, in-process, on the 3-link arm: eq. (54a) and (100b) against the certified k_g and k_c
in [lower, upper] (accepted below -upper, refused at or above -lower, not proven in between),
definiteness and symmetry for the other laws, the rest points, and --suggest.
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
def bounds():
    from planar_arm_sim.arm.urdf_model import UrdfArm
    from planar_arm_sim.controllers.conditions_n import arm_bounds
    return arm_bounds(UrdfArm(ARM3))


@pytest.fixture(scope='module')
def k_g(bounds):
    return bounds.k_g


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
    assert good['accepted'] and good['equilibria_search']['complete']
    res = validate(capsys, law, np.diag([-1.0, -1.0, 0.5]), -np.eye(3), 1)
    assert res['decided'] and 'λmax(Kp)' in res['reason']
    asym = -np.eye(3)
    asym[0, 2] = 0.3
    res = validate(capsys, law, -np.eye(3), asym, 1)
    assert 'Kv = Kv^T' in res['reason']


def test_augmented_pd_against_the_certified_k_c(capsys, bounds):
    k_c = bounds.k_c
    kp = -30 * np.eye(3)
    ok = validate(capsys, 'augmented_pd', kp, -1.01 * k_c.upper * np.eye(3), 0)
    assert ok['accepted'] and ok['decided']
    gap = validate(capsys, 'augmented_pd', kp, -0.5 * (k_c.lower + k_c.upper) * np.eye(3), 1)
    assert not gap['accepted'] and not gap['decided'] and 'not proven' in gap['reason']
    assert gap['undecided'] == ['λmax(Kv) < −k_c·λmin(Kp)/λmax(Kp)']
    no = validate(capsys, 'augmented_pd', kp, -0.99 * k_c.lower * np.eye(3), 1)
    assert no['decided'] and '100b' in no['reason']
    # A condition that certainly fails is a decided refusal.
    res = validate(capsys, 'augmented_pd', np.eye(3), -5 * np.eye(3), 1)
    assert res['decided'] and '100a' in res['reason']


def test_json_fields(capsys, bounds):
    res = validate(capsys, 'pd_gravity', -np.eye(3), -np.eye(3), 0, '--velocity-bound=2')
    assert res['k_g'] == bounds.k_g.upper and res['k_g_lower'] == bounds.k_g.lower
    assert res['k_c'] == pytest.approx(2 * bounds.k_c.upper, rel=1e-12)
    assert res['k_c_lower'] == pytest.approx(2 * bounds.k_c.lower, rel=1e-12)
    assert res['velocity_bound'] == 2.0 and res['k_c_evaluations'] > 0
    assert res['k_g_gap'] <= 0.05 and res['k_g_reached']
    assert res['equilibria'][0]['is_desired'] and res['suggestion']['unchanged']
    assert 'only rest point' in res['equilibria_search']['region']


def test_a_second_rest_point_is_reported_not_proven_complete(capsys):
    res = validate(capsys, 'pd_desired_gravity', -3 * np.eye(3), -np.eye(3), 1,
                   '--qd-deg=20,-30,10')
    search = res['equilibria_search']
    assert not search['complete'] and '[-pi, pi]^3' in search['region']
    assert len(res['equilibria']) > 1 and 'besides q_d' in res['reason']
    assert res['q_desired_deg'] == [20.0, -30.0, 10.0]
    assert res['equilibria'][0]['joint_deg'] == pytest.approx([20.0, -30.0, 10.0])


@pytest.mark.parametrize('law, kp, kv', [
    ('pd_desired_gravity', -5.0 * np.eye(3), -np.eye(3)),
    ('augmented_pd', np.diag([-10.0, -20.0, -35.0]), -np.eye(3)),
    ('computed_torque', np.diag([-1.0, 1.0, -1.0]), -np.eye(3)),
])
def test_the_suggestion_passes_when_fed_back(capsys, law, kp, kv):
    res = validate(capsys, law, kp, kv, 1, '--suggest')
    s = res['suggestion']
    assert not s['unchanged']
    again = validate(capsys, law, np.array(s['kp']), np.array(s['kv']), 0)
    assert again['accepted'] and again['decided']
    code, out, err = run(['validate', '--urdf', ARM3, '--law', law, f'--kp={matrix(kp)}',
                          f'--kv={matrix(kv)}', '--suggest'], capsys)
    assert code == 1 and 'nearest accepted' in out and s['paste'] in out


def test_text_output(capsys, k_g):
    code, out, err = run(['validate', '--urdf', ARM3, '--law', 'pd_desired_gravity',
                          f'--kp={matrix(-0.5 * (k_g.lower + k_g.upper) * np.eye(3))}',
                          f'--kv={matrix(-np.eye(3))}'], capsys)
    assert code == 1, err
    assert out.startswith('REFUSED (not proven): ')
    assert '[open] eq. (54a)' in out
    assert 'k_g in [' in out and 'k_c in [' in out and 'NOT proven complete' in out


@pytest.mark.parametrize('change, message', [
    (['--kp=-1,0,0,-1'], 'kp must have exactly 9 numbers (a 3x3 matrix, row-major, for the 3 '
     'joints of planar_3link); got 4'),
    (['--qd-deg=1,2'], '--qd-deg must have exactly 3 numbers'),
    (['--velocity-bound=0'], '--velocity-bound must be a positive finite number'),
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
