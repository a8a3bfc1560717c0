"""``planar_arm reproduce``: the paper's seven cases (Figs. 2-8) against every number it states.

Each case runs twice for 20 s from q0 = [0, 0] deg towards q_d = [90, -45] deg (link angles):
sampled (this project's loop, zero-order hold) and continuous (the law inside the ODE, the loop
the paper simulated); their difference is the hold's effect. Writes ``reproduce.md`` (one table
row per number the paper states), ``reproduce.json`` (the same, machine-readable) and, unless
``figures`` is false, ``figN.png`` in the style of the paper's figures. matplotlib is an
optional extra: it is imported only when drawing.

The work is split by what it does:

* :mod:`.runs`: running the cases (sampled and continuous);
* :mod:`.rows`: the table's rows, ours against the paper's numbers (``arm/paper.py``);
* :mod:`.report`: the JSON document, the Markdown and the console lines;
* :mod:`.figures`: the figures (drawn by :mod:`planar_arm_sim.tools.figures`, shared with analyze).

Importing this package is light (no scipy, no matplotlib): ``planar_arm`` imports it to build its
parser; the work's modules load when :func:`reproduce` runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time
from typing import Any, Sequence

from planar_arm_sim.arm.integrate import SimulationError, step_count
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.paper import DURATION, PRESETS
from planar_arm_sim.controllers.numbers import real
from planar_arm_sim.core.paths import output_path
from planar_arm_sim.errors import (
    EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_MISMATCH, EXIT_OK, OutputPathError)
from planar_arm_sim.limits import DEFAULT_DT
from planar_arm_sim.tools.arguments import dt_refusal
from planar_arm_sim.tools.output import Progress

__all__ = ['HELP', 'add_arguments', 'main', 'reproduce', 'run_one', 'continuous_run']
_FROM_RUNS = ('run_one', 'continuous_run', 'CaseRun')

HELP = 'the seven paper cases: table and figures'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--out', default='out/reproduce', help='output directory')
    parser.add_argument('--dt', type=real, default=DEFAULT_DT)
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    parser.add_argument('--quiet', action='store_true',
                        help='no progress line on stderr (there is one only on a terminal)')


def main(args: argparse.Namespace) -> int:
    return reproduce(args.out, dt=args.dt, figures=not args.no_figures, quiet=args.quiet)


def _check(dt: float, cases: Sequence[str], duration: float) -> None:
    reason = dt_refusal(dt)
    if reason:
        raise ValueError(reason)
    unknown = [c for c in cases if c not in PRESETS]
    if unknown or not cases:
        raise ValueError(f'cases must be among {", ".join(PRESETS)}; got {list(cases)}')
    step_count(duration, dt, "the cases' duration", '--dt')


def reproduce(out_dir: str | Path, dt: float = DEFAULT_DT, figures: bool = True,
              cases: Sequence[str] = PRESETS, duration: float = DURATION,
              headlines: bool = True, quiet: bool = False) -> int:
    """Run the paper's cases, write reproduce.md / .json (and figN.png); return an exit code.

    0: written, every verdict agrees with the paper; 1: written, some verdict disagrees;
    2: bad input or the output directory cannot be written; 3: a run stopped (non-finite state).
    ``headlines``: print the summary lines (stdout); ``quiet``: no progress line (stderr, only
    on a terminal: cases done, elapsed, ETA).
    """
    from planar_arm_sim.tools.reproduce import report
    from planar_arm_sim.tools.reproduce.rows import build_rows, worst_deviations
    from planar_arm_sim.tools.reproduce.runs import run_one

    _check(dt, cases, duration)
    try:  # before any run: a directory that cannot be made is known at once
        out = output_path(str(out_dir), '--out', directory=True)
        out.mkdir(parents=True, exist_ok=True)
    except (OutputPathError, OSError) as err:
        print(f'planar_arm reproduce: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    start, cpu_start = time.perf_counter(), time.process_time()
    plant = ArmModel()
    runs = {}
    stopped = None
    with Progress('reproduce', len(cases), 'cases', quiet=quiet) as bar:
        try:
            for name in cases:
                bar.note(name)
                runs[name] = run_one(name, dt, duration, plant)
                bar.advance()
        except SimulationError as err:
            stopped = f'planar_arm reproduce: {name}: simulation stopped: {err}'
        if stopped is None and figures:
            from planar_arm_sim.tools.reproduce.figures import draw_figure
            bar.note('figures')
            for name, run in runs.items():
                draw_figure(out / f'{name}.png', name, run, dt)
    if stopped is not None:  # printed once the progress line is gone
        print(stopped)
        return EXIT_DIVERGED
    rows = build_rows(runs, plant)
    worst = worst_deviations(rows, runs)
    doc = report.document(runs, rows, worst, dt, duration, figures)
    doc['runtime_s'] = time.perf_counter() - start
    doc['cpu_s'] = time.process_time() - cpu_start  # wall time depends on the machine's load
    report.write_markdown(out / 'reproduce.md', doc)
    report.write_json(out / 'reproduce.json', doc)
    disagree = [r for r in rows if r['kind'] == 'verdict' and not r['agrees']]
    if headlines:
        report.headlines(out, doc, disagree)
    return EXIT_MISMATCH if disagree else EXIT_OK


def __getattr__(name: str) -> Any:
    # run_one, continuous_run, CaseRun: loaded from .runs (scipy) on first use.
    if name in _FROM_RUNS:
        from planar_arm_sim.tools.reproduce import runs
        return getattr(runs, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
