"""A serial arm from its URDF through Pinocchio (arm/urdf_model.py): closed forms and physics.

The paper's arm read from urdf/planar_arm.urdf in absolute link angles equals ArmModel's eq. (101);
the two example arms obey what every rigid-body model must (M symmetric positive definite,
M' - 2C skew, G = dV/dq, energy kept without input, forward = inverse dynamics inverted); what
the model does not take is refused in one line naming the joint.
"""

import ast
import math
from pathlib import Path
import subprocess
import sys
import warnings

import numpy as np
import pinocchio as pin
import pytest

from planar_arm_sim.arm.integrate import rk4_step, rk4_step_n, simulate
from planar_arm_sim.arm.model import ArmModel, D, JOINT_TO_LINK
from planar_arm_sim.arm.urdf_model import link_angles_map, UrdfArm
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.controllers.laws_n import ControlLawN
from planar_arm_sim.core.presets import load_case, share_dir
from planar_arm_sim.errors import ModelError, SimulationError
from test.in_process import without_tip_mass

REPO = Path(__file__).resolve().parent.parent
URDF = share_dir() / 'urdf'
PAPER_URDF = URDF / 'planar_arm.urdf'
EXAMPLES = ('planar_3link.urdf', 'arm_6dof.urdf')
# Both sides are double precision: the closed form and Pinocchio's recursions round differently,
# at ~1e-14 of each quantity.
RTOL = 1e-12
# The shipped file's tip frame carries 1e-12 kg (urdf/planar_arm.urdf says why), which the closed
# form does not have: ~5e-12 N m of gravity at the 0.9 m reach, and 2e-12 of M22 (0.0725 kg m^2),
# which the solve for q'' amplifies to ~2e-11 of the largest accelerations.
RTOL_TIP = 1e-10
N_STATES = 200


def relative(actual: np.ndarray, expected: np.ndarray) -> float:
    """Worst entry error relative to the reference's size (at least 1: an absolute floor)."""
    return float(np.max(np.abs(actual - expected)) / max(1.0, np.max(np.abs(expected))))


@pytest.fixture(scope='module')
def paper_arm() -> UrdfArm:
    """Build the paper's arm from its URDF text (robot_description), in absolute link angles."""
    return UrdfArm(without_tip_mass(PAPER_URDF.read_text(encoding='utf-8')),
                   coordinates=link_angles_map(2))


