"""``planar_arm sweep``: a grid of gains through the validator and the batch simulator.

For each gain set the map says whether the validator accepts it (the paper's sufficient
conditions, contract §3) and whether the closed loop actually converges to q_d (a simulation), so
it shows how conservative each condition is. The grid spans the two diagonal entries of Kp
(``--kp-grid``) or of Kv (``--kv-grid``); the other entries stay at the base gains. Output: a
CSV (one row per gain set) and a PNG heat map. ``--workers N`` runs the grid's chunks in N local
processes; ``--scheduler ADDRESS`` on a dask.distributed cluster (the optional ``dask`` extra).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import json
import math
from pathlib import Path
import time
from typing import Any, Callable, Iterable

import numpy as np

from planar_arm_sim.arm.integrate import step_count
from planar_arm_sim.closed_loop.batch import GainBatch, simulate_batch
from planar_arm_sim.controllers.conditions import validate
from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.controllers.numbers import (
    integer, parse_float, parse_int, parse_matrix, parse_vector, real)
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.arm.paper import DURATION, LAW_PRESETS
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.errors import exact
from planar_arm_sim.core.paths import output_path
from planar_arm_sim.limits import DEFAULT_DT, DEFAULT_VELOCITY_BOUND, MAX_DURATION, MAX_GAIN
from planar_arm_sim.tools.arguments import angles_deg, check_velocity_bound, dt_refusal
from planar_arm_sim.tools.output import Progress

CHUNK = 4096  # gain sets per task: one batch block
# Outcome of a simulation: at q_d (within tolerance) by the end; still closing in on it (the
# error at the end below half the error at mid-run: slow, not stuck); neither (another
# equilibrium, a cycle, divergence, or too slow for the run).
CONVERGED, APPROACHING, NOT_CONVERGING = 2, 1, 0
# (accepted, outcome) -> the key of the JSON counts, the label ({run}: the run length), colour.
# The validator's verdict and the simulation's are said apart: "refused by the validator" is
# the conditions; "not settled within the run" is what a simulation of that length showed.
CATEGORIES = (
    ((True, CONVERGED), 'accepted_converges',
     'accepted, at q_d by the end of the run ({run})', '#2ca02c'),
    ((True, APPROACHING), 'accepted_approaching',
     'accepted, still approaching q_d at the end of the run ({run})', '#98df8a'),
    ((False, CONVERGED), 'refused_converges',
     'refused by the validator, at q_d by the end of the run ({run}): conservative', '#f2c14e'),
    ((False, APPROACHING), 'refused_approaching',
     'refused by the validator, still approaching q_d at the end of the run ({run})',
     '#fbe3a6'),
    ((False, NOT_CONVERGING), 'refused_not_settled',
     'refused by the validator, not settled within the run ({run})', '#9e9e9e'),
    ((True, NOT_CONVERGING), 'accepted_not_settled',
     'accepted, not settled within the run ({run})', '#d62728'),
)


def category_label(label: str, duration: float) -> str:
    """Return a CATEGORIES label with the run length, e.g. 'not settled within the run (3 s)'."""
    return label.format(run=f'{duration:g} s')


def parse_grid(text: str, label: str) -> tuple[np.ndarray, np.ndarray]:
    """'A:B:N' (both axes) or 'A:B:N,C:D:M' (x then y) -> the axes' values."""
    parts = [p.strip() for p in str(text).split(',')]
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2:
        raise ValueError(f'{label}: expected START:STOP:NUM or X0:X1:NX,Y0:Y1:NY; got {text!r}')
    axes = []
    for part in parts:
        fields = part.split(':')
        if len(fields) != 3:
            raise ValueError(f'{label}: {part!r} is not START:STOP:NUM (two numbers and a '
                             'count)')
        where = f'{label}: {part!r} is not START:STOP:NUM:'
        start, stop = (parse_float(x, f'{where} {name}', ValueError)
                       for x, name in zip(fields, ('START', 'STOP')))
        num = parse_int(fields[2], f'{where} NUM', ValueError)
        if not (math.isfinite(start) and math.isfinite(stop)) or not 1 <= num <= 1000:
            raise ValueError(f'{label}: {part!r} needs finite bounds and 1 <= NUM <= 1000')
        axes.append(np.linspace(start, stop, num))
    return axes[0], axes[1]


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """What a sweep runs: the grid over one gain's diagonal, and the case of every gain set.

    Kp (or Kv, ``axis``) = the base gain with its (1, 1) entry from ``xs`` and its (2, 2) entry
    from ``ys``; every other entry stays at the base. Angles are link angles, rad.
    """

    law: str
    kp: np.ndarray  # base gains, 2x2
    kv: np.ndarray
    axis: str  # 'kp' or 'kv': whose diagonal the grid spans
    xs: np.ndarray  # entry (1, 1)
    ys: np.ndarray  # entry (2, 2)
    q0: np.ndarray
    q_desired: np.ndarray
    duration: float
    dt: float = DEFAULT_DT
    model: ArmModel = field(default_factory=ArmModel)
    velocity_bound: float = DEFAULT_VELOCITY_BOUND  # for k_c of eq. (94)
    tol_deg: float = 0.1  # converged: |q - q_d| (deg) and |q'| (deg/s) within this at the end

    def __post_init__(self) -> None:
        if self.axis not in ('kp', 'kv'):
            raise ValueError(f'axis must be kp or kv; got {self.axis!r}')
        for name in ('xs', 'ys'):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))

    @property
    def points(self) -> int:
        return len(self.xs) * len(self.ys)

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Kp and Kv of every grid point, (N, 2, 2) each, N = len(ys) * len(xs), x fastest."""
        gx, gy = np.meshgrid(self.xs, self.ys)  # rows: y, columns: x
        kp = np.broadcast_to(self.kp, (gx.size, 2, 2)).copy()
        kv = np.broadcast_to(self.kv, (gx.size, 2, 2)).copy()
        grid = kp if self.axis == 'kp' else kv
        grid[:, 0, 0], grid[:, 1, 1] = gx.ravel(), gy.ravel()
        return kp, kv


@dataclass
class SweepResult:
    spec: SweepSpec
    kp: np.ndarray  # (N, 2, 2), as SweepSpec.gains
    kv: np.ndarray
    accepted: np.ndarray
    outcome: np.ndarray  # CONVERGED, APPROACHING or NOT_CONVERGING per gain set
    diverged: np.ndarray
    final_error_deg: np.ndarray
    settle_time_s: np.ndarray
    reasons: list[str]
    wall_s: float

    # the spec's fields that the summary, the CSV and the map name
    law = property(lambda self: self.spec.law)
    axis = property(lambda self: self.spec.axis)
    xs = property(lambda self: self.spec.xs)
    ys = property(lambda self: self.spec.ys)
    duration = property(lambda self: self.spec.duration)
    dt = property(lambda self: self.spec.dt)
    tol_deg = property(lambda self: self.spec.tol_deg)

    @property
    def converged(self) -> np.ndarray:
        return self.outcome == CONVERGED

    def counts(self) -> dict[str, int]:
        """Gain sets per category, by the categories' keys."""
        return {key: int(np.sum((self.accepted == a) & (self.outcome == o)))
                for (a, o), key, _, _ in CATEGORIES}

    def labels(self) -> dict[str, str]:
        """Each category's words, with this sweep's run length."""
        return {key: category_label(label, self.duration) for _, key, label, _ in CATEGORIES}

    def summary(self) -> dict[str, Any]:
        conv = int(self.converged.sum())
        refused_conv = int(np.sum(~self.accepted & self.converged))
        return {'law': self.law, 'axis': self.axis, 'points': len(self.accepted),
                'accepted': int(self.accepted.sum()), 'converged': conv,
                'approaching': int(np.sum(self.outcome == APPROACHING)),
                'diverged': int(self.diverged.sum()), 'counts': self.counts(),
                'labels': self.labels(),
                'refused_share_of_converging': refused_conv / conv if conv else None,
                'duration_s': self.duration, 'dt': self.dt, 'tol_deg': self.tol_deg,
                'wall_s': self.wall_s}


