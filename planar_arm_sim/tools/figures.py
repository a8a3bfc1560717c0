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
# joints 3, 4, ... of a longer arm (tab:green marks the settle time)
MORE_COLORS = ('tab:purple', 'tab:orange', 'tab:brown', 'tab:pink', 'tab:olive', 'tab:cyan',
               'tab:gray')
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


def color(i: int) -> str:
    """Return the colour of link or joint ``i`` (from 0)."""
    palette = COLORS + MORE_COLORS
    return palette[i % len(palette)]


def setpoint_line(ax: Any, i: int, value: float, name: str | None = None) -> None:
    """Link ``i``'s constant set-point (deg) as a dashed line in its colour.

    ``name``: a joint's name for the label (default the paper's q_d1, q_d2).
    """
    label = f'$q_{{d{i + 1}}}$' if name is None else f'{name} $q_d$'
    ax.axhline(value, color=color(i), ls='--', lw=1.0, label=f'{label} = {value:g}°')


def plot_states(axes: Sequence[Any], t: np.ndarray, q_deg: np.ndarray, dq_deg: np.ndarray,
                u: np.ndarray, q_d_deg: Sequence[float] | None = None,
                names: Sequence[str] | None = None) -> None:
    """Draw every link's q, q' and u (one colour per link); with ``q_d_deg``, q_d dashed.

    ``names``: the joints' names for the labels (an arm in joint angles; default the paper's
    links q_1, q_2).
    """
    for i in range(q_deg.shape[1]):
        if names is None:
            labels = (f'$q_{i + 1}$', f'$\\dot q_{i + 1}$', f'$u_{i + 1}$')
        else:
            labels = (names[i], f"{names[i]}'", f'{names[i]} u')
        axes[0].plot(t, q_deg[:, i], color=color(i), label=labels[0])
        if q_d_deg is not None:
            setpoint_line(axes[0], i, q_d_deg[i], None if names is None else names[i])
        axes[1].plot(t, dq_deg[:, i], color=color(i), label=labels[1])
        axes[2].plot(t, u[:, i], color=color(i), label=labels[2])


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
