"""Start paused, pause, unpause: a reader that joins before the unpause gets every state.

What `ros2 bag record` gets when it is started before `~/unpause`: the writers are volatile, so
the plant's pause is what makes the record complete from t = 0. In-process nodes, counted in
steps and answers.
"""

from __future__ import annotations

from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.core.names import stamp_ns
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.ros.qos import RECORD_QOS
from test.samples import assert_equals_offline, DistinctCount, offline

DT = 0.004
DT_NS = int(DT * 1e9)


def trigger(ros, node, name: str) -> Trigger.Response:
    return ros.call(node.create_client(Trigger, name), Trigger.Request())


def test_a_reader_started_before_the_unpause_gets_every_state_from_t0(ros):
    plant = ros.add(PlantNode, parameter_overrides=[
        Parameter('dt', value=DT), Parameter('start_paused', value=True)])
    ctrl = ros.add(ControllerNode, parameter_overrides=[
        Parameter('kp', value=list(load_case('fig4').kp))])
    # the pair is matched and would run; paused, no state goes out and no sim time passes
    assert ros.spin_until(lambda: plant.count_subscribers('/joint_states') > 0
                          and plant.count_publishers('/effort_controller/commands') > 0,
                          timeout=60)
    assert plant.core.k == 0 and ctrl.stats['states'] == 0
    client = ros.node('pause_client')
    states: list[JointState] = []
    client.create_subscription(JointState, '/joint_states', states.append, RECORD_QOS)
    # the reader is there, matched by the plant's writer (the controller's and this one): go
    assert ros.spin_until(lambda: plant._state_pub.get_subscription_count() >= 2, timeout=60)
    rsp = trigger(ros, client, '/planar_arm_plant/unpause')
    assert rsp.success and rsp.message == 'running from t = 0.000000 s', rsp.message
    count = DistinctCount(states)
    assert ros.spin_until(lambda: count() > 300, timeout=120)
    assert_equals_offline(states, offline('fig4', 300, DT), 300, DT, 'started paused')
    assert ctrl.stats['states'] >= 300


def test_pause_holds_the_answer_and_unpause_takes_exactly_that_step(ros):
    plant = ros.add(PlantNode, parameter_overrides=[Parameter('dt', value=DT)])
    ctrl = ros.add(ControllerNode)
    client = ros.node('pause_client')
    states: list[JointState] = []
    client.create_subscription(JointState, '/joint_states', states.append, RECORD_QOS)
    assert ros.spin_until(lambda: plant.core.k >= 100, timeout=120)
    rsp = trigger(ros, client, '/planar_arm_plant/pause')
    assert rsp.success and rsp.message.startswith('paused at t = ')
    # the state out is answered, and the answer is held: the step waits for the unpause
    assert ros.spin_until(lambda: plant.lockstep.held is not None, timeout=60)
    k, held = plant.core.k, plant.lockstep.held
    answered = ctrl.stats['commands']
    rsp = trigger(ros, client, '/planar_arm_plant/pause')  # a service round trip later ...
    assert rsp.message == 'already paused'
    assert plant.core.k == k and ctrl.stats['commands'] == answered  # ... nothing moved
    assert trigger(ros, client, '/planar_arm_plant/unpause').success
    assert ros.spin_until(lambda: plant.core.k > k + 10 and any(
        stamp_ns(m) == (k + 1) * DT_NS for m in states), timeout=60)
    after = next(m for m in states if stamp_ns(m) == (k + 1) * DT_NS)
    assert tuple(after.effort) == held  # the step taken is the held answer's
    assert plant.lockstep.counts['unanswered_steps'] == 0


def test_realtime_passes_no_sim_time_while_paused(ros):
    plant = ros.add(PlantNode, parameter_overrides=[
        Parameter('dt', value=DT), Parameter('mode', value='realtime'),
        Parameter('start_paused', value=True)])
    client = ros.node('pause_client')
    states: list[JointState] = []
    client.create_subscription(JointState, '/joint_states', states.append, RECORD_QOS)
    # many timer periods pass (a service round trip each), no state goes out
    for _ in range(5):
        assert trigger(ros, client, '/planar_arm_plant/pause').message == 'already paused'
    assert plant.core.k == 0 and not states
    assert trigger(ros, client, '/planar_arm_plant/unpause').success
    assert ros.spin_until(lambda: plant.core.k > 20, timeout=60)
    assert trigger(ros, client, '/planar_arm_plant/pause').success
    k = plant.core.k
    for _ in range(5):
        assert trigger(ros, client, '/planar_arm_plant/pause').message == 'already paused'
    assert plant.core.k == k
