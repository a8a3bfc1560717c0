"""Each limit and default is written once, in ``planar_arm_sim/limits.py``; the rest read it.

The scan: every number in the product's code (planar_arm_sim/, controllers/, launch/; in code
and in string literals such as help texts) is given the subject it is a value of (the parameter,
option, keyword, dict key, variable or function it belongs to). A number equal to a limit, whose
subject names that limit (``dt``, ``velocity_bound``, ``effort``...), is a copy of the limit,
and only limits.py may write it. The default preset's name is checked the same way.
"""

import ast
import math
from pathlib import Path
import re

import pytest

from planar_arm_sim import limits
from planar_arm_sim.core.controller import CONTROLLER_TABLE
from planar_arm_sim.core.launch_support import pair_parameters
from planar_arm_sim.core.params import MODEL_PARAMETERS
from planar_arm_sim.core.plant import PLANT_TABLE
from planar_arm_sim.core.presets import load_case

REPO = Path(__file__).resolve().parent.parent
PRODUCT = ('planar_arm_sim', 'controllers', 'launch')
LIMITS_FILE = REPO / 'planar_arm_sim' / 'limits.py'
# The paper's own tables name every case, fig4 among them: facts, not the default.
PAPER_FILE = REPO / 'planar_arm_sim' / 'arm' / 'paper.py'

# (limit, its values, what a subject of it is called: a regex, case-insensitive)
DT = r'(?<![a-z])dt(?![a-z])'
LIMITS = [
    ('DEFAULT_DT', [limits.DEFAULT_DT], DT),
    ('DT_RANGE', list(limits.DT_RANGE), DT),
    ('MAX_STEPS', [limits.MAX_STEPS], r'step'),
    ('MAX_DURATION', [limits.MAX_DURATION], r'duration'),
    ('MAX_ANGLE', [limits.MAX_ANGLE], r'angle|position|q_desired|q0|qd'),
    ('MAX_GAIN', [limits.MAX_GAIN], r'gain|(?<![a-z])k[pv](?![a-z])'),
    ('DEFAULT_VELOCITY_BOUND', [limits.DEFAULT_VELOCITY_BOUND], r'velocity.bound'),
    ('VELOCITY_BOUND_RANGE', list(limits.VELOCITY_BOUND_RANGE), r'velocity.bound'),
    ('DEFAULT_EFFORT_LIMIT', [limits.DEFAULT_EFFORT_LIMIT], r'effort'),
    ('EFFORT_LIMIT_RANGE', list(limits.EFFORT_LIMIT_RANGE), r'effort'),
    ('MAX_MODEL_VALUE', [limits.MAX_MODEL_VALUE], r'model'),
    ('MIN_POSITIVE', [limits.MIN_POSITIVE], r'model|positive'),
]
NUMBER = re.compile(r'(?<![\w.])\d[\d_]*(?:\.\d*)?(?:[eE][-+]?\d+)?(?![\w.])')
# Keywords that say how a value is used, not what it is: the subject is further up.
GENERIC = {None, 'default', 'default_value', 'bounds', 'help', 'description', 'choices'}


