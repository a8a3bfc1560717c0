"""``make bench`` / ``planar_arm bench [--json] [--quick]``: every hot path against its floor.

Figures are measured side by side in one run, so the ratios hold on a shared, noisy machine.
One module per thing measured, and one that renders:

1. ``laws``: us per evaluation of each law and of forward_dynamics, against one 2x2 numpy solve;
2. ``offline``: sim-seconds per wall-second of ``planar_arm simulate`` (dt = 1 ms), and the wall
   time to 1e-6 rad against scipy's solve_ivp (DOP853, RK45) on the same sampled loop;
3. ``dds``: the two-process two-message ping-pong of ``pingpong`` (JointState out,
   Float64MultiArray back, the nodes' QoS) on the nodes' executor and on the
   SingleThreadedExecutor, rounds interleaved;
4. ``dds``: plant and controller as two processes in realtime at 1 kHz: achieved rate, period
   jitter, age of the applied command (the plant's own timing, from its /diagnostics);
5. ``batch``: trajectory-seconds per wall-second of closed_loop.batch at N = 1, 100, 10 000;
6. ``equilibria``: the equilibria search of one gain set, and the CLI's import;
7. ``loop``: the lockstep loop, composed and as two processes, against its two-message floors;
   the recording's slow-down and what every recording lost; realtime composed; the spread of
   rounds; scaling; a cProfile split of a composed step;
8. ``urdf``: ``simulate --urdf`` of the 6-DoF example arm against real time and ``validate
   --urdf`` of it in CPU s, each law, and what a step of that loop is made of.

The ROS sections run on ``ROS_DOMAIN_ID`` when it is set, else on a free domain the bench
claims (``planar_arm_sim.tools.localhost``); discovery stays on this machine either way.
``report`` turns the figures into the goals and BENCHMARKS.md (prose included); ``processes``
and ``common`` hold what the sections share. This module is the ``planar_arm bench`` command.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
from pathlib import Path
import tempfile
import time
from typing import Any

HELP = 'every hot path against its floor; writes BENCHMARKS.md'
SECTIONS = ('laws', 'offline', 'dds', 'loop', 'batch', 'equilibria', 'urdf')
ROS_SECTIONS = ('dds', 'loop')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--quick', action='store_true', help='short runs (< 1 min); writes '
                        'nothing unless --write')
    parser.add_argument('--json', action='store_true', help='print the figures as JSON')
    parser.add_argument('--write', metavar='FILE.md', help='the Markdown report (default: '
                        'BENCHMARKS.md, none with --quick)')
    parser.add_argument('--only', help='comma-separated sections: laws,offline,dds,loop,batch,'
                        'equilibria,urdf')
    parser.add_argument('--logs', help='directory for the output of the node processes (each '
                        'run in a new folder in it)')
    parser.add_argument('--quiet', action='store_true', help='no progress line on stderr (there '
                        'is one only on a terminal: sections done, the measurement running)')


def run(quick: bool, sections: list[str], logs: Path, quiet: bool = False) -> dict[str, Any]:
    """Measure ``sections`` (in the report's order of measuring); the figures, goals, notes.

    ``quiet``: no progress line (stderr, only on a terminal).
    """
    # deferred: `planar_arm --help` and the other commands do not import the sections
    from planar_arm_sim.tools.bench import report
    from planar_arm_sim.tools.bench.common import machine, ros_domain
    from planar_arm_sim.tools.output import Progress
    r: dict[str, Any] = {'quick': quick, 'machine': machine(),
                         'date': datetime.datetime.now().astimezone().isoformat(
                             timespec='seconds')}
    t0 = time.monotonic()
    lock = None
    try:
        if any(s in sections for s in ROS_SECTIONS):
            r['domain_id'], lock = ros_domain()
        with Progress('bench', len(sections), 'sections', quiet=quiet) as bar:
            _measure(r, quick, sections, logs, bar)
    finally:
        if lock is not None:
            lock.close()
    r['load_average_end'] = [round(x, 2) for x in os.getloadavg()]
    r['wall_s'] = time.monotonic() - t0
    r['goals'] = report.goals(r)
    r['notes'] = report.notes(r)
    return r


def _measure(r: dict[str, Any], quick: bool, sections: list[str], logs: Path, bar) -> None:
    """Run ``sections`` in the report's order of measuring; their figures go into ``r``.

    ``bar`` (an output.Progress) counts the sections; its note names the measurement running.
    """
    if 'laws' in sections:
        from planar_arm_sim.tools.bench.laws import bench_laws
        bar.note('law cost')
        r['laws'] = bench_laws(quick)
        bar.advance()
    if 'offline' in sections:
        from planar_arm_sim.tools.bench.offline import bench_offline
        bar.note('offline simulation and solve_ivp')
        r['offline'] = bench_offline(quick)
        bar.advance()
    if 'dds' in sections:
        from planar_arm_sim.tools.bench.dds import bench_dds
        r['dds'] = bench_dds(quick, logs, r['domain_id'], bar.note)
        bar.advance()
    if 'loop' in sections:
        from planar_arm_sim.tools.bench.loop import bench_loop
        r['loop'] = bench_loop(quick, logs, r['domain_id'], bar.note)
        bar.advance()
    if 'batch' in sections:
        from planar_arm_sim.tools.bench.batch import bench_batch
        bar.note('batch')
        r['batch'] = bench_batch(quick)
        bar.advance()
    if 'equilibria' in sections:
        from planar_arm_sim.tools.bench.equilibria import bench_equilibria
        bar.note('equilibria')
        r['equilibria'] = bench_equilibria(quick)
        bar.advance()
    if 'urdf' in sections:
        from planar_arm_sim.tools.bench.urdf import bench_urdf
        bar.note('URDF arm simulate and validate')
        r['urdf'] = bench_urdf(quick)
        bar.advance()


def main(args: argparse.Namespace) -> int:
    from planar_arm_sim.errors import EXIT_OK
    from planar_arm_sim.tools.bench import report
    from planar_arm_sim.core.paths import output_path
    from planar_arm_sim.tools.bench.common import log
    quick = bool(args.quick)
    write = args.write if args.write is not None else (None if quick else 'BENCHMARKS.md')
    # both outputs checked before minutes of measuring
    base = output_path(args.logs, '--logs', directory=True) if args.logs is not None else Path(
        'out/bench' if not quick else '/tmp/planar_arm_bench')
    if write is not None:
        output_path(write, '--write')
    base.mkdir(parents=True, exist_ok=True)
    # a folder of its own per run: the process logs are appended to, and the loss count reads
    # one plant summary per log
    logs = Path(tempfile.mkdtemp(prefix=time.strftime('run-%Y%m%d-%H%M%S-'), dir=base))
    sections = args.only.split(',') if args.only else list(SECTIONS)
    r = run(quick, sections, logs, quiet=args.quiet)
    if write is not None:
        Path(write).write_text(report.markdown(r), encoding='utf-8')
        log(f'wrote {write}')
    if args.json:
        print(json.dumps(r, indent=2, default=float, allow_nan=True))
    else:
        print(report.markdown(r))
    return EXIT_OK
