"""``planar_arm reproduce``: the paper's seven cases (Figs. 2-8) against every number it states.

Each case runs twice for 20 s from q0 = [0, 0] deg towards q_d = [90, -45] deg (link angles):

* **sampled**: this project's loop, RK4 with the command held over each step (zero-order hold),
  the same loop ``planar_arm simulate`` and the ROS nodes run (contract §6);
* **continuous**: the law evaluated inside the ODE (scipy ``solve_ivp``, DOP853, rtol = atol =
  1e-10), the loop the paper simulated. Their difference is the hold's effect.

Writes ``reproduce.md`` (one table row per number the paper states), ``reproduce.json`` (the
same, machine-readable) and, unless ``figures`` is false, ``figN.png`` in the style of the
paper's figures. matplotlib is an optional extra: it is imported only when drawing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from pathlib import Path
import time
from typing import Any, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from planar_arm_sim.controllers.conditions import validate, ValidationResult
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.arm.integrate import DEFAULT_DT, simulate, SimulationError, Trajectory
from planar_arm_sim.arm.metrics import run_metrics, settle_time, SETTLE_BAND_DEG
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.presets import Case, load_case, PRESETS
from planar_arm_sim.errors import EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_MISMATCH, EXIT_OK

DURATION = 20.0
ODE_METHOD = 'DOP853'
ODE_TOL = 1e-10
# The continuous reference is read on a grid no coarser than this (peaks, settle times).
REFERENCE_GRID = 1e-3
SETTLE_BANDS_DEG = (2.0, 1.0, 0.5, 0.1)
# "reaches q_d": the state at t = 20 s is this close to (q_d, 0).
CONVERGED_DEG, CONVERGED_DEG_S = 0.01, 0.01


LAW_TITLES = {
    'pd_gravity': ('PD plus gravity compensation', '(11)'),
    'pd_desired_gravity': ('PD plus desired gravity compensation', '(22)'),
    'computed_torque': ('computed torque', '(55)-(56)'),
    'augmented_pd': ('augmented PD plus gravity compensation', '(71)'),
}


@dataclass(frozen=True)
class PaperCase:
    """What the paper prints about one figure: the gains' equations and whether it converges."""

    kp_eq: str
    kv_eq: str
    accepted: bool
    converges: bool


PAPER_CASES = {
    'fig2': PaperCase('(104a)', '(104b)', True, True),
    'fig3': PaperCase('(105a)', '(105b)', True, True),
    'fig4': PaperCase('(107a)', '(107b)', True, True),
    'fig5': PaperCase('(108)', '(107b)', False, False),
    'fig6': PaperCase('(109a)', '(109b)', True, True),
    'fig7': PaperCase('(113a)', '(113b)', True, True),
    'fig8': PaperCase('(114a)', '(114b)', True, True),
}
PAPER_U_INF = 1.7342
PAPER_Q_INF_FIG5 = (27.2468, -42.1061)
# The paper's q_inf of Fig. 5 is the continuous loop's state at t = 5.0 s to all four decimals
# (not the equilibrium, which the arm is still creeping towards); the paper gives no run length.
FIG5_PAPER_T = 5.0
# (quantity key, metrics field, index, paper value, the paper's words)
PAPER_PEAKS = {
    'fig2': [('dq1_max', 'dq_max_link_deg_s', 0, 150.0, 'about 150 deg/s'),
             ('dq2_min', 'dq_min_link_deg_s', 1, -50.0, '≈ −50 deg/s'),
             ('u1_max', 'u_max', 0, 45.0, 'about 45'),
             ('u2_min', 'u_min', 1, -15.0, '−15')],
    'fig3': [('dq1_max', 'dq_max_link_deg_s', 0, 60.0, 'around 60 deg/s'),
             ('dq2_min', 'dq_min_link_deg_s', 1, -80.0, '≈ −80 deg/s'),
             ('u1_max', 'u_max', 0, 16.0, 'around 16'),
             ('u2_max', 'u_max', 1, 3.0, '3')],
}
PEAK_LABELS = {'dq1_max': ("q1' max", 'deg/s'), 'dq2_min': ("q2' min", 'deg/s'),
               'u1_max': ('u1 max', 'N m'), 'u2_min': ('u2 min', 'N m'),
               'u2_max': ('u2 max', 'N m')}
