"""The nodes' parameter tables, the one check of a value, the divergence rule, the stamp helpers.

ROS-free but for the descriptor test (rcl_interfaces messages, no node): the tables are data.
"""

from __future__ import annotations

import math
from pathlib import Path
import re

import numpy as np
import pytest

from planar_arm_sim.arm.integrate import DIVERGENCE_RATE, simulate
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.errors import SimulationError
from planar_arm_sim.nodes.controller import CONTROLLER_PARAMETERS, CONTROLLER_TABLE, decide
from planar_arm_sim.nodes.names import (
    NS_PER_S, seconds_to_stamp, stamp_from_label, stamp_label, stamp_ns, stamp_seconds)
from planar_arm_sim.nodes.params import (
    DOUBLE, DOUBLE_ARRAY, MODEL_PREFIX, MIN_POSITIVE, ParameterSpec, STRING, value_refusal)
from planar_arm_sim.nodes.plant import PLANT_PARAMETERS, PLANT_TABLE, plant_refusal, PlantCore

README = Path(__file__).resolve().parent.parent / 'README.md'
# The README section of each node's parameter table, and the parameters it lists beyond the
# table (rclpy's own).
SECTIONS = {'### Plant': (PLANT_PARAMETERS, ()),
            '### Controller': (CONTROLLER_PARAMETERS, ('use_sim_time',))}


# --- the one check ---------------------------------------------------------------------------

@pytest.mark.parametrize('spec, value, says', [
    (CONTROLLER_TABLE['velocity_bound'], 0.0, 'velocity_bound must lie in [1e-06, 1000]'),
    (CONTROLLER_TABLE['velocity_bound'], math.nan, 'got nan'),
    (CONTROLLER_TABLE['velocity_bound'], 2, 'must be of type double'),
    (CONTROLLER_TABLE['kp'], [1, 2, 3, 4], 'write the numbers with a decimal point'),
    (CONTROLLER_TABLE['kp'], [-1.0, 0.0, 0.0], 'kp must have 4 elements; got 3: [-1.0, 0.0, 0.0]'),
    (CONTROLLER_TABLE['kv'], [-1.0, 0.0, 0.0, math.inf], 'kv[3] must be finite; got inf'),
    (CONTROLLER_TABLE['kp'], [-2e6, 0.0, 0.0, -1.0],
     'kp entries must lie within +-1e+06; got [-2000000.0, 0.0, 0.0, -1.0]'),
    (CONTROLLER_TABLE['q_desired'], [101.0, 0.0],
     'q_desired must lie within +-100 rad per joint; got [101.0, 0.0]'),
    (PLANT_TABLE['effort_limit'], [0.0, 1.0],
     'effort_limit must lie in [0.001, 1e+06] N m per joint; got [0.0, 1.0]'),
    (CONTROLLER_TABLE['control_law'], 'pid', 'control_law must be one of pd_gravity, '
     "pd_desired_gravity, computed_torque, augmented_pd; got 'pid'"),
    (PLANT_TABLE['mode'], 'fast', "mode must be one of lockstep, realtime; got 'fast'"),
    (PLANT_TABLE[MODEL_PREFIX + 'm1'], 0.0, 'model.m1 must lie in [1e-09, 1e+06]'),
])
def test_a_refused_value_is_named_with_its_bound(spec, value, says):
    reason = value_refusal(spec, value)
    assert says in reason, reason
    assert spec.name in reason


def test_every_default_passes_its_own_entry():
    for spec in PLANT_PARAMETERS + CONTROLLER_PARAMETERS:
        assert value_refusal(spec, spec.default) == '', spec
    assert plant_refusal({s.name: s.default for s in PLANT_PARAMETERS}) == ''
    assert decide({s.name: s.default for s in CONTROLLER_PARAMETERS}).successful


def test_cross_parameter_rules_stay_in_the_cores():
    values = {s.name: s.default for s in PLANT_PARAMETERS}
    # each initial velocity in bounds on its own, their link sum q2' = theta1' + theta2' not
    limit = DIVERGENCE_RATE
    reason = plant_refusal({**values, 'initial_velocities': [0.75 * limit, 0.75 * limit]})
    assert reason == (f'initial_velocities must keep |dq| <= {limit:g} rad/s (link coordinates); '
                      f'got {[0.75 * limit, 0.75 * limit]}')
    ctrl = {s.name: s.default for s in CONTROLLER_PARAMETERS}
    assert 'eq. 54a' in decide({**ctrl, 'kp': [-10.0, -1.0, -1.0, -20.0]}).reason


