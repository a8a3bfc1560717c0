"""The example URDF arms' presets, config/urdf/<arm>_<law>.yaml (core/presets.py).

Offline, in-process. Each preset loads; its gains meet its law's conditions with the certified
bounds (k_g of ``gravity_bound``, k_c of ``coriolis_bound``: eq. 94 at |q'| <= 1 rad/s, in the
URDF's joint angles); its closed loop, run for a count of steps from the preset's start,
ends within 0.5 deg of q_d and stays there; ``--preset`` through the CLI equals the same run
given by explicit options. Also ``urdf_path``, which resolves the presets' ``urdf`` value.
"""

from __future__ import annotations

import json
from pathlib import Path
import re

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
import yaml

from planar_arm_sim.arm.urdf_model import UrdfArm
from planar_arm_sim.closed_loop.run import run_urdf_case
from planar_arm_sim.controllers import gravity_bound as gb
from planar_arm_sim.controllers.conditions_n import arm_bounds, validate_n
from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.core.names import CONTROLLER_NODE, PLANT_NODE
from planar_arm_sim.core.presets import (
    load_case, load_urdf_case, NAMES, preset_path, PRESETS, share_dir, URDF_ARMS, URDF_PRESETS,
    urdf_path)
from planar_arm_sim.limits import DEFAULT_VELOCITY_BOUND, DT_RANGE
from test.in_process import run_cli

REPO = Path(__file__).resolve().parent.parent
TOLERANCE_DEG = 0.5  # the final error, and the band it must stay in
RUN_S = 2.5  # sim time of each convergence run (its step count is this over the preset's dt)
HOLD_S = 0.5  # the run's last part, in which the error must stay in the band
# Presets that run with enforce_conditions off (each would say why in its comments): none, every
# preset meets its law's conditions with the certified bounds.
NOT_ENFORCED: frozenset[str] = frozenset()
pytestmark = pytest.mark.filterwarnings('error')


def arm_and_law(name: str) -> tuple[str, str]:
    arm = next(a for a in URDF_ARMS if name.startswith(a + '_'))
    return arm, name[len(arm) + 1:]


@pytest.fixture(scope='module')
def arms() -> dict[str, UrdfArm]:
    return {a: UrdfArm(share_dir() / 'urdf' / f'{a}.urdf') for a in URDF_ARMS}


@pytest.fixture(scope='module')
def bounds(arms) -> dict:
    """Return the certified k_g and k_c per arm: the ones ``validate --urdf`` uses."""
    return {a: arm_bounds(arm, DEFAULT_VELOCITY_BOUND) for a, arm in arms.items()}


def pinocchio_model(arm: str):
    return pin.buildModelFromUrdf(str(share_dir() / 'urdf' / f'{arm}.urdf'))


def eq100b_bound(kp: np.ndarray, k_c_value: float) -> float:
    lp = np.linalg.eigvalsh(kp)
    return -k_c_value * lp[0] / lp[-1]


# --- the registry and the files ----------------------------------------------------------------

def test_one_registry_names_every_preset_and_each_file_exists():
    assert URDF_PRESETS == tuple(f'{a}_{law}' for a in URDF_ARMS for law in LAW_NAMES)
    assert len(URDF_PRESETS) == 8 and NAMES == PRESETS + URDF_PRESETS
    assert sorted(p.stem for p in (REPO / 'config' / 'urdf').glob('*.yaml')) == \
        sorted(URDF_PRESETS)
    for name in NAMES:
        folder = 'urdf' if name in URDF_PRESETS else 'paper'
        assert preset_path(name) == share_dir() / 'config' / folder / f'{name}.yaml'
        assert preset_path(name).is_file()
    with pytest.raises(ValueError, match="unknown preset 'fig9'; allowed: fig2, .*arm_6dof_augm"):
        preset_path('fig9')
    with pytest.raises(ValueError, match="'arm_6dof_pd_gravity' is a URDF arm's"):
        load_case('arm_6dof_pd_gravity')
    with pytest.raises(ValueError, match="'fig4' is not a URDF arm's"):
        load_urdf_case('fig4')