# (case, paper value in s, the paper's words, where)
PAPER_SETTLE = [
    ('fig2', 7.0, 'about 7 s', 'Sec. PD + gravity, Figs. 2-3'),
    ('fig3', 7.0, 'about 7 s', 'Sec. PD + gravity, Figs. 2-3'),
    ('fig2', 10.0, 'almost 10 s', 'Discussion (law 11)'),
    ('fig4', 4.0, 'almost 4 s', 'Discussion (law 22)'),
    ('fig6', 5.0, 'about 5 s', 'Discussion (law 55-56)'),
    ('fig7', 6.0, 'almost 6 s', 'Discussion (law 71)'),
]
# (case, matrix, paper's eigenvalues ascending, equation)
PAPER_EIGENVALUES = [
    ('fig3', 'kp', (-3.0, -1.0), 'text after (105)'),
    ('fig3', 'kv', (-3.0, -1.0), 'text after (105)'),
    ('fig4', 'kp', (-20.1926, -14.8074), 'text after (107)'),
    ('fig5', 'kp', (-20.0990, -9.9010), 'text after (108)'),
    ('fig7', 'kp', (-22.0711, -7.9289), '(111a), (111b)'),
    ('fig7', 'kv', (-22.0711, -7.9289), 'text after (113)'),
    ('fig8', 'kp', (-3.6180, -1.3820), 'text after (114)'),
    ('fig8', 'kv', (-3.6180, -1.3820), 'text after (114)'),
]
PAPER_KV_BOUNDS = [('fig7', -1.3918, '(112)'), ('fig8', -1.3090, '(115)')]
PAPER_K_G, PAPER_K_C = 12.2625, 0.5


@dataclass
class CaseRun:
    case: Case
    paper: PaperCase
    validation: ValidationResult
    sampled: Trajectory
    continuous: Trajectory
    sampled_metrics: dict[str, Any]
    continuous_metrics: dict[str, Any]
    hold_effect: dict[str, float]
    settle_by_band: dict[str, dict[str, float | None]]
    continuous_nfev: int


def _gains(case: Case) -> tuple[np.ndarray, np.ndarray]:
    return np.array(case.kp).reshape(2, 2), np.array(case.kv).reshape(2, 2)


def continuous_run(plant: ArmModel, law: ControlLaw, q0: np.ndarray, dq0: np.ndarray,
                   duration: float, t_eval: np.ndarray) -> tuple[Trajectory, Any]:
    """Run the law inside the ODE (no hold): DOP853, rtol = atol = 1e-10, read at ``t_eval``."""
    def rhs(_t: float, x: np.ndarray) -> tuple[float, float, float, float]:
        u = law(x[:2], x[2:])
        a1, a2 = plant.accel(x[0], x[1], x[2], x[3], float(u[0]), float(u[1]))
        return x[2], x[3], a1, a2

    x0 = np.concatenate([q0, dq0]).astype(float)
    sol = solve_ivp(rhs, (0.0, duration), x0, method=ODE_METHOD, rtol=ODE_TOL, atol=ODE_TOL,
                    t_eval=t_eval, dense_output=True)
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        raise SimulationError(f'the continuous-time reference failed: {sol.message}')
    q, dq = sol.y[:2].T.copy(), sol.y[2:].T.copy()
    u = np.array([law(a, b) for a, b in zip(q, dq)])
    return Trajectory(t=sol.t.copy(), q=q, dq=dq, u=u), sol


def run_one(name: str, dt: float, duration: float = DURATION,
            plant: ArmModel | None = None) -> CaseRun:
    plant = plant or ArmModel()
    case = load_case(name)
    kp, kv = _gains(case)
    q_d = case.q_desired_link
    validation = validate(case.law, kp, kv, plant, q_desired=q_d, equilibria=(name == 'fig5'))
    law = ControlLaw(case.law, kp, kv, q_d, plant)
    # Every case runs, the refused fig5 included (its preset turns enforcement off on purpose).
    sampled = simulate(plant, law, case.q0_link, case.dq0_link, duration, dt)
    # Same span as the sampled run (its last instant is round(duration / dt) * dt).
    t_end = float(sampled.t[-1])
    step = min(dt, REFERENCE_GRID)
    grid = np.minimum(np.arange(int(round(t_end / step)) + 1) * step, t_end)
    continuous, sol = continuous_run(plant, law, case.q0_link, case.dq0_link, t_end, grid)
    # The hold's effect: both loops compared at the sampled loop's own instants.
    if len(grid) == len(sampled.t) and np.allclose(grid, sampled.t, rtol=0, atol=1e-12):
        x_ref, u_ref = np.hstack([continuous.q, continuous.dq]), continuous.u
    else:
        x_ref = sol.sol(sampled.t).T
        u_ref = np.array([law(x[:2], x[2:]) for x in x_ref])
    hold = {
        'q_deg': float(np.degrees(np.abs(sampled.q - x_ref[:, :2])).max()),
        'dq_deg_s': float(np.degrees(np.abs(sampled.dq - x_ref[:, 2:])).max()),
        'u_Nm': float(np.abs(sampled.u - u_ref).max()),
    }
    bands = {}
    for label, traj in (('sampled', sampled), ('continuous', continuous)):
        bands[label] = {f'{b:g}': settle_time(traj.t, traj.q, q_d, b) for b in SETTLE_BANDS_DEG}
    return CaseRun(
        case=case, paper=PAPER_CASES[name], validation=validation, sampled=sampled,
        continuous=continuous,
        sampled_metrics=run_metrics(sampled.t, sampled.q, sampled.dq, sampled.u, q_d),
        continuous_metrics=run_metrics(continuous.t, continuous.q, continuous.dq,
                                       continuous.u, q_d),
        hold_effect=hold, settle_by_band=bands, continuous_nfev=int(sol.nfev))