def run_chunk(task: dict[str, Any]) -> dict[str, Any]:
    """One chunk of the grid through the batch simulator (what workers run; picklable I/O)."""
    model = ArmModel(**task['model'])
    gains = GainBatch.build(task['law'], task['kp'], task['kv'], task['q_desired'], model)
    mid = int(round(task['duration'] / task['dt'])) // 2
    res = simulate_batch(model, gains, task['q0'], task['dq0'], task['duration'], task['dt'],
                         progress=task.get('progress'), checkpoints=[mid])
    err = np.degrees(res.final_error(gains.q_desired))
    mid_err = np.degrees(np.abs(res.q_at(mid) - gains.q_desired).max(axis=1))
    speed = np.degrees(np.abs(res.dq).max(axis=1))
    return {'start': task['start'], 'final_error_deg': err, 'mid_error_deg': mid_err,
            'final_speed_deg_s': speed, 'diverged': res.diverged | ~res.valid,
            'settle_time_s': res.settle_time}


def _tasks(spec: SweepSpec, kp: np.ndarray, kv: np.ndarray, chunk: int) -> list[dict[str, Any]]:
    return [{'start': i, 'law': spec.law, 'kp': kp[i:i + chunk], 'kv': kv[i:i + chunk],
             'q_desired': spec.q_desired, 'q0': spec.q0, 'dq0': np.zeros(2),
             'duration': spec.duration, 'dt': spec.dt, 'model': spec.model.to_dict()}
            for i in range(0, len(kp), chunk)]


