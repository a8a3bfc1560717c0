"""The plant and controller nodes in one process, over real rclpy/DDS (loopback, own domain)."""

from __future__ import annotations

import json
import math
from pathlib import Path
import re
import signal

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout
from std_srvs.srv import Trigger

from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.tools.processes import executable
from planar_arm_sim.arm.integrate import rk4_step
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.arm.paper import K_G
from planar_arm_sim.core.names import COMMANDS_TOPIC, stamp_label, stamp_seconds as stamp_s
from planar_arm_sim.core.params import plain
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.ros.qos import RECORD_QOS
from test.samples import (
    assert_equals_offline, DistinctCount, distinct_states, EQUIVALENCE_STEPS, offline)

REPO = Path(__file__).resolve().parent.parent

CTRL = '/planar_arm_controller'


def loop_guard(steps: int) -> float:
    """Return the wall seconds after which an in-process loop of ``steps`` steps is hung.

    A deadlock guard, never a performance bound: at load 18 the in-process loop (plant,
    controller and probe on one executor) ran under 20 steps/s; the guard allows 4.
    """
    return max(120.0, steps / 4.0)


def controller_params(case_name: str, **extra) -> list[Parameter]:
    case = load_case(case_name)
    values = {'control_law': case.law, 'kp': [float(x) for x in case.kp],
              'kv': [float(x) for x in case.kv], 'q_desired': list(case.q_desired_joint),
              'enforce_conditions': case.enforce_conditions, **extra}
    return [Parameter(k, value=v) for k, v in values.items()]


def plant_params(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Probe:
    """Every /joint_states sample, in order."""

    def __init__(self, ros) -> None:
        self.node = ros.node('probe')
        self.states: list[JointState] = []
        self.node.create_subscription(JointState, '/joint_states', self.states.append, RECORD_QOS)


def param_msg(name: str, value) -> ParameterMsg:
    return Parameter(name, value=value).to_parameter_msg()


# --- closed loop -------------------------------------------------------------------------------

def run_lockstep_against_offline(ros, case_name: str, steps: int = EQUIVALENCE_STEPS,
                                 dt: float = 0.004, deadlock_guard_s: float | None = None):
    """Run plant + controller over DDS for ``steps`` steps; return the controller node.

    Check every sample against `planar_arm simulate` and that each step was taken on its
    answer.
    """
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(dt=dt))
    ros.add(ControllerNode, parameter_overrides=controller_params(case_name))
    # distinct samples: a re-sent state (README) is one
    distinct = DistinctCount(probe.states)
    assert ros.spin_until(lambda: distinct() > steps,
                          timeout=deadlock_guard_s or loop_guard(steps))
    counts = plant.lockstep.counts
    # every step on the answer to its own state: none without one, none held
    assert counts['unanswered_steps'] == 0 and counts['held_steps'] == 0, counts
    assert counts['answered_steps'] == plant.stats['steps'] >= steps, counts
    assert plant.stats['invalid_commands'] == 0
    assert_equals_offline(probe.states, offline(case_name, steps, dt), steps, dt, case_name)
    assert list(probe.states[-1].name) == ['joint1', 'joint2']
    return ros.nodes[-1]  # the controller


# One preset per law: the DDS loop equals the offline run step by step.
@pytest.mark.parametrize('case_name', ['fig3', 'fig4', 'fig6', 'fig8'])
def test_lockstep_equals_offline_simulation_for_each_law(ros, case_name):
    """The ROS loop equals `planar_arm simulate` sample by sample."""
    run_lockstep_against_offline(ros, case_name)


# Where the loop ends, offline at the lockstep tests' dt (the DDS run is the offline run, step
# by step): within 0.01 deg of q_d (fig3 8.9 s, fig4 4.7 s, fig6 5.7 s, fig8 13.3 s at dt = 2
# ms), and Fig. 5's refused gains at a stable equilibrium other than q_d.
@pytest.mark.parametrize('case_name, duration', [
    ('fig3', 9.5), ('fig4', 5.0), ('fig6', 6.0), ('fig8', 14.0)])
def test_each_paper_case_settles_offline_at_the_lockstep_dt(case_name, duration):
    dt = 0.004
    traj = offline(case_name, int(round(duration / dt)), dt)
    err_deg = np.degrees(np.abs(traj.q[-1] - load_case(case_name).q_desired_link))
    assert err_deg.max() < 0.01, f'{case_name}: final error {err_deg} deg'


