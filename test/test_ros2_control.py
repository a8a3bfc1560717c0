"""The controller on a ros2_control-style arm: the `joints` parameter, the mapping, a closed loop.

The pure mapping (``read_joint_state``, the ``joints`` parameter's check) offline; then, in
process, the controller node renamed to another arm's joints closes the loop on
``test/ros2_control_standin.py`` (joint_state_broadcaster + JointGroupEffortController's topics
and QoS, no /clock, no lockstep) for each of the four laws, counted in the stand-in's ticks.
"""

from __future__ import annotations

from collections import deque
import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from planar_arm_sim.arm.integrate import rk4_step
from planar_arm_sim.arm.model import ArmModel, JOINT_NAMES, joint_to_link2
from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.core.controller import CONTROLLER_TABLE, decide, read_joint_state
from planar_arm_sim.core.names import stamp_label
from planar_arm_sim.core.params import value_refusal
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.ros.qos import RECORD_QOS
from test.ros2_control_standin import (
    COMMAND_JOINTS, CONTROLLER_NAME, ELBOW, GRIPPER, Ros2ControlStandIn, SHOULDER, STATE_NAMES)
from test.samples import offline

GUARD_S = 300.0  # a deadlock guard only: the runs are counted in ticks

# --- the pure mapping ------------------------------------------------------------------------

JOINTS = (SHOULDER, ELBOW)


def test_the_default_joints_are_the_plants():
    assert CONTROLLER_TABLE['joints'].default == list(JOINT_NAMES)
    assert decide({s.name: s.default for s in CONTROLLER_TABLE.values()}).successful


def test_plant_order_reads_as_before():
    got = read_joint_state(list(JOINT_NAMES), [0.1, 0.2], [0.3, 0.4])
    assert got == (*joint_to_link2(0.1, 0.2), *joint_to_link2(0.3, 0.4))


@pytest.mark.parametrize('names', [
    [SHOULDER, ELBOW], [ELBOW, SHOULDER], [GRIPPER, ELBOW, SHOULDER], [ELBOW, GRIPPER, SHOULDER]])
def test_any_order_and_extra_joints_map_by_name(names):
    values = {SHOULDER: (0.1, 0.3), ELBOW: (0.2, 0.4), GRIPPER: (7.0, 8.0)}
    got = read_joint_state(names, [values[n][0] for n in names], [values[n][1] for n in names],
                           JOINTS)
    assert got == (*joint_to_link2(0.1, 0.2), *joint_to_link2(0.3, 0.4))


def test_joints_order_is_the_role_order():
    """joints[0] is the paper's joint 1 (the shoulder), joints[1] joint 2."""
    names, pos, vel = [SHOULDER, ELBOW], [0.1, 0.2], [0.3, 0.4]
    assert read_joint_state(names, pos, vel, (ELBOW, SHOULDER)) == (
        *joint_to_link2(0.2, 0.1), *joint_to_link2(0.4, 0.3))


def test_a_missing_joint_is_named():
    reason = read_joint_state([GRIPPER, SHOULDER], [0.0, 0.1], [0.0, 0.3], JOINTS)
    assert reason == "missing joint(s) ['elbow']; unknown names ['gripper']"
    reason = read_joint_state(list(JOINT_NAMES), [0.0, 0.1], [0.0, 0.3], JOINTS)
    assert reason == "missing joint(s) ['shoulder', 'elbow']; unknown names ['joint1', 'joint2']"


def test_a_missing_velocity_is_named():
    reason = read_joint_state(list(STATE_NAMES), [0.0, 0.2, 0.1], [], JOINTS)
    assert reason == ("no velocity for joint(s) ['shoulder', 'elbow']: the message has 3 "
                      'names and no velocities')
    reason = read_joint_state(list(STATE_NAMES), [], [0.0, 0.2, 0.1], JOINTS)
    assert reason.startswith("no position for joint(s) ['shoulder', 'elbow']")


def test_a_nan_velocity_names_its_joint():
    # joint_state_broadcaster's value of a state interface the arm does not have
    reason = read_joint_state(list(STATE_NAMES), [0.0, 0.2, 0.1], [0.0, math.nan, 0.3], JOINTS)
    assert reason.startswith("non-finite state of joints ['shoulder', 'elbow']: positions "
                             '[0.1, 0.2], velocities [0.3, nan]'), reason


def test_malformed_arrays_and_duplicates_are_refused():
    assert read_joint_state(list(STATE_NAMES), [0.0] * 3, [0.0] * 2, JOINTS) == (
        'array lengths differ: 3 names, 3 positions, 2 velocities')
    assert read_joint_state([SHOULDER, ELBOW, SHOULDER], [0.0] * 3, [0.0] * 3, JOINTS) == (
        "joint(s) ['shoulder'] listed more than once")


