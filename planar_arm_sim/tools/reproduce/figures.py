"""``planar_arm reproduce``'s figures: each case's sampled run as the paper draws Figs. 2-8."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planar_arm_sim.arm.paper import LAW_TITLES, U_INF
from planar_arm_sim.tools import figures
from planar_arm_sim.tools.reproduce.runs import CaseRun


def draw_figure(path: Path, name: str, run: CaseRun, dt: float) -> None:
    """Three stacked panels as in the paper's Figs. 2-8: q, q' (deg, deg/s) and U (N m)."""
    traj, paper = run.sampled, run.paper
    fig, axes = figures.three_panels(footnote=True)
    figures.plot_states(axes, traj.t, np.degrees(traj.q), np.degrees(traj.dq), traj.u,
                        q_d_deg=np.degrees(run.case.q_desired_link))
    if paper.converges:
        axes[2].axhline(U_INF, color='gray', ls=':', lw=1.0, label=f'$u_\\infty$ = {U_INF}')
    else:
        q_end = run.sampled_metrics['q_final_link_deg']
        axes[0].text(0.98, 0.65, f'$q_\\infty$ = [{q_end[0]:.4f}°, {q_end[1]:.4f}°]',
                     transform=axes[0].transAxes, ha='right', va='center',
                     bbox={'facecolor': 'white', 'edgecolor': 'none', 'alpha': 0.8})
    figures.finish(axes, traj.t, 'time [s]')
    title, law_eq = LAW_TITLES[run.case.law]
    fig.suptitle(f'Fig. {name[3:]}: {title} {law_eq}\n'
                 f'$K_p$ {paper.kp_eq}, $K_v$ {paper.kv_eq}'
                 + ('' if paper.accepted else ' — breaks (54a), run anyway'))
    h = run.hold_effect
    fig.text(0.01, 0.002, f'planar_arm_sim: RK4 + zero-order hold, dt = {dt * 1e3:g} ms; '
             f'max |sampled − continuous|: q {h["q_deg"]:.2g}°, q\' {h["dq_deg_s"]:.2g}°/s, '
             f'u {h["u_Nm"]:.2g} N m', fontsize='x-small', color='dimgray')
    figures.save(fig, path)