def test_fig5_runs_its_refused_gains_with_enforcement_off(ros):
    # the loop is the offline run step by step; where that run ends: the test below
    ctrl = run_lockstep_against_offline(ros, 'fig5', dt=0.005)
    assert not ctrl.decision.result.accepted


def test_fig5_settles_offline_at_a_stable_equilibrium_other_than_q_d():
    from planar_arm_sim.controllers.conditions import validate
    traj = offline('fig5', 2400, 0.005)  # 12 s
    q_final = np.degrees(traj.q[-1])
    case = load_case('fig5')
    eqs = validate(case.law, case.kp, case.kv, q_desired=case.q_desired_link,
                   equilibria=True).equilibria
    wrong = [e for e in eqs if e.stable and not e.is_desired]
    dist = min(np.abs(q_final - e.q_link_deg).max() for e in wrong)
    assert dist < 0.1, f'final {q_final} deg is not one of the stable equilibria {wrong}'
    assert abs(q_final[0] - 90) > 30


def test_changing_q_desired_moves_the_arm(ros):
    """Each command after the change is the law toward the new q_desired at its state."""
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(dt=0.005))
    ctrl = ros.add(ControllerNode, parameter_overrides=controller_params('fig4'))
    distinct = DistinctCount(probe.states)  # a re-sent state is one sample
    assert ros.spin_until(lambda: distinct() > 200, timeout=600)
    target = [math.radians(45.0), math.radians(-30.0)]
    assert ctrl.set_parameters([Parameter('q_desired', value=target)])[0].successful
    # the plant's newest state may be answered on the old q_d already; the next one is not
    n = plant.core.k + 1
    assert ros.spin_until(lambda: distinct() > n + 300, timeout=600)
    states = distinct_states(probe.states)
    case = load_case('fig4')
    new = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                     joint_to_link(target), ArmModel())
    # the effort a state carries was applied over the step before it, computed at that state
    after = [k for k in range(n, len(states) - 1)
             if np.allclose(states[k + 1].effort, law_at(new, states[k]), rtol=0, atol=1e-9)]
    assert after == list(range(n, len(states) - 1)), 'a command after the change on the old q_d'
    moved = np.abs(joint_to_link(states[-1].position) - joint_to_link(states[n].position))
    assert np.degrees(moved).max() > 1.0


# --- parameters through the real services (what `ros2 param set` does) ------------------------

@pytest.fixture
def loop(ros):
    plant = ros.add(PlantNode, parameter_overrides=plant_params(dt=0.005))
    ctrl = ros.add(ControllerNode, parameter_overrides=controller_params('fig4'))
    client_node = ros.node('param_client')
    return plant, ctrl, client_node


def set_params(ros, client_node, params: dict, atomic: bool = False):
    srv_type = SetParametersAtomically if atomic else SetParameters
    name = f'{CTRL}/set_parameters' + ('_atomically' if atomic else '')
    client = client_node.create_client(srv_type, name)
    req = srv_type.Request(parameters=[param_msg(k, v) for k, v in params.items()])
    res = ros.call(client, req)
    return [res.result] if atomic else list(res.results)


def test_refused_gain_change_names_the_condition_and_changes_nothing(ros, loop):
    _, ctrl, cn = loop
    before = list(ctrl.get_parameter('kp').value)
    [res] = set_params(ros, cn, {'kp': [-10.0, -1.0, -1.0, -20.0]})
    assert not res.successful
    assert 'eq. 54a' in res.reason and str(K_G) in res.reason and '9.9010' in res.reason
    assert list(ctrl.get_parameter('kp').value) == before
    assert np.allclose(ctrl.decision.law.kp.ravel(), before)
    # the reason ends with the nearest gains that pass, as doubles to paste
    assert re.search(r'; nearest accepted: kp=\[[^\]]+\], kv=\[[^\]]+\]$', res.reason)
    kp = json.loads(res.reason.split('kp=')[-1].split(', kv=')[0])
    [res] = set_params(ros, cn, {'kp': kp})
    assert res.successful, res.reason


def test_model_ranges_parameter_covers_a_payload(ros, loop):
    _, ctrl, cn = loop
    [res] = set_params(ros, cn, {'model_ranges': 'm2=1:1.5'})
    assert res.successful, res.reason  # Fig. 4: lambda_max(Kp) = -14.8074 < -14.715
    assert 'worst case m2 = 1.5' in ctrl.decision.result.reason
    [res] = set_params(ros, cn, {'model_ranges': 'm2=1:1.6'})
    assert not res.successful and 'k_g = 15.2055' in res.reason
    assert 'nearest accepted' in res.reason
    [res] = set_params(ros, cn, {'model_ranges': 'm2=1:x'})
    assert not res.successful
    assert res.reason == ("model_ranges: 'm2=1:x': the bounds must be numbers; got 'x' (numbers "
                          "are written in ASCII: digits 0-9, '.', 'e', a sign)")
    assert ctrl.get_parameter('model_ranges').value == 'm2=1:1.5'


