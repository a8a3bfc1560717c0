"""The plant and controller nodes on a URDF arm, in one process over real rclpy/DDS.

Each shipped URDF preset (config/urdf/) is loaded as ``--params-file`` loads it: the DDS loop in
lockstep equals the offline run (``run_urdf_case``, what ``planar_arm simulate`` runs) to 1e-9,
sample by sample, with the URDF's joint names on the wire.
"""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
import yaml

from planar_arm_sim.closed_loop.run import run_urdf_case
from planar_arm_sim.core.names import CONTROLLER_NODE, PLANT_NODE, stamp_ns
from planar_arm_sim.core.params import urdf_arm_from
from planar_arm_sim.core.presets import urdf_path
from planar_arm_sim.errors import StartupError
from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.ros.qos import RECORD_QOS
from planar_arm_sim.tools.demo import run_samples
from test.samples import DistinctCount, distinct_states, TOLERANCE

REPO = Path(__file__).resolve().parent.parent
PRESETS = sorted(p.stem for p in (REPO / 'config' / 'urdf').glob('*.yaml'))
STEPS = 300
URDF_3 = 'package://planar_arm_sim/urdf/planar_3link.urdf'


def sections(preset: str) -> tuple[dict, dict]:
    """Return the plant's and the controller's parameters of a preset file (its /** sections)."""
    doc = yaml.safe_load((REPO / 'config' / 'urdf' / f'{preset}.yaml').read_text())
    return (doc[f'/**/{PLANT_NODE}']['ros__parameters'],
            doc[f'/**/{CONTROLLER_NODE}']['ros__parameters'])


def overrides(values: dict) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def offline(plant: dict, ctrl: dict, steps: int):
    """Return the offline run of a preset (joint angles): ``steps`` steps of the plant's dt."""
    arm = urdf_arm_from(ctrl)
    n = arm.n
    traj, _ = run_urdf_case(ctrl['control_law'], np.reshape(ctrl['kp'], (n, n)),
                            np.reshape(ctrl['kv'], (n, n)), np.array(plant['initial_positions']),
                            np.array(ctrl['q_desired']), steps * plant['dt'], plant['dt'], arm)
    return arm, traj


class Probe:
    def __init__(self, ros) -> None:
        self.node = ros.node('probe')
        self.states: list[JointState] = []
        self.node.create_subscription(JointState, '/joint_states', self.states.append, RECORD_QOS)


def test_every_arm_has_a_preset_for_every_law():
    from planar_arm_sim.controllers.laws import LAW_NAMES
    arms = {'planar_3link', 'arm_6dof'}
    assert set(PRESETS) == {f'{arm}_{law}' for arm in arms for law in LAW_NAMES}


def run_preset_over_dds(ros, preset: str, steps: int) -> tuple[np.ndarray, dict]:
    """Run a preset's pair in lockstep for ``steps`` steps; assert it is the offline run.

    Returns the states' positions and the controller's parameters.
    """
    plant_values, ctrl_values = sections(preset)
    assert plant_values['urdf'] == ctrl_values['urdf']
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=overrides(plant_values))
    ros.add(ControllerNode, parameter_overrides=overrides(ctrl_values))
    distinct = DistinctCount(probe.states)
    assert ros.spin_until(lambda: distinct() > steps, timeout=max(120.0, steps / 4.0))
    counts = plant.lockstep.counts
    assert counts['unanswered_steps'] == 0 and counts['held_steps'] == 0, counts
    assert plant.stats['invalid_commands'] == 0
    arm, traj = offline(plant_values, ctrl_values, steps)
    got = distinct_states(probe.states)[:steps + 1]
    dt_ns = int(round(plant_values['dt'] * 1e9))
    assert [stamp_ns(m) for m in got] == [k * dt_ns for k in range(steps + 1)]
    assert all(list(m.name) == list(arm.joint_names) for m in got)
    q = np.array([m.position for m in got])
    dq = np.array([m.velocity for m in got])
    eff = np.array([m.effort for m in got])
    assert np.abs(q - traj.q[:steps + 1]).max() <= TOLERANCE, preset
    assert np.abs(dq - traj.dq[:steps + 1]).max() <= TOLERANCE, preset
    assert np.all(eff[0] == 0.0)
    assert np.abs(eff[1:] - traj.u[:steps]).max() <= TOLERANCE, preset
    assert np.abs(traj.q[steps] - traj.q[0]).max() > 1e-3  # the arm moved
    return q, ctrl_values


