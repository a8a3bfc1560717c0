"""`planar_arm validate` and `planar_arm simulate`: exit codes, JSON, CSV, presets, bad input."""

from contextlib import redirect_stdout
import io
import json
import math
from pathlib import Path
import shutil
import subprocess
import sys

import numpy as np
import pytest

from planar_arm_sim.tools.cli import main
from planar_arm_sim.controllers.conditions import validate
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.paper import K_C, K_G, Q_INF_FIG5, QD_LINK_DEG
from planar_arm_sim.core.presets import load_case
from test.in_process import run_cli as run

Q_D_LINK_DEG = list(QD_LINK_DEG)
U_HOLD = 9.81 * 0.25 * math.cos(math.pi / 4)  # D^-1 G(q_d), both entries
CONVERGING = ['fig2', 'fig3', 'fig4', 'fig6', 'fig7', 'fig8']


def gain_options(name):
    """Return the options that spell a paper case's law and gains: --law, --kp, --kv."""
    case = load_case(name)
    return ['--law', case.law, '--kp=' + ','.join(f'{x:g}' for x in case.kp),
            '--kv=' + ','.join(f'{x:g}' for x in case.kv)]


FIG4_GAINS, FIG5_GAINS = gain_options('fig4'), gain_options('fig5')
Q_INF_DEG = np.array(Q_INF_FIG5)  # the paper's Fig. 5 end point
# No numpy warning may reach stderr: every warning in these tests is an error.
pytestmark = pytest.mark.filterwarnings('error')


def run_json(argv, capsys, expect=0):
    code, out, err = run(argv + ['--json'], capsys)
    assert code == expect, err
    return json.loads(out), err


def one_line_error(err, command):
    """Our own errors: exactly one line on stderr, prefixed, no traceback."""
    assert 'Traceback' not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'planar_arm {command}: error: ')
    return lines[0]


def planar_arm_exe():
    exe = Path(sys.executable).parent / 'planar_arm'
    return str(exe) if exe.exists() else shutil.which('planar_arm')


# --- validate ------------------------------------------------------------------------------

def test_validate_accepts_fig4_json(capsys):
    doc, _ = run_json(['validate'] + FIG4_GAINS, capsys, expect=0)
    for key in ('accepted', 'law', 'reason', 'k_g', 'k_c', 'kp_eigenvalues', 'kv_eigenvalues',
                'kv_bound', 'checks', 'equilibria'):
        assert key in doc, key
    assert doc['accepted'] is True and doc['law'] == 'pd_desired_gravity'
    assert doc['k_g'] == pytest.approx(K_G, abs=1e-12)
    assert doc['k_c'] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(doc['kp_eigenvalues'], [-20.1926, -14.8074], atol=1e-4)
    assert doc['kv_bound'] is None  # only augmented_pd has one
    assert {c['equation'] for c in doc['checks']} == {'54a', '54b'}
    for c in doc['checks']:
        assert set(c) >= {'equation', 'holds', 'value', 'bound'}
        assert c['holds'] is True
    kp_check = [c for c in doc['checks'] if c['equation'] == '54a' and 'λmax' in c['condition']]
    assert kp_check[0]['value'] == pytest.approx(-14.8074, abs=1e-4)
    assert kp_check[0]['bound'] == pytest.approx(-K_G, abs=1e-12)
    assert len(doc['equilibria']) == 1
    assert doc['equilibria'][0]['stable'] is True
    np.testing.assert_allclose(doc['equilibria'][0]['q_link_deg'], Q_D_LINK_DEG, atol=1e-9)


def test_validate_refuses_fig5(capsys):
    doc, _ = run_json(['validate'] + FIG5_GAINS, capsys, expect=1)
    assert doc['accepted'] is False
    assert '54a' in doc['reason'] and '9.9010' in doc['reason'] and str(K_G) in doc['reason']
    failed = [c for c in doc['checks'] if not c['holds']]
    assert [c['equation'] for c in failed] == ['54a']
    # The equilibria: q_d (not stable) and the paper's q_inf (stable), among others.
    ends = [e for e in doc['equilibria']
            if np.abs(np.array(e['q_link_deg']) - Q_INF_DEG).max() < 0.01]
    assert len(ends) == 1 and ends[0]['stable'] is True
    desired = [e for e in doc['equilibria']
               if np.abs(np.array(e['q_link_deg']) - Q_D_LINK_DEG).max() < 1e-9]
    assert len(desired) == 1 and desired[0]['stable'] is False