def test_descriptors_are_built_from_the_table():
    from rcl_interfaces.msg import ParameterType
    from planar_arm_sim.nodes.ros_params import descriptor
    d = descriptor(CONTROLLER_TABLE['velocity_bound'])
    assert d.type == ParameterType.PARAMETER_DOUBLE and not d.read_only
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
        (1e-6, 1e3)
    d = descriptor(PLANT_TABLE['dt'])
    assert d.read_only and d.floating_point_range[0].to_value == 0.1
    d = descriptor(CONTROLLER_TABLE['kp'])
    assert d.type == ParameterType.PARAMETER_DOUBLE_ARRAY and not d.floating_point_range
    assert d.additional_constraints.startswith('4 doubles [k11, k12, k21, k22], each within '
                                               '[-1e+06, 1e+06]; symmetric')
    assert descriptor(PLANT_TABLE['mode']).additional_constraints == 'lockstep | realtime'


# --- README's parameter tables agree with the code's -------------------------------------------

def _rows(section: str) -> dict[str, str]:
    """Return {parameter name: its README row} of the table under ``section``."""
    text = README.read_text(encoding='utf-8')
    start = text.index('\n' + section)
    body = text[start + 1:].split('\n|---|', 1)[1]
    rows = {}
    for line in body.splitlines()[1:]:
        if not line.startswith('|'):
            break
        names_cell = line.split('|')[1]
        names = re.findall(r'`([^`]+)`', names_cell)
        if any('…' in n and n.startswith(MODEL_PREFIX) for n in names):  # model.m1 … model.g
            names = [s.name for s in PLANT_PARAMETERS if s.name.startswith(MODEL_PREFIX)]
        for name in names:
            rows[name] = line
    return rows


def _numbers(text: str) -> set[float]:
    found = set()
    for m in re.finditer(r'(?<![\w.])[−-]?\d+(?:\.\d+)?(?:e[−+-]?\d+)?', text.replace('−', '-')):
        found.add(abs(float(m.group(0))))
    return found


def _literal(cell: str):
    cell = cell.strip()
    if cell in ('true', 'false', '**true**', '**false**'):
        return cell.strip('*') == 'true'
    if cell == "`''`":
        return ''
    if re.fullmatch(r'`[\w./]+`', cell):
        return cell.strip('`')
    try:
        value = eval(cell, {})  # numbers and lists of numbers only (checked below)
    except Exception:
        return None
    ok = isinstance(value, (int, float)) or (
        isinstance(value, list) and all(isinstance(x, (int, float)) for x in value))
    return value if ok else None


def readme_problems(rows: dict[str, str], table: tuple[ParameterSpec, ...],
                    extra: tuple[str, ...]) -> list[str]:
    """List where README's rows differ from the table: names, defaults, read-only, bounds."""
    problems = []
    names = {s.name for s in table} | set(extra)
    if set(rows) != names:
        problems.append(f'README lists {sorted(set(rows) - names)} not in the code; the code '
                        f'has {sorted(names - set(rows))} not in README')
    for spec in table:
        row = rows.get(spec.name)
        if row is None:
            continue
        cells = row.split('|')
        default = _literal(cells[2])
        if default is not None and default != spec.default:
            problems.append(f'{spec.name}: README default {cells[2].strip()}, code '
                            f'{spec.default!r}')
        if ('read-only' in row) != spec.read_only:
            problems.append(f'{spec.name}: read-only is {spec.read_only} in the code')
        numbers = _numbers(cells[3])
        for bound in spec.bounds or ():
            said = abs(bound) in numbers or (bound == MIN_POSITIVE and '> 0' in row) or (
                bound == 0.0 and '≥ 0' in row)
            if not said:
                problems.append(f'{spec.name}: bound {bound:g} not in README: {cells[3].strip()}')
        for choice in spec.choices:
            if f'`{choice}`' not in row:
                problems.append(f'{spec.name}: allowed value {choice} not in README')
    return problems