@pytest.fixture(scope='module')
def states() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(q, q', U) in link coordinates: angles over several turns, fast motion, large torques."""
    rng = np.random.default_rng(20261222)
    return [(rng.uniform(-6 * math.pi, 6 * math.pi, 2), rng.uniform(-20.0, 20.0, 2),
             rng.uniform(-50.0, 50.0, 2)) for _ in range(N_STATES)]


def worst_errors(arm, model: ArmModel, states) -> dict[str, float]:
    worst: dict[str, float] = {}
    for q, dq, u in states:
        for key, actual, expected in (
                ('inertia', arm.inertia(q), model.inertia(q)),
                ('coriolis', arm.coriolis(q, dq), model.coriolis(q, dq)),
                ('coriolis_vector', arm.coriolis(q, dq) @ dq, model.coriolis(q, dq) @ dq),
                ('gravity', arm.gravity(q), model.gravity(q)),
                ('gravity_jacobian', arm.gravity_jacobian(q), model.gravity_jacobian(q)),
                ('forward_dynamics', arm.forward_dynamics(q, dq, u),
                 model.forward_dynamics(q, dq, u))):
            worst[key] = max(worst.get(key, 0.0), relative(actual, expected))
    return worst


# --- the paper's arm: the URDF path equals the closed form ------------------------------------

def test_paper_arm_through_the_urdf_equals_the_closed_form(paper_arm, states):
    assert paper_arm.joint_names == ('joint1', 'joint2') and paper_arm.n == 2
    np.testing.assert_array_equal(paper_arm.joint_to_coordinates, JOINT_TO_LINK)
    # U are joint torques on both: the input map on the absolute angles is the paper's D
    np.testing.assert_array_equal(paper_arm.input_matrix, D)
    worst = worst_errors(paper_arm, ArmModel(), states)
    assert all(err < RTOL for err in worst.values()), worst


def test_the_shipped_paper_urdf_equals_the_closed_form_but_for_its_tip(states):
    worst = worst_errors(UrdfArm(PAPER_URDF, link_angles_map(2)), ArmModel(), states)
    assert all(err < RTOL_TIP for err in worst.values()), str(worst)


def test_the_comparison_sees_the_coordinates_and_the_parameters(states):
    # In joint coordinates (no map) every quantity differs from eq. 101 (in link angles).
    joint = worst_errors(UrdfArm(PAPER_URDF), ArmModel(), states)
    assert all(joint[key] > 1e-3 for key in (
        'inertia', 'coriolis', 'gravity', 'gravity_jacobian', 'forward_dynamics')), joint
    # A 1 % heavier link 2 in the closed form is seen far above the tolerance.
    wrong = worst_errors(UrdfArm(PAPER_URDF, link_angles_map(2)), ArmModel(m2=1.01), states)
    assert all(err > 1e6 * RTOL for err in wrong.values()), wrong


def test_fig4_runs_the_same_through_both_models(paper_arm):
    c = load_case('fig4')
    law = ControlLaw(c.law, c.kp, c.kv, c.q_desired_link, ArmModel())
    closed = simulate(ArmModel(), law, c.q0_link, c.dq0_link, 2.0, 1e-3)
    urdf = simulate(paper_arm, law, c.q0_link, c.dq0_link, 2.0, 1e-3)
    assert len(urdf.t) == len(closed.t) == 2001
    assert np.abs(urdf.q - closed.q).max() <= 1e-9
    assert np.abs(urdf.dq - closed.dq).max() <= 1e-8
    assert np.abs(urdf.u - closed.u).max() <= 1e-7
    # the run went somewhere: most of the way from q0 = 0 toward q_d = [90, -45] deg
    assert np.abs(closed.q[-1]).max() > 0.5 and np.abs(closed.dq).max() > 1.0


def test_the_array_step_is_the_paper_step_term_by_term():
    model = ArmModel()
    x = (0.3, -1.2, 4.0, -7.0)
    paper = rk4_step(model, x, 12.0, -3.0, 1e-3)
    generic = rk4_step_n(model, x, np.array([12.0, -3.0]), 1e-3)
    # only forward_dynamics' 2x2 solve and accel's closed form differ, at rounding level
    assert len(generic) == 4
    np.testing.assert_allclose(generic, paper, rtol=1e-13, atol=1e-13)


def test_simulate_refuses_a_state_or_command_of_the_wrong_size(paper_arm):
    with pytest.raises(SimulationError, match='must have 2 angles and 2 rates; got 3 and 3'):
        simulate(ArmModel(), lambda q, dq: np.zeros(2), np.zeros(3), np.zeros(3), 0.01)
    with pytest.raises(SimulationError, match='returned 3 torques .* for the 2 joints at step 0'):
        simulate(paper_arm, lambda q, dq: np.zeros(3), np.zeros(2), np.zeros(2), 0.01)


# --- the example arms ------------------------------------------------------------------------

@pytest.fixture(scope='module', params=EXAMPLES)
def example(request) -> UrdfArm:
    return UrdfArm(URDF / request.param)


def random_poses(arm: UrdfArm, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-2 * math.pi, 2 * math.pi, arm.n), rng.uniform(-5.0, 5.0, arm.n))
            for _ in range(count)]