def test_validate_augmented_json_has_the_kv_bound(capsys):
    doc, _ = run_json(['validate', '--law', 'augmented_pd', '--kp=-20,5,5,-10',
                       '--kv=-10,5,5,-20'], capsys)
    assert doc['kv_bound'] == pytest.approx(-1.3918, abs=1e-4)
    doc, _ = run_json(['validate', '--law', 'augmented_pd', '--kp=-20,5,5,-10',
                       '--kv=-10,5,5,-20', '--velocity-bound', '2'], capsys)
    assert doc['k_c'] == pytest.approx(1.0) and doc['kv_bound'] == pytest.approx(-2.7836,
                                                                                 abs=1e-4)


def test_validate_gain_syntaxes_agree(capsys):
    plain, _ = run_json(['validate', '--law', 'pd_gravity', '--kp=-20,5,5,-10',
                         '--kv=-10,5,5,-20'], capsys)
    as_json, _ = run_json(['validate', '--law', 'pd_gravity', '--kp=[-20, 5, 5, -10]',
                           '--kv=[[-10, 5], [5, -20]]'], capsys)
    spaced, _ = run_json(['validate', '--law', 'pd_gravity', '--kp', '[-20, 5, 5, -10]',
                          '--kv= -10, 5, 5, -20'], capsys)
    assert plain == as_json == spaced
    np.testing.assert_allclose(plain['kp_eigenvalues'], [-22.0711, -7.9289], atol=1e-4)


@pytest.mark.parametrize('preset, code', [('fig4', 0), ('fig5', 1), ('fig8', 0)])
def test_validate_preset_and_text_output(capsys, preset, code):
    rc, out, err = run(['validate', '--preset', preset], capsys)
    assert rc == code, err
    first = out.splitlines()[0]
    assert first.startswith('ACCEPTED: ' if code == 0 else 'REFUSED: ')
    c = load_case(preset)
    assert first[first.index(' ') + 1:] == validate(c.law, c.kp, c.kv).reason
    assert f'k_g = {K_G:.4f}' in out and f'k_c = {K_C:.4f}' in out
    assert 'equilibria of the closed loop' in out


# --- simulate ------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def converged(tmp_path_factory):
    """Run each converging preset for 30 s with the trajectory in a CSV.

    The 20 s sample is the default run's end, and the 30 s end shows u_inf (fig2/fig7 have a
    slow mode, 0.48 1/s).
    """
    return _converged(tmp_path_factory)


def _converged(tmp_path_factory) -> dict:
    out = {}
    tmp = tmp_path_factory.mktemp('runs')
    for name in CONVERGING:
        path = tmp / f'{name}.csv'
        buf = io.StringIO()  # capsys is per test; this fixture is per module
        with redirect_stdout(buf):
            code = main(['simulate', '--preset', name, '--duration', '30', '--json',
                         '--csv', str(path)])
        assert code == 0
        header = path.read_text().split('\n', 1)[0].split(',')
        columns = np.loadtxt(path, delimiter=',', skiprows=1)
        data = {key: columns[:, i] for i, key in enumerate(header)}
        data['header'] = header
        out[name] = (json.loads(buf.getvalue()), data)
    return out


@pytest.mark.parametrize('name', CONVERGING)
def test_converging_preset_ends_at_q_d(converged, name):
    doc, data = converged[name]
    assert doc['accepted'] is True
    # At the default 20 s the arm is within 0.01 deg of q_d.
    k20 = int(np.flatnonzero(np.isclose(data['t_s'], 20.0))[0])
    q20 = np.degrees([data['q1_link_rad'][k20], data['q2_link_rad'][k20]])
    assert np.abs(q20 - Q_D_LINK_DEG).max() < 0.01, q20
    # The paper's u_inf = 1.7342 (4 decimals) for both motors, and the closed form.
    assert [round(u, 4) for u in doc['u_final']] == [1.7342, 1.7342]
    np.testing.assert_allclose(doc['u_final'], [U_HOLD, U_HOLD], atol=5e-5)
    assert np.abs(np.array(doc['q_final_link_deg']) - Q_D_LINK_DEG).max() < 1e-3
    np.testing.assert_allclose(doc['q_final_joint_deg'], [90.0, -135.0], atol=1e-3)
    assert doc['settle_time_s'] is not None and 0 < doc['settle_time_s'] < 20