@pytest.mark.parametrize('value, says', [
    ([SHOULDER], 'joints must have 2 names; got 1'),
    ([SHOULDER, ELBOW, GRIPPER], 'joints must have 2 names; got 3'),
    ([SHOULDER, SHOULDER], "joints must hold 2 different names; got ['shoulder', 'shoulder']"),
    ([SHOULDER, ''], "joints[1] must be a non-empty name; got ''"),
    ([SHOULDER, ' '], "joints[1] must be a non-empty name; got ' '"),
    ([0.5, 1.5], 'joints must be of type string_array'),
])
def test_the_joints_parameter_is_checked(value, says):
    reason = value_refusal(CONTROLLER_TABLE['joints'], value)
    assert reason.startswith(says), reason
    values = {s.name: s.default for s in CONTROLLER_TABLE.values()}
    assert not decide({**values, 'joints': value}).successful


# --- the closed loop on the stand-in ----------------------------------------------------------

# One preset per law (config/paper), at a step the paper's dt range allows that keeps the run
# short and stable with the command a few ticks late.
CASES = {'pd_gravity': ('fig3', 0.005, 1200), 'pd_desired_gravity': ('fig4', 0.002, 1500),
         'computed_torque': ('fig6', 0.01, 600), 'augmented_pd': ('fig8', 0.004, 2000)}
TOL_DEG = 0.5   # |q - q_d| per link over the last WINDOW ticks
WINDOW = 100
MAX_AGE = 4     # ticks from a state to the tick its command is first applied (1: at once)


def held_run(case_name: str, dt: float, steps: int, age: int) -> np.ndarray:
    """Return the link states of a run whose command over step k answers state k - ``age``.

    Zero effort until the first answer, as the stand-in's interfaces hold before a command.
    """
    case = load_case(case_name)
    model = ArmModel()
    law = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                     case.q_desired_link, model)
    x = (*case.q0_link, *case.dq0_link)
    pending = deque([(0.0, 0.0)] * age)
    xs = []
    for _ in range(steps + 1):
        xs.append(x)
        pending.append(law.evaluate(*x))
        u = pending.popleft()
        x = rk4_step(model, x, u[0], u[1], dt)
    return np.array(xs)


def error_deg(states: np.ndarray, case_name: str) -> np.ndarray:
    return np.degrees(np.abs(np.asarray(states)[:, :2] - load_case(case_name).q_desired_link))


def test_held_run_at_age_0_is_the_offline_run():
    case_name, dt, ticks = CASES['augmented_pd']
    traj = offline(case_name, 300, dt)
    run = held_run(case_name, dt, 300, 0)
    assert np.abs(run[:, :2] - traj.q).max() <= 1e-12
    assert np.abs(run[:, 2:] - traj.dq).max() <= 1e-12


@pytest.mark.parametrize('law', list(CASES))
def test_each_case_settles_with_its_command_up_to_max_age_late(law):
    """Offline: where the stand-in run must end, for every delay it may see (WINDOW, TOL)."""
    case_name, dt, ticks = CASES[law]
    assert load_case(case_name).law == law
    for age in range(MAX_AGE + 1):
        err = error_deg(held_run(case_name, dt, ticks, age), case_name)
        assert err[-WINDOW:].max() < TOL_DEG, (case_name, age, err[-WINDOW:].max())


def controller_overrides(case_name: str, joints: tuple[str, ...]) -> list[Parameter]:
    case = load_case(case_name)
    values = {'control_law': case.law, 'kp': [float(x) for x in case.kp],
              'kv': [float(x) for x in case.kv], 'q_desired': list(case.q_desired_joint),
              'joints': list(joints)}
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.mark.parametrize('law', list(CASES))
def test_the_controller_drives_a_ros2_control_arm_to_q_d(ros, law):
    case_name, dt, ticks = CASES[law]
    case = load_case(case_name)
    arm = ros.add(Ros2ControlStandIn, dt=dt, q0_joint=case.initial_positions, max_ticks=ticks,
                  max_age=MAX_AGE)
    ctrl = ros.add(ControllerNode, parameter_overrides=controller_overrides(case_name, JOINTS))
    assert ros.spin_until(lambda: arm.matched() and ctrl._cmd_pub.get_subscription_count() > 0
                          and ctrl._state_sub.get_publisher_count() > 0, timeout=GUARD_S)
    arm.start()
    assert ros.spin_until(lambda: arm.ticks >= ticks, timeout=GUARD_S), arm.ticks
    # A command is applied 1 to MAX_AGE ticks after its state (observed: 1 to 3): the stand-in
    # waits for a later one (counts['waited']); up to MAX_AGE the offline test above says where
    # the run ends, however loaded the machine.
    ages = dict(sorted(arm.command_ages.items()))
    assert ages and max(ages) <= MAX_AGE, f'commands applied up to {max(ages)} ticks late: {ages}'
    assert sum(ages.values()) >= ticks - MAX_AGE, ages  # a command held at every tick after that
    assert ctrl.stats['invalid_states'] == 0 and ctrl.stats['nonfinite_commands'] == 0
    assert arm.counts['wrong_size'] == arm.counts['non_finite'] == 0
    err = error_deg(arm.states, case_name)
    assert len(err) == ticks
    assert err[-WINDOW:].max() < TOL_DEG, f'{case_name}: error {err[-1]} deg; ages {ages}'