def _subject(node: ast.AST, parents: dict) -> str:
    """Return what ``node`` (a constant) is a value of: the names around it, up to its function."""
    names, child = [], node
    while child in parents:
        up = parents[child]
        if isinstance(up, ast.keyword):
            if up.arg not in GENERIC:
                names.append(up.arg)
        elif isinstance(up, ast.Call):
            first = up.args[0] if up.args else None
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                names.append(first.value)  # ParameterSpec('dt', ...), add_argument('--dt', ...)
            func = up.func
            names.append(func.attr if isinstance(func, ast.Attribute) else getattr(func, 'id', ''))
        elif isinstance(up, (ast.Tuple, ast.List)):
            names += [e.value for e in up.elts
                      if isinstance(e, ast.Constant) and isinstance(e.value, str)]
        elif isinstance(up, ast.Dict):
            names += [k.value for k, v in zip(up.keys, up.values) if v is child
                      and isinstance(k, ast.Constant) and isinstance(k.value, str)]
        elif isinstance(up, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = up.targets if isinstance(up, ast.Assign) else [up.target]
            names += [n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)]
            names += [n.attr for t in targets for n in ast.walk(t)
                      if isinstance(n, ast.Attribute)]
        elif isinstance(up, ast.arguments):
            args = up.posonlyargs + up.args
            names += [a.arg for a, d in zip(args[len(args) - len(up.defaults):], up.defaults)
                      if d is child]
            names += [a.arg for a, d in zip(up.kwonlyargs, up.kw_defaults) if d is child]
        elif isinstance(up, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.append(up.name)
            break
        child = up
    return ' '.join(n for n in names if n)


def _numbers(node: ast.Constant) -> list[float]:
    if isinstance(node.value, bool):
        return []
    if isinstance(node.value, (int, float)):
        return [abs(float(node.value))]
    if isinstance(node.value, str):
        return [float(m.group().replace('_', '')) for m in NUMBER.finditer(node.value)]
    return []


def copies(source: str, name: str = '<source>') -> list[str]:
    """Every number in ``source`` that copies a limit, and every copy of the default preset."""
    tree = ast.parse(source, name)
    parents = {child: up for up in ast.walk(tree) for child in ast.iter_child_nodes(up)}
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef,
                                    ast.ClassDef))
                  and n.body and isinstance(n.body[0], ast.Expr)
                  and isinstance(n.body[0].value, ast.Constant)}
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Constant) or id(node) in docstrings:
            continue
        subject = _subject(node, parents)
        if isinstance(node.value, str):
            subject += ' ' + node.value  # '--dt must be in (0, 0.1] s' names its subject
            named = node.value == limits.DEFAULT_PRESET or 'preset' in subject.lower()
            if named and re.search(rf'\b{re.escape(limits.DEFAULT_PRESET)}\b', node.value):
                found.append(f'{name}:{node.lineno}: DEFAULT_PRESET {node.value!r}')
        for number in _numbers(node):
            for limit, values, pattern in LIMITS:
                if any(math.isclose(number, abs(v), rel_tol=1e-12) for v in values) \
                        and re.search(pattern, subject, re.IGNORECASE):
                    found.append(f'{name}:{node.lineno}: {limit} {number!r} ({subject!r})')
    return found


def _product_files():
    for root in PRODUCT:
        for path in sorted((REPO / root).rglob('*.py')):
            if path not in (LIMITS_FILE, PAPER_FILE):
                yield path


def test_each_limit_is_written_in_limits_py_only():
    found = [c for path in _product_files()
             for c in copies(path.read_text(encoding='utf-8'), str(path.relative_to(REPO)))]
    assert not found, 'limits written outside planar_arm_sim/limits.py:\n' + '\n'.join(found)
    # the paper's tables name fig4 as a case; its only other spelling is the default
    paper = PAPER_FILE.read_text(encoding='utf-8')
    assert not [c for c in copies(paper) if 'DEFAULT_PRESET' not in c]


def test_limits_py_holds_every_limit():
    source = LIMITS_FILE.read_text(encoding='utf-8')
    for limit, values, _ in LIMITS:
        assert getattr(limits, limit) is not None
        assert re.search(rf'^{limit} = ', source, re.MULTILINE), limit
    assert copies(source), 'the scan finds nothing in limits.py itself: it is blind'