@pytest.mark.parametrize('name', CONVERGING)
def test_simulate_json_agrees_with_its_csv(converged, name):
    doc, data = converged[name]
    assert tuple(data['header']) == (
        't_s', 'q1_link_rad', 'q2_link_rad', 'dq1_link_rad_s', 'dq2_link_rad_s',
        'theta1_joint_rad', 'theta2_joint_rad', 'u1_Nm', 'u2_Nm')
    assert len(data['t_s']) == 30001 and doc['samples'] == 30001
    assert doc['t_final'] == pytest.approx(30.0) and data['t_s'][-1] == pytest.approx(30.0)
    q = np.column_stack([data['q1_link_rad'], data['q2_link_rad']])
    dq = np.column_stack([data['dq1_link_rad_s'], data['dq2_link_rad_s']])
    u = np.column_stack([data['u1_Nm'], data['u2_Nm']])
    np.testing.assert_allclose(data['theta1_joint_rad'], q[:, 0], atol=1e-11)
    np.testing.assert_allclose(data['theta2_joint_rad'], q[:, 1] - q[:, 0], atol=1e-11)
    np.testing.assert_allclose(doc['q_final_link_deg'], np.degrees(q[-1]), atol=1e-8)
    np.testing.assert_allclose(doc['dq_max_link_deg_s'], np.degrees(dq.max(axis=0)), rtol=1e-9)
    np.testing.assert_allclose(doc['dq_min_link_deg_s'], np.degrees(dq.min(axis=0)), rtol=1e-9)
    np.testing.assert_allclose(doc['u_max'], u.max(axis=0), rtol=1e-9)
    np.testing.assert_allclose(doc['u_min'], u.min(axis=0), rtol=1e-9)
    # settle_time_s: the last sample outside the 2 deg band.
    outside = np.flatnonzero(np.abs(np.degrees(q) - Q_D_LINK_DEG).max(axis=1) > 2.0)
    assert doc['settle_time_s'] == pytest.approx(data['t_s'][outside[-1]], abs=1e-9)


def test_simulate_default_run_fields(capsys):
    doc, _ = run_json(['simulate', '--preset', 'fig4'], capsys)
    for key in ('accepted', 't_final', 'q_final_link_deg', 'q_final_joint_deg', 'u_final',
                'dq_max_link_deg_s', 'dq_min_link_deg_s', 'u_max', 'u_min', 'settle_time_s'):
        assert key in doc, key
    assert doc['t_final'] == pytest.approx(20.0) and doc['dt'] == 0.001
    assert doc['q0_joint_deg'] == [0.0, 0.0]
    np.testing.assert_allclose(doc['qd_joint_deg'], [90.0, -135.0], atol=1e-12)
    # Same as giving the gains by hand.
    by_hand, _ = run_json(['simulate'] + FIG4_GAINS, capsys)
    assert by_hand['q_final_link_deg'] == doc['q_final_link_deg']
    assert by_hand['u_max'] == doc['u_max']


def test_simulate_positions_are_joint_coordinates(capsys):
    doc, _ = run_json(['simulate', '--preset', 'fig6', '--qd-deg=45,30', '--q0-deg=-10,20',
                       '--duration', '15'], capsys)
    np.testing.assert_allclose(doc['q_final_joint_deg'], [45.0, 30.0], atol=1e-6)
    np.testing.assert_allclose(doc['q_final_link_deg'], [45.0, 75.0], atol=1e-6)
    # Holding there: D^-1 G(q) at the link angles [45, 75] deg.
    g1, g2 = 9.81 * 1.25 * math.cos(math.radians(45)), 9.81 * 0.25 * math.cos(math.radians(75))
    np.testing.assert_allclose(doc['u_final'], [g1 + g2, g2], atol=1e-6)


def test_simulate_fig5_refused_unless_no_enforce(capsys):
    code, out, err = run(['simulate'] + FIG5_GAINS + ['--json'], capsys)
    assert code == 1 and out == ''
    assert err.startswith('refused: ') and '54a' in err and '--no-enforce' in err
    assert len(err.strip().splitlines()) == 1