@pytest.mark.parametrize('section', SECTIONS)
def test_readme_parameter_tables_match_the_code(section):
    table, extra = SECTIONS[section]
    assert readme_problems(_rows(section), table, extra) == []


def test_the_readme_check_can_fail():
    rows = _rows('### Plant')
    wrong = dict(rows, dt=rows['dt'].replace('0.001', '0.002').replace('1e-5', '1e-4'))
    del wrong['frame_id']
    problems = readme_problems(wrong, PLANT_PARAMETERS, ())
    assert any('frame_id' in p for p in problems)
    assert any(p.startswith('dt: README default') for p in problems)
    assert any(p.startswith('dt: bound 1e-05') for p in problems)
    spec = ParameterSpec('x', STRING, 'a', '', choices=('a', 'b'))
    assert readme_problems({'x': '| `x` | `a` | `a` only |'}, (spec,), ()) == \
        ['x: allowed value b not in README']
    spec = ParameterSpec('y', DOUBLE, 1.0, '', read_only=True, bounds=(0.5, 2.0))
    assert len(readme_problems({'y': '| `y` | 1.0 | in [0.5, 2] |'}, (spec,), ())) == 1
    assert DOUBLE_ARRAY  # the array rows are checked above, through the real tables


# --- one divergence rule for the offline run and the plant --------------------------------------

def test_lockstep_plant_diverges_at_the_step_simulate_does():
    """An unstable loop: the plant core stops at the very step simulate raises at, same state."""
    model = ArmModel()
    q_d = joint_to_link(np.array([math.pi / 2, -3 * math.pi / 4]))
    law = ControlLaw('pd_gravity', np.diag([20.0, 20.0]), np.diag([50.0, 50.0]), q_d, model)
    q0 = np.array([0.1, 0.2])
    with pytest.raises(SimulationError) as err:
        simulate(model, law, joint_to_link(q0), np.zeros(2), duration=10.0, dt=1e-3)
    step = int(re.search(r'\(step (\d+)\)', str(err.value)).group(1))
    assert step > 10, str(err.value)  # it took a while: the rule, not the first step, stopped it
    core = PlantCore(model, 1e-3, q0, [0.0, 0.0], effort_limit=(1e300, 1e300))
    steps = 0
    while not core.diverged:
        core.step(law.evaluate(*core.x))
        steps += 1
        assert steps <= 10_000
    assert steps == step + 1  # simulate's step k is the one whose result broke the rule
    assert f'|dq| > {DIVERGENCE_RATE:g} rad/s' in core.diverged
    last = re.search(r'q = \[([^\]]+)\] rad, dq = \[([^\]]+)\]', str(err.value))
    offline = [float(x) for x in (last.group(1) + ', ' + last.group(2)).split(', ')]
    assert list(core.x) == offline  # the last finite state, bit for bit
    assert max(abs(core.x[2]), abs(core.x[3])) > 1e4  # the old plant-only bound would have cut


def test_the_presets_read_the_sections_of_the_node_names():
    from planar_arm_sim.arm import presets
    from planar_arm_sim.nodes.names import CONTROLLER_NODE, PLANT_NODE
    assert (presets._PLANT_SECTION, presets._CONTROLLER_SECTION) == (PLANT_NODE, CONTROLLER_NODE)


# --- stamps ------------------------------------------------------------------------------------

class _Time:
    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class _Stamped:
    def __init__(self, sec: int, nanosec: int) -> None:
        self.header = type('Header', (), {'stamp': _Time(sec, nanosec)})()


def test_stamp_helpers():
    assert stamp_ns(_Time(3, 5)) == 3 * NS_PER_S + 5 == stamp_ns(_Stamped(3, 5))
    assert stamp_seconds(_Stamped(2, 500_000_000)) == 2.5
    assert seconds_to_stamp(2.0005) == (2, 500_000)
    assert seconds_to_stamp(stamp_seconds(_Time(12, 3_000_000))) == (12, 3_000_000)
    assert stamp_from_label(stamp_label(*seconds_to_stamp(1.25))) == 1_250_000_000
