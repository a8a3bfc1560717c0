"""The layers of the package, kept: imports only point down, and no module imports itself back.

errors and limits (bottom) <- arm <- controllers <- closed_loop <- core <- ros <- tools (top).
A module may import its own layer or any lower one, never a higher one; the bottom layer imports
nothing of the package; the module graph has no cycle (a cycle through deferred imports inside
functions counts too); the ROS-free layers (all below ros, and tools/processes.py, which starts
the executables) import no rclpy.
"""

import ast
import graphlib
import os
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGE = 'planar_arm_sim'
# Layer of each sub-package, bottom first. controllers/ installs as planar_arm_sim.controllers.
LAYERS = ('errors', 'arm', 'controllers', 'closed_loop', 'core', 'ros', 'tools')
RANK = {name: rank for rank, name in enumerate(LAYERS)}
# The bottom layer's modules, beside errors: they import nothing of the package.
BOTTOM = ('errors', 'limits')
RANK['limits'] = RANK['errors']
# What must import without rclpy (and without any ROS message package): layers, or modules.
ROS_FREE = ('planar_arm_sim.errors', 'planar_arm_sim.limits', 'planar_arm_sim.arm',
            'planar_arm_sim.controllers', 'planar_arm_sim.closed_loop', 'planar_arm_sim.core',
            'planar_arm_sim.tools.processes')


def _ros_free(module: str) -> bool:
    # 'planar_arm_sim.core.plant' is ROS-free; 'planar_arm_sim.ros.plant_node' is not
    return any(module == r or module.startswith(r + '.') for r in ROS_FREE)


def _module_files():
    for path in sorted((REPO / PACKAGE).rglob('*.py')):
        parts = path.relative_to(REPO).with_suffix('').parts
        yield '.'.join(p for p in parts if p != '__init__'), path
    for path in sorted((REPO / 'controllers').rglob('*.py')):
        parts = ('controllers',) + path.relative_to(REPO / 'controllers').with_suffix('').parts
        yield '.'.join((PACKAGE,) + tuple(p for p in parts if p != '__init__')), path


MODULES = dict(_module_files())


def _imports(path: Path) -> set[str]:
    """Every planar_arm_sim module ``path`` imports, at the top or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # `from pkg import mod` imports a module; `from mod import name` the module
            names = [f'{node.module}.{alias.name}' for alias in node.names] + [node.module]
        else:
            continue
        for name in names:
            while name and name not in MODULES:
                name = name.rpartition('.')[0]
            if name.startswith(PACKAGE + '.'):
                found.add(name)
    return found


def _layer(module: str) -> str:
    return module.split('.')[1]


GRAPH = {module: _imports(path) - {module} for module, path in MODULES.items()}


def test_every_module_is_in_a_layer():
    assert {_layer(m) for m in MODULES if m != PACKAGE} <= set(RANK), \
        sorted({_layer(m) for m in MODULES if m != PACKAGE} - set(RANK))
    flat = [m for m in MODULES if m.count('.') == 1 and _layer(m) not in BOTTOM
            and not (REPO / PACKAGE / _layer(m)).is_dir() and _layer(m) != 'controllers']
    assert not flat, f'modules outside a layer folder: {flat}'


def test_imports_only_point_down():
    upward = sorted(f'{src} -> {dst}' for src, dsts in GRAPH.items() if src != PACKAGE
                    for dst in dsts if RANK[_layer(dst)] > RANK[_layer(src)])
    assert not upward, 'imports pointing up a layer:\n' + '\n'.join(upward)


def test_the_bottom_layer_imports_nothing_of_the_package():
    bottom = {f'{PACKAGE}.{name}' for name in BOTTOM}
    assert bottom <= set(MODULES)
    leaning = {m: sorted(GRAPH[m]) for m in bottom if GRAPH[m]}
    assert not leaning, f'the bottom layer imports the package: {leaning}'


def test_no_import_cycle():
    try:
        order = list(graphlib.TopologicalSorter(GRAPH).static_order())
    except graphlib.CycleError as err:
        pytest.fail(f'import cycle: {" -> ".join(err.args[1])}')
    assert set(order) >= set(MODULES)


def test_the_checks_can_fail():
    # An upward edge and a cycle, fed to the same code, are caught.
    fake = {'planar_arm_sim.arm.model': {'planar_arm_sim.tools.cli'},
            'planar_arm_sim.tools.cli': {'planar_arm_sim.arm.model'}}
    assert any(RANK[_layer(d)] > RANK[_layer(s)] for s, ds in fake.items() for d in ds)
    with pytest.raises(graphlib.CycleError):
        list(graphlib.TopologicalSorter(fake).static_order())


def test_controllers_use_the_models_public_api_only():
    # controllers/ reads the model through its methods and public fields, never `_private`.
    bad = []
    for module, path in MODULES.items():
        if module == PACKAGE or _layer(module) not in ('controllers', 'closed_loop'):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr.startswith('_') \
                    and not node.attr.startswith('__') \
                    and not (isinstance(node.value, ast.Name)
                             and node.value.id in ('self', 'cls')):
                bad.append(f'{path.relative_to(REPO)}:{node.lineno}: .{node.attr}')
    assert not bad, 'private attributes read across modules:\n' + '\n'.join(bad)


@pytest.mark.process
def test_ros_free_layers_import_without_rclpy():
    # rclpy and the message packages made unimportable: the math must still load.
    modules = [m for m in MODULES if _ros_free(m)]
    assert 'planar_arm_sim.core.plant' in modules
    assert 'planar_arm_sim.ros.plant_node' not in modules
    assert 'planar_arm_sim.tools.processes' in modules  # the demo's, bench's, tests' starter
    code = ('import sys\n'
            'for name in ("rclpy", "std_msgs", "sensor_msgs", "rcl_interfaces",\n'
            '             "rosgraph_msgs"):\n'
            '    sys.modules[name] = None\n'
            'import importlib\n'
            f'for m in {modules!r}:\n'
            '    importlib.import_module(m)\n')
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1')
    proc = subprocess.run([sys.executable, '-c', code], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