def test_simulate_fig5_ends_at_the_validators_equilibrium(capsys):
    # The preset ships enforce_conditions: false, so --preset fig5 alone runs.
    doc, err = run_json(['simulate', '--preset', 'fig5'], capsys)
    assert doc['accepted'] is False and 'warning: conditions broken' in err
    forced, _ = run_json(['simulate', '--no-enforce'] + FIG5_GAINS, capsys)
    assert forced['q_final_link_deg'] == doc['q_final_link_deg']
    end = np.array(doc['q_final_link_deg'])
    val, _ = run_json(['validate', '--preset', 'fig5'], capsys, expect=1)
    listed = [e for e in val['equilibria'] if np.abs(np.array(e['q_link_deg']) - end).max()
              < 0.01]
    assert len(listed) == 1 and listed[0]['stable'] is True
    assert np.abs(end - Q_INF_DEG).max() < 0.01
    assert np.abs(end - Q_D_LINK_DEG).max() > 50
    assert doc['settle_time_s'] is None  # never inside the 2 deg band of q_d


def test_simulate_with_controller_model_mismatch(capsys, tmp_path):
    model = tmp_path / 'ctrl.yaml'
    model.write_text('model:\n  m2: 1.3\n')
    doc, _ = run_json(['simulate', '--preset', 'fig4', '--duration', '10',
                       '--controller-model', str(model)], capsys)
    # The wrong G(q_d) offsets the rest point by about a degree.
    err = np.abs(np.array(doc['q_final_link_deg']) - Q_D_LINK_DEG).max()
    assert 0.5 < err < 5


def test_simulate_diverging_run_exit_3(capsys):
    code, out, err = run(['simulate', '--law', 'pd_gravity', '--kp=1e6,0,0,1e6',
                          '--kv=1e6,0,0,1e6', '--no-enforce', '--duration', '2'], capsys)
    assert code == 3 and out == ''
    assert 'simulation stopped: ' in err and 'Traceback' not in err


def test_simulate_text_summary(capsys):
    code, out, _ = run(['simulate', '--preset', 'fig6', '--duration', '8'], capsys)
    assert code == 0
    assert out.startswith('computed_torque: accepted')
    assert 'settle time (2 deg band): ' in out


# --- bad input: exit 2, one specific line, no traceback -------------------------------------

