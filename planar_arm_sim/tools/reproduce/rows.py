"""The rows of ``planar_arm reproduce``'s table: each number the paper prints, against ours.

The paper's numbers come from :mod:`planar_arm_sim.arm.paper`; a row holds the paper's value and
words, where the paper prints it, the sampled and continuous values and their deviations. A
``verdict`` row compares words (accepted / refused, yes / no) instead of numbers.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from planar_arm_sim.arm.integrate import Trajectory
from planar_arm_sim.arm.metrics import SETTLE_BAND_DEG
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.paper import (EIGENVALUES, FIG5_PAPER_T, K_C, K_G, KV_BOUNDS, PEAKS,
                                      Q_INF_FIG5, QD_LINK_DEG, SETTLE, U_INF)
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.controllers.conditions import validate, ValidationResult
from planar_arm_sim.tools.reproduce.runs import CaseRun, gains

# "reaches q_d": the state at t = 20 s is this close to (q_d, 0).
CONVERGED_DEG, CONVERGED_DEG_S = 0.01, 0.01
PEAK_LABELS = {'dq1_max': ("q1' max", 'deg/s'), 'dq2_min': ("q2' min", 'deg/s'),
               'u1_max': ('u1 max', 'N m'), 'u2_min': ('u2 min', 'N m'),
               'u2_max': ('u2 max', 'N m')}
Row = dict[str, Any]


# --- text --------------------------------------------------------------------------------------

def minus(text: str) -> str:
    """Replace each hyphen-minus by the typographic minus sign."""
    return text.replace('-', '−')


def num(value: Any, digits: int = 4) -> str:
    if value is None:
        return '—'
    if isinstance(value, str):
        return value
    return minus(f'{value:.{digits}f}')


def pair(values: Sequence[float]) -> str:
    return '[' + ', '.join(minus(f'{v:.4f}') for v in values) + ']'


# --- one row -----------------------------------------------------------------------------------

def make_row(rid: str, case: str, quantity: str, paper: Any, paper_text: str, ref: str,
             sampled: Any, continuous: Any = None, unit: str = '', kind: str = 'simulation',
             note: str = '') -> Row:
    out = {'id': rid, 'case': case, 'quantity': quantity, 'unit': unit, 'kind': kind,
           'paper': paper, 'paper_text': paper_text, 'ref': ref,
           'sampled': sampled, 'continuous': continuous, 'note': note}
    if kind == 'verdict':
        out['agrees'] = bool(sampled == paper and (continuous is None or continuous == paper))
        return out
    for label, value in (('sampled', sampled), ('continuous', continuous)):
        if value is None:
            out[f'deviation_{label}'] = out[f'deviation_{label}_rel'] = None
            continue
        dev = float(value) - float(paper)
        out[f'deviation_{label}'] = dev
        out[f'deviation_{label}_rel'] = dev / abs(paper) if paper else None
    out['hold_effect'] = (float(sampled) - float(continuous)
                          if sampled is not None and continuous is not None else None)
    return out


def _verdict(accepted: bool) -> str:
    return 'accepted' if accepted else 'refused'


def _yes(flag: bool) -> str:
    return 'yes' if flag else 'no'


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


# --- the rows of each kind ---------------------------------------------------------------------

def constant_rows(v: ValidationResult) -> list[Row]:
    """k_g (106), also by eq. (6) as printed, and k_c (110): the same for every case."""
    return [
        make_row('k_g', 'all', 'k_g (Lipschitz constant of G)', K_G, f'{K_G:g}', '(106)', v.k_g,
                 kind='validator', note=v.k_g_method),
        make_row('k_g_eq6', 'all', 'k_g by eq. (6) as printed', K_G, f'{K_G:g}',
                 '(106) "according to (6)"', v.k_g_eq6, kind='validator',
                 note='eq. (6), n·max|∂G_i/∂q_j|, gives twice (106): an erratum '
                      '(contract §3); the validator uses the exact eq. (7) value'),
        make_row('k_c', 'all', 'k_c (eq. 94)', K_C, f'{K_C:g}', '(110)', v.k_c, kind='validator',
                 note=v.k_c_method),
    ]


def gain_rows(name: str, res: ValidationResult) -> list[Row]:
    """Rows for the eigenvalues of Kp, Kv and the Kv bound of (100b) printed for ``name``."""
    rows = []
    for case, mat, values, ref in EIGENVALUES:
        if case != name:
            continue
        eig = res.kp_eigenvalues if mat == 'kp' else res.kv_eigenvalues
        label = 'Kp' if mat == 'kp' else 'Kv'
        for which, k in (('λmin', 0), ('λmax', 1)):
            rows.append(make_row(f'{name}.{mat}_eig{k}', name, f'{which}({label})', values[k],
                                 num(values[k]), ref, eig[k], kind='validator'))
    for case, bound, ref in KV_BOUNDS:
        if case == name:
            rows.append(make_row(f'{name}.kv_bound', name, 'Kv bound of (100b): Kv < b·I, b',
                                 bound, num(bound), ref, res.kv_bound, kind='validator'))
    return rows


def verdict_rows(name: str, run: CaseRun, plant: ArmModel) -> list[Row]:
    """Rows for the validator's verdict on the case (fig8: also on (105)'s gains under (71))."""
    res, paper = run.validation, run.paper
    eqs = sorted({c.equation for c in res.checks}, key=lambda e: (len(e), e))
    rows = [make_row(f'{name}.verdict', name, f'validator verdict for {run.case.law}',
                     _verdict(paper.accepted), _verdict(paper.accepted), f'eq. ({", ".join(eqs)})',
                     _verdict(res.accepted), kind='verdict', note=res.reason)]
    if name == 'fig8':
        r105 = validate('augmented_pd', *gains(load_case('fig3')), plant)
        rows.append(make_row('fig8.verdict_105', name, '(105) gains under augmented_pd', 'refused',
                             'refused ("(112) was not verified")', 'text before (114)',
                             _verdict(r105.accepted), kind='verdict', note=r105.reason))
    return rows


def end_rows(name: str, run: CaseRun) -> list[Row]:
    """Whether the run reaches q_d, and where it ends (q, u; fig5: q_inf)."""
    ms, mc, paper = run.sampled_metrics, run.continuous_metrics, run.paper
    t_end = ms['t_final']
    rows = [make_row(f'{name}.converges', name,
                     f"reaches q_d (|q − q_d| < {CONVERGED_DEG}°, |q'| < "
                     f'{CONVERGED_DEG_S}°/s at t = {t_end:g} s)',
                     _yes(paper.converges), _yes(paper.converges), f'Fig. {name[3:]}',
                     _yes(_converged(ms)), _yes(_converged(mc)), kind='verdict')]
    if not paper.converges:
        return rows + _fig5_rows(name, run)
    for i, qd in enumerate(QD_LINK_DEG):
        rows.append(make_row(f'{name}.q{i + 1}_final', name, f'q{i + 1}(t = {t_end:g} s)',
                             qd, minus(f'{qd:g} (q_d)'), '(102)',
                             ms['q_final_link_deg'][i], mc['q_final_link_deg'][i], 'deg'))
    for i in range(2):
        rows.append(make_row(f'{name}.u{i + 1}_inf', name, f'u{i + 1}(t = {t_end:g} s)',
                             U_INF, f'{U_INF:g}', f'Fig. {name[3:]}(c) text, Discussion',
                             ms['u_final'][i], mc['u_final'][i], 'N m'))
    return rows


def _fig5_rows(name: str, run: CaseRun) -> list[Row]:
    """q_inf of the case that misses q_d: the state at the end, and the validator's equilibrium."""
    ms, mc = run.sampled_metrics, run.continuous_metrics
    t_end = ms['t_final']
    rows = [make_row(f'{name}.q{i + 1}_inf', name, f'q∞{i + 1} (state at t = {t_end:g} s)', qinf,
                     num(qinf), 'text after Fig. 5',
                     ms['q_final_link_deg'][i], mc['q_final_link_deg'][i], 'deg')
            for i, qinf in enumerate(Q_INF_FIG5)]
    stable = [e for e in run.validation.equilibria or [] if e.stable and not e.is_desired]
    near = min(stable, key=lambda e: float(np.abs(
        np.array(e.q_link_deg) - np.array(Q_INF_FIG5)).max()), default=None)
    rows += [make_row(f'{name}.q{i + 1}_inf_equilibrium', name,
                      f'q∞{i + 1} (stable equilibrium, validator)', qinf, num(qinf),
                      'text after Fig. 5', None if near is None else near.q_link_deg[i],
                      kind='validator', unit='deg')
             for i, qinf in enumerate(Q_INF_FIG5)]
    return rows