@pytest.mark.parametrize('name', URDF_PRESETS)
def test_each_preset_loads_in_the_layout_of_the_papers(name, arms):
    arm, law = arm_and_law(name)
    case = load_urdf_case(name)
    n = arms[arm].n
    assert case.law == law and case.n == n
    assert case.urdf == f'package://planar_arm_sim/urdf/{arm}.urdf'
    assert case.urdf_file == REPO / 'urdf' / f'{arm}.urdf' and case.urdf_file.is_file()
    assert case.kp.shape == case.kv.shape == (n, n)
    assert case.initial_positions.shape == case.initial_velocities.shape == (n,)
    assert not case.initial_velocities.any()
    assert DT_RANGE[0] <= case.dt <= DT_RANGE[1]
    assert case.enforce_conditions == (name not in NOT_ENFORCED)
    doc = yaml.safe_load(preset_path(name).read_text(encoding='utf-8'))
    assert list(doc) == [f'/**/{PLANT_NODE}', f'/**/{CONTROLLER_NODE}']
    plant = doc[f'/**/{PLANT_NODE}']['ros__parameters']
    ctrl = doc[f'/**/{CONTROLLER_NODE}']['ros__parameters']
    assert set(plant) == {'urdf', 'initial_positions', 'initial_velocities', 'dt', 'mode'}
    assert set(ctrl) == {'urdf', 'control_law', 'kp', 'kv', 'q_desired', 'enforce_conditions'}
    assert plant['mode'] == 'lockstep' and plant['urdf'] == ctrl['urdf']
    assert all(isinstance(x, float) for x in plant['initial_positions'] + ctrl['kp'])


@pytest.mark.parametrize('name', URDF_PRESETS)
def test_the_comments_give_the_start_and_the_goal_in_degrees(name):
    text = preset_path(name).read_text(encoding='utf-8')
    found = re.search(r'q0 = \[([^]]*)\] deg, q_d = \[([^]]*)\] deg \(joint angles', text)
    assert found, text
    q0, qd = (np.radians([float(x) for x in g.split(',')]) for g in found.groups())
    case = load_urdf_case(name)
    assert q0.tolist() == case.initial_positions.tolist()
    assert qd.tolist() == case.q_desired.tolist()
    assert np.degrees(np.abs(qd - q0)).max() >= 20  # a visible move
    assert f'planar_arm simulate --preset {name}' in text


@pytest.mark.parametrize('name', URDF_PRESETS)
def test_neither_the_start_nor_the_goal_is_a_singular_pose(name):
    arm, _ = arm_and_law(name)
    model = pinocchio_model(arm)
    data = model.createData()
    case = load_urdf_case(name)
    for theta in (case.initial_positions, case.q_desired):
        jac = pin.computeJointJacobian(model, data, gb.configuration(model, theta),
                                       model.njoints - 1)
        # rank n, well away from it: the last joint moves in n independent directions
        assert np.linalg.svd(jac, compute_uv=False)[model.nv - 1] > 0.05, theta


# --- the gains against the law's conditions ----------------------------------------------------

@pytest.mark.parametrize('name', URDF_PRESETS)
def test_the_gains_meet_every_condition_of_the_law(name, arms, bounds):
    arm, law = arm_and_law(name)
    case = load_urdf_case(name)
    bound = bounds[arm]
    result = validate_n(law, case.kp, case.kv, bound, arm=arms[arm], q_desired=case.q_desired)
    if law == 'pd_desired_gravity':
        assert bound.k_g.upper > bound.k_g.lower > 0
        assert result.kp_eigenvalues[-1] < -bound.k_g.upper  # the certified bound, not the lower
    if law == 'augmented_pd' and name not in NOT_ENFORCED:
        assert bound.k_c.upper >= bound.k_c.lower > 0
        assert np.linalg.eigvalsh(case.kv)[-1] < eq100b_bound(case.kp, bound.k_c.upper)
    if name in NOT_ENFORCED:
        assert not result.accepted and not case.enforce_conditions, result.reason
        return  # its preset says why
    assert result.accepted and result.decided, result.reason
    assert case.enforce_conditions


@pytest.mark.parametrize('name', [n for n in URDF_PRESETS if n.endswith('_augmented_pd')])
def test_the_fast_mode_of_eq100b_is_stable_at_the_presets_step_in_every_pose(name, arms):
    # (100b) puts Kv beyond k_c; the error's fast part s = phi' + Omega phi then obeys
    # M s' = Kv s, which a command held over dt keeps stable only while dt lmax(M^-1 |Kv|) < 2.
    # The lightest pose of M (a joint's own inertia and its rotor's) sets it, not q_d alone.
    arm = arms[arm_and_law(name)[0]]
    case = load_urdf_case(name)
    rng = np.random.default_rng(100)
    rates = [scipy.linalg.eigh(-case.kv, arm.inertia(theta), eigvals_only=True)[-1]
             for theta in rng.uniform(-np.pi, np.pi, (300, arm.n))]
    assert max(rates) * case.dt < 2, (max(rates), case.dt)