DT_REFUSED = "--dt must lie in [1e-05, 0.1] s (the plant node's range); "
BAD_OWN = [
    (['validate', '--law', 'pd_gravity', '--kp=-20,5,5,abc', '--kv=-1,0,0,-1'],
     "kp[3] is not a number: 'abc'"),
    (['validate', '--law', 'pd_gravity', '--kp=-20,5,5', '--kv=-1,0,0,-1'],
     'kp must have exactly 4 numbers (a 2x2 matrix, row-major); got 3'),
    (['validate', '--law', 'pd_gravity', '--kp=-20,5,5,-10', '--kv=-1,0,0,nan'],
     'kv[3] must be finite; got nan'),
    (['validate', '--law', 'pd_gravity', '--kp=[-20, 5, 5', '--kv=-1,0,0,-1'],
     'kp: not a JSON list of 4 numbers'),
    (['validate', '--kp=-20,5,5,-10', '--kv=-1,0,0,-1'], '--law is required (or --preset)'),
    (['validate', '--law', 'pd_gravity'], '--kp and --kv are required (or --preset)'),
    (['validate', '--law', 'pid', '--kp=-1,0,0,-1', '--kv=-1,0,0,-1'],
     "unknown law 'pid'; allowed: pd_gravity, pd_desired_gravity, computed_torque, "
     'augmented_pd'),
    (['validate', '--preset', 'fig4', '--velocity-bound', '0'],
     '--velocity-bound must be a positive finite number of rad/s; got 0.0'),
    (['validate', '--preset', 'fig4', '--velocity-bound', 'nan'],
     '--velocity-bound must be a positive finite number of rad/s; got nan'),
    (['validate', '--preset', 'fig4', '--qd-deg=90'],
     "--qd-deg must have exactly 2 numbers; got 1: ['90']"),
    (['simulate', '--preset', 'fig4', '--dt=-0.001'], DT_REFUSED + 'got -0.001'),
    (['simulate', '--preset', 'fig4', '--dt=0'], DT_REFUSED + 'got 0.0'),
    (['simulate', '--preset', 'fig4', '--dt=inf'], DT_REFUSED + 'got inf'),
    (['simulate', '--preset', 'fig4', '--dt=1e-6'], DT_REFUSED + 'got 1e-06'),
    (['validate', '--preset', 'fig4', '--dt=0.2'], DT_REFUSED + 'got 0.2'),
    (['simulate', '--preset', 'fig4', '--duration=-1'],
     '--duration must be in [0, 3600] s; got -1.0'),
    (['simulate', '--preset', 'fig4', '--duration=nan'],
     '--duration must be in [0, 3600] s; got nan'),
    (['simulate', '--preset', 'fig4', '--q0-deg=1,2,3'],
     "--q0-deg must have exactly 2 numbers; got 3: ['1', '2', '3']"),
    (['simulate', '--preset', 'fig4', '--q0-deg=1,x'], "--q0-deg[1] is not a number: 'x'"),
    (['simulate', '--preset', 'fig4', '--qd-deg=1,inf'], '--qd-deg[1] must be finite; got inf'),
    (['simulate', '--preset', 'fig4', '--model', '/nonexistent/arm.yaml'],
     '--model: no such file: /nonexistent/arm.yaml'),
    (['simulate', '--preset', 'fig4', '--controller-model', '/nonexistent/arm.yaml'],
     '--controller-model: no such file: /nonexistent/arm.yaml'),
    # the nodes' limits: beyond them the numbers overflow
    (['validate', '--law', 'augmented_pd', '--kp=-1e200,1e199,1e199,-2e200',
      '--kv=-1e200,0,0,-1e200'],
     'kp entries must lie within +-1e+06; got [-1e+200, 1e+199, 1e+199, -2e+200]'),
    (['validate', '--law', 'pd_gravity', '--kp=-1,0,0,-1', '--kv=-1.7e308,0,0,-1.7e308'],
     'kv entries must lie within +-1e+06; got [-1.7e+308, 0.0, 0.0, -1.7e+308]'),
    (['validate', '--law', 'pd_gravity', '--kp=-1,0,0,-1000000.5', '--kv=-1,0,0,-1'],
     'kp entries must lie within +-1e+06'),
    (['simulate', '--law', 'pd_gravity', '--kp=-1,0,0,-1', '--kv=-1,0,0,-2e6'],
     'kv entries must lie within +-1e+06'),
    (['validate', '--preset', 'fig4', '--velocity-bound', '1e4'],
     "--velocity-bound must lie in [1e-06, 1000] rad/s (the controller node's range); "
     'got 10000.0'),
    (['validate', '--preset', 'fig4', '--qd-deg=1e308,1e308'],
     "--qd-deg entries must lie within +-100 rad (+-5729.58 deg, the nodes' limit); got "
     '[1e+308, 1e+308] deg'),
    (['simulate', '--preset', 'fig4', '--q0-deg=0,-1e300'],
     '--q0-deg entries must lie within +-100 rad'),
    (['simulate', '--preset', 'fig4', '--q0-deg=0,-5730'],
     '--q0-deg entries must lie within +-100 rad'),
    (['validate', '--preset', 'fig4', '--model-range', 'm2=2:1'],
     "--model-range: 'm2=2:1': LOW must be <= HIGH; got 2 > 1"),
    (['validate', '--preset', 'fig4', '--model-range', 'mass=1:2'],
     "--model-range: unknown model parameter 'mass'"),
    (['validate', '--preset', 'fig4', '--margin', '0'],
     '--margin must lie in (0, 1) (a fraction of each bound); got 0.0'),
]


@pytest.mark.parametrize('argv, message', BAD_OWN, ids=[' '.join(a[1:]) for a, _ in BAD_OWN])
def test_bad_input_exit_2(capsys, argv, message):
    code, out, err = run(argv, capsys)
    assert code == 2
    assert out == ''
    line = one_line_error(err, argv[0])
    assert message in line


@pytest.mark.parametrize('argv', [
    ['simulate', '--preset', 'fig4', '--dt=1e-5', '--duration=0.01'],
    ['simulate', '--preset', 'fig4', '--dt=0.1', '--duration=1'],
    ['simulate', '--preset', 'fig4', '--q0-deg=5729,-5729', '--duration=0.01'],
], ids=['dt low', 'dt high', 'angles'])
def test_the_nodes_limits_themselves_pass(capsys, argv):
    # The bounds are closed, as the nodes': a value at a limit is not a usage error.
    code, _, err = run(argv, capsys)
    assert code != 2, err


def test_singular_kv_for_augmented_pd_exit_2(capsys):
    # Refused by (100b); with --no-enforce the law itself cannot be built (Omega = Kv^-1 Kp).
    code, _, err = run(['simulate', '--law', 'augmented_pd', '--kp=-20,5,5,-10',
                        '--kv=-1,-1,-1,-1'], capsys)
    assert code == 1 and '100b' in err
    code, out, err = run(['simulate', '--law', 'augmented_pd', '--kp=-20,5,5,-10',
                          '--kv=-1,-1,-1,-1', '--no-enforce'], capsys)
    assert code == 2 and out == '' and 'Traceback' not in err
    warning, error = err.strip().splitlines()
    assert warning.startswith('warning: conditions broken, running anyway: ')
    assert error.startswith('planar_arm simulate: error: augmented_pd needs an invertible Kv')


