"""The plant and controller nodes in one process, over real rclpy/DDS (loopback, own domain)."""

from __future__ import annotations

import json
import math
import re
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from planar_arm_sim.cli import run_case
from planar_arm_sim.controller_node import ControllerNode
from planar_arm_sim.model import joint_to_link
from planar_arm_sim.plant_node import PlantNode
from planar_arm_sim.presets import load_case
from planar_arm_sim.ros_common import RECORD_QOS

CTRL = '/planar_arm_controller'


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


def stamp_s(msg: JointState) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def param_msg(name: str, value) -> ParameterMsg:
    return Parameter(name, value=value).to_parameter_msg()


# --- closed loop -------------------------------------------------------------------------------

# One preset per law, run long enough to come within 0.01 deg of q_d (offline: fig3 8.9 s,
# fig4 4.7 s, fig6 5.7 s, fig8 13.3 s at dt = 2 ms).
@pytest.mark.parametrize('case_name, duration', [
    ('fig3', 9.5), ('fig4', 5.0), ('fig6', 6.0), ('fig8', 14.0)])
def test_lockstep_reaches_q_d_and_equals_offline_simulation(ros, case_name, duration):
    """The ROS loop reaches q_d and equals `planar_arm simulate` sample by sample."""
    dt = 0.004
    steps = int(round(duration / dt))
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(dt=dt))
    ros.add(ControllerNode, parameter_overrides=controller_params(case_name))
    assert ros.spin_until(lambda: len(probe.states) > steps, timeout=120)
    assert plant.stats['lockstep_timeouts'] == 0
    assert plant.stats['invalid_commands'] == 0

    case = load_case(case_name)
    traj, _ = run_case(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                       np.array(case.initial_positions), np.array(case.q_desired_joint),
                       steps * dt, dt)
    got = probe.states[:steps + 1]
    t = np.array([stamp_s(m) for m in got])
    assert np.allclose(t, traj.t, atol=1e-12, rtol=0), 'stamps are k * dt in sim time'
    q = np.array([joint_to_link(m.position) for m in got])
    dq = np.array([joint_to_link(m.velocity) for m in got])
    assert np.abs(q - traj.q).max() <= 1e-9
    assert np.abs(dq - traj.dq).max() <= 1e-9
    # effort at sample k is what was applied over step k-1 (the command at state k-1)
    eff = np.array([m.effort for m in got])
    assert np.abs(eff[1:] - traj.u[:-1]).max() <= 1e-9
    assert np.allclose(eff[0], 0.0)
    assert list(got[-1].name) == ['joint1', 'joint2']
    err_deg = np.degrees(np.abs(q[-1] - case.q_desired_link))
    assert err_deg.max() < 0.01, f'{case_name}: final error {err_deg} deg'


def test_fig5_settles_at_the_wrong_equilibrium_with_enforcement_off(ros):
    from planar_arm_sim.controllers.conditions import validate
    probe = Probe(ros)
    ros.add(PlantNode, parameter_overrides=plant_params(dt=0.005))
    ctrl = ros.add(ControllerNode, parameter_overrides=controller_params('fig5'))
    assert not ctrl.decision.result.accepted
    assert ros.spin_until(lambda: len(probe.states) > 2400, timeout=120)  # 12 s
    q_final = np.degrees(joint_to_link(probe.states[-1].position))
    case = load_case('fig5')
    eqs = validate(case.law, case.kp, case.kv, q_desired=case.q_desired_link,
                   equilibria=True).equilibria
    wrong = [e for e in eqs if e.stable and not e.is_desired]
    dist = min(np.abs(q_final - e.q_link_deg).max() for e in wrong)
    assert dist < 0.1, f'final {q_final} deg is not one of the stable equilibria {wrong}'
    assert abs(q_final[0] - 90) > 30


def test_changing_q_desired_moves_the_arm(ros):
    probe = Probe(ros)
    ros.add(PlantNode, parameter_overrides=plant_params(dt=0.005))
    ctrl = ros.add(ControllerNode, parameter_overrides=controller_params('fig4'))
    assert ros.spin_until(lambda: len(probe.states) > 200, timeout=60)
    target = [math.radians(45.0), math.radians(-30.0)]
    assert ctrl.set_parameters([Parameter('q_desired', value=target)])[0].successful
    n = len(probe.states)
    assert ros.spin_until(lambda: len(probe.states) > n + 1600, timeout=120)  # 8 s more
    assert np.degrees(np.abs(np.array(probe.states[-1].position) - target)).max() < 0.05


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
    assert 'eq. 54a' in res.reason and '12.2625' in res.reason and '9.9010' in res.reason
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
    assert res.reason == "model_ranges: 'm2=1:x': the bounds must be numbers"
    assert ctrl.get_parameter('model_ranges').value == 'm2=1:1.5'