# --- the table ---------------------------------------------------------------------------------

def _row(rid: str, case: str, quantity: str, paper: Any, paper_text: str, ref: str,
         sampled: Any, continuous: Any = None, unit: str = '', kind: str = 'simulation',
         note: str = '') -> dict[str, Any]:
    row = {'id': rid, 'case': case, 'quantity': quantity, 'unit': unit, 'kind': kind,
           'paper': paper, 'paper_text': paper_text, 'ref': ref,
           'sampled': sampled, 'continuous': continuous, 'note': note}
    if kind == 'verdict':
        row['agrees'] = bool(sampled == paper and (continuous is None or continuous == paper))
        return row
    for label, value in (('sampled', sampled), ('continuous', continuous)):
        if value is None:
            row[f'deviation_{label}'] = row[f'deviation_{label}_rel'] = None
            continue
        dev = float(value) - float(paper)
        row[f'deviation_{label}'] = dev
        row[f'deviation_{label}_rel'] = dev / abs(paper) if paper else None
    row['hold_effect'] = (float(sampled) - float(continuous)
                          if sampled is not None and continuous is not None else None)
    return row


def _verdict(accepted: bool) -> str:
    return 'accepted' if accepted else 'refused'


def _converged(metrics: dict[str, Any]) -> bool:
    err = np.abs(np.array(metrics['final_error_link_deg'], dtype=float))
    vel = np.abs(np.array(metrics['dq_final_link_deg_s'], dtype=float))
    return bool(np.all(err < CONVERGED_DEG) and np.all(vel < CONVERGED_DEG_S))


def _extreme_at_start(traj: Trajectory, field: str, index: int) -> bool:
    """Tell whether the extreme a metric reports is the first sample (the command at t = 0)."""
    series = traj.u[:, index] if field.startswith('u_') else np.degrees(traj.dq[:, index])
    k = int(np.argmax(series) if field.endswith('max') or '_max_' in field
            else np.argmin(series))
    return k == 0


