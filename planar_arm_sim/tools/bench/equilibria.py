"""Section 6: the equilibria search of one gain set against a multi-start root search.

The multi-start (:func:`find_equilibria_multistart`: scipy's hybr from a grid of starts) is the
reference the bench and ``test/test_equilibria.py`` compare ``search_equilibria`` with. Also
what the CLI's start costs: importing it in a fresh interpreter (wall and process CPU), against
numpy alone and against the CLI with scipy.optimize imported too.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from typing import Any, Callable

import numpy as np

from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.paper import QD_LINK
from planar_arm_sim.controllers.equilibria import Equilibrium, equilibrium_at
from planar_arm_sim.controllers.laws import ControlLaw

EQUILIBRIA_CASES = {
    # name: (law, Kp, Kv, plant parameters differing from Table 1)
    'fig5 (108)': ('pd_desired_gravity', [[-10.0, -1.0], [-1.0, -20.0]],
                   [[-2.0, -1.0], [-1.0, -6.0]], {}),
    'Kp = diag(-0.1, -20), 79 rest points': ('pd_desired_gravity', [[-0.1, 0.0], [0.0, -20.0]],
                                             [[-2.0, -1.0], [-1.0, -6.0]], {}),
    '(114a) with Kp = [[-3, 1], [1, -2]]': ('pd_desired_gravity', [[-3.0, 1.0], [1.0, -2.0]],
                                            [[-2.0, 1.0], [1.0, -3.0]], {}),
    'fig8, exact model (theory)': ('augmented_pd', [[-3.0, 1.0], [1.0, -2.0]],
                                   [[-2.0, 1.0], [1.0, -3.0]], {}),
    'fig6, plant m2 = 1.5 kg': ('computed_torque', [[-4.0, 0.0], [0.0, -4.0]],
                                [[-4.0, 0.0], [0.0, -4.0]], {'m2': 1.5}),
}


def find_equilibria_multistart(law: ControlLaw, plant: ArmModel | None = None
                               ) -> list[Equilibrium]:
    """Find rest points by scipy's hybr from a grid of starts (the reference of the comparison).

    The grid spans |phi| <= 6 pi (capped) around q_d; roots are deduplicated to 1e-6 rad, with
    fixed tolerances. It misses rest points beyond the cap and reports spurious ones for tiny
    gains, which ``search_equilibria`` does not: it is the baseline, not a result.
    """
    from scipy import optimize

    from planar_arm_sim.arm.model import D
    plant = plant or law.model

    def residual(q: np.ndarray) -> np.ndarray:
        return D @ law(q, np.zeros(2)) - plant.gravity(q)

    gmax = sum(math.hypot(m.g1, m.g2) for m in (law.model, plant))
    smin_kp = float(np.linalg.svd(law.kp, compute_uv=False)[-1])
    smin_a = 1.0
    if law.name == 'computed_torque':
        m = law.model
        smin_a = min(1.0, 0.5 * (m.m11 + m.m22 - math.hypot(m.m11 - m.m22, 2 * m.c)))
    radius = 6 * math.pi
    if smin_kp > 1e-12:
        radius = min(radius, max(math.pi, gmax / (smin_a * smin_kp)))
    n = int(min(41, max(13, math.ceil(2 * radius / 0.4))))
    axis = np.linspace(-radius, radius, n)
    found: list[np.ndarray] = []
    for a in axis:
        for b in axis:
            sol = optimize.root(residual, law.q_desired + np.array([a, b]), method='hybr',
                                tol=1e-13)
            if not sol.success or np.abs(residual(sol.x)).max() > 1e-9:
                continue
            if any(np.abs(sol.x - f).max() < 1e-6 for f in found):
                continue
            found.append(sol.x)
    found.sort(key=lambda v: float(np.abs(v - law.q_desired).max()))
    return [equilibrium_at(law, plant, q, 1e-6) for q in found]


def _cpu_best(fn: Callable[[], Any], repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def _same(new: list, old: list) -> bool:
    # every rest point the multi-start found is in the search's list, same class, to 1e-10 rad
    for o in old:
        d = [float(np.abs(np.array(o.q_link) - e.q_link).max()) for e in new]
        if not d or min(d) > 1e-10 or new[int(np.argmin(d))].stable is not o.stable:
            return False
    return True


def import_seconds(code: str, repeat: int) -> dict[str, float]:
    """Wall and process CPU of ``code`` in a fresh interpreter, best of ``repeat``."""
    prog = ('import resource, time; t = time.perf_counter(); ' + code + '; '
            'w = time.perf_counter() - t; u = resource.getrusage(resource.RUSAGE_SELF); '
            'print(w, u.ru_utime + u.ru_stime)')
    walls, cpus = [], []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, '-c', prog], capture_output=True, text=True,
                             check=True).stdout.split()
        walls.append(float(out[0]))
        cpus.append(float(out[1]))
    return {'wall_s': min(walls), 'process_cpu_s': min(cpus)}


def bench_equilibria(quick: bool) -> dict[str, Any]:
    """Benchmark controllers.equilibria against the multi-start.

    search_equilibria (cell exclusion + vectorized Newton) against find_equilibria_multistart
    (scipy hybr from a grid of starts).
    """
    from planar_arm_sim.controllers.equilibria import search_equilibria
    q_d = np.array(QD_LINK)
    out: dict[str, Any] = {'cases': {}}
    for name, (law_name, kp, kv, plant_values) in EQUILIBRIA_CASES.items():
        plant = ArmModel(**plant_values)
        law = ControlLaw(law_name, kp, kv, q_d)
        eqs, search = search_equilibria(law, plant)
        new_cpu = _cpu_best(lambda: search_equilibria(law, plant), 2 if quick else 5)
        old = find_equilibria_multistart(law, plant)
        old_cpu = _cpu_best(lambda: find_equilibria_multistart(law, plant), 1)
        out['cases'][name] = {
            'law': law_name, 'cells_tested': search.cells_tested, 'count': len(eqs),
            'stable': sum(e.stable for e in eqs),
            'complete': search.complete, 'method': search.method, 'cpu_s': new_cpu,
            'old_count': len(old), 'old_cpu_s': old_cpu, 'old_agrees': _same(eqs, old),
            'speedup': old_cpu / new_cpu if new_cpu > 0 else None}
    out['max_cpu_s'] = max(v['cpu_s'] for v in out['cases'].values())
    repeat = 2 if quick else 3
    out['import_cli'] = import_seconds('import planar_arm_sim.tools.cli', repeat)
    # the CLI with scipy.optimize loaded too (what a validator importing it at the top costs)
    out['import_cli_with_scipy_optimize'] = import_seconds(
        'import planar_arm_sim.tools.cli, scipy.optimize', repeat)
    out['import_numpy'] = import_seconds('import numpy', repeat)  # the floor of any import
    return out