@pytest.mark.parametrize('preset', PRESETS)
def test_lockstep_on_a_urdf_arm_equals_the_offline_run(ros, preset):
    run_preset_over_dds(ros, preset, STEPS)


@pytest.mark.parametrize('preset', ['planar_3link_augmented_pd', 'arm_6dof_pd_desired_gravity'])
def test_a_urdf_preset_converges_over_dds(ros, preset):
    # run until the preset's run has settled (docs/urdf_arms.md: 0.5 deg within 1.8 s)
    q, ctrl = run_preset_over_dds(ros, preset, 2000)
    error = np.degrees(np.abs(q - np.array(ctrl['q_desired']))).max(axis=1)
    assert error[0] > 10 and error[-200:].max() < 0.5, (error[0], error[-200:].max())


def test_robot_description_text_is_the_same_arm_as_its_file(ros):
    plant_values, ctrl_values = sections(PRESETS[0])
    text = urdf_path(plant_values['urdf']).read_text()
    for values in (plant_values, ctrl_values):
        del values['urdf']
        values['robot_description'] = text
    probe = Probe(ros)
    ros.add(PlantNode, parameter_overrides=overrides(plant_values))
    ros.add(ControllerNode, parameter_overrides=overrides(ctrl_values))
    distinct = DistinctCount(probe.states)
    assert ros.spin_until(lambda: distinct() > 50, timeout=120.0)
    arm, traj = offline(plant_values, ctrl_values, 50)
    got = distinct_states(probe.states)[:51]
    assert np.abs(np.array([m.position for m in got]) - traj.q).max() <= TOLERANCE


def gains(n: int, p: float, v: float) -> dict:
    return {'kp': (-p * np.eye(n)).ravel().tolist(), 'kv': (-v * np.eye(n)).ravel().tolist()}


@pytest.mark.parametrize('node_cls, values, words', [
    (PlantNode, {'urdf': URDF_3, 'robot_description': '<robot name="x"/>'},
     'set one of urdf and robot_description, not both'),
    (PlantNode, {'urdf': 'no/such/arm.urdf'}, 'urdf: cannot read the URDF file no/such/arm.urdf'),
    (PlantNode, {'urdf': 'package://no_such_package/arm.urdf'},
     "package 'no_such_package' is not on the ament index"),
    (PlantNode, {'urdf': URDF_3, 'initial_positions': [0.0, 0.0]},
     'initial_positions must have 3 elements'),
    (PlantNode, {'urdf': URDF_3, 'initial_velocities': [0.0, 2e6, 0.0]},
     'initial_velocities must keep |dq| <= 1e+06 rad/s (joint coordinates); got [0.0, 2000000.0'),
    (ControllerNode, {'robot_description': '<robot name="x"><joint name="j" type="prismatic"/>'
                      '</robot>'}, "joint 'j' is of type 'prismatic'"),
    (ControllerNode, {'urdf': URDF_3}, 'kp and kv are the gains of the URDF arm planar_3link: '
     '9 numbers each'),
    (ControllerNode, {'urdf': URDF_3, **gains(3, 1.0, 1.0), 'control_law': 'pd_gravity',
                      'joints': ['joint1', 'joint2', 'elbow']},
     "joints must name the URDF arm's 3 joints ['joint1', 'joint2', 'joint3']"),
    (ControllerNode, {'urdf': URDF_3, 'kp': [-1.0] * 4, 'kv': [-1.0] * 4},
     'kp must have 9 elements'),
    (ControllerNode, {'gain_coordinates': 'joint'}, "gain_coordinates = 'joint' needs a URDF arm"),
])
def test_a_urdf_arm_the_node_cannot_run_is_one_clear_line(ros, node_cls, values, words):
    with pytest.raises(StartupError) as err:
        ros.add(node_cls, parameter_overrides=overrides(values))
    assert words in str(err.value) and '\n' not in str(err.value)