@pytest.mark.parametrize('content, message', [
    ('model:\n  m1: -2.0\n', 'model parameter m1 must be > 0; got -2.0'),
    ('model:\n  m1: heavy\n', "model parameter m1 must be a number; got 'heavy'"),
    ('model:\n  m3: 1.0\n', "unknown model parameter(s) ['m3']"),
    ('model: [1\n', 'not valid YAML'),
    ('- 1\n- 2\n', 'a model file must be a YAML mapping'),
    ('node:\n  ros__parameters:\n    dt: 0.1\n', 'no "model" mapping found'),
])
def test_bad_model_file_exit_2(capsys, tmp_path, content, message):
    path = tmp_path / 'arm.yaml'
    path.write_text(content)
    code, out, err = run(['validate', '--preset', 'fig4', '--model', str(path)], capsys)
    assert code == 2 and out == ''
    line = one_line_error(err, 'validate')
    assert message in line and str(path) in line


def test_model_path_is_a_directory_exit_2(capsys, tmp_path):
    code, _, err = run(['simulate', '--preset', 'fig4', '--model', str(tmp_path)], capsys)
    assert code == 2
    assert 'cannot read it: Is a directory' in one_line_error(err, 'simulate')


def test_csv_path_unwritable_exit_2(capsys, tmp_path):
    code, _, err = run(['simulate', '--preset', 'fig4', '--duration', '0.01', '--csv',
                        str(tmp_path / 'missing' / 'x.csv')], capsys)
    assert code == 2
    assert f'--csv: {tmp_path / "missing"} does not exist (the directory of ' \
        in one_line_error(err, 'simulate')


@pytest.mark.parametrize('argv, message', [
    (['simulate', '--preset', 'fig9'], "argument --preset: invalid choice: 'fig9'"),
    (['validate', '--preset', 'fig9'], "argument --preset: invalid choice: 'fig9'"),
    (['simulate', '--preset', 'fig4', '--dt', 'fast'], 'argument --dt: invalid float value'),
    (['simulate', '--kp', '-20,5,5,-10'], 'argument --kp: expected one argument'),
    (['validate', '--preset', 'fig4', '--bogus'], 'unrecognized arguments: --bogus'),
    (['frobnicate'], "argument command: invalid choice: 'frobnicate'"),
    ([], 'the following arguments are required: command'),
])
def test_argparse_errors_exit_2(capsys, argv, message):
    """Check argparse's own errors: the usage, then one specific error line, no traceback."""
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ''
    assert 'Traceback' not in err
    errors = [line for line in err.splitlines() if ': error: ' in line]
    assert len(errors) == 1 and message in errors[0]
    assert err.startswith('usage: planar_arm')


# --- the installed console script ----------------------------------------------------------

@pytest.mark.skipif(planar_arm_exe() is None, reason='planar_arm console script not installed')
@pytest.mark.parametrize('argv, code', [
    (['validate', '--preset', 'fig4', '--json'], 0),
    (['validate', '--law', 'pd_desired_gravity', '--kp=-10,-1,-1,-20', '--kv=-2,-1,-1,-6'], 1),
    (['simulate', '--preset', 'fig4', '--dt=-1'], 2),
    (['simulate', '--preset', 'fig4', '--model', '/nonexistent.yaml'], 2),
])
@pytest.mark.process
def test_console_script_exit_codes(argv, code):
    proc = subprocess.run([planar_arm_exe()] + argv, capture_output=True, text=True, timeout=120)
    assert proc.returncode == code, proc.stderr
    assert 'Traceback' not in proc.stderr
    if code == 0:
        assert json.loads(proc.stdout)['accepted'] is True
    if code == 2:
        assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.process