def test_examples_declare_joints_limits_and_valid_inertias(example):
    model = pin.buildModelFromUrdf(str(URDF / f'{example.name}.urdf'))
    assert example.joint_names == tuple(model.names)[1:] and example.n == model.nv
    assert example.n == {'planar_3link': 3, 'arm_6dof': 6}[example.name]
    # the limits as Pinocchio's own URDF reader sees them, every one finite and positive
    np.testing.assert_array_equal(example.effort_limit, model.effortLimit)
    np.testing.assert_array_equal(example.velocity_limit, model.velocityLimit)
    assert np.all(example.effort_limit > 0) and np.all(np.isfinite(example.velocity_limit))
    for joint_id in range(1, model.njoints):
        inertia = model.inertias[joint_id]
        assert inertia.mass > 0
        a, b, c = np.linalg.eigvalsh(inertia.inertia)
        assert min(a, b, c) > 0 and a + b >= c  # eigvalsh sorts: c is the largest
    # the holding torque of every pose is within the effort limits (the limits are usable)
    for q, _ in random_poses(example, 50, 1):
        assert np.all(np.abs(example.gravity(q)) < example.effort_limit)


def test_example_inertia_is_symmetric_positive_definite(example):
    for q, _ in random_poses(example, 100, 2):
        m = example.inertia(q)
        np.testing.assert_array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0


@pytest.mark.parametrize('coordinates', ['joint', 'absolute'])
def test_m_dot_minus_two_c_is_skew(coordinates):
    # the planar arm in both coordinates: the map must keep Property 2
    arm = UrdfArm(URDF / 'planar_3link.urdf',
                  link_angles_map(3) if coordinates == 'absolute' else None)
    h = 1e-6
    for q, dq in random_poses(arm, 50, 3):
        m_dot = (arm.inertia(q + h * dq) - arm.inertia(q - h * dq)) / (2 * h)
        n = m_dot - 2 * arm.coriolis(q, dq)
        # central differences: truncation ~h^2, rounding ~1e-16 / h
        assert np.abs(n + n.T).max() < 1e-7 * max(1.0, np.abs(m_dot).max())


def test_example_6dof_m_dot_minus_two_c_is_skew():
    arm = UrdfArm(URDF / 'arm_6dof.urdf')
    h = 1e-6
    for q, dq in random_poses(arm, 50, 4):
        m_dot = (arm.inertia(q + h * dq) - arm.inertia(q - h * dq)) / (2 * h)
        n = m_dot - 2 * arm.coriolis(q, dq)
        assert np.abs(n + n.T).max() < 1e-7 * max(1.0, np.abs(m_dot).max())


def test_example_gravity_is_the_gradient_of_the_potential(example):
    h = 1e-6
    for q, _ in random_poses(example, 30, 5):
        zero = np.zeros(example.n)
        grad = np.array([(example.energy(q + h * e, zero) - example.energy(q - h * e, zero))
                         / (2 * h) for e in np.eye(example.n)])
        g = example.gravity(q)
        # truncation ~h^2 V''' (1e-11), rounding ~1e-16 V / h (1e-8 with V ~ 60 J)
        assert np.abs(grad - g).max() < 1e-6 * max(1.0, np.abs(g).max())
        jac = np.array([(example.gravity(q + h * e) - example.gravity(q - h * e)) / (2 * h)
                        for e in np.eye(example.n)]).T
        jg = example.gravity_jacobian(q)
        assert np.abs(jac - jg).max() < 1e-6 * max(1.0, np.abs(jg).max())


@pytest.mark.parametrize('name, coordinates', [
    ('planar_3link.urdf', None), ('planar_3link.urdf', 'absolute'), ('arm_6dof.urdf', None)])