def _map_local(tasks: list[dict[str, Any]], workers: int,
               progress: Callable[[float, float], None]) -> Iterable[dict[str, Any]]:
    if workers <= 1:
        steps_done = 0
        for task in tasks:
            n = len(task['kp'])
            base = steps_done

            def tick(done: int, total: int, base: int = base, n: int = n) -> None:
                progress(base + n * done / max(total, 1), sum(len(t['kp']) for t in tasks))
            yield run_chunk({**task, 'progress': tick})
            steps_done += n
        return
    import multiprocessing
    # spawn: a clean interpreter per worker, whatever threads this process holds.
    with multiprocessing.get_context('spawn').Pool(workers) as pool:
        done = 0
        total = sum(len(t['kp']) for t in tasks)
        for out in pool.imap_unordered(run_chunk, tasks):
            done += len(out['final_error_deg'])
            progress(done, total)
            yield out


def _map_dask(tasks: list[dict[str, Any]], address: str,
              progress: Callable[[float, float], None]) -> Iterable[dict[str, Any]]:
    try:
        from distributed import as_completed, Client
    except ImportError:
        raise ValueError('--scheduler needs dask.distributed: pip install "dask[distributed]" '
                         '(the optional extra)') from None
    with Client(address, timeout='30s') as client:
        futures = client.map(run_chunk, tasks, pure=False)
        done = 0
        total = sum(len(t['kp']) for t in tasks)
        for fut in as_completed(futures):
            out = fut.result()
            done += len(out['final_error_deg'])
            progress(done, total)
            yield out


def run_sweep(spec: SweepSpec, workers: int = 1, scheduler: str | None = None,
              chunk: int = CHUNK, progress: Callable[[float, float], None] | None = None
              ) -> SweepResult:
    """Run every gain set of the grid: whether the validator accepts it, whether it converges.

    ``workers`` local processes, or a dask.distributed ``scheduler``; ``chunk`` gain sets per
    task; ``progress(done, total)`` as gain sets finish.
    """
    t0 = time.monotonic()
    kp, kv = spec.gains()
    accepted, reasons = _verdicts(spec, kp, kv)
    tasks = _tasks(spec, kp, kv, chunk)
    progress = progress or (lambda done, total: None)
    stream = (_map_dask(tasks, scheduler, progress) if scheduler
              else _map_local(tasks, workers, progress))
    runs = _gather(stream, len(kp))
    return SweepResult(spec, kp, kv, accepted, _outcome(runs, spec.tol_deg), runs['diverged'],
                       runs['final_error_deg'], runs['settle_time_s'], reasons,
                       time.monotonic() - t0)