def test_limits_as_a_subprocess_with_warnings_as_errors():
    """Inputs beyond the limits through a fresh interpreter with -W error: one line, exit 2."""
    for gains, code in ((['--kp=-1e200,1e199,1e199,-2e200', '--kv=-1e200,0,0,-1e200'], 2),
                        (['--kp=-1e308,1e308,1e308,-1e308', '--kv=-1,0,0,-1'], 2),
                        (['--kp=-1e6,1e6,1e6,-1e6', '--kv=-1e6,1e6,1e6,-1e6'], 1),
                        (['--kp=-1e6,0,0,-1e-300', '--kv=-1e6,0,0,-1e-300'], 1)):
        proc = subprocess.run([sys.executable, '-W', 'error', '-m', 'planar_arm_sim.tools.cli',
                               'validate', '--law', 'augmented_pd', '--suggest'] + gains,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == code, proc.stderr
        if code == 2:
            one_line_error(proc.stderr, 'validate')
        else:
            assert proc.stderr == '' and 'nearest accepted' in proc.stdout


# --- equilibria ------------------------------------------------------------------------------

def test_validate_far_reaching_equilibria_all_79(capsys):
    doc, _ = run_json(['validate', '--law', 'pd_desired_gravity', '--kp=-0.1,0,0,-20',
                       '--kv=-2,-1,-1,-6'], capsys, expect=1)
    assert len(doc['equilibria']) == 79
    assert doc['equilibria_search']['complete'] is True
    assert 'R^2' in doc['equilibria_search']['region']
    assert sum(e['stable'] for e in doc['equilibria']) == 40


def test_validate_tiny_gains_one_stable_rest_point(capsys):
    # refused: |lambda| = 1e-12 is inside the definiteness tolerance (1e-9 at this scale), an
    # arm with no stiffness; but the rest points are still reported right: q_d alone, stable
    doc, _ = run_json(['validate', '--law', 'pd_gravity', '--kp=-1e-12,0,0,-1e-12',
                       '--kv=-1,0,0,-1'], capsys, expect=1)
    assert 'definiteness tolerance' in doc['reason'] and '21a' in doc['reason']
    assert len(doc['equilibria']) == 1 and doc['equilibria'][0]['stable'] is True
    assert doc['equilibria_search']['method'] == 'theory'


def test_validate_singular_kp_is_a_continuum(capsys):
    doc, _ = run_json(['validate', '--law', 'computed_torque', '--kp=-1,1,1,-1',
                       '--kv=-2,0,0,-2'], capsys, expect=1)
    assert len(doc['equilibria']) == 1
    assert 'a line' in doc['equilibria_search']['continuum']
    code, out, _ = run(['validate', '--law', 'computed_torque', '--kp=-1,1,1,-1',
                        '--kv=-2,0,0,-2'], capsys)
    assert 'a line, not isolated points' in out


def test_validate_unbounded_search_says_so(capsys):
    code, out, _ = run(['validate', '--law', 'pd_desired_gravity', '--kp=-1,1,1,-1',
                        '--kv=-2,0,0,-2'], capsys)
    assert code == 1 and 'NOT proven complete' in out and 'Kp is singular' in out


# --- suggestions -----------------------------------------------------------------------------

REFUSED = {
    'pd_gravity': ['--kp=-20,5,5,4', '--kv=-10,5,5,-20'],
    'pd_desired_gravity': ['--kp=-10,-1,-1,-20', '--kv=-2,-1,-1,-6'],
    'computed_torque': ['--kp=-4,0,0,-4', '--kv=-4,3,3,1'],
    'augmented_pd': ['--kp=-2,1,1,-2', '--kv=-2,1,1,-2'],
}


@pytest.mark.parametrize('law', list(REFUSED))
def test_suggest_prints_gains_that_pass(capsys, law):
    code, out, err = run(['validate', '--law', law, *REFUSED[law], '--suggest'], capsys)
    assert code == 1, err
    line = [x for x in out.splitlines() if x.strip().startswith('kp=[')]
    assert len(line) == 1 and 'nearest accepted' in out
    kp = line[0].split('kp=')[1].split('], kv=')[0] + ']'
    kv = line[0].split('kv=')[1]
    assert validate(law, kp, kv).accepted
    doc, _ = run_json(['validate', '--law', law, *REFUSED[law]], capsys, expect=1)
    assert doc['suggestion']['unchanged'] is False
    assert doc['suggestion']['paste'] == line[0].strip()
    assert validate(law, doc['suggestion']['kp'], doc['suggestion']['kv']).accepted


def test_suggest_for_passing_gains_is_the_input(capsys):
    doc, _ = run_json(['validate', '--preset', 'fig4'], capsys, expect=0)
    assert doc['suggestion']['unchanged'] is True
    assert doc['suggestion']['kp'] == list(load_case('fig4').kp)


# --- an uncertain arm ------------------------------------------------------------------------

def test_model_range_payload_fig4(capsys):
    doc, _ = run_json(['validate', '--preset', 'fig4', '--model-range', 'm2=1:1.5',
                       '--sim-duration', '5'], capsys, expect=0)
    r = doc['model_ranges']
    assert r['worst_case_arm'] == {'m2': 1.5} and r['k_g_worst'] == pytest.approx(14.715)
    assert doc['k_g'] == pytest.approx(14.715)
    assert [a['kind'] for a in r['arms']][:2] == ['corner', 'corner']
    ss = doc['steady_state']
    assert ss['arm'] == {'m2': 1.5} and ss['rest_point_stable'] is True
    assert ss['simulated']['duration_s'] == 5
    doc, _ = run_json(['validate', '--preset', 'fig4', '--model-range', 'm2=1:1.6',
                       '--sim-duration', '0'], capsys, expect=1)
    assert 'worst case m2 = 1.6' in doc['reason']
    assert validate(doc['law'], doc['suggestion']['kp'], doc['suggestion']['kv'],
                    ArmModel(m2=1.6)).accepted


def test_controller_model_mismatch_steady_state(capsys, tmp_path):
    ctrl = tmp_path / 'ctrl.yaml'
    ctrl.write_text('model: {m1: 2.0, a1: 0.375, m2: 1.0, a2: 0.25, l1: 0.5, I1: 0.02, '
                    'l2: 0.4, I2: 0.01, g: 9.81}\n')
    plant = tmp_path / 'plant.yaml'
    plant.write_text('model: {m1: 2.0, a1: 0.375, m2: 1.1, a2: 0.25, l1: 0.5, I1: 0.02, '
                     'l2: 0.4, I2: 0.01, g: 9.81}\n')
    doc, _ = run_json(['validate', '--preset', 'fig4', '--model', str(plant),
                       '--controller-model', str(ctrl)], capsys, expect=0)
    ss = doc['steady_state']
    assert ss['arm'] == {'m2': 1.1}
    # the exact rest point solves G_c(q_d) + Kp phi = G_p(q_d + phi)
    kp = np.reshape(load_case('fig4').kp, (2, 2))
    qd = np.radians(Q_D_LINK_DEG)
    q = np.radians(ss['rest_point_deg'])
    res = ArmModel().gravity(qd) + kp @ (q - qd) - ArmModel(m2=1.1).gravity(q)
    assert np.abs(res).max() < 1e-9
    # the simulated run (20 s) ends at it
    assert ss['simulated']['gap_to_rest_point_deg'] < 0.05


# --- the demo's verdict and the summary's settle line, on the metrics of offline runs ----------

def fig4_metrics(duration):
    from planar_arm_sim.arm.integrate import simulate
    from planar_arm_sim.arm.metrics import run_metrics
    from planar_arm_sim.controllers.laws import ControlLaw
    case = load_case('fig4')
    law = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                     case.q_desired_link, ArmModel())
    traj = simulate(ArmModel(), law, case.q0_link, case.dq0_link, duration)
    return run_metrics(traj.t, traj.q, traj.dq, traj.u, case.q_desired_link)