def test_efforts_go_out_in_joints_order(ros):
    """data[i] is the effort of joints[i], whatever order the state names the joints in."""
    case_name = CASES['augmented_pd'][0]
    case = load_case(case_name)
    ctrl = ros.add(ControllerNode, parameter_overrides=controller_overrides(case_name, JOINTS))
    node = ros.node('probe')
    cmds: list[Float64MultiArray] = []
    node.create_subscription(Float64MultiArray, f'/{CONTROLLER_NAME}/commands', cmds.append,
                             RECORD_QOS)
    pub = node.create_publisher(JointState, '/joint_states', RECORD_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0
                          and ctrl._cmd_pub.get_subscription_count() > 0, timeout=GUARD_S)
    theta, dtheta = {SHOULDER: 0.3, ELBOW: -0.4}, {SHOULDER: 0.5, ELBOW: -0.6}
    pub.publish(JointState(name=list(STATE_NAMES), position=[9.0, theta[ELBOW], theta[SHOULDER]],
                           velocity=[9.0, dtheta[ELBOW], dtheta[SHOULDER]], effort=[0.0] * 3))
    assert ros.spin_until(lambda: len(cmds) == 1, timeout=GUARD_S)
    law = ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                     case.q_desired_link, ArmModel())
    u = law.evaluate(*joint_to_link2(*[theta[j] for j in COMMAND_JOINTS]),
                     *joint_to_link2(*[dtheta[j] for j in COMMAND_JOINTS]))
    assert list(cmds[0].data) == [float(u[0]), float(u[1])]
    assert ctrl.get_parameter('joints').value == list(JOINTS)


def test_a_state_without_velocities_is_warned_about_not_answered(ros, capfd):
    ctrl = ros.add(ControllerNode, parameter_overrides=[Parameter('joints', value=list(JOINTS))])
    node = ros.node('probe')
    pub = node.create_publisher(JointState, '/joint_states', RECORD_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=GUARD_S)
    pub.publish(JointState(name=list(STATE_NAMES), position=[0.0, 0.1, 0.2]))
    assert ros.spin_until(lambda: ctrl.stats['states'] == 1, timeout=GUARD_S)
    assert ctrl.stats['invalid_states'] == 1 and ctrl.stats['commands'] == 0
    assert "no velocity for joint(s) ['shoulder', 'elbow']" in capfd.readouterr().err


def stand_in_and_commander(ros, max_ticks: int):
    """Return a stand-in arm at rest and a commands writer matched with it on both sides."""
    arm = ros.add(Ros2ControlStandIn, dt=0.001, q0_joint=[0.0, 0.0], max_ticks=max_ticks,
                  max_age=MAX_AGE)
    node = ros.node('commander')
    pub = node.create_publisher(Float64MultiArray, f'/{CONTROLLER_NAME}/commands', RECORD_QOS)
    # matched on both sides: the effort controller's reader is best-effort (SystemDefaultsQoS)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0 and arm.matched_commands(),
                          timeout=GUARD_S)
    return arm, pub


def test_the_stand_in_ignores_a_command_of_the_wrong_size(ros):
    """As forward_command_controller: not applied, the interfaces keep the last command."""
    arm, pub = stand_in_and_commander(ros, max_ticks=0)
    # one at a time: the reader keeps the newest command only (keep-last 1 under Fast DDS)
    for k, data in enumerate(([1.0, 2.0], [3.0, 4.0, 5.0], [6.0], [math.nan, 1.0])):
        pub.publish(Float64MultiArray(data=data))
        assert ros.spin_until(lambda: sum(arm.counts.values()) == k + 1, timeout=GUARD_S)
    assert arm.counts == {'received': 1, 'wrong_size': 2, 'non_finite': 1}
    assert arm.effort == {SHOULDER: 1.0, ELBOW: 2.0}


def test_the_stand_in_waits_for_a_late_answer_and_goes_on_with_it(ros):
    """Past max_age ticks without an answer no tick happens; the answer lets the next one go."""
    arm, pub = stand_in_and_commander(ros, max_ticks=100)
    arm.start()
    assert ros.spin_until(lambda: arm.counts['waited'] >= 20, timeout=GUARD_S)
    assert arm.ticks == MAX_AGE  # ticks 0 .. MAX_AGE - 1, then no answer: it waits
    sec, nanosec = divmod(arm.stamps[-1], 1_000_000_000)  # answer the newest state
    pub.publish(Float64MultiArray(data=[1.0, 2.0], layout=MultiArrayLayout(
        dim=[MultiArrayDimension(label=stamp_label(sec, nanosec), size=2, stride=2)])))
    assert ros.spin_until(lambda: arm.ticks > MAX_AGE, timeout=GUARD_S)
    assert arm.effort == {SHOULDER: 1.0, ELBOW: 2.0}
    assert ros.spin_until(lambda: arm.ticks == 2 * MAX_AGE, timeout=GUARD_S)
    waited = arm.counts['waited']
    assert ros.spin_until(lambda: arm.counts['waited'] >= waited + 20, timeout=GUARD_S)
    assert arm.ticks == 2 * MAX_AGE  # that answer is MAX_AGE ticks old again: it waits
