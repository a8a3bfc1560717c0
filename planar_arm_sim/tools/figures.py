"""The figure of a run, as in the paper's Figs. 2-8: q, q' (deg, deg/s) and U (N m) against t.

One helper for ``planar_arm reproduce`` (the paper's cases) and ``planar_arm analyze --plot`` (a
recorded run). matplotlib is an optional extra, imported only when a figure is drawn; each figure
gets its own Agg canvas (no pyplot, no global backend state).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

COLORS = ('tab:blue', 'tab:red')  # link 1, link 2
PANELS = (('(a)', 'deg'), ('(b)', 'deg/s'), ('(c)', 'N m'))
FIGSIZE, DPI = (7.0, 9.0), 100
# The strip kept free at the bottom for a footnote (constrained layout ignores fig.text).
FOOTNOTE_RECT = (0.0, 0.025, 1.0, 0.975)  # left, bottom, width, height


def three_panels(footnote: bool = False) -> tuple[Any, Sequence[Any]]:
    """Return a new figure with the three stacked panels (shared time axis) and its axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE, dpi=DPI, layout='constrained')
    FigureCanvasAgg(fig)
    if footnote:
        fig.get_layout_engine().set(rect=FOOTNOTE_RECT)
    return fig, fig.subplots(3, 1, sharex=True)


def setpoint_line(ax: Any, i: int, value: float) -> None:
    """Link ``i``'s constant set-point (deg) as a dashed line in its colour."""
    ax.axhline(value, color=COLORS[i], ls='--', lw=1.0, label=f'$q_{{d{i + 1}}}$ = {value:g}°')


def plot_states(axes: Sequence[Any], t: np.ndarray, q_deg: np.ndarray, dq_deg: np.ndarray,
                u: np.ndarray, q_d_deg: Sequence[float] | None = None) -> None:
    """Draw both links' q, q' and u (one colour per link); with ``q_d_deg``, q_d dashed."""
    for i in range(2):
        axes[0].plot(t, q_deg[:, i], color=COLORS[i], label=f'$q_{i + 1}$')
        if q_d_deg is not None:
            setpoint_line(axes[0], i, q_d_deg[i])
        axes[1].plot(t, dq_deg[:, i], color=COLORS[i], label=f'$\\dot q_{i + 1}$')
        axes[2].plot(t, u[:, i], color=COLORS[i], label=f'$u_{i + 1}$')


def finish(axes: Sequence[Any], t: np.ndarray, xlabel: str) -> None:
    """Axis labels, grids, legends and the time span."""
    for ax, (label, unit) in zip(axes, PANELS):
        ax.set_ylabel(f'{label}  [{unit}]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize='small', ncol=2)
    axes[2].set_xlabel(xlabel)
    if t[-1] > t[0]:
        axes[2].set_xlim(t[0], t[-1])


def save(fig: Any, path: str | Path) -> None:
    fig.savefig(path)
