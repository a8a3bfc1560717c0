"""`planar_arm sweep`: the validator's verdicts and the simulated convergence over a gain grid."""

import csv
import io
import json

import numpy as np
import pytest

from planar_arm_sim.tools.cli import main
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.arm.integrate import simulate
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.paper import K_G, QD_LINK
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.tools.sweep import (APPROACHING, CONVERGED, NOT_CONVERGING, parse_grid,
                                        print_summary, run_sweep, SweepSpec)

Q_D = np.array(QD_LINK)
KP4 = np.array(load_case('fig4').kp).reshape(2, 2)  # (107a)
KV4 = np.array(load_case('fig4').kv).reshape(2, 2)  # (107b)
XS = np.array([-20.0, -15.0, -10.0])  # Kp[1,1]; -10 is Fig. 5's (108)
YS = np.array([-20.0, -8.0])  # Kp[2,2]
DURATION = 6.0


@pytest.fixture(scope='module')
def grid():
    return run_sweep(SweepSpec('pd_desired_gravity', KP4, KV4, 'kp', XS, YS, np.zeros(2), Q_D,
                               DURATION), chunk=2)


def test_the_validator_column_is_eq_54a(grid):
    assert len(grid.accepted) == len(XS) * len(YS)
    for i, kp in enumerate(grid.kp):
        lam_max = np.linalg.eigvalsh(kp).max()
        assert grid.accepted[i] == (lam_max < -K_G), kp
    assert grid.accepted.any() and not grid.accepted.all()
    for i in np.flatnonzero(~grid.accepted):
        assert '54a' in grid.reasons[i]


def test_the_convergence_column_is_the_scalar_simulation(grid):
    plant = ArmModel()
    for i, (kp, kv) in enumerate(zip(grid.kp, grid.kv)):
        traj = simulate(plant, ControlLaw('pd_desired_gravity', kp, kv, Q_D), np.zeros(2),
                        np.zeros(2), DURATION)
        err = np.degrees(np.abs(traj.q[-1] - Q_D)).max()
        speed = np.degrees(np.abs(traj.dq[-1])).max()
        assert grid.final_error_deg[i] == pytest.approx(err, abs=1e-9)
        assert grid.converged[i] == (err <= 0.1 and speed <= 0.1)


def test_the_paper_cases_land_where_the_paper_says(grid):
    def at(x, y):
        return int(np.flatnonzero((grid.kp[:, 0, 0] == x) & (grid.kp[:, 1, 1] == y))[0])
    fig4, fig5 = at(-15.0, -20.0), at(-10.0, -20.0)
    assert grid.accepted[fig4] and grid.converged[fig4]
    # Fig. 5: refused by (54a), and indeed it settles at q ~ [27.2468, -42.1061] deg, not q_d
    assert not grid.accepted[fig5] and grid.outcome[fig5] == NOT_CONVERGING
    assert grid.final_error_deg[fig5] == pytest.approx(90.0 - 27.2468, abs=0.05)
    # the conditions are sufficient: nothing accepted fails to converge here
    assert not np.any(grid.accepted & ~grid.converged)
    counts = grid.counts()
    assert sum(counts.values()) == len(grid.accepted)
    assert counts['accepted_converges'] == int(np.sum(grid.accepted & grid.converged))


def test_the_labels_say_the_run_length_and_keep_the_validator_apart(grid, capsys):
    labels = grid.labels()
    assert labels['accepted_not_settled'] == 'accepted, not settled within the run (6 s)'
    assert labels['refused_not_settled'] == ('refused by the validator, not settled within the '
                                             'run (6 s)')
    # only a refusal names the validator; no label says "does not converge"
    for key, text in labels.items():
        assert ('refused by the validator' in text) == key.startswith('refused'), text
        assert 'converge' not in text.lower(), text
    print_summary(grid, {**grid.summary(), 'csv': 'x.csv', 'png': None})
    out = capsys.readouterr().out
    # Fig. 5's (108) and Kp[2,2] = -8: refused by (54a), and at the end of 6 s not at q_d
    assert '  refused by the validator, not settled within the run (6 s): 2\n' in out
    assert '  accepted, not settled within the run (6 s): 0\n' in out