def test_forward_dynamics_inverts_inverse_dynamics(name, coordinates):
    arm = UrdfArm(URDF / name, link_angles_map(3) if coordinates else None)
    model = pin.buildModelFromUrdf(str(URDF / name))
    data = model.createData()
    rng = np.random.default_rng(6)
    for q, dq in random_poses(arm, 50, 7):
        u = rng.uniform(-1.0, 1.0, arm.n) * arm.effort_limit
        ddq = arm.forward_dynamics(q, dq, u)
        theta, dtheta, ddtheta = arm.to_joint(q), arm.to_joint(dq), arm.to_joint(ddq)
        x = np.concatenate([[math.cos(a), math.sin(a)] for a in theta]) if model.nq == 2 * arm.n \
            else theta
        tau = pin.rnea(model, data, x, dtheta, ddtheta)
        assert relative(tau, u) < 1e-10
        np.testing.assert_allclose(arm.inverse_dynamics(q, dq, ddq), tau, rtol=0, atol=1e-12)
        # and the textbook terms agree with ABA: M q'' + C q' + G = D U, in the coordinates q
        lhs = arm.inertia(q) @ ddq + arm.coriolis(q, dq) @ dq + arm.gravity(q)
        assert relative(lhs, arm.input_matrix @ u) < 1e-10


@pytest.mark.parametrize('name, coordinates', [
    ('planar_3link.urdf', None), ('planar_3link.urdf', 'absolute'), ('arm_6dof.urdf', None)])
def test_the_unchecked_dynamics_are_the_checked_ones(name, coordinates):
    """UrdfArm.unchecked gives every quantity of the checked API.

    Bit for bit in joint coordinates; with a map T to round-off, since numpy's matrix products
    of the transform may round one call differently from the next (memory alignment).
    """
    arm = UrdfArm(URDF / name, link_angles_map(3) if coordinates else None)
    fast = arm.unchecked
    rng = np.random.default_rng(8)
    for q, dq in random_poses(arm, 20, 9):
        u = rng.uniform(-1.0, 1.0, arm.n) * arm.effort_limit
        for key, args in (('inertia', (q,)), ('coriolis', (q, dq)), ('gravity', (q,)),
                          ('gravity_jacobian', (q,)), ('inverse_dynamics', (q, dq, u)),
                          ('forward_dynamics', (q, dq, u)), ('energy', (q, dq)),
                          ('to_joint', (q,))):
            fast_value, value = getattr(fast, key)(*args), getattr(arm, key)(*args)
            if coordinates is None:
                np.testing.assert_array_equal(fast_value, value, err_msg=key)
            else:
                assert relative(fast_value, value) <= 1e-15, key
        if coordinates is None:
            m = fast.inertia(q)
            np.testing.assert_array_equal(m, m.T)


def test_simulate_checks_the_state_once_and_steps_unchecked():
    """The RK4 stages of a URDF arm's loop skip the argument checks; the state is still checked.

    The law checks (q, q') once per call, and nothing else does: no check per RK4 stage. The
    trajectory is the checked API's step, term by term (rk4_step_n through forward_dynamics).
    """
    arm = UrdfArm(URDF / 'arm_6dof.urdf')
    n, steps = arm.n, 20
    law = ControlLawN('computed_torque', -100.0 * np.eye(n), -20.0 * np.eye(n),
                      np.linspace(0.5, -0.5, n), arm)
    labels = []
    checked = arm.checked

    def counting(value, label):
        labels.append(label)
        return checked(value, label)
    arm.checked = counting
    law = ControlLawN(law.name, law.kp, law.kv, law.q_desired, arm)
    traj = simulate(arm, law, np.zeros(n), np.zeros(n), steps * 1e-3, 1e-3)
    assert labels == ['q', 'dq'] * (steps + 1)
    arm.checked = checked

    class Checked:  # forward_dynamics only: the checked API, as any other model offers it
        n = arm.n
        forward_dynamics = arm.forward_dynamics
    x = (0.0,) * (2 * n)
    for k in range(steps):
        np.testing.assert_array_equal(traj.q[k], x[:n])
        x = rk4_step_n(Checked(), x, traj.u[k], 1e-3)
    np.testing.assert_array_equal(traj.dq[steps], x[n:])


