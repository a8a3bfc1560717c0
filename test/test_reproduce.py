"""`planar_arm reproduce`: the paper's seven cases against the numbers the paper prints.

One full run through the CLI (default dt = 1 ms, figures on) feeds most tests; the expected
values below are typed in from the paper, not taken from the module under test.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.integrate import simulate
from planar_arm_sim.model import ArmModel, D_INV
from planar_arm_sim.presets import load_case, PRESETS
from planar_arm_sim.reproduce import continuous_run, reproduce

CONVERGING = ('fig2', 'fig3', 'fig4', 'fig6', 'fig7', 'fig8')
Q_D_DEG = np.array([90.0, -45.0])

# Printed in the paper: (106), (110), the eigenvalues after (105), (107), (108), (111a/b),
# (113), (114), and the bounds (112), (115). The paper rounds to 4 decimals.
PAPER_VALIDATOR = {
    'k_g': 12.2625, 'k_c': 0.5,
    'fig3.kp_eig0': -3.0, 'fig3.kp_eig1': -1.0, 'fig3.kv_eig0': -3.0, 'fig3.kv_eig1': -1.0,
    'fig4.kp_eig0': -20.1926, 'fig4.kp_eig1': -14.8074,
    'fig5.kp_eig0': -20.0990, 'fig5.kp_eig1': -9.9010,
    'fig7.kp_eig0': -22.0711, 'fig7.kp_eig1': -7.9289,
    'fig7.kv_eig0': -22.0711, 'fig7.kv_eig1': -7.9289, 'fig7.kv_bound': -1.3918,
    'fig8.kp_eig0': -3.6180, 'fig8.kp_eig1': -1.3820,
    'fig8.kv_eig0': -3.6180, 'fig8.kv_eig1': -1.3820, 'fig8.kv_bound': -1.3090,
}
PAPER_VERDICTS = {f'{c}.verdict': 'accepted' for c in CONVERGING}
PAPER_VERDICTS.update({'fig5.verdict': 'refused', 'fig8.verdict_105': 'refused'})
PAPER_U_INF = 1.7342
PAPER_Q_INF = (27.2468, -42.1061)
# Values the paper reads off its own plots ("about", "around", "≈"): the test allows 10 %.
PAPER_PEAKS = {
    'fig2.dq1_max': 150.0, 'fig2.dq2_min': -50.0, 'fig2.u1_max': 45.0,
    'fig3.dq1_max': 60.0, 'fig3.dq2_min': -80.0, 'fig3.u1_max': 16.0, 'fig3.u2_max': 3.0,
}
PEAK_TOLERANCE = 0.10


def _cli() -> list[str]:
    script = Path(sys.executable).with_name('planar_arm')
    return [str(script)] if script.is_file() else [sys.executable, '-m', 'planar_arm_sim.cli']


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(MPLBACKEND='Agg', PYTHONDONTWRITEBYTECODE='1')
    return env


@pytest.fixture(scope='module')
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('reproduce')
    proc = subprocess.run(_cli() + ['reproduce', '--out', str(out)], env=_env(),
                          capture_output=True, text=True, timeout=300)
    doc = json.loads((out / 'reproduce.json').read_text()) if proc.returncode == 0 else None
    return out, proc, doc


@pytest.fixture(scope='module')
def rows(cli_run):
    out, proc, doc = cli_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return {r['id']: r for r in doc['rows']}


def test_cli_writes_the_table_json_and_figures(cli_run):
    out, proc, doc = cli_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ['reproduce.md', 'reproduce.json'] + [f'{n}.png' for n in PRESETS]:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert f'wrote {out}' in proc.stdout
    assert 'verdicts agreeing with the paper: 15/15' in proc.stdout
    assert doc['dt'] == 1e-3 and doc['duration'] == 20.0 and doc['figures'] is True


def test_pngs_are_three_panel_plots(cli_run):
    out, _, _ = cli_run
    for name in PRESETS:
        path = out / f'{name}.png'
        assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        with Image.open(path) as img:
            img.verify()
        with Image.open(path) as img:
            assert img.format == 'PNG'
            w, h = img.size
            pixels = np.asarray(img.convert('RGB')).astype(int)
        assert 500 <= w <= 2000 and 600 <= h <= 3000 and h > w, (name, w, h)
        ink = np.any(pixels < 230, axis=2).mean()
        assert 0.01 < ink < 0.5, (name, ink)
        # Both links' curves are drawn: matplotlib's tab:blue and tab:red line colours.
        for rgb in ((31, 119, 180), (214, 39, 40)):
            near = np.all(np.abs(pixels - np.array(rgb)) < 25, axis=2).sum()
            assert near > 500, (name, rgb, near)


def test_validator_numbers_match_the_paper(rows):
    for rid, value in PAPER_VALIDATOR.items():
        assert rows[rid]['sampled'] == pytest.approx(value, abs=1e-4), rid
    # Eq. (6) as printed, n * max |dG_i/dq_j|, is twice the value (106) the paper uses.
    assert rows['k_g_eq6']['sampled'] == pytest.approx(2 * 12.2625, abs=1e-9)


def test_every_verdict_matches_the_paper(rows):
    for rid, verdict in PAPER_VERDICTS.items():
        assert rows[rid]['sampled'] == verdict, (rid, rows[rid]['note'])
    assert '54a' in rows['fig5.verdict']['note']
    assert '100b' in rows['fig8.verdict_105']['note']
    for case in CONVERGING:
        assert rows[f'{case}.converges']['sampled'] == 'yes'
        assert rows[f'{case}.converges']['continuous'] == 'yes'
    assert rows['fig5.converges']['sampled'] == 'no'
    verdicts = [r for r in rows.values() if r['kind'] == 'verdict']
    assert len(verdicts) == 15 and all(r['agrees'] for r in verdicts)


def test_converging_cases_end_at_q_d_with_the_holding_torque(rows):
    # Closed form of SPEC §2: U = D^-1 G(q_d).
    u_hold = D_INV @ ArmModel().gravity(np.radians(Q_D_DEG))
    for case in CONVERGING:
        for loop in ('sampled', 'continuous'):
            q = [rows[f'{case}.q{i}_final'][loop] for i in (1, 2)]
            assert q == pytest.approx(Q_D_DEG, abs=0.01), (case, loop)
            u = [rows[f'{case}.u{i}_inf'][loop] for i in (1, 2)]
            assert u == pytest.approx([PAPER_U_INF] * 2, abs=1e-3), (case, loop)
            assert u == pytest.approx(u_hold, abs=1e-3), (case, loop)


def test_fig5_settles_at_the_papers_q_inf(rows, cli_run):
    for key in ('sampled', 'continuous'):
        q = [rows[f'fig5.q{i}_inf'][key] for i in (1, 2)]
        assert q == pytest.approx(PAPER_Q_INF, abs=0.01), key
    q_eq = [rows[f'fig5.q{i}_inf_equilibrium']['sampled'] for i in (1, 2)]
    assert q_eq == pytest.approx(PAPER_Q_INF, abs=0.01)
    equilibria = cli_run[2]['fig5_equilibria']
    desired = [e for e in equilibria if e['is_desired']]
    assert len(desired) == 1 and not desired[0]['stable']  # (54a) broken: q_d repels here
    assert sum(e['stable'] for e in equilibria) >= 1


def test_peaks_within_ten_percent_of_the_papers_read_off_values(rows):
    for rid, value in PAPER_PEAKS.items():
        for loop in ('sampled', 'continuous'):
            got = rows[rid][loop]
            assert abs(got - value) <= PEAK_TOLERANCE * abs(value), (rid, loop, got, value)


def test_fig2_u2_min_is_the_command_at_t0(rows):
    # The paper says u2 reaches "-15"; the minimum is the first command, a closed form:
    # U(0) = D^-1 (G(q0) + Kp (q0 - q_d)) with q0 = 0 (11.6 % from the read-off value).
    kp = np.array([[-20.0, 5.0], [5.0, -10.0]])
    u0 = D_INV @ (ArmModel().gravity(np.zeros(2)) + kp @ (0.0 - np.radians(Q_D_DEG)))
    row = rows['fig2.u2_min']
    assert row['sampled'] == pytest.approx(u0[1], abs=1e-9)
    assert row['continuous'] == pytest.approx(u0[1], abs=1e-9)
    assert 't = 0' in row['note']


def test_hold_effect_is_reported_and_consistent(rows, cli_run):
    for row in rows.values():
        if row['kind'] == 'simulation':
            assert row['hold_effect'] == pytest.approx(row['sampled'] - row['continuous'],
                                                       abs=1e-12), row['id']
    # SPEC §6: the stiff link-2 velocity loop of Fig. 2 is where the hold shows most.
    cases = cli_run[2]['cases']
    assert max(cases, key=lambda c: cases[c]['hold_effect']['dq_deg_s']) in ('fig2', 'fig7')
    assert all(0 < c['hold_effect']['q_deg'] < 0.5 for c in cases.values())


def test_settle_times_use_the_stated_band(rows, cli_run):
    doc = cli_run[2]
    assert '2°' in doc['settle_definition']
    for case, c in doc['cases'].items():
        times = list(c['settle_by_band']['continuous'].values())
        if case == 'fig5':
            assert all(t is None for t in times)
            continue
        assert times == sorted(times), case  # a tighter band can only settle later
        assert c['sampled']['settle_time_s'] == c['settle_by_band']['sampled']['2']
    for rid in ('fig2.settle_section', 'fig3.settle_section', 'fig2.settle_discussion',
                'fig4.settle_discussion', 'fig6.settle_discussion', 'fig7.settle_discussion'):
        assert rows[rid]['sampled'] is not None and rows[rid]['unit'] == 's'
    # Fig. 2's "about 7 s" holds for the 2-degree band.
    assert rows['fig2.settle_section']['sampled'] == pytest.approx(7.0, rel=0.10)


def test_markdown_has_one_row_per_number_and_the_worst_deviations(cli_run):
    out, _, doc = cli_run
    text = (out / 'reproduce.md').read_text()
    table = [line for line in text.splitlines()
             if line.startswith('| ') and not line.startswith('| case')]
    main = table[:len(doc['rows'])]
    assert len(main) == len(doc['rows'])
    for line, row in zip(main, doc['rows']):
        cells = [c.strip() for c in line.replace('\\|', '/').strip('|').split(' | ')]
        assert len(cells) == 7, line
        assert cells[0] == row['case']
        if isinstance(row['sampled'], float):
            assert cells[3] == f'{row["sampled"]:.4f}'.replace('-', '−'), line
    assert '## Worst deviations' in text
    worst = doc['worst_deviations']
    assert len(worst) >= 5 and all(w['why'] for w in worst)
    scores = [w['relative_deviation'] for w in worst]
    assert scores == sorted(scores, reverse=True)
    assert worst[0]['id'] == 'k_g_eq6'
    assert 'Equilibria of Fig. 5' in text and '27.2483' in text


def test_in_process_call_matches_the_cli(cli_run, tmp_path, capsys):
    # A cheap subset through the Python API, no figures: the same numbers as the CLI run.
    rc = reproduce(tmp_path, figures=False, cases=('fig5', 'fig6'))
    assert rc == 0
    assert f'wrote {tmp_path}' in capsys.readouterr().out
    assert not list(tmp_path.glob('*.png'))
    mine = {r['id']: r for r in json.loads((tmp_path / 'reproduce.json').read_text())['rows']}
    cli_rows = {r['id']: r for r in cli_run[2]['rows']}
    for rid, row in mine.items():
        assert row == cli_rows[rid], rid
    assert any(rid.startswith('fig5.') for rid in mine)


def test_no_figures_does_not_import_matplotlib(tmp_path):
    code = ('import sys; from planar_arm_sim.reproduce import reproduce; '
            f'rc = reproduce({str(tmp_path)!r}, figures=False, cases=("fig6",), quiet=True); '
            'assert rc == 0; print(sorted(m for m in sys.modules if m.startswith("matplotlib")))')
    proc = subprocess.run([sys.executable, '-c', code], env=_env(), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == '[]'


def test_bad_dt_and_unwritable_out_are_exit_2(tmp_path):
    proc = subprocess.run(_cli() + ['reproduce', '--out', str(tmp_path), '--dt', '0'],
                          env=_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and '--dt' in proc.stderr and 'Traceback' not in proc.stderr
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    assert reproduce(blocker / 'sub', figures=False) == 2


def test_continuous_reference_is_the_zero_dt_limit_of_the_sampled_loop():
    # The hold's error is first order in dt, so halving dt halves the gap to the reference.
    case = load_case('fig3')
    plant = ArmModel()
    law = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                     case.q_desired_link, plant)
    duration = 2.0
    gaps = []
    for dt in (2e-3, 1e-3, 5e-4):
        sampled = simulate(plant, law, case.q0_link, case.dq0_link, duration, dt)
        ref, _ = continuous_run(plant, law, case.q0_link, case.dq0_link, duration, sampled.t)
        gaps.append(float(np.abs(sampled.q - ref.q).max()))
    assert gaps[0] / gaps[1] == pytest.approx(2.0, rel=0.1)
    assert gaps[1] / gaps[2] == pytest.approx(2.0, rel=0.1)


def test_committed_docs_are_what_make_reproduce_writes(cli_run):
    # README shows docs/reproduce/: a change to the numbers needs `make reproduce` (committed)
    out, proc, _ = cli_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    docs = Path(__file__).resolve().parent.parent / 'docs' / 'reproduce'

    def table(path: Path) -> list[str]:  # all but the line with the run's wall and CPU time
        return [ln for ln in path.read_text().splitlines() if not ln.startswith('Generated by')]
    assert table(docs / 'reproduce.md') == table(out / 'reproduce.md'), \
        'docs/reproduce/reproduce.md is stale: run `make reproduce`'
    for name in PRESETS:
        png = (docs / f'{name}.png').read_bytes()
        assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 20_000, name