def _verdicts(spec: SweepSpec, kp: np.ndarray, kv: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Run the validator on each gain set: accepted, and the equations of the refused ones."""
    results = [validate(spec.law, kp[i], kv[i], spec.model, spec.velocity_bound)
               for i in range(len(kp))]
    accepted = np.array([r.accepted for r in results])
    reasons = ['' if r.accepted else '; '.join(f'eq. {c.equation}' for c in r.failed())
               for r in results]
    return accepted, reasons


def _gather(stream: Iterable[dict[str, Any]], n: int) -> dict[str, np.ndarray]:
    """Collect the chunks' outputs (in any order) into arrays of the n gain sets."""
    keys = ('final_error_deg', 'mid_error_deg', 'final_speed_deg_s', 'settle_time_s')
    runs = {key: np.full(n, np.nan) for key in keys}
    runs['diverged'] = np.zeros(n, dtype=bool)
    for out in stream:
        s = slice(out['start'], out['start'] + len(out['final_error_deg']))
        for key, values in runs.items():
            values[s] = out[key]
    return runs


def _outcome(runs: dict[str, np.ndarray], tol_deg: float) -> np.ndarray:
    """CONVERGED, APPROACHING (the end error below half the mid-run one) or NOT_CONVERGING."""
    err, live = runs['final_error_deg'], ~runs['diverged']
    outcome = np.full(len(err), NOT_CONVERGING)
    outcome[live & (err < 0.5 * runs['mid_error_deg'])] = APPROACHING
    outcome[live & (err <= tol_deg) & (runs['final_speed_deg_s'] <= tol_deg)] = CONVERGED
    return outcome


def write_csv(path: Path, r: SweepResult) -> None:
    header = ['kp11', 'kp12', 'kp21', 'kp22', 'kv11', 'kv12', 'kv21', 'kv22', 'accepted',
              'converged', 'approaching', 'diverged', 'final_error_deg', 'settle_time_s',
              'refused_by']
    with open(path, 'w', encoding='utf-8') as f:
        f.write(','.join(header) + '\n')
        for i in range(len(r.accepted)):
            nums = [*r.kp[i].ravel(), *r.kv[i].ravel()]
            f.write(','.join(f'{x:.12g}' for x in nums) + f',{int(r.accepted[i])},'
                    f'{int(r.outcome[i] == CONVERGED)},{int(r.outcome[i] == APPROACHING)},'
                    f'{int(r.diverged[i])},{r.final_error_deg[i]:.6g},'
                    f'{r.settle_time_s[i]:.6g},{r.reasons[i]}\n')


def draw_map(path: Path, r: SweepResult) -> None:
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure  # no pyplot: no global backend state
    from matplotlib.patches import Patch
    code = np.zeros(len(r.accepted), dtype=int)
    for k, ((a, o), _, _, _) in enumerate(CATEGORIES):
        code[(r.accepted == a) & (r.outcome == o)] = k
    img = code.reshape(len(r.ys), len(r.xs))
    fig = Figure(figsize=(7.5, 6.0), layout='constrained')
    ax = fig.add_subplot()
    dx = (r.xs[1] - r.xs[0]) / 2 if len(r.xs) > 1 else 0.5
    dy = (r.ys[1] - r.ys[0]) / 2 if len(r.ys) > 1 else 0.5
    extent = [r.xs[0] - dx, r.xs[-1] + dx, r.ys[0] - dy, r.ys[-1] + dy]
    ax.imshow(img, origin='lower', extent=extent, aspect='auto', interpolation='nearest',
              cmap=ListedColormap([c for _, _, _, c in CATEGORIES]), vmin=-0.5,
              vmax=len(CATEGORIES) - 0.5)
    name = 'Kp' if r.axis == 'kp' else 'Kv'
    ax.set_xlabel(f'{name}[1,1]')
    ax.set_ylabel(f'{name}[2,2]')
    other = r.kv[0] if r.axis == 'kp' else r.kp[0]
    fixed = (f'{name}[1,2] = {(r.kp if r.axis == "kp" else r.kv)[0, 0, 1]:g}, '
             f'{"Kv" if r.axis == "kp" else "Kp"} = {np.round(other, 4).tolist()}')
    ax.set_title(f'{r.law}: validator vs simulation ({r.duration:g} s, dt {r.dt:g} s, '
                 f'|q - q_d| <= {r.tol_deg:g} deg)\n{fixed}', fontsize=9)
    counts, labels = r.counts(), r.labels()
    fig.legend(handles=[Patch(color=c, label=f'{labels[key]}: {counts[key]}')
                        for _, key, _, c in CATEGORIES], loc='outside lower center', ncols=2,
               fontsize=7)
    fig.savefig(path, dpi=110)


HELP = 'a gain grid: validator accepts vs converges (CSV, PNG)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--law', required=True, help=f'one of {", ".join(LAW_NAMES)}')
    p.add_argument('--kp-grid', help='diag(Kp) grid: START:STOP:NUM (both entries) or '
                   'X0:X1:NX,Y0:Y1:NY, e.g. --kp-grid=-30:-1:40')
    p.add_argument('--kv-grid', help='diag(Kv) grid, same form')
    p.add_argument('--kp', help="base Kp, 4 numbers row-major (default: the law's paper case)")
    p.add_argument('--kv', help='base Kv, 4 numbers row-major')
    p.add_argument('--q0-deg', help='initial joint position, deg (default 0,0)')
    p.add_argument('--qd-deg', help='desired joint position, deg (default 90,-135)')
    p.add_argument('--duration', type=real, default=DURATION,
                   help='sim s per gain set (%(default)g)')
    p.add_argument('--dt', type=real, default=DEFAULT_DT, help='integration step, s (%(default)s)')
    p.add_argument('--tol-deg', type=real, default=0.1, help='converged: |q - q_d| (deg) and '
                   "|q'| (deg/s) within this at the end (0.1)")
    p.add_argument('--velocity-bound', type=real, default=DEFAULT_VELOCITY_BOUND,
                   help="|q'| bound for k_c of eq. (94), rad/s (%(default)s)")
    p.add_argument('--workers', type=integer, default=1, help='local processes (1)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='a dask.distributed scheduler, e.g. '
                   'tcp://127.0.0.1:8786 (optional extra)')
    p.add_argument('--out', default='out/sweep', help='output directory (out/sweep)')
    p.add_argument('--no-plot', action='store_true', help='CSV only')
    p.add_argument('--quiet', action='store_true',
                   help='no progress line on stderr (there is one only on a terminal)')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    """Return the sweep the options ask for (what they leave out: the law's paper case)."""
    law = args.law
    if law not in LAW_NAMES:
        raise ValueError(f'unknown law {law!r}; allowed: {", ".join(LAW_NAMES)}')
    if (args.kp_grid is None) == (args.kv_grid is None):
        raise ValueError('give exactly one of --kp-grid or --kv-grid (the map has two axes)')
    axis = 'kp' if args.kp_grid is not None else 'kv'
    xs, ys = parse_grid(args.kp_grid if axis == 'kp' else args.kv_grid, f'--{axis}-grid')
    case = load_case(LAW_PRESETS[law])
    kp = parse_matrix(args.kp if args.kp is not None else list(case.kp), 'kp')
    kv = parse_matrix(args.kv if args.kv is not None else list(case.kv), 'kv')
    for label, values in (('kp', kp), ('kv', kv), (f'--{axis}-grid', np.concatenate([xs, ys]))):
        if not np.abs(values).max() <= MAX_GAIN:  # the nodes' limit
            raise ValueError(f'{label} entries must lie within +-{exact(MAX_GAIN)}; got '
                             f'{np.ravel(values).tolist()}')
    q0 = case.q0_link if args.q0_deg is None else joint_to_link(np.radians(
        angles_deg(parse_vector(args.q0_deg, '--q0-deg'), '--q0-deg')))
    qd = case.q_desired_link if args.qd_deg is None else joint_to_link(np.radians(
        angles_deg(parse_vector(args.qd_deg, '--qd-deg'), '--qd-deg')))
    for label, v, lo, hi in (('--duration', args.duration, 0.0, MAX_DURATION),
                             ('--tol-deg', args.tol_deg, 0.0, 90.0)):
        if not (math.isfinite(v) and lo < v <= hi):
            raise ValueError(f'{label} must be in ({exact(lo)}, {exact(hi)}]; got {v}')
    reason = dt_refusal(args.dt)
    if reason:
        raise ValueError(reason)
    check_velocity_bound(args.velocity_bound)
    step_count(args.duration, args.dt, '--duration', '--dt')
    return SweepSpec(law, kp, kv, axis, xs, ys, q0, qd, args.duration, args.dt,
                     velocity_bound=args.velocity_bound, tol_deg=args.tol_deg)