def test_a_diverging_urdf_run_stops_in_one_error_without_a_warning():
    """A Kv far past what a 1 ms held command holds diverges: the divergence rule stops it."""
    arm = UrdfArm(URDF / 'arm_6dof.urdf')
    # Kv / M near 1e6 / s against the 2 / dt = 2e3 / s a held command keeps stable
    law = ControlLawN('pd_gravity', -1e4 * np.eye(6), -1e5 * np.eye(6), np.full(6, 0.5), arm)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        with pytest.raises(SimulationError, match=r'the state stopped being finite .* after '
                                                  r't = \S+ s \(step \d+\); last finite state'):
            simulate(arm, law, np.zeros(6), np.zeros(6), 1.0, 1e-3)


def unforced_energy_drift(arm: UrdfArm, dt: float) -> float:
    """Worst |E(t) - E(0)| of a 2 s unforced RK4 run, relative to the run's peak kinetic energy."""
    q0 = np.linspace(0.3, -0.6, arm.n)
    run = simulate(arm, lambda q, dq: np.zeros(arm.n), q0, np.full(arm.n, 0.5), 2.0, dt)
    energy = np.array([arm.energy(q, dq) for q, dq in zip(run.q, run.dq)])
    kinetic = np.array([0.5 * dq @ arm.inertia(q) @ dq for q, dq in zip(run.q, run.dq)])
    return float(np.abs(energy - energy[0]).max() / kinetic.max())


def test_example_keeps_its_energy_without_input(example):
    # RK4's energy error is O(dt^4): at 1 ms it is ~1e-7 of the kinetic energy the arm reaches
    # falling from rest (a swing of about 1e-3 rad a step at the fastest joint); halving dt
    # divides it by ~16. A model that is not conservative (M not symmetric, C not the Christoffel
    # term, G not dV/dq) drifts by its own error instead, which no dt removes.
    coarse, fine = unforced_energy_drift(example, 1e-3), unforced_energy_drift(example, 5e-4)
    assert coarse < 1e-5, coarse
    assert 8 < coarse / fine < 32, (coarse, fine)


# --- refusals ----------------------------------------------------------------------------------

def three_link_xml() -> str:
    return (URDF / 'planar_3link.urdf').read_text(encoding='utf-8')


BRANCH = """
  <joint name="jointB" type="revolute">
    <parent link="link1"/>
    <child link="linkB"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
  </joint>
  <link name="linkB">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
</robot>"""
FIXED_BRANCH = """
  <joint name="camera_joint" type="fixed">
    <parent link="link1"/>
    <child link="camera"/>
    <origin xyz="0.2 0 0.05" rpy="0 0 0"/>
  </joint>
  <link name="camera"/>
</robot>"""