def build_rows(runs: dict[str, CaseRun], plant: ArmModel) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    any_run = next(iter(runs.values()))
    v = any_run.validation
    rows.append(_row('k_g', 'all', 'k_g (Lipschitz constant of G)', PAPER_K_G, '12.2625',
                     '(106)', v.k_g, kind='validator', note=v.k_g_method))
    rows.append(_row('k_g_eq6', 'all', 'k_g by eq. (6) as printed', PAPER_K_G, '12.2625',
                     '(106) "according to (6)"', v.k_g_eq6, kind='validator',
                     note='eq. (6), n·max|∂G_i/∂q_j|, gives twice (106): an erratum '
                          '(contract §3); the validator uses the exact eq. (7) value'))
    rows.append(_row('k_c', 'all', 'k_c (eq. 94)', PAPER_K_C, '0.5', '(110)', v.k_c,
                     kind='validator', note=v.k_c_method))

    for name, run in runs.items():
        res, paper = run.validation, run.paper
        ms, mc = run.sampled_metrics, run.continuous_metrics
        for case, mat, values, ref in PAPER_EIGENVALUES:
            if case != name:
                continue
            eig = res.kp_eigenvalues if mat == 'kp' else res.kv_eigenvalues
            label = 'Kp' if mat == 'kp' else 'Kv'
            for which, k in (('λmin', 0), ('λmax', 1)):
                rows.append(_row(f'{name}.{mat}_eig{k}', name, f'{which}({label})', values[k],
                                 _num(values[k]), ref, eig[k],
                                 kind='validator'))
        for case, bound, ref in PAPER_KV_BOUNDS:
            if case == name:
                rows.append(_row(f'{name}.kv_bound', name, 'Kv bound of (100b): Kv < b·I, b',
                                 bound, _num(bound), ref, res.kv_bound,
                                 kind='validator'))
        eqs = sorted({c.equation for c in res.checks}, key=lambda e: (len(e), e))
        rows.append(_row(f'{name}.verdict', name, f'validator verdict for {run.case.law}',
                         _verdict(paper.accepted), _verdict(paper.accepted),
                         f'eq. ({", ".join(eqs)})', _verdict(res.accepted), kind='verdict',
                         note=res.reason))
        if name == 'fig8':
            fig3 = load_case('fig3')
            r105 = validate('augmented_pd', *_gains(fig3), plant)
            rows.append(_row('fig8.verdict_105', name, '(105) gains under augmented_pd',
                             'refused', 'refused ("(112) was not verified")',
                             'text before (114)', _verdict(r105.accepted), kind='verdict',
                             note=r105.reason))
        t_end = ms['t_final']
        converged = (_converged(ms), _converged(mc))
        rows.append(_row(f'{name}.converges', name,
                         f"reaches q_d (|q − q_d| < {CONVERGED_DEG}°, |q'| < "
                         f'{CONVERGED_DEG_S}°/s at t = {t_end:g} s)',
                         'yes' if paper.converges else 'no', 'yes' if paper.converges else 'no',
                         f'Fig. {name[3:]}', 'yes' if converged[0] else 'no',
                         'yes' if converged[1] else 'no', kind='verdict'))
        if paper.converges:
            for i, qd in enumerate((90.0, -45.0)):
                rows.append(_row(f'{name}.q{i + 1}_final', name, f'q{i + 1}(t = {t_end:g} s)',
                                 qd, _minus(f'{qd:g} (q_d)'), '(102)',
                                 ms['q_final_link_deg'][i], mc['q_final_link_deg'][i], 'deg'))
            for i in range(2):
                rows.append(_row(f'{name}.u{i + 1}_inf', name, f'u{i + 1}(t = {t_end:g} s)',
                                 PAPER_U_INF, '1.7342', f'Fig. {name[3:]}(c) text, Discussion',
                                 ms['u_final'][i], mc['u_final'][i], 'N m'))
        else:
            for i, qinf in enumerate(PAPER_Q_INF_FIG5):
                rows.append(_row(f'{name}.q{i + 1}_inf', name,
                                 f'q∞{i + 1} (state at t = {t_end:g} s)', qinf, _num(qinf),
                                 'text after Fig. 5',
                                 ms['q_final_link_deg'][i], mc['q_final_link_deg'][i], 'deg'))
            stable = [e for e in res.equilibria or [] if e.stable and not e.is_desired]
            near = min(stable, key=lambda e: float(np.abs(
                np.array(e.q_link_deg) - np.array(PAPER_Q_INF_FIG5)).max()), default=None)
            for i, qinf in enumerate(PAPER_Q_INF_FIG5):
                rows.append(_row(f'{name}.q{i + 1}_inf_equilibrium', name,
                                 f'q∞{i + 1} (stable equilibrium, validator)', qinf,
                                 _num(qinf), 'text after Fig. 5',
                                 None if near is None else near.q_link_deg[i], kind='validator',
                                 unit='deg'))
        for key, field, i, value, words in PAPER_PEAKS.get(name, []):
            label, unit = PEAK_LABELS[key]
            at_t0 = _extreme_at_start(run.sampled, field, i)
            note = ('this extreme is the command at t = 0, U = D⁻¹(G(q0) + Kp(q0 − q_d)), '
                    'the same in both loops' if at_t0 else '')
            rows.append(_row(f'{name}.{key}', name, label, value, words,
                             f'text on Fig. {name[3:]}', ms[field][i], mc[field][i], unit,
                             note=note))
        for case, value, words, where in PAPER_SETTLE:
            if case == name:
                tag = 'discussion' if where.startswith('Discussion') else 'section'
                rows.append(_row(f'{name}.settle_{tag}', name,
                                 f'settle time ({SETTLE_BAND_DEG:g}° band)', value, words, where,
                                 ms['settle_time_s'], mc['settle_time_s'], 's'))
    return rows


def _minus(text: str) -> str:
    return text.replace('-', '−')