def test_accepted_gain_change_is_applied(ros, loop):
    _, ctrl, cn = loop
    [res] = set_params(ros, cn, {'kp': [-16.0, -1.0, -1.0, -20.0]})
    assert res.successful, res.reason
    assert np.allclose(ctrl.decision.law.kp.ravel(), [-16.0, -1.0, -1.0, -20.0])


class Log:
    """A node's logger, standing in: the lines it was given, level by level."""

    def __init__(self) -> None:
        self.lines: dict[str, list[str]] = {}

    def __getattr__(self, level: str):
        return lambda text, **_: self.lines.setdefault(level, []).append(text) if not (
            text.startswith('waiting for ')) else None  # the plant's status until it steps


def test_a_loaded_unchanged_dump_logs_nothing_and_a_change_logs_only_itself(
        ros, loop, monkeypatch):
    plant, ctrl, cn = loop
    logs = {'/planar_arm_plant': Log(), CTRL: Log()}
    nodes = {'/planar_arm_plant': plant, CTRL: ctrl}
    for name, node in nodes.items():
        monkeypatch.setattr(node, 'get_logger', lambda log=logs[name]: log)

    def load(name: str, params: dict) -> None:  # what `ros2 param load` sends: one request
        client = cn.create_client(SetParameters, f'{name}/set_parameters')
        res = ros.call(client, SetParameters.Request(
            parameters=[param_msg(k, v) for k, v in params.items()]))
        assert all(r.successful for r in res.results), [r.reason for r in res.results]

    for name, node in nodes.items():  # `ros2 param dump`, loaded back unchanged
        names = node.list_parameters([], 0).names
        load(name, {n: plain(node.get_parameter(n).value) for n in names})
    assert {name: log.lines for name, log in logs.items()} == {'/planar_arm_plant': {}, CTRL: {}}
    same = {n: plant.get_parameter(n).value for n in ('model.m1', 'model.a1')}
    load('/planar_arm_plant', {**same, 'model.m2': 1.25})
    assert logs['/planar_arm_plant'].lines == {'info': ['plant model changed: m2 = 1.25']}
    load(CTRL, {'kp': list(load_case('fig4').kp), 'velocity_bound': 1.5})
    [line] = logs[CTRL].lines['info']
    assert line.startswith('applied velocity_bound=1.5; '), line


def test_law_switch_needs_the_gains_to_come_along_atomically(ros):
    ros.add(PlantNode, parameter_overrides=plant_params(dt=0.005))
    ctrl = ros.add(ControllerNode, parameter_overrides=controller_params('fig2'))
    cn = ros.node('param_client')
    # (104) gains under pd_desired_gravity break (54a): the law alone is refused...
    [res] = set_params(ros, cn, {'control_law': 'pd_desired_gravity'})
    assert not res.successful and 'eq. 54a' in res.reason
    assert ctrl.decision.law.name == 'pd_gravity'
    # ...and with the (107) gains, atomically, accepted.
    case = load_case('fig4')
    [res] = set_params(ros, cn, {'control_law': 'pd_desired_gravity',
                                 'kp': [float(x) for x in case.kp],
                                 'kv': [float(x) for x in case.kv]}, atomic=True)
    assert res.successful, res.reason
    assert ctrl.decision.law.name == 'pd_desired_gravity'
    assert np.allclose(ctrl.decision.law.kp.ravel(), case.kp)


def test_wrong_types_and_shapes_are_refused_with_a_reason(ros, loop):
    _, ctrl, cn = loop
    [res] = set_params(ros, cn, {'kp': [-16, -1, -1, -20]})  # integers: INTEGER_ARRAY
    assert not res.successful and 'type' in res.reason.lower()
    [res] = set_params(ros, cn, {'kp': [-16.0, -1.0, -20.0]})
    assert not res.successful and 'kp must have 4 elements' in res.reason
    [res] = set_params(ros, cn, {'control_law': 'pid'})
    assert not res.successful and 'pid' in res.reason and 'augmented_pd' in res.reason
    [res] = set_params(ros, cn, {'kv': [-2.0, -1.0, 0.5, -6.0]})
    assert not res.successful and 'Kv = Kv^T' in res.reason
    [res] = set_params(ros, cn, {'model.m1': -1.0})
    assert not res.successful
    assert tuple(ctrl.get_parameter('kp').value) == load_case('fig4').kp