# --- the closed loop ---------------------------------------------------------------------------

@pytest.mark.parametrize('name', URDF_PRESETS)
def test_each_preset_converges_and_stays_settled_within_the_effort_limits(name, arms):
    arm = arms[arm_and_law(name)[0]]
    case = load_urdf_case(name)
    steps = round(RUN_S / case.dt)
    traj, metrics = run_urdf_case(case.law, case.kp, case.kv, case.initial_positions,
                                  case.q_desired, steps * case.dt, case.dt, arm,
                                  case.initial_velocities)
    assert metrics['samples'] == steps + 1
    error = np.degrees(np.abs(traj.q - case.q_desired)).max(axis=1)
    hold = round(HOLD_S / case.dt)
    assert error[0] >= 20  # it has somewhere to go
    assert error[-1] < TOLERANCE_DEG and error[-hold:].max() < TOLERANCE_DEG, \
        (error[-1], error[-hold:].max())
    assert np.degrees(np.abs(traj.dq[-1])).max() < 5.0  # at rest there, not passing through
    assert metrics['settle_time_s'] is not None
    assert (np.abs(traj.u).max(axis=0) <= arm.effort_limit).all(), np.abs(traj.u).max(axis=0)


def test_stiff_computed_torque_gains_converge_at_1ms_on_the_6dof_arm(arms):
    # Kp = -100 I, Kv = -20 I (w = 10 rad/s), the gains `simulate` of this arm is timed with:
    # the start saturates the large joints (the plant clips at <limit effort>), then it settles.
    arm = arms['arm_6dof']
    case = load_urdf_case('arm_6dof_computed_torque')
    dt = 1e-3
    steps = round(RUN_S / dt)
    traj, _ = run_urdf_case('computed_torque', -100 * np.eye(arm.n), -20 * np.eye(arm.n),
                            case.initial_positions, case.q_desired, steps * dt, dt, arm)
    error = np.degrees(np.abs(traj.q - case.q_desired)).max(axis=1)
    assert error[-round(HOLD_S / dt):].max() < TOLERANCE_DEG, error[-1]
    assert np.degrees(np.abs(traj.dq[-1])).max() < 5.0


# --- the CLI -----------------------------------------------------------------------------------

def numbers(values) -> str:
    return ','.join(repr(float(x)) for x in np.ravel(values))


def explicit(case) -> list[str]:
    """Return the options that spell out a URDF preset."""
    return ['--urdf', str(case.urdf_file), '--law', case.law, f'--kp={numbers(case.kp)}',
            f'--kv={numbers(case.kv)}', f'--qd-deg={numbers(np.degrees(case.q_desired))}']


@pytest.mark.parametrize('name', URDF_PRESETS)
def test_simulate_preset_equals_the_explicit_options(name, capsys):
    case = load_urdf_case(name)
    short = ['--duration=0.1', '--json']
    code, out, err = run_cli(['simulate', '--preset', name, *short], capsys)
    assert code == 0, err
    code, spelled, err = run_cli(['simulate', *explicit(case),
                                  f'--q0-deg={numbers(np.degrees(case.initial_positions))}',
                                  f'--dt={case.dt!r}', *short], capsys)
    assert code == 0, err
    assert json.loads(out) == json.loads(spelled)
    assert json.loads(out)['dt'] == case.dt


@pytest.mark.parametrize('name', URDF_PRESETS)
def test_validate_preset_equals_the_explicit_options(name, capsys):
    case = load_urdf_case(name)
    code, out, err = run_cli(['validate', '--preset', name, '--json'], capsys)
    code2, spelled, err2 = run_cli(['validate', *explicit(case), '--json'], capsys)
    assert (code, json.loads(out)) == (code2, json.loads(spelled)), (err, err2)
    if name not in NOT_ENFORCED:
        assert code == 0 and json.loads(out)['accepted'], out