def _explain(row: dict[str, Any], runs: dict[str, CaseRun]) -> str:
    rid = row['id']
    if rid == 'k_g_eq6':
        return row['note'] + '.'
    if '.settle_' in rid:
        bands = runs[row['case']].settle_by_band['continuous']
        listed = ', '.join(f'{b}°: {"never" if t is None else f"{t:.2f} s"}'
                           for b, t in bands.items())
        timed = {b: t for b, t in bands.items() if t is not None}
        closest = min(timed, key=lambda b: abs(timed[b] - row['paper']), default=None)
        near = '' if closest is None else (
            f'; the {closest}° band comes closest to the paper\'s {row["paper"]:g} s')
        return ('the paper does not define "stabilized" and judges it by eye; ours is the last '
                f'time either link is outside a {SETTLE_BAND_DEG:g}° band around q_d. '
                f'Continuous loop by band: {listed}{near}.')
    if row['note'].startswith('this extreme is the command at t = 0'):
        return (f'{row["note"]}, exactly {_num(row["sampled"])} N m: the paper\'s '
                f'"{row["paper_text"]}" is a read-off from its plot.')
    if row['kind'] == 'simulation' and row.get('hold_effect') is not None:
        shift = _minus(f'{row["hold_effect"]:+.3g}')
        hold = f'the zero-order hold shifts it by {shift} {row["unit"]}'
        cont = _minus(f'{row["deviation_continuous_rel"] * 100:+.1f} %')
        if rid.startswith('fig5.q'):
            i = int(rid[len('fig5.q')]) - 1
            eq = [e.q_link_deg[i] for e in runs['fig5'].validation.equilibria or []
                  if e.stable and not e.is_desired]
            gap = min((abs(row['sampled'] - e) for e in eq), default=math.nan)
            at = fig5_paper_time_state(runs['fig5'])
            if at is None:
                return (f"our final state equals the validator's exact equilibrium to "
                        f'{gap:.1g}°.')
            same = round(at[i], 4) == round(row['paper'], 4)
            there = _minus(f'{at[i]:.4f}')
            off = _minus(f"{at[i] - row['paper']:+.4f}")
            match = 'the printed value to all four decimals' if same else \
                f'{off}° from the printed value'
            return (f"our final state equals the validator's exact equilibrium to {gap:.1g}°. "
                    f"The paper's value is the state at t = {FIG5_PAPER_T:g} s: the continuous "
                    f'loop there is at {there}°, {match}; the arm is still creeping towards '
                    'the equilibrium then.')
        return (f'the paper reads "{row["paper_text"]}" off its plot; {hold}; the continuous '
                f"loop (the paper's) is off by {cont}.")
    return row['note'] or 'rounding of the printed value.'


def fig5_paper_time_state(run: CaseRun) -> list[float] | None:
    """Return the continuous loop's link angles (deg) at t = FIG5_PAPER_T.

    That is where the paper's q_inf of Fig. 5 is read: [27.2468, -42.1061] to all four
    decimals.
    """
    t = run.continuous.t
    k = int(np.argmin(np.abs(t - FIG5_PAPER_T)))
    if abs(t[k] - FIG5_PAPER_T) > 1e-9:
        return None
    return np.degrees(run.continuous.q[k]).tolist()


def worst_deviations(rows: list[dict[str, Any]], runs: dict[str, CaseRun],
                     count: int = 10) -> list[dict[str, Any]]:
    scored = []
    for row in rows:
        keys = ('deviation_sampled_rel', 'deviation_continuous_rel')
        rel = [abs(row.get(k) or 0.0) for k in keys]
        if row['kind'] != 'verdict' and max(rel) > 0:
            scored.append((max(rel), row))
    scored.sort(key=lambda s: -s[0])
    return [{'id': r['id'], 'case': r['case'], 'quantity': r['quantity'],
             'relative_deviation': score, 'why': _explain(r, runs)}
            for score, r in scored[:count]]


# --- output ------------------------------------------------------------------------------------

def _num(value: Any, unit: str = '', digits: int = 4) -> str:
    if value is None:
        return '—'
    if isinstance(value, str):
        return value
    return _minus(f'{value:.{digits}f}')


def _dev(row: dict[str, Any]) -> str:
    if row['kind'] == 'verdict':
        return 'agrees' if row['agrees'] else '**DISAGREES**'
    parts = []
    for label in ('sampled', 'continuous'):
        dev, rel = row[f'deviation_{label}'], row[f'deviation_{label}_rel']
        if dev is None:
            continue
        if abs(dev) < 1e-9:
            parts.append('0')
            continue
        txt = f'{dev:+.4g}'
        if rel is not None:
            txt += f' ({rel * 100:+.3g} %)'
        parts.append(_minus(txt))
    return ' / '.join(parts) if parts else '—'