def peak_rows(name: str, run: CaseRun) -> list[Row]:
    """Rows for the peaks of q' and u the paper reads off its plot of ``name``."""
    rows = []
    for key, field, i, value, words in PEAKS.get(name, []):
        label, unit = PEAK_LABELS[key]
        at_t0 = _extreme_at_start(run.sampled, field, i)
        note = ('this extreme is the command at t = 0, U = D⁻¹(G(q0) + Kp(q0 − q_d)), '
                'the same in both loops' if at_t0 else '')
        rows.append(make_row(f'{name}.{key}', name, label, value, words,
                             f'text on Fig. {name[3:]}', run.sampled_metrics[field][i],
                             run.continuous_metrics[field][i], unit, note=note))
    return rows


def settle_rows(name: str, run: CaseRun) -> list[Row]:
    """Rows for the settle times the paper states for ``name`` (section and Discussion)."""
    rows = []
    for case, value, words, where in SETTLE:
        if case == name:
            tag = 'discussion' if where.startswith('Discussion') else 'section'
            rows.append(make_row(f'{name}.settle_{tag}', name,
                                 f'settle time ({SETTLE_BAND_DEG:g}° band)', value, words, where,
                                 run.sampled_metrics['settle_time_s'],
                                 run.continuous_metrics['settle_time_s'], 's'))
    return rows