@pytest.mark.parametrize('source, limit', [
    ("ParameterSpec('dt', DOUBLE, 0.001, 'step')", 'DEFAULT_DT'),
    ("ParameterSpec('dt', DOUBLE, DEFAULT_DT, 'step', bounds=(1e-5, 0.1))", 'DT_RANGE'),
    ('def check_dt(value):\n    return 0 < value <= 0.1', 'DT_RANGE'),
    ("for a in (('--dt', args.dt, 1e-6, 0.1),):\n    pass", 'DT_RANGE'),
    ("raise ValueError(f'--dt must be in (0, 0.1] s; got {dt}')", 'DT_RANGE'),
    ("dt = float(plant.get('dt', 1e-3))", 'DEFAULT_DT'),
    ('m, dt = ArmModel(), 1e-3', 'DEFAULT_DT'),
    ("p.add_argument('--dt', type=real, help='integration step, s (default 0.001)')",
     'DEFAULT_DT'),
    ("p.add_argument('--velocity-bound', type=real, default=1.0)", 'DEFAULT_VELOCITY_BOUND'),
    ('def validate(law, velocity_bound: float = 1.0):\n    pass', 'DEFAULT_VELOCITY_BOUND'),
    ('class S:\n    velocity_bound: float = 1.0', 'DEFAULT_VELOCITY_BOUND'),
    ('VELOCITY_BOUND_RANGE = (1.0e-6, 1.0e3)', 'VELOCITY_BOUND_RANGE'),
    ('MAX_GAIN = 1.0e6', 'MAX_GAIN'),
    ("ParameterSpec('effort_limit', DOUBLE_ARRAY, [1000.0, 1000.0], 'u')",
     'DEFAULT_EFFORT_LIMIT'),
    ('MAX_MODEL_VALUE = 1.0e6', 'MAX_MODEL_VALUE'),
    ('MAX_ANGLE = 100.0', 'MAX_ANGLE'),
    ('MAX_STEPS = 10_000_000', 'MAX_STEPS'),
    ("raise UsageError(f'--duration must be in [0, 3600] s; got {args.duration}')",
     'MAX_DURATION'),
    ("p.add_argument('--preset', default='fig4')", 'DEFAULT_PRESET'),
    ("def pair_parameters(preset='fig4'):\n    pass", 'DEFAULT_PRESET'),
    ("paper = load_case('fig4')", 'DEFAULT_PRESET'),
])
def test_the_scan_finds_a_copy(source, limit):
    assert any(f': {limit} ' in c for c in copies(source)), copies(source)


@pytest.mark.parametrize('source', [
    'spin_once(timeout_sec=0.1)',
    "ParameterSpec('command_timeout', DOUBLE, 0.1, 'realtime', bounds=(1e-4, 60.0))",
    'DIVERGENCE_RATE = 1e6',
    "def f():\n    '''Step dt = 0.001 by default.'''",
])
def test_the_scan_leaves_other_numbers(source):
    assert copies(source) == []


def test_the_tables_read_the_limits():
    assert PLANT_TABLE['dt'].default == limits.DEFAULT_DT
    assert PLANT_TABLE['dt'].bounds == limits.DT_RANGE
    assert PLANT_TABLE['effort_limit'].default == [limits.DEFAULT_EFFORT_LIMIT] * 2
    assert PLANT_TABLE['effort_limit'].bounds == limits.EFFORT_LIMIT_RANGE
    for name in ('initial_positions',):
        assert PLANT_TABLE[name].bounds == (-limits.MAX_ANGLE, limits.MAX_ANGLE)
    assert CONTROLLER_TABLE['q_desired'].bounds == (-limits.MAX_ANGLE, limits.MAX_ANGLE)
    for name in ('kp', 'kv'):
        assert CONTROLLER_TABLE[name].bounds == (-limits.MAX_GAIN, limits.MAX_GAIN)
    assert CONTROLLER_TABLE['velocity_bound'].default == limits.DEFAULT_VELOCITY_BOUND
    assert CONTROLLER_TABLE['velocity_bound'].bounds == limits.VELOCITY_BOUND_RANGE
    for spec in MODEL_PARAMETERS:
        assert spec.bounds[1] == limits.MAX_MODEL_VALUE
        assert spec.bounds[0] in (0.0, limits.MIN_POSITIVE)


def test_the_controller_defaults_are_the_default_preset():
    case = load_case(limits.DEFAULT_PRESET)
    assert CONTROLLER_TABLE['control_law'].default == case.law
    assert CONTROLLER_TABLE['kp'].default == list(case.kp)
    assert CONTROLLER_TABLE['kv'].default == list(case.kv)
    assert CONTROLLER_TABLE['q_desired'].default == list(case.q_desired_joint)
    assert pair_parameters() == pair_parameters(limits.DEFAULT_PRESET)


def test_make_demo_runs_the_default_preset():
    makefile = (REPO / 'Makefile').read_text(encoding='utf-8')
    presets = re.findall(r'^PRESET \?= (\S+)$', makefile, re.MULTILINE)
    assert presets == [limits.DEFAULT_PRESET]