def write_markdown(path: Path, doc: dict[str, Any]) -> None:
    dt_ms = doc['dt'] * 1e3
    out = [
        "# The paper's seven cases, reproduced",
        '',
        f'Generated by `planar_arm reproduce` in {doc["runtime_s"]:.1f} s ({doc["cpu_s"]:.1f} s '
        f'CPU). Every case runs '
        f'{doc["duration"]:g} s from q0 = [0°, 0°] to q_d = [90°, −45°] (link angles), twice:',
        '',
        f"- **sampled**: this project's loop, RK4 with the command held over each step "
        f'(zero-order hold), dt = {dt_ms:g} ms — what `planar_arm simulate` and the ROS nodes '
        'run;',
        f'- **continuous**: the law evaluated inside the ODE, scipy `solve_ivp` {ODE_METHOD}, '
        f'rtol = atol = {ODE_TOL:g}, read every {doc["reference_grid"] * 1e3:g} ms — the loop '
        'the paper simulated (contract §6).',
        '',
        'Deviation = value − paper (relative to |paper|), sampled / continuous. Hold effect = '
        'sampled − continuous. Validator rows do not simulate: their value is in the sampled '
        'column. Peaks and settle times are taken on the sample grid. Settle time: '
        f'{doc["settle_definition"]}.',
        '',
        '| case | quantity | paper (ref) | this project (sampled) | continuous | deviation | '
        'hold effect |',
        '|---|---|---|---|---|---|---|',
    ]
    for row in doc['rows']:
        unit = f' {row["unit"]}' if row['unit'] else ''
        hold = row.get('hold_effect')
        hold_text = '—' if hold is None else ('0' if hold == 0 else _minus(f'{hold:+.3g}'))
        cells = [row['case'], f'{row["quantity"]}{unit}', f'{row["paper_text"]} [{row["ref"]}]',
                 _num(row['sampled']), _num(row['continuous']), _dev(row), hold_text]
        # A literal | would split the cell.
        out.append('| ' + ' | '.join(c.replace('|', '\\|') for c in cells) + ' |')
    out += ['', '## Worst deviations', '',
            "The largest relative deviations from the paper's printed numbers (the larger of "
            'sampled and continuous), with the reason:', '']
    for w in doc['worst_deviations']:
        out.append(f'- **{w["case"]} {w["quantity"]}** ({w["relative_deviation"] * 100:.1f} %): '
                   f'{w["why"]}')
    out += ['', "## The zero-order hold's effect on the trajectories", '',
            f'max over the run of |sampled − continuous| at the sample instants (dt = {dt_ms:g} '
            'ms):', '', "| case | law | q [deg] | q' [deg/s] | u [N m] | ODE evaluations |",
            '|---|---|---|---|---|---|']
    for name, c in doc['cases'].items():
        h = c['hold_effect']
        out.append(f'| {name} | {c["law"]} | {h["q_deg"]:.3g} | {h["dq_deg_s"]:.3g} | '
                   f'{h["u_Nm"]:.3g} | {c["continuous_nfev"]} |')
    out += ['', '## Settle time by band (continuous loop)', '',
            "The last time either link angle is outside the band around q_d; the paper's "
            'values are read off its plots.', '',
            '| case | ' + ' | '.join(f'{b:g}°' for b in SETTLE_BANDS_DEG) + ' |',
            '|---|' + '---|' * len(SETTLE_BANDS_DEG)]
    for name, c in doc['cases'].items():
        cells = ['never' if t is None else f'{t:.2f} s'
                 for t in c['settle_by_band']['continuous'].values()]
        out.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    if 'fig5' in doc['cases']:
        out += ['', "## Equilibria of Fig. 5's loop (validator, beyond the paper)", '',
                "Kp (108) breaks (54a), so q_d need not be the only rest point. The validator's "
                'search in R² around q_d (a region that provably holds every rest point; '
                'angles are not wrapped), classified by the analytic linearization:', '',
                '| q (link, deg) | q (joint, deg) | is q_d | locally stable | max Re λ |',
                '|---|---|---|---|---|']
        for e in doc['fig5_equilibria']:
            stable = 'yes' if e['stable'] else 'no'
            out.append(f'| {_pair(e["q_link_deg"])} | {_pair(e["q_joint_deg"])} | '
                       f'{"yes" if e["is_desired"] else "no"} | {stable} | '
                       f'{_num(e["max_real_eigenvalue"])} |')
        q_end = np.array(doc['cases']['fig5']['sampled']['q_final_link_deg'])
        if doc['fig5_equilibria']:
            gaps = [float(np.abs(q_end - np.array(e['q_link_deg'])).max())
                    for e in doc['fig5_equilibria']]
            k = int(np.argmin(gaps))
            out += ['', f'From q0 = [0°, 0°] the sampled run ends at {_pair(q_end)}, '
                    f'{gaps[k]:.1g}° from the equilibrium '
                    f'{_pair(doc["fig5_equilibria"][k]["q_link_deg"])}; the paper gives '
                    f'q∞ = {_pair(PAPER_Q_INF_FIG5)}.', '']
    if doc['figures']:
        out += ['## Figures', '', ' '.join(f'[{n}]({n}.png)' for n in doc['cases']), '']
    path.write_text('\n'.join(out), encoding='utf-8')