def test_slow_convergence_is_told_apart_from_none():
    """Augmented PD+ with a large |Kv| converges at the rate of Omega = Kv^-1 Kp: slowly."""
    kp, kv = np.array([[-3.0, 1.0], [1.0, -2.0]]), np.array([[-2.0, 1.0], [1.0, -3.0]])
    r = run_sweep(SweepSpec('augmented_pd', kp, kv, 'kv', np.array([-3.0, -12.0]),
                            np.array([-3.0]), np.zeros(2), Q_D, 10.0))
    plant = ArmModel()
    for i, want in enumerate((CONVERGED, APPROACHING)):
        assert r.accepted[i] and r.outcome[i] == want
        traj = simulate(plant, ControlLaw('augmented_pd', kp, r.kv[i], Q_D), np.zeros(2),
                        np.zeros(2), 10.0)
        err = np.degrees(np.abs(traj.q - Q_D).max(axis=1))
        assert (err[-1] <= 0.1) == (want == CONVERGED)
        assert err[-1] < 0.5 * err[len(err) // 2]  # closing in, in both cases
    assert r.summary()['approaching'] == 1


@pytest.mark.process  # --workers 2 and the dask worker start processes
def test_workers_and_dask_give_the_same_map():
    """--workers N (local processes) and --scheduler (dask.distributed on loopback)."""
    LocalCluster = pytest.importorskip(
        'distributed', reason='dask.distributed is the optional extra of sweep --scheduler (in '
        'requirements-dev.txt, not in a stock ROS install)').LocalCluster
    spec = SweepSpec('pd_gravity', np.array([[-20.0, 5.0], [5.0, -10.0]]),
                     np.array([[-10.0, 5.0], [5.0, -20.0]]), 'kv', np.linspace(-20, -2, 3),
                     np.array([-20.0, -4.0]), np.zeros(2), Q_D, 1.0)
    one = run_sweep(spec, chunk=2)
    two = run_sweep(spec, chunk=2, workers=2)
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, host='127.0.0.1',
                      protocol='tcp', scheduler_port=0, dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        seen = []
        dask = run_sweep(spec, chunk=2, scheduler=cluster.scheduler_address,
                         progress=lambda done, total: seen.append((done, total)))
    for other in (two, dask):
        np.testing.assert_array_equal(other.final_error_deg, one.final_error_deg)
        np.testing.assert_array_equal(other.outcome, one.outcome)
        np.testing.assert_array_equal(other.accepted, one.accepted)
    assert seen[-1] == (6, 6)


def test_cli_writes_the_csv_and_the_heat_map(tmp_path, capsys):
    code = main(['sweep', '--law', 'pd_desired_gravity', '--kp-grid=-20:-10:3,-20:-8:2',
                 '--duration', str(DURATION), '--out', str(tmp_path), '--json'])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['points'] == 6 and summary['law'] == 'pd_desired_gravity'
    with open(summary['csv'], newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6
    assert {(float(r['kp11']), float(r['kp22'])) for r in rows} == {
        (x, y) for x in XS for y in YS}
    assert all(float(r['kp12']) == -1.0 and float(r['kv22']) == -6.0 for r in rows)
    assert sum(int(r['accepted']) for r in rows) == summary['accepted']
    assert sum(int(r['converged']) for r in rows) == summary['converged']
    refused_conv = sum(1 for r in rows if r['accepted'] == '0' and r['converged'] == '1')
    assert summary['counts']['refused_converges'] == refused_conv
    assert summary['labels']['refused_converges'] == (
        'refused by the validator, at q_d by the end of the run (6 s): conservative')
    with open(summary['png'], 'rb') as f:
        assert f.read(8) == b'\x89PNG\r\n\x1a\n'


@pytest.mark.parametrize('argv, message', [
    (['--law', 'pd_gravity'], 'exactly one of --kp-grid or --kv-grid'),
    (['--law', 'pd_gravity', '--kp-grid=-1:-2:3', '--kv-grid=-1:-2:3'], 'exactly one'),
    (['--law', 'pd_gravity', '--kp-grid=-1:-2'], 'START:STOP:NUM'),
    (['--law', 'pd_gravity', '--kp-grid=a:b:3'], 'START:STOP:NUM'),
    (['--law', 'pd_gravity', '--kp-grid=-1:-2:0'], 'NUM <= 1000'),
    (['--law', 'nope', '--kp-grid=-1:-2:3'], 'unknown law'),
    (['--law', 'pd_gravity', '--kp-grid=-1:-2:3', '--workers', '0'], '--workers'),
    (['--law', 'pd_gravity', '--kp-grid=-1:-2:3', '--duration', 'nan'], '--duration'),
    # the nodes' limits: gains, angles, the velocity bound, the step
    (['--law', 'pd_gravity', '--kp-grid=-2e6:-1:2'],
     '--kp-grid entries must lie within +-1e+06; got [-2000000.0, -1.0, -2000000.0, -1.0]'),
    (['--law', 'pd_gravity', '--kp-grid=-2:-1:2', '--kv=-2e6,0,0,-1'],
     'kv entries must lie within +-1e+06'),
    (['--law', 'pd_gravity', '--kp-grid=-2:-1:2', '--qd-deg=6000,0'],
     '--qd-deg entries must lie within +-100 rad'),
    (['--law', 'pd_gravity', '--kp-grid=-2:-1:2', '--velocity-bound', '1e4'],
     "--velocity-bound must lie in [1e-06, 1000] rad/s (the controller node's range)"),
    (['--law', 'pd_gravity', '--kp-grid=-2:-1:2', '--dt', '1e-6'],
     "--dt must lie in [1e-05, 0.1] s (the plant node's range); got 1e-06"),
])
def test_bad_input_exits_2_with_a_reason(argv, message, tmp_path, capsys):
    assert main(['sweep', *argv, '--out', str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_grid():
    xs, ys = parse_grid('-30:-10:5', 'g')
    np.testing.assert_array_equal(xs, np.linspace(-30, -10, 5))
    np.testing.assert_array_equal(ys, xs)
    xs, ys = parse_grid('1:2:2, 3:5:3', 'g')
    assert xs.tolist() == [1.0, 2.0] and ys.tolist() == [3.0, 4.0, 5.0]


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_progress_line_is_on_a_terminal_only_and_stdout_stays_the_same(
        tmp_path, capsys, monkeypatch):
    argv = ['sweep', '--law', 'pd_gravity', '--kp-grid=-20:-10:2,-10:-10:1', '--duration', '0.5',
            '--no-plot', '--out', str(tmp_path), '--json']
    outputs = {}
    for name, extra, stderr in (('piped', [], None), ('terminal', [], Terminal()),
                                ('quiet', ['--quiet'], Terminal())):
        if stderr is not None:
            monkeypatch.setattr('sys.stderr', stderr)
        assert main(argv + extra) == 0
        captured = capsys.readouterr()
        outputs[name] = json.loads(captured.out)
        outputs[name].pop('wall_s')  # the one field that differs from run to run
        shown = captured.err if stderr is None else stderr.getvalue()
        if name == 'terminal':
            assert 'sweep pd_gravity:' in shown and '2/2 grid points' in shown, shown
        else:
            assert shown == '', name
    assert outputs['terminal'] == outputs['piped'] == outputs['quiet']


def test_the_spec_names_a_bad_axis():
    with pytest.raises(ValueError, match="axis must be kp or kv; got 'kd'"):
        SweepSpec('pd_gravity', KP4, KV4, 'kd', XS, YS, np.zeros(2), Q_D, 1.0)