def build_rows(runs: dict[str, CaseRun], plant: ArmModel) -> list[Row]:
    """Every row of the table: the constants, then each case's rows in the paper's order."""
    rows = constant_rows(next(iter(runs.values())).validation)
    for name, run in runs.items():
        rows += gain_rows(name, run.validation)
        rows += verdict_rows(name, run, plant)
        rows += end_rows(name, run)
        rows += peak_rows(name, run)
        rows += settle_rows(name, run)
    return rows


# --- the worst deviations, explained -----------------------------------------------------------

def _explain_settle(row: Row, run: CaseRun) -> str:
    bands = run.settle_by_band['continuous']
    listed = ', '.join(f'{b}°: {"never" if t is None else f"{t:.2f} s"}'
                       for b, t in bands.items())
    timed = {b: t for b, t in bands.items() if t is not None}
    closest = min(timed, key=lambda b: abs(timed[b] - row['paper']), default=None)
    near = '' if closest is None else (
        f'; the {closest}° band comes closest to the paper\'s {row["paper"]:g} s')
    return ('the paper does not define "stabilized" and judges it by eye; ours is the last '
            f'time either link is outside a {SETTLE_BAND_DEG:g}° band around q_d. '
            f'Continuous loop by band: {listed}{near}.')


def _explain_fig5(row: Row, run: CaseRun) -> str:
    i = int(row['id'][len('fig5.q')]) - 1
    eq = [e.q_link_deg[i] for e in run.validation.equilibria or []
          if e.stable and not e.is_desired]
    gap = min((abs(row['sampled'] - e) for e in eq), default=math.nan)
    at = fig5_paper_time_state(run)
    if at is None:
        return f"our final state equals the validator's exact equilibrium to {gap:.1g}°."
    same = round(at[i], 4) == round(row['paper'], 4)
    there = minus(f'{at[i]:.4f}')
    off = minus(f"{at[i] - row['paper']:+.4f}")
    match = 'the printed value to all four decimals' if same else \
        f'{off}° from the printed value'
    return (f"our final state equals the validator's exact equilibrium to {gap:.1g}°. "
            f"The paper's value is the state at t = {FIG5_PAPER_T:g} s: the continuous "
            f'loop there is at {there}°, {match}; the arm is still creeping towards '
            'the equilibrium then.')


def _explain(row: Row, runs: dict[str, CaseRun]) -> str:
    """Why a row deviates from the paper, in one sentence or two."""
    rid = row['id']
    if rid == 'k_g_eq6':
        return row['note'] + '.'
    if '.settle_' in rid:
        return _explain_settle(row, runs[row['case']])
    if row['note'].startswith('this extreme is the command at t = 0'):
        return (f'{row["note"]}, exactly {num(row["sampled"])} N m: the paper\'s '
                f'"{row["paper_text"]}" is a read-off from its plot.')
    if row['kind'] == 'simulation' and row.get('hold_effect') is not None:
        if rid.startswith('fig5.q'):
            return _explain_fig5(row, runs['fig5'])
        shift = minus(f'{row["hold_effect"]:+.3g}')
        cont = minus(f'{row["deviation_continuous_rel"] * 100:+.1f} %')
        return (f'the paper reads "{row["paper_text"]}" off its plot; the zero-order hold '
                f'shifts it by {shift} {row["unit"]}; the continuous loop (the paper\'s) is off '
                f'by {cont}.')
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


def worst_deviations(rows: list[Row], runs: dict[str, CaseRun], count: int = 10) -> list[Row]:
    """Return the ``count`` rows furthest from the paper (relative), each with the reason."""
    scored = []
    for r in rows:
        keys = ('deviation_sampled_rel', 'deviation_continuous_rel')
        rel = [abs(r.get(k) or 0.0) for k in keys]
        if r['kind'] != 'verdict' and max(rel) > 0:
            scored.append((max(rel), r))
    scored.sort(key=lambda s: -s[0])
    return [{'id': r['id'], 'case': r['case'], 'quantity': r['quantity'],
             'relative_deviation': score, 'why': _explain(r, runs)}
            for score, r in scored[:count]]