def _pair(values: Sequence[float]) -> str:
    return '[' + ', '.join(_minus(f'{v:.4f}') for v in values) + ']'


def draw_figure(path: Path, name: str, run: CaseRun, dt: float) -> None:
    """Three stacked panels as in the paper's Figs. 2-8: q, q' (deg, deg/s) and U (N m)."""
    from matplotlib.figure import Figure  # optional extra; no pyplot, no global backend state

    traj, case = run.sampled, run.case
    q_d = np.degrees(case.q_desired_link)
    title, law_eq = LAW_TITLES[case.law]
    fig = Figure(figsize=(7.0, 9.0), dpi=100, layout='constrained')
    # Keep a strip at the bottom for the footnote (constrained layout ignores fig.text).
    fig.get_layout_engine().set(rect=(0.0, 0.025, 1.0, 0.975))
    axes = fig.subplots(3, 1, sharex=True)
    colors = ('tab:blue', 'tab:red')
    q, dq = np.degrees(traj.q), np.degrees(traj.dq)
    for i in range(2):
        axes[0].plot(traj.t, q[:, i], color=colors[i], label=f'$q_{i + 1}$')
        axes[0].axhline(q_d[i], color=colors[i], ls='--', lw=1.0,
                        label=f'$q_{{d{i + 1}}}$ = {q_d[i]:g}°')
        axes[1].plot(traj.t, dq[:, i], color=colors[i], label=f'$\\dot q_{i + 1}$')
        axes[2].plot(traj.t, traj.u[:, i], color=colors[i], label=f'$u_{i + 1}$')
    if run.paper.converges:
        axes[2].axhline(PAPER_U_INF, color='gray', ls=':', lw=1.0,
                        label=f'$u_\\infty$ = {PAPER_U_INF}')
    else:
        q_end = run.sampled_metrics['q_final_link_deg']
        axes[0].text(0.98, 0.65, f'$q_\\infty$ = [{q_end[0]:.4f}°, {q_end[1]:.4f}°]',
                     transform=axes[0].transAxes, ha='right', va='center',
                     bbox={'facecolor': 'white', 'edgecolor': 'none', 'alpha': 0.8})
    for ax, label, unit in zip(axes, ('(a)', '(b)', '(c)'), ('deg', 'deg/s', 'N m')):
        ax.set_ylabel(f'{label}  [{unit}]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize='small', ncol=2)
    axes[2].set_xlabel('time [s]')
    axes[2].set_xlim(traj.t[0], traj.t[-1])
    paper = run.paper
    fig.suptitle(f'Fig. {name[3:]}: {title} {law_eq}\n'
                 f'$K_p$ {paper.kp_eq}, $K_v$ {paper.kv_eq}'
                 + ('' if paper.accepted else ' — breaks (54a), run anyway'))
    h = run.hold_effect
    fig.text(0.01, 0.002, f'planar_arm_sim: RK4 + zero-order hold, dt = {dt * 1e3:g} ms; '
             f'max |sampled − continuous|: q {h["q_deg"]:.2g}°, q\' {h["dq_deg_s"]:.2g}°/s, '
             f'u {h["u_Nm"]:.2g} N m', fontsize='x-small', color='dimgray')
    fig.savefig(path)


def reproduce(out_dir: str | Path, dt: float = DEFAULT_DT, figures: bool = True,
              cases: Sequence[str] = PRESETS, duration: float = DURATION,
              quiet: bool = False) -> int:
    """Run the paper's cases, write reproduce.md / .json (and figN.png); return an exit code.

    0: written, every verdict agrees with the paper; 1: written, some verdict disagrees;
    2: bad input or the output directory cannot be written; 3: a run stopped (non-finite state).
    """
    from planar_arm_sim.tools.output import dump_json, validation_dict

    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0 < dt <= 0.1):
        raise ValueError(f'--dt must be in (0, 0.1] s; got {dt}')
    unknown = [c for c in cases if c not in PRESETS]
    if unknown or not cases:
        raise ValueError(f'cases must be among {", ".join(PRESETS)}; got {list(cases)}')
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f'planar_arm reproduce: cannot create {out}: {err}')
        return EXIT_BAD_INPUT
    start, cpu_start = time.perf_counter(), time.process_time()
    plant = ArmModel()
    runs: dict[str, CaseRun] = {}
    try:
        for name in cases:
            runs[name] = run_one(name, dt, duration, plant)
    except SimulationError as err:
        print(f'planar_arm reproduce: {name}: simulation stopped: {err}')
        return EXIT_DIVERGED
    rows = build_rows(runs, plant)
    worst = worst_deviations(rows, runs)
    fig5 = (runs['fig5'].validation.equilibria or []) if 'fig5' in runs else []
    if figures:
        for name, run in runs.items():
            draw_figure(out / f'{name}.png', name, run, dt)
    doc = {
        'dt': dt, 'duration': duration, 'reference_grid': min(dt, REFERENCE_GRID),
        'continuous': {'method': ODE_METHOD, 'rtol': ODE_TOL, 'atol': ODE_TOL},
        'settle_definition': f'last sample at which either link angle is more than '
                             f'{SETTLE_BAND_DEG:g}° from q_d '
                             f'(planar_arm_sim.arm.metrics.settle_time)',
        'converged_definition': f"|q − q_d| < {CONVERGED_DEG}° and |q'| < {CONVERGED_DEG_S}°/s "
                                'on both links at the end of the run',
        'figures': bool(figures),
        'rows': rows,
        'worst_deviations': worst,
        'fig5_equilibria': [asdict(e) for e in fig5],
        'cases': {name: {
            'law': r.case.law, 'kp': list(r.case.kp), 'kv': list(r.case.kv),
            'kp_eq': r.paper.kp_eq, 'kv_eq': r.paper.kv_eq,
            'validation': validation_dict(r.validation),
            'sampled': r.sampled_metrics, 'continuous': r.continuous_metrics,
            'hold_effect': r.hold_effect, 'settle_by_band': r.settle_by_band,
            'continuous_nfev': r.continuous_nfev,
        } for name, r in runs.items()},
    }
    doc['runtime_s'] = time.perf_counter() - start
    doc['cpu_s'] = time.process_time() - cpu_start  # wall time depends on the machine's load
    write_markdown(out / 'reproduce.md', doc)
    (out / 'reproduce.json').write_text(dump_json(doc) + '\n', encoding='utf-8')
    disagree = [r for r in rows if r['kind'] == 'verdict' and not r['agrees']]
    if not quiet:
        _headlines(out, doc, disagree)
    return EXIT_MISMATCH if disagree else EXIT_OK