def test_accepted_gain_change_is_applied(ros, loop):
    _, ctrl, cn = loop
    [res] = set_params(ros, cn, {'kp': [-16.0, -1.0, -1.0, -20.0]})
    assert res.successful, res.reason
    assert np.allclose(ctrl.decision.law.kp.ravel(), [-16.0, -1.0, -1.0, -20.0])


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
    assert list(ctrl.get_parameter('kp').value) == [-15.0, -1.0, -1.0, -20.0]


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
        for d in diags for s in d.status), timeout=10)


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
    assert list(ctrl.get_parameter('kp').value) == [-15.0, -1.0, -1.0, -20.0]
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

    assert ros.spin_until(lambda: controller_status() is not None, timeout=10)
    s = controller_status()
    assert s.level == DiagnosticStatus.OK
    values = {kv.key: kv.value for kv in s.values}
    assert values['control_law'] == 'pd_desired_gravity'
    assert values['conditions_met'] == 'True'
    assert abs(float(values['k_g']) - 12.2625) < 1e-9
    key = [k for k in values if k.startswith('eq. 54a: λmax(Kp)')]
    assert key and 'holds' in values[key[0]]
    margin = float(values[key[0]].split('margin ')[1])
    assert abs(margin - (-12.2625 + 14.8074)) < 1e-3


# --- plant services and modes ------------------------------------------------------------------

def test_reset_returns_to_the_initial_state_and_time_keeps_going(ros):
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(dt=0.005))
    ros.add(ControllerNode, parameter_overrides=controller_params('fig4'))
    cn = ros.node('reset_client')
    assert ros.spin_until(lambda: len(probe.states) > 300, timeout=60)
    assert abs(probe.states[-1].position[0]) > 0.5
    res = ros.call(cn.create_client(Trigger, '/planar_arm_plant/reset'), Trigger.Request())
    assert res.success, res.message
    n_at_reset = len(probe.states)
    assert ros.spin_until(lambda: len(probe.states) > n_at_reset + 3, timeout=10)
    after = probe.states[n_at_reset:]
    first = next(m for m in after if abs(m.position[0]) < 1e-12)
    assert list(first.position) == [0.0, 0.0] and list(first.velocity) == [0.0, 0.0]
    stamps = [stamp_s(m) for m in probe.states]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), 'sim time never goes back'
    assert plant.stats['resets'] == 1


def test_realtime_mode_keeps_rate_and_zeroes_a_stale_command(ros):
    dt = 0.005  # 200 Hz: loose enough for a loaded CI machine
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(
        mode='realtime', dt=dt, command_timeout=0.2))
    pub_node = ros.node('commander')
    pub = pub_node.create_publisher(Float64MultiArray, '/effort_controller/commands', 10)
    assert ros.spin_until(lambda: len(probe.states) > 5, timeout=10)
    wall0, n0 = time.monotonic(), len(probe.states)
    u = [2.0, 0.5]
    end = time.monotonic() + 1.0
    while time.monotonic() < end:  # a fresh command every 50 ms for 1 s
        pub.publish(Float64MultiArray(data=u))
        ros.spin_for(0.05)
    rate = (len(probe.states) - n0) / (time.monotonic() - wall0)
    assert 0.6 / dt < rate < 1.2 / dt, f'{rate:.0f} Hz for a {1 / dt:.0f} Hz plant'
    assert list(probe.states[-1].effort) == u
    ros.spin_for(0.6)  # no command for 3x command_timeout
    assert list(probe.states[-1].effort) == [0.0, 0.0]
    assert plant.stats['stale_commands'] > 0


def test_lockstep_without_commands_times_out_to_zero_effort(ros):
    probe = Probe(ros)
    plant = ros.add(PlantNode, parameter_overrides=plant_params(dt=0.01, lockstep_timeout=0.02))
    silent = ros.node('silent_controller')
    # a controller that is there but never answers: the plant must not deadlock
    silent.create_publisher(Float64MultiArray, '/effort_controller/commands', 10)
    assert ros.spin_until(lambda: plant.stats['lockstep_timeouts'] >= 10
                          and len(probe.states) > 15, timeout=20)
    assert all(list(m.effort) == [0.0, 0.0] for m in probe.states)
    # before giving up on an answer the plant re-sent the first state (no controller reader
    # was discovered): copies with the same stamp, then time moves on
    stamps = [stamp_s(m) for m in probe.states]
    assert all(b >= a for a, b in zip(stamps, stamps[1:])) and stamps[-1] > stamps[0]
    # the arm falls under gravity with zero effort
    assert probe.states[-1].position[0] < 0.0
