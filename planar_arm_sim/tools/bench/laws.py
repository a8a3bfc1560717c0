"""Section 1: what one evaluation of each law costs, against one 2x2 numpy solve."""

from __future__ import annotations

from typing import Any

import numpy as np

from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.arm.paper import LAW_PRESETS
from planar_arm_sim.tools.bench.common import case_law, repeat_times

FORMS = ('call_us', 'evaluate_us', 'matrix_form_us')


def bench_laws(quick: bool) -> dict[str, Any]:
    number, repeat = (2000, 5) if quick else (20000, 7)
    m = ArmModel()
    q, dq, u = np.array([0.3, -0.4]), np.array([0.5, -0.7]), np.array([1.0, 2.0])
    a, b = m.inertia(q), np.array([1.0, 2.0])
    spreads: list[float] = []

    def us(fn) -> float:  # best of the repeats, µs; how far their median lies above it too
        times = repeat_times(fn, number, repeat)
        spreads.append(float(np.median(times)) / min(times) - 1.0)
        return 1e6 * min(times)
    out: dict[str, Any] = {
        'baseline_solve_us': us(lambda: np.linalg.solve(a, b)),
        'forward_dynamics_us': us(lambda: m.forward_dynamics(q, dq, u)),
        'accel_closed_form_us': us(lambda: m.accel(0.3, -0.4, 0.5, -0.7, 1.0, 2.0)),
        'laws': {}}
    for name in LAW_NAMES:
        _, law = case_law(LAW_PRESETS[name], m)
        out['laws'][name] = {
            'call_us': us(lambda: law(q, dq)),  # arrays in and out: what the controller calls
            'evaluate_us': us(lambda: law.evaluate(0.3, -0.4, 0.5, -0.7)),  # floats: simulate
            'matrix_form_us': us(lambda: law.matrix_form(q, dq)),  # the textbook expressions
        }
    for form in FORMS:
        ranked = sorted(LAW_NAMES, key=lambda n: out['laws'][n][form])
        out[f'ranking_{form[:-3]}'] = ranked
    # The noise of this run: (median of the repeats / best) - 1, over the figures above.
    out['repeats'] = repeat
    out['repeat_spread'] = max(spreads)
    out['repeat_spread_median'] = float(np.median(spreads))
    rank = out['ranking_matrix_form']
    out['paper_claim'] = {
        'claim': 'PD + desired gravity is the cheapest law, the augmented PD+ the dearest',
        'textbook_form_confirms': rank[0] == 'pd_desired_gravity' and rank[-1] == 'augmented_pd',
        'closed_form_confirms': (out['ranking_evaluate'][0] == 'pd_desired_gravity'
                                 and out['ranking_evaluate'][-1] == 'augmented_pd')}
    return out