def _headlines(out: Path, doc: dict[str, Any], disagree: list[dict[str, Any]]) -> None:
    rows = {r['id']: r for r in doc['rows']}
    files = ['reproduce.md', 'reproduce.json'] + (
        [f'{n}.png' for n in doc['cases']] if doc['figures'] else [])
    print(f'wrote {out}/: {", ".join(files)} ({doc["runtime_s"]:.1f} s)')
    print(f'  k_g = {rows["k_g"]["sampled"]:.4f} (paper 12.2625; eq. (6) as printed gives '
          f'{rows["k_g_eq6"]["sampled"]:.4f}), k_c = {rows["k_c"]["sampled"]:.4f} (paper 0.5)')
    verdicts = [r for r in doc['rows'] if r['kind'] == 'verdict']
    print(f'  verdicts agreeing with the paper: {len(verdicts) - len(disagree)}/{len(verdicts)}'
          + ('' if not disagree else ' - disagree: ' + ', '.join(r['id'] for r in disagree)))
    if 'fig5.q1_inf' in rows:
        q = [rows['fig5.q1_inf']['sampled'], rows['fig5.q2_inf']['sampled']]
        print(f'  fig5: q_inf = {_pair(q)} deg (paper [27.2468, −42.1061])')
    u_inf = [r['sampled'] for r in doc['rows'] if r['id'].endswith('_inf') and '.u' in r['id']]
    if u_inf:
        print(f'  u_inf over the converging cases: {min(u_inf):.4f} .. {max(u_inf):.4f} N m '
              '(paper 1.7342)')
    if doc['worst_deviations']:
        w = doc['worst_deviations'][0]
        print(f'  worst deviation: {w["case"]} {w["quantity"]} '
              f'({w["relative_deviation"] * 100:.0f} %), see reproduce.md')