def test_an_option_overrides_the_preset(capsys):
    case = load_urdf_case('planar_3link_computed_torque')
    argv = ['--duration=0.1', '--json', '--dt=0.0005', '--qd-deg=10,20,30']
    code, out, err = run_cli(['simulate', '--preset', case.name, *argv], capsys)
    assert code == 0, err
    code, spelled, err = run_cli(['simulate', *explicit(case)[:-1], *argv,
                                  f'--q0-deg={numbers(np.degrees(case.initial_positions))}'],
                                 capsys)
    assert code == 0, err
    res = json.loads(out)
    assert res == json.loads(spelled)
    assert res['dt'] == 0.0005 and res['qd_joint_deg'] == [10.0, 20.0, 30.0]


def test_urdf_beside_a_urdf_preset_must_name_its_arm(capsys, tmp_path):
    same = ['--urdf', str(REPO / 'urdf' / '..' / 'urdf' / 'arm_6dof.urdf')]
    code, _, err = run_cli(['simulate', '--preset', 'arm_6dof_computed_torque', *same,
                            '--duration=0.01'], capsys)
    assert code == 0, err
    for command in ('simulate', 'validate'):
        code, out, err = run_cli([command, '--preset', 'arm_6dof_computed_torque', '--urdf',
                                  str(REPO / 'urdf' / 'planar_3link.urdf')], capsys)
        assert code == 2 and not out
        lines = err.strip().splitlines()
        assert len(lines) == 1 and 'Traceback' not in err, err
        assert lines[0] == (
            f'planar_arm {command}: error: --urdf {REPO}/urdf/planar_3link.urdf is not the arm '
            'of --preset arm_6dof_computed_torque (package://planar_arm_sim/urdf/arm_6dof.urdf)'
            '; leave --urdf out with a URDF preset')


def test_a_paper_preset_still_runs_the_papers_arm(capsys):
    code, out, err = run_cli(['simulate', '--preset', 'fig4', '--duration=0.1', '--json'],
                             capsys)
    assert code == 0, err
    res = json.loads(out)
    assert res['law'] == 'pd_desired_gravity' and 'q_final_link_deg' in res
    code, _, err = run_cli(['simulate', '--preset', 'fig4', '--urdf',
                            str(REPO / 'urdf' / 'planar_3link.urdf')], capsys)
    assert code == 2 and '--preset does not apply with --urdf' in err


# --- urdf_path ---------------------------------------------------------------------------------

def test_urdf_path_resolves_a_path_a_file_uri_and_this_package():
    assert urdf_path('urdf/arm_6dof.urdf') == Path('urdf/arm_6dof.urdf')
    assert urdf_path('/tmp/x.urdf') == Path('/tmp/x.urdf')
    assert urdf_path('file:///opt/arm/x.urdf') == Path('/opt/arm/x.urdf')
    resolved = urdf_path('package://planar_arm_sim/urdf/planar_3link.urdf')
    assert resolved == share_dir() / 'urdf' / 'planar_3link.urdf' and resolved.is_file()


@pytest.mark.parametrize('text, message', [
    ('package://no_such_package_xyz/urdf/a.urdf', "package 'no_such_package_xyz'"),
    ('package://planar_arm_sim', 'is not package://PACKAGE/PATH'),
    ('package:///urdf/a.urdf', 'is not package://PACKAGE/PATH'),
])
def test_urdf_path_refuses_in_one_line_naming_the_text(text, message):
    with pytest.raises(ValueError) as info:
        urdf_path(text)
    assert repr(text) in str(info.value) and message in str(info.value)
    assert '\n' not in str(info.value)


def test_a_bad_urdf_preset_file_is_refused_naming_it(monkeypatch, tmp_path):
    import planar_arm_sim.core.presets as presets
    good = preset_path('planar_3link_pd_gravity').read_text(encoding='utf-8')
    bad = tmp_path / 'planar_3link_pd_gravity.yaml'
    bad.write_text(good.replace('    initial_velocities: [0.0, 0.0, 0.0]',
                                '    initial_velocities: [0.0, 0.0]'), encoding='utf-8')
    monkeypatch.setattr(presets, 'preset_path', lambda name: bad)
    with pytest.raises(ValueError, match=re.escape(
            f'{bad}: initial_velocities must have 3 numbers for the 3 joints of q_desired; '
            'got 2')):
        load_urdf_case('planar_3link_pd_gravity')
    bad.write_text(good.replace('urdf: package://planar_arm_sim/urdf/planar_3link.urdf',
                                'urdf: package://planar_arm_sim/urdf/arm_6dof.urdf', 1),
                   encoding='utf-8')
    with pytest.raises(ValueError, match="the plant's urdf .* must be the same arm"):
        load_urdf_case('planar_3link_pd_gravity')