def print_summary(r: SweepResult, summary: dict[str, Any]) -> None:
    print(f'{r.law}: {r.spec.points} gain sets ({r.axis} diagonal), {r.duration:g} s each, '
          f'{r.wall_s:.1f} s wall')
    labels = r.labels()
    for key, count in r.counts().items():
        print(f'  {labels[key]}: {count}')
    share = summary['refused_share_of_converging']
    if share is not None:
        print(f'  the validator refuses {100 * share:.1f} % of the gain sets that converge')
    print(f"  wrote {summary['csv']}" + ('' if summary['png'] is None
                                         else f" and {summary['png']}"))


def main(args: argparse.Namespace) -> int:
    spec = spec_from_args(args)
    if args.workers < 1:
        raise ValueError(f'--workers must be >= 1; got {args.workers}')
    out = output_path(args.out, '--out', directory=True)
    with Progress(f'sweep {spec.law}', spec.points, 'grid points', quiet=args.quiet) as bar:
        r = run_sweep(spec, workers=args.workers, scheduler=args.scheduler,
                      progress=lambda done, _total: bar.set(done))
    out.mkdir(parents=True, exist_ok=True)
    name = f'sweep_{spec.law}_{spec.axis}'
    csv_path, png_path = out / f'{name}.csv', out / f'{name}.png'
    write_csv(csv_path, r)
    if not args.no_plot:
        draw_map(png_path, r)
    summary = {**r.summary(), 'csv': str(csv_path),
               'png': None if args.no_plot else str(png_path)}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print_summary(r, summary)
    return 0