def test_gains_on_a_urdf_arm_go_through_its_certified_k_g(ros):
    ctrl = ros.add(ControllerNode, parameter_overrides=overrides(
        {'urdf': URDF_3, **gains(3, 10.0, 2.0), 'control_law': 'pd_gravity'}))
    client = ros.node('client').create_client(SetParameters,
                                              '/planar_arm_controller/set_parameters')
    request = SetParameters.Request(parameters=[
        Parameter('control_law', value='pd_desired_gravity').to_parameter_msg()])
    result = ros.call(client, request).results[0]
    assert not result.successful
    assert 'pd_desired_gravity needs λmax(Kp) < −k_g (eq. 54a)' in result.reason
    assert ctrl.get_parameter('control_law').value == 'pd_gravity'
    k_g = ctrl.urdf.bounds(1.0).k_g
    strong = gains(3, 1.1 * k_g.upper, 2.0)
    request = SetParameters.Request(parameters=[
        Parameter(k, value=v).to_parameter_msg() for k, v in
        [('kp', strong['kp']), ('control_law', 'pd_desired_gravity')]])
    results = ros.call(client, request).results
    assert all(r.successful for r in results), [r.reason for r in results]
    assert ctrl.decision.config.law == 'pd_desired_gravity'


def test_link_coordinates_give_the_papers_convention_on_a_urdf_arm(ros):
    # the paper's arm through its URDF, gains on absolute link angles: the law the paper's
    # closed form runs (ControlLaw), in joint order on the wire
    from planar_arm_sim.core.presets import load_case
    case = load_case('fig4')
    ctrl = ros.add(ControllerNode, parameter_overrides=overrides({
        'urdf': 'package://planar_arm_sim/urdf/planar_arm.urdf', 'gain_coordinates': 'link',
        'control_law': case.law, 'kp': list(case.kp), 'kv': list(case.kv),
        'q_desired': list(case.q_desired_joint)}))
    from planar_arm_sim.controllers.laws import ControlLaw
    from planar_arm_sim.arm.model import ArmModel, joint_to_link
    exact = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                       case.q_desired_link, ArmModel())
    theta, dtheta = [0.3, -0.4], [0.1, 0.2]
    got = ctrl.decision.law.evaluate(theta, dtheta)
    want = exact.evaluate(*joint_to_link(theta), *joint_to_link(dtheta))
    # the URDF's tip mass (1e-12 kg) is the only difference
    assert np.allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.process
def test_demo_runs_a_urdf_preset_and_reports_its_joints(ros_env):
    proc = subprocess.run(
        [str(Path(sys.executable).parent / 'planar_arm'), 'demo', '--preset',
         'planar_3link_computed_torque', '--duration', '0.3'],
        env=ros_env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'demo: 300 lockstep steps' in proc.stdout, proc.stdout
    assert 'final t = 0.300 s: planar_3link joints joint1, joint2, joint3: q = ' in proc.stdout
    assert "exit codes: {'plant': 0, 'controller': 0}" in proc.stdout


def test_the_demo_reports_the_requested_sim_time_only():
    # states the monitor took after the run's end (before the stop reached the plant) are not
    # part of it: the last kept state's command is the effort the next state carries
    samples = [(k * 0.001, [0.0], [0.0], [float(k)]) for k in range(13)]
    kept, command = run_samples(samples, 0.010, [99.0])
    assert [s[0] for s in kept] == [k * 0.001 for k in range(11)]
    assert command == [11.0]
    kept, command = run_samples(samples[:11], 0.010, [99.0])
    assert len(kept) == 11 and command == [99.0]