def test_model_change_that_breaks_the_condition_is_refused(ros, loop):
    _, ctrl, cn = loop
    # a heavier link 1 raises k_g = g (m1 a1 + m2 l1) above |λmax(Kp)| = 14.8074
    [res] = set_params(ros, cn, {'model.m1': 3.0})
    assert not res.successful and 'k_g' in res.reason and 'eq. 54a' in res.reason
    assert ctrl.decision.config.model.m1 == 2.0


def test_enforcement_off_applies_broken_gains_with_a_warning_diagnostic(ros, loop):
    _, ctrl, cn = loop
    diags: list[DiagnosticArray] = []
    cn.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    [res] = set_params(ros, cn, {'enforce_conditions': False})
    assert res.successful
    [res] = set_params(ros, cn, {'kp': [-10.0, -1.0, -1.0, -20.0]})
    assert res.successful, res.reason
    assert not ctrl.decision.result.accepted
    assert ros.spin_until(lambda: any(
        s.name.startswith('planar_arm_controller') and s.level == DiagnosticStatus.WARN
        for d in diags for s in d.status), timeout=120)


def test_validate_gains_is_a_dry_run(ros, loop):
    _, ctrl, cn = loop
    client = cn.create_client(SetParametersAtomically, f'{CTRL}/validate_gains')
    bad = SetParametersAtomically.Request(parameters=[
        param_msg('kp', [-10.0, -1.0, -1.0, -20.0])])
    res = ros.call(client, bad)
    assert not res.result.successful and 'eq. 54a' in res.result.reason
    assert 'nearest accepted: kp=[' in res.result.reason
    good = SetParametersAtomically.Request(parameters=[
        param_msg('control_law', 'augmented_pd'), param_msg('kp', [-3.0, 1.0, 1.0, -2.0]),
        param_msg('kv', [-2.0, 1.0, 1.0, -3.0])])
    res = ros.call(client, good)
    assert res.result.successful, res.result.reason
    assert '100b' in res.result.reason
    # nothing was applied
    assert ctrl.decision.law.name == 'pd_desired_gravity'
    assert tuple(ctrl.get_parameter('kp').value) == load_case('fig4').kp
    res = ros.call(client, SetParametersAtomically.Request(parameters=[
        param_msg('no_such_parameter', 1.0)]))
    assert not res.result.successful and 'no_such_parameter' in res.result.reason


def test_diagnostics_report_law_verdict_and_margins(ros, loop):
    _, _, cn = loop
    diags: list[DiagnosticArray] = []
    cn.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)

    def controller_status():
        for d in diags:
            for s in d.status:
                if s.name == 'planar_arm_controller: gain conditions':
                    return s
        return None

    assert ros.spin_until(lambda: controller_status() is not None, timeout=120)
    s = controller_status()
    assert (s.level, s.hardware_id) == (DiagnosticStatus.OK, 'planar_arm')  # the root's arm
    values = {kv.key: kv.value for kv in s.values}
    assert values['control_law'] == 'pd_desired_gravity'
    assert values['conditions_met'] == 'True'
    assert abs(float(values['k_g']) - K_G) < 1e-9
    key = [k for k in values if k.startswith('eq. 54a: λmax(Kp)')]
    assert key and 'holds' in values[key[0]]
    margin = float(values[key[0]].split('margin ')[1])
    assert abs(margin - (-K_G + 14.8074)) < 1e-3


# --- plant services and modes ------------------------------------------------------------------

def test_reset_returns_to_the_initial_state_and_time_keeps_going(ros):
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(dt=0.005))
    ros.add(ControllerNode, parameter_overrides=controller_params('fig4'))
    cn = ros.node('reset_client')
    distinct = DistinctCount(probe.states)  # a re-sent state is one sample
    assert ros.spin_until(lambda: distinct() > 300, timeout=loop_guard(300))
    assert abs(probe.states[-1].position[0]) > 0.5
    res = ros.call(cn.create_client(Trigger, '/planar_arm_plant/reset'), Trigger.Request())
    assert res.success, res.message
    # the probe may still have states from before the reset on their way: wait for the first
    # state back at 0 (the arm is past 0.5 rad before it)
    n_at_reset = len(probe.states)

    def back_at_zero():
        return next((m for m in probe.states[n_at_reset:] if abs(m.position[0]) < 1e-12), None)
    assert ros.spin_until(lambda: back_at_zero() is not None, timeout=loop_guard(3))
    first = back_at_zero()
    assert list(first.position) == [0.0, 0.0] and list(first.velocity) == [0.0, 0.0]
    stamps = [stamp_s(m) for m in distinct_states(probe.states)]  # a re-sent state is one
    assert all(b > a for a, b in zip(stamps, stamps[1:])), 'sim time never goes back'
    assert plant.stats['resets'] == 1