@pytest.mark.parametrize('edit, says', [
    (lambda x: x.replace('name="joint2" type="continuous"', 'name="joint2" type="prismatic"'),
     "joint 'joint2' is of type 'prismatic'; a URDF arm takes revolute, continuous, fixed"),
    (lambda x: x.replace('name="joint1" type="continuous"', 'name="joint1" type="floating"'),
     "joint 'joint1' is of type 'floating'"),
    (lambda x: x.replace('</robot>', BRANCH),
     "is not a serial chain: joints 'joint2', 'jointB' all move from joint 'joint1'"),
    (lambda x: x[:len(x) // 2], 'robot_description is not well-formed XML: '),
    (lambda x: x.replace('<robot name="planar_3link">', '<robt name="planar_3link">', 1),
     'robot_description is not well-formed XML: mismatched tag'),
    (lambda x: '<sdf version="1.9"></sdf>', 'its root element is <sdf>, not <robot>'),
    (lambda x: x.replace(
        '<dynamics damping="0" friction="0"/>\n  </joint>\n\n  <link name="link2">',
        '<mimic joint="joint1"/>\n  </joint>\n\n  <link name="link2">'),
     "joint 'joint2' mimics another joint"),
])
def test_refusals_are_one_clear_line(edit, says):
    with pytest.raises(ModelError) as err:
        UrdfArm(edit(three_link_xml()))
    message = str(err.value)
    assert says in message and '\n' not in message, message


def test_a_joint_without_limit_has_an_infinite_one():
    arm = UrdfArm(three_link_xml().replace('<limit effort="25" velocity="4.0"/>', ''))
    np.testing.assert_array_equal(arm.effort_limit, [60.0, math.inf, 8.0])
    np.testing.assert_array_equal(arm.velocity_limit, [3.0, math.inf, 6.0])


def test_a_fixed_branch_is_still_a_serial_arm():
    arm = UrdfArm(three_link_xml().replace('</robot>', FIXED_BRANCH))
    assert arm.joint_names == ('joint1', 'joint2', 'joint3')


@pytest.mark.parametrize('call, says', [
    (lambda a: a.inertia([0.1, 0.2]), 'q must be 3 numbers (the joints of planar_3link); '
                                      'got shape (2,)'),
    (lambda a: a.gravity([0.1, math.nan, 0.0]), 'q must be finite; got [0.1, nan, 0.0]'),
    (lambda a: a.forward_dynamics(np.zeros(3), np.zeros(3), [1.0, math.inf, 0.0]),
     'u must be finite'),
    (lambda a: a.coriolis(np.zeros(3), np.zeros(4)), 'dq must be 3 numbers'),
])
def test_bad_arrays_are_refused(call, says):
    arm = UrdfArm(URDF / 'planar_3link.urdf')
    with pytest.raises(ModelError) as err:
        call(arm)
    assert str(err.value).startswith(says), str(err.value)


@pytest.mark.parametrize('kwargs, says', [
    ({'source': 'no/such/arm.urdf'}, 'cannot read the URDF file no/such/arm.urdf'),
    ({'source': 42}, 'a URDF arm is built from a file path or URDF XML text; got int'),
    ({'coordinates': np.eye(2)}, 'coordinates must be a 3 x 3 matrix'),
    ({'coordinates': np.ones((3, 3))}, 'coordinates must be invertible: condition number'),
    ({'coordinates': np.full((3, 3), math.nan)}, 'coordinates must be finite'),
])
def test_bad_sources_and_coordinates_are_refused(kwargs, says):
    kwargs = {'source': URDF / 'planar_3link.urdf', **kwargs}
    with pytest.raises(ModelError) as err:
        UrdfArm(kwargs.pop('source'), **kwargs)
    assert says in str(err.value) and '\n' not in str(err.value), str(err.value)


def test_pinocchio_is_imported_lazily():
    # Every import of Pinocchio is inside a function: the paper's path never pays for it.
    importers = []
    for root in ('planar_arm_sim', 'controllers'):
        for path in sorted((REPO / root).rglob('*.py')):
            tree = ast.parse(path.read_text(encoding='utf-8'))
            for node in ast.walk(tree):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                    [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
                if any(n.split('.')[0] == 'pinocchio' for n in names):
                    importers.append((path.relative_to(REPO).as_posix(), node.col_offset > 0))
    assert ('planar_arm_sim/arm/urdf_model.py', True) in importers, importers
    assert all(lazy for _, lazy in importers), importers


@pytest.mark.process
def test_the_papers_path_does_not_load_pinocchio():
    """The nodes, the CLI and a validate and simulate of the paper's arm, in a process."""
    code = ('import sys, contextlib, io\n'
            'import planar_arm_sim.ros.plant_node, planar_arm_sim.ros.controller_node\n'
            'import planar_arm_sim.ros.recorder, planar_arm_sim.ros.composed\n'
            'from planar_arm_sim.tools import cli\n'
            'with contextlib.redirect_stdout(io.StringIO()):\n'
            '    for argv in (["validate", "--preset", "fig4"],\n'
            '                 ["simulate", "--preset", "fig4", "--duration", "0.1"]):\n'
            '        assert cli.main(argv) == 0, argv\n'
            'print("pinocchio" in sys.modules)\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.splitlines()[-1] == 'False', proc.stdout