def test_the_demo_says_a_run_settled_in_the_band_until_its_end():
    from planar_arm_sim.arm.metrics import summary_lines
    from planar_arm_sim.tools.demo import verdict
    m = fig4_metrics(3.0)  # inside 2 deg from 2.342 s on, not yet within 0.01 deg of q_d
    assert m['settle_time_s'] == pytest.approx(2.342)
    assert verdict(m) == ('settled: inside the 2 deg band around q_d from t = 2.342 s to the end '
                          'of the run (t = 3.000 s)')
    assert summary_lines(m)[-1] == '  settle time (2 deg band): 2.342 s'


def test_the_demo_says_a_run_too_short_to_settle_ended_outside_the_band():
    from planar_arm_sim.arm.metrics import summary_lines
    from planar_arm_sim.tools.demo import verdict
    m = fig4_metrics(1.0)
    error = max(abs(e) for e in m['final_error_link_deg'])
    speed = max(abs(v) for v in m['dq_final_link_deg_s'])
    assert m['settle_time_s'] is None and error > 2.0 and speed > 1.0  # still on its way
    assert verdict(m) == (f'not settled when the run ended (t = 1.000 s): {error:.4g} deg from '
                          f'q_d (band 2 deg), moving at {speed:.4g} deg/s')
    assert 'enforce_conditions is false' in verdict(m, enforce=False)
    assert summary_lines(m)[-1] == ('  settle time (2 deg band): not settled when the run ended '
                                    '(t = 1.000 s)')