def labelled(stamp_ns: int, u) -> Float64MultiArray:
    """Make a command answering the state stamped ``stamp_ns``, labelled as our controller does."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    dim = MultiArrayDimension(label=stamp_label(sec, nanosec), size=2, stride=2)
    return Float64MultiArray(layout=MultiArrayLayout(dim=[dim]), data=list(u))


def test_realtime_applies_a_command_only_while_the_state_it_answers_is_recent(ros):
    dt, timeout = 0.005, 0.2  # 40 steps of sim time
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(
        mode='realtime', dt=dt, command_timeout=timeout))
    pub = ros.node('commander').create_publisher(Float64MultiArray, COMMANDS_TOPIC, 10)
    assert ros.spin_until(lambda: len(probe.states) > 5, timeout=120)

    # unlabelled (`ros2 topic pub`): applied, then zero once it was received > timeout ago
    u = [2.0, 0.5]
    pub.publish(Float64MultiArray(data=u))
    assert ros.spin_until(lambda: list(probe.states[-1].effort) == u, timeout=120)
    assert ros.spin_until(lambda: list(probe.states[-1].effort) == [0.0, 0.0], timeout=120)
    assert plant.stats['stale_commands'] > 0

    # labelled with a state 60 steps (0.3 s of sim time) back: stale on arrival, never applied
    assert ros.spin_until(lambda: plant.core.k > 100, timeout=120)
    stale0, n = plant.stats['stale_commands'], len(probe.states)
    pub.publish(labelled(plant.core.sim_time_ns - 60 * plant.core.dt_ns, [5.0, 5.0]))
    assert ros.spin_until(lambda: plant.stats['stale_commands'] >= stale0 + 20
                          and len(probe.states) > n + 20, timeout=120)
    assert all(list(m.effort) != [5.0, 5.0] for m in probe.states)

    # labelled with the current state: applied while it lags <= 40 steps, then zero effort
    answered = plant.core.sim_time_ns
    pub.publish(labelled(answered, [1.0, -1.0]))
    assert ros.spin_until(lambda: any(list(m.effort) == [1.0, -1.0] for m in probe.states),
                          timeout=120)
    assert ros.spin_until(lambda: stamp_s(probe.states[-1]) > answered * 1e-9 + 2 * timeout,
                          timeout=60)
    applied = [stamp_s(m) for m in probe.states if list(m.effort) == [1.0, -1.0]]
    # the effort in the sample stamped t was applied over [t - dt, t]: at lag t - dt - t_answer
    lags = [round((t - dt) / dt) - round(answered * 1e-9 / dt) for t in applied]
    assert max(lags) == 40, lags  # applied up to the last step the lag rule allows, not beyond
    assert min(lags) >= 0
    assert list(probe.states[-1].effort) == [0.0, 0.0]
    # /diagnostics reports the lag in steps and ms next to the receipt age
    summary = plant.timing.summary()
    for key in ('command_lag_p50_steps', 'command_lag_p99_steps', 'command_lag_max_steps',
                'command_lag_p50_ms', 'command_lag_p99_ms', 'command_lag_max_ms',
                'command_age_p50_ms'):
        assert key in summary, key
    assert summary['command_lag_max_steps'] >= 60


def fig4_law() -> ControlLaw:
    case = load_case('fig4')
    return ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                      case.q_desired_link, ArmModel())


def law_at(law: ControlLaw, msg: JointState) -> list[float]:
    return law(joint_to_link(msg.position), joint_to_link(msg.velocity)).tolist()


def test_lockstep_waits_for_a_silent_controller_and_steps_on_only_once_it_is_gone(ros):
    probe = Probe(ros)
    diags: list[DiagnosticArray] = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(dt=0.01, lockstep_timeout=0.05))
    # a controller that is there (reads states, has a commands publisher) but never answers
    silent = ros.node('silent_controller')
    silent.create_subscription(JointState, '/joint_states', lambda _: None, RECORD_QOS)
    pub = silent.create_publisher(Float64MultiArray, COMMANDS_TOPIC, 10)

    def silent_warning():
        return next((s for d in diags for s in d.status if s.name == 'planar_arm_plant: '
                     'simulation' and s.level == DiagnosticStatus.WARN and 'silent' in s.message),
                    None)
    assert ros.spin_until(lambda: silent_warning() is not None, timeout=60)
    values = {kv.key: kv.value for kv in silent_warning().values}
    assert float(values['waiting_for_answer_s']) > 0.05
    assert values['unanswered_steps'] == '0' and values['steps'] == '0'
    # many lockstep_timeouts later: still the first state, no step taken without the answer
    assert plant.stats['steps'] == 0 and plant.lockstep.counts['unanswered_steps'] == 0
    assert probe.states and all(stamp_s(m) == 0.0 for m in probe.states)

    # the controller goes away (the graph says so): zero effort, one step per lockstep_timeout
    silent.destroy_publisher(pub)
    assert ros.spin_until(lambda: plant.lockstep.counts['unanswered_steps'] >= 10
                          and len(probe.states) > 10, timeout=60)
    assert all(list(m.effort) == [0.0, 0.0] for m in probe.states)
    stamps = [stamp_s(m) for m in probe.states]
    assert all(b >= a for a, b in zip(stamps, stamps[1:])) and stamps[-1] > stamps[0]
    assert probe.states[-1].position[0] < 0.0  # the arm falls under gravity

    # a controller comes back: the plant gets in step with it and never steps alone again
    ros.add(ControllerNode, parameter_overrides=controller_params('fig4'))
    assert ros.spin_until(lambda: plant.lockstep.counts['answered_steps'] >= 100, timeout=60)
    unanswered = plant.lockstep.counts['unanswered_steps']
    assert ros.spin_until(lambda: plant.lockstep.counts['answered_steps'] >= 200, timeout=60)
    assert plant.lockstep.counts['unanswered_steps'] == unanswered
    ros.executor.remove_node(plant)  # no step more: the probe takes every state published
    now = round(stamp_s(plant._state_msg) / 0.01)
    assert ros.spin_until(lambda: round(stamp_s(probe.states[-1]) / 0.01) == now, timeout=60)
    ros.executor.add_node(plant)  # so the harness tears it down with the rest
    law = fig4_law()
    by_stamp = {round(stamp_s(m) / 0.01): m for m in probe.states}
    answered = [k for k, m in by_stamp.items() if k - 1 in by_stamp and list(m.effort) != [0, 0]]
    assert len(answered) >= 100
    for k in answered:  # effort at sample k is the law at sample k - 1: in step
        assert np.allclose(by_stamp[k].effort, law_at(law, by_stamp[k - 1]), rtol=0, atol=1e-9)


# --- under load: CPU burners of our own (2 x the cores) ------------------------------------------

@pytest.mark.parametrize('case_name', ['fig3', 'fig4', 'fig6', 'fig8'])
def test_lockstep_under_cpu_load_equals_offline_simulation(ros, cpu_load, case_name):
    """Load slows the loop; it must not change it.

    Sample by sample `planar_arm simulate`, and not one step taken without its answer (the
    plant's own counters).
    """
    assert all(p.poll() is None for p in cpu_load)
    run_lockstep_against_offline(ros, case_name, steps=500, deadlock_guard_s=600)
    assert all(p.poll() is None for p in cpu_load), 'the load must last the whole run'


# The realtime test's energy bound holds while zero-effort stretches (a starved controller)
# last at most this many steps of the loop; test_the_energy_bound_needs_short_zero_effort_
# stretches shows it offline, and that longer ones break it.
ENERGY_BOUND_STRETCH = 50


def longest_zero_effort_stretch(efforts: list[list[float]]) -> int:
    """Return the longest run of zero-effort samples after the first one (t = 0, no effort).

    The run before the first answer counts too: a realtime plant steps on its clock, so a
    controller that starts late leaves the arm falling from rest, and the law then meets a
    moving arm, which the offline premise (the law from the first step) does not cover.
    """
    longest = run = 0
    for effort in efforts[1:]:
        run = run + 1 if effort == [0.0, 0.0] else 0
        longest = max(longest, run)
    return longest


def starved_fig4_energy(dt: float, stretch: int, max_lag: int, seed: int, steps: int = 3000,
                        per_step: float = 0.01) -> float:
    """Return the peak energy of an offline Fig. 4 run with old answers and zero-effort gaps.

    Answers up to ``max_lag`` steps old; zero effort for stretches of up to ``stretch`` steps,
    each starting with probability ``per_step`` (a starved controller).
    """
    rng = np.random.default_rng(seed)
    law, model = fig4_law(), ArmModel()
    x = (0.0, 0.0, 0.0, 0.0)
    history, zero_until, peak = [x], -1, 0.0
    for k in range(steps):
        if zero_until < k and rng.random() < per_step:
            zero_until = k + int(rng.integers(1, stretch + 1))
        if k <= zero_until:
            u = (0.0, 0.0)
        else:
            old = history[max(0, len(history) - 1 - int(rng.integers(0, max_lag + 1)))]
            u = law(np.array(old[:2]), np.array(old[2:]))
        x = rk4_step(model, x, float(u[0]), float(u[1]), dt)
        history.append(x)
        peak = max(peak, model.energy(np.array(x[:2]), np.array(x[2:])))
    return peak


def test_the_energy_bound_needs_short_zero_effort_stretches():
    # The premise of the realtime test's energy bound, offline: with its 5-step lag rule and
    # zero-effort stretches of at most ENERGY_BOUND_STRETCH steps the arm stays under the
    # bound; with stretches of 300 steps (a controller starved for 0.6 s) it does not.
    model = ArmModel()
    e_bound = model.energy(np.array([math.pi / 2, math.pi / 2]), np.zeros(2)) + 5.0
    short = [starved_fig4_energy(0.002, ENERGY_BOUND_STRETCH, 5, seed) for seed in range(6)]
    assert max(short) < e_bound, short
    long = [starved_fig4_energy(0.002, 300, 0, seed, per_step=0.003) for seed in range(6)]
    assert max(long) > e_bound, long
    assert longest_zero_effort_stretch([[0.0, 0.0], [1.0, 2.0], [0.0, 0.0], [0.0, 0.0],
                                        [3.0, 1.0], [0.0, 0.0]]) == 2
    # a controller that starts late: the arm fell for 3 steps before the first answer
    assert longest_zero_effort_stretch([[0.0, 0.0]] * 4 + [[1.0, 2.0], [0.0, 0.0]]) == 3


class FreshEfforts:
    """Check each effort a realtime run applied, as its sample comes, against the law.

    The effort in the sample stamped k was applied over [t_(k-1), t_k]: it must be the law at
    a state j with k - 1 - j <= ``lag_max``. One writer's samples arrive in order, so every
    state an effort can answer has come before it. ``applied``: efforts checked fresh;
    ``unchecked``: efforts whose window lacks a state the probe never got (cannot tell).
    """

    def __init__(self, states: list[JointState], dt: float, lag_max: int) -> None:
        self.states, self.dt, self.lag_max = states, dt, lag_max
        self.law = fig4_law()
        self.by_stamp: dict[int, JointState] = {}
        self.seen = self.applied = self.unchecked = 0

    def __call__(self) -> int:
        """Check the samples that came since the last call; return ``applied``."""
        for m in self.states[self.seen:]:
            k = round(stamp_s(m) / self.dt)
            self.by_stamp[k] = m
            if list(m.effort) != [0.0, 0.0]:
                self._check(k, m)
        self.seen = len(self.states)
        return self.applied

    def _check(self, k: int, m: JointState) -> None:
        window = range(k - 1, k - 2 - self.lag_max - 20, -1)
        lags = [k - 1 - j for j in window if j in self.by_stamp and np.allclose(
            m.effort, law_at(self.law, self.by_stamp[j]), rtol=0, atol=1e-9)]
        if not lags and any(j not in self.by_stamp for j in window):
            self.unchecked += 1  # the probe missed the state it answers: cannot tell
            return
        assert lags, f'the effort at step {k} answers no state within {len(window)} steps'
        assert min(lags) <= self.lag_max, \
            f'step {k}: a stale answer applied (lag {min(lags)} steps)'
        self.applied += 1


# Counted, never timed: the run lasts until this many efforts were applied and checked fresh,
# however many stale-command ticks a loaded machine makes on the way.
CONTROLLED_STEPS = 300
REALTIME_SAMPLES = 1000  # 2 s of sim time at dt 2 ms: Fig. 4's approach (it settles at 2.342 s)


def test_realtime_under_cpu_load_never_applies_a_stale_answer(ros, cpu_load, procs):
    """Fig. 4 in realtime, plant and controller separate processes (as `ros2 run` starts them).

    Every effort applied is the law at a state at most command_timeout of sim time before the
    step it is applied over, and the arm stays bounded. command_timeout is 5 steps (10 ms):
    inside Fig. 4's delay margin (offline, a constant lag of 12 ms still converges, 15 ms
    does not), so what the lag rule lets through cannot destabilise the loop. The run lasts
    until CONTROLLED_STEPS efforts were applied (and REALTIME_SAMPLES samples): on a machine
    loaded beyond these burners the controller answers in time less often, and the run is
    longer, not weaker. The probe is waited for (wait_for_readers): it has every state.

    Bounded by energy, not speed: with zero effort (stale commands) the arm swings freely and
    keeps its energy (from q_d that reaches 40 rad/s at the elbow), a converging loop takes
    energy out (its peak is 11.0 J from q = 0, 11.3 J with a 12 ms lag). A loop driven by old
    answers pumps energy in without bound: the arm spinning up that the lag rule prevents.
    The energy bound holds while the controller is never starved for long: zero effort
    (the right answer to a stale command) for longer stretches lets the arm fall and the
    returning law pump energy in even with fresh answers (offline: stretches of 0.2 s reach
    24 J, of 1.2 s 500 J; see test_the_energy_bound_needs_short_zero_effort_stretches). On a
    run whose longest stretch exceeds ENERGY_BOUND_STRETCH the lag checks still hold and the
    energy is reported, not bounded.
    """
    dt, timeout = 0.002, 0.01
    probe = Probe(ros)
    diags: list[DiagnosticArray] = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    params = str(REPO / 'config' / 'paper' / 'fig4.yaml')
    fresh = FreshEfforts(probe.states, dt, round(timeout / dt))
    for name, extra in (('plant', ['-p', 'mode:=realtime', '-p', f'dt:={dt}',
                                   '-p', f'command_timeout:={timeout}',
                                   '-p', f'wait_for_readers:={probe.node.get_name()}']),
                        ('controller', [])):
        procs.spawn(executable(name) + ['--ros-args', '--params-file', params, *extra],
                    name=name)
    # a deadlock guard only: the run is counted in efforts applied and samples
    assert ros.spin_until(lambda: procs.running() and fresh() >= CONTROLLED_STEPS
                          and len(probe.states) >= REALTIME_SAMPLES, timeout=3600), \
        f'{fresh.applied} efforts applied in {len(probe.states)} samples'
    n_diag = len(diags)
    assert ros.spin_until(lambda: procs.running() and len(diags) > n_diag + 2, timeout=300)
    for p in procs.started:
        p.send_signal(signal.SIGINT)
    assert {p.name: p.wait().code for p in procs.started} == {'plant': 0, 'controller': 0}
    assert all(p.poll() is None for p in cpu_load), 'the load must last the whole run'

    applied = fresh()  # the samples that came after the wait too
    by_stamp = fresh.by_stamp
    model = ArmModel()
    # upright at rest (the most potential energy there is) plus 5 J
    e_bound = model.energy(np.array([math.pi / 2, math.pi / 2]), np.zeros(2)) + 5.0
    energy = {k: model.energy(joint_to_link(m.position), joint_to_link(m.velocity))
              for k, m in by_stamp.items()}
    stretch = longest_zero_effort_stretch([list(by_stamp[k].effort) for k in sorted(by_stamp)])
    bounded = stretch <= ENERGY_BOUND_STRETCH
    for k, m in by_stamp.items():
        assert all(math.isfinite(x) for x in [*m.position, *m.velocity, *m.effort])
        assert energy[k] < e_bound or not bounded, \
            f'the arm ran away at step {k}: {energy[k]:.1f} J'
    assert sorted(by_stamp) == list(range(len(by_stamp))), 'the probe has every state from 0'
    assert fresh.unchecked == 0, f'{fresh.unchecked} samples could not be checked'
    report = [{kv.key: kv.value for kv in s.values} for d in diags for s in d.status
              if s.name == 'planar_arm_plant: simulation'][-1]
    lag = '/'.join(report.get(f'command_lag_{q}_steps', '?') for q in ('p50', 'p99', 'max'))
    print(f'\nrealtime under load: {len(by_stamp)} samples, {applied} under control (all '
          f'fresh), {report["stale_commands"]} stale-command ticks (zero effort), '
          f'{report["overruns"]} overruns, {report.get("tick_rate_hz")} Hz, lag p50/p99/max '
          f'{lag} steps, energy max {max(energy.values()):.2f} J (bound {e_bound:.2f} J, '
          f'{"checked" if bounded else "not applicable"}: longest zero-effort stretch '
          f'{stretch} steps)')
