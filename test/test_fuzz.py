"""Bad input, fuzzed (hypothesis, bounded, derandomized).

Commands into the real plant node, joint states into the real controller node, parameter
values into both.

Commands and joint states travel over DDS (loopback, the session's domain) to nodes spun by this
process's executor, one hypothesis example = a batch of 1-6 messages; the oracle is an
independent statement of what the node must do with each message (contract §5).
Parameters: the bulk through ``node.set_parameters`` / ``set_parameters_atomically`` in
process, a smaller sample through the real ``/planar_arm_controller/set_parameters`` services.
"""

from __future__ import annotations

from collections import Counter
import math
import time

from hypothesis import example, given, HealthCheck, settings, strategies as st
import numpy as np
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES
from planar_arm_sim.arm.integrate import DIVERGENCE_RATE
from planar_arm_sim.arm.model import ArmModel, joint_to_link, PARAMETER_DOC
from planar_arm_sim.core.plant import PlantCore
from planar_arm_sim.ros.plant_node import PlantNode, WARN_PERIOD_S
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.core.names import COMMANDS_TOPIC, JOINT_STATES_TOPIC
from planar_arm_sim.ros.qos import RECORD_QOS

EXAMPLES = 500
# Deadlock guards, never figures: what is waited for is counted (states, commands, callbacks).
GUARD_S = 120.0
NAN, INF = math.nan, math.inf
ODD = [NAN, INF, -INF, 1e308, -1e308, 1e300, -1e300, 5e-324, -5e-324, 0.0, -0.0, 1e-300]
LIMIT = (20.0, 8.0)  # effort_limit of the fuzzed plant: random commands saturate often
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
COUNTS: dict[str, Counter] = {}  # per test, printed at the end (pytest -s shows them)


def any_float(moderate: float = 50.0) -> st.SearchStrategy[float]:
    return st.one_of(st.floats(-moderate, moderate), st.sampled_from(ODD),
                     st.floats(allow_nan=True, allow_infinity=True))


def report(name: str, counts: Counter) -> None:
    COUNTS[name] = counts
    print(f'\n{name}: ' + ', '.join(f'{k} {v}' for k, v in sorted(counts.items())))


def finite(msg: JointState) -> bool:
    return all(math.isfinite(x) for x in [*msg.position, *msg.velocity, *msg.effort])


# --- (a) effort commands into the plant ----------------------------------------------------------

commands = st.tuples(
    st.one_of(st.lists(any_float(), min_size=2, max_size=2),   # right length, any value
              st.lists(st.floats(-60, 60), min_size=2, max_size=2),  # valid, often saturated
              st.lists(any_float(), max_size=7),               # any length
              st.just([NAN, NAN])),                            # all-NaN: "no command"
    st.one_of(st.just(((), 0)), st.just(((2,), 0)),            # layouts a sender may use
              st.tuples(st.lists(st.integers(0, 6), max_size=3).map(tuple),
                        st.integers(0, 3)))).map(lambda c: (c[0], *c[1]))
batches = st.lists(commands, min_size=1, max_size=6)


def command_msg(data, dims, offset) -> Float64MultiArray:
    layout = MultiArrayLayout(dim=[MultiArrayDimension(label='u', size=s, stride=s)
                                   for s in dims], data_offset=offset)
    return Float64MultiArray(layout=layout, data=list(data))


def classify(data, dims, offset) -> str:
    """Return what contract §5 says the plant does with a command: refused, none or valid."""
    if offset != 0 or tuple(dims) not in ((), (2,)) or len(data) != 2:
        return 'refused'
    if all(math.isnan(x) for x in data):
        return 'none'
    return 'valid' if all(math.isfinite(x) for x in data) else 'refused'


def clip(u) -> tuple[float, float]:
    return tuple(float(np.clip(x, -lim, lim)) for x, lim in zip(u, LIMIT))


class Fuzzer:
    """A plant in ``mode``, a commander and a /joint_states probe on the test's executor."""

    def __init__(self, ros, mode: str) -> None:
        self.ros = ros
        self.states: list[JointState] = []
        node = self.node = ros.node('fuzz_commander')
        node.create_subscription(JointState, JOINT_STATES_TOPIC, self.states.append, RECORD_QOS)
        self.pub = node.create_publisher(Float64MultiArray, COMMANDS_TOPIC, RECORD_QOS)
        # lockstep waits for each answer while this commander is matched: every state then
        # answers exactly one command; a long command_timeout keeps a held (unlabelled) command
        # from going stale (realtime); the timeouts have their own tests (test_faults)
        self.plant = ros.add(PlantNode, parameter_overrides=[
            Parameter('mode', value=mode), Parameter('dt', value=0.002),
            Parameter('effort_limit', value=list(LIMIT)),
            Parameter('lockstep_timeout', value=60.0), Parameter('command_timeout', value=60.0)])
        assert ros.spin_until(lambda: len(self.states) >= 1, timeout=GUARD_S), \
            'plant never started'

    def send(self, batch, counts: Counter) -> tuple[list[tuple[float, float]], int, bool]:
        """Publish; (saturated valid efforts in order, number refused, any all-NaN)."""
        valid, refused, none = [], 0, False
        for data, dims, offset in batch:
            kind = classify(data, dims, offset)
            if kind == 'valid':
                valid.append(clip(data))
                counts['saturated'] += valid[-1] != tuple(data)
            refused += kind == 'refused'
            none |= kind == 'none'
            self.pub.publish(command_msg(data, dims, offset))
        counts.update(examples=1, messages=len(batch), valid=len(valid), refused=refused,
                      all_nan=none)
        return valid, refused, none


def check_states(msgs: list[JointState]) -> None:
    for m in msgs:
        assert finite(m), f'non-finite /joint_states: {m}'
        assert list(m.name) == ['joint1', 'joint2']
        assert abs(m.effort[0]) <= LIMIT[0] and abs(m.effort[1]) <= LIMIT[1], list(m.effort)


def warnings_throttled(capfd, text: str, seconds: float) -> int:
    """Check that the node's warnings with ``text`` come at most once per WARN_PERIOD_S."""
    out = capfd.readouterr()
    lines = [line for line in (out.err + out.out).splitlines() if text in line]
    assert 1 <= len(lines) <= seconds / WARN_PERIOD_S + 2, f'{len(lines)} in {seconds:.1f} s'
    return len(lines)


def test_fuzz_effort_commands_lockstep(ros, capfd):
    """Each batch steps the plant once: with its first valid command, saturated.

    The batch is in the plant's reader before the plant takes its first message, so the rest
    of it arrived before that step's state went out: the valid ones are dropped as queued
    (unlabelled, they answer only the state out when they arrived), the others refused.
    """
    from rclpy.duration import Duration

    f = Fuzzer(ros, 'lockstep')
    counts = Counter()
    sentinel = (0.5, -0.25)  # a valid command closing every batch: the batch steps at least once

    @FUZZ
    @given(batch=batches)
    def run(batch):
        n0, refused0 = len(f.states), f.plant.stats['invalid_commands']
        queued0 = f.plant.lockstep.counts['queued_commands']
        valid, refused, none = f.send(batch, counts)
        f.pub.publish(Float64MultiArray(data=list(sentinel)))
        assert f.pub.wait_for_all_acked(Duration(seconds=GUARD_S))  # all of it in the reader
        valid.append(clip(sentinel))
        assert ros.spin_until(lambda: len(f.states) > n0 and f.plant.stats['invalid_commands']
                              + f.plant.lockstep.counts['queued_commands']
                              >= refused0 + refused + queued0 + len(valid) - 1, timeout=GUARD_S), \
            f'{len(f.states) - n0} states for a batch'
        got = f.states[n0:]
        check_states(got)
        assert [tuple(m.effort) for m in got] == valid[:1]
        assert f.plant.stats['invalid_commands'] - refused0 == refused
        assert f.plant.lockstep.counts['queued_commands'] - queued0 == len(valid) - 1

    t0 = time.monotonic()
    run()
    n = len(f.states)
    ros.quiesce([f.plant, f.node])  # nothing arrives late: one state per batch, no more
    assert len(f.states) == n == 1 + counts['examples']
    assert f.plant.lockstep.counts['unanswered_steps'] == 0 and not f.plant.core.diverged
    assert f.plant.stats['invalid_commands'] == counts['refused']
    assert counts['examples'] >= EXAMPLES and counts['refused'] > 0 and counts['saturated'] > 0
    counts['seconds'] = round(time.monotonic() - t0, 1)
    counts['warnings_logged'] = warnings_throttled(capfd, 'command refused',
                                                   time.monotonic() - t0)
    report('commands lockstep', counts)


def test_fuzz_effort_commands_realtime(ros):
    """Every state applies the latest valid command (saturated) or zero after an all-NaN one."""
    f = Fuzzer(ros, 'realtime')
    counts = Counter()
    last = [(0.0, 0.0)]  # what the plant holds before each batch

    @FUZZ
    @given(batch=batches)
    def run(batch):
        k = counts['examples']
        sentinel = (0.1 + 1e-4 * k, -0.1 - 1e-4 * k)  # distinct: its state ends this batch
        n0, refused0 = len(f.states), f.plant.stats['invalid_commands']
        valid, refused, none = f.send(batch, counts)
        f.pub.publish(Float64MultiArray(data=list(sentinel)))
        assert ros.spin_until(lambda: any(tuple(m.effort) == sentinel for m in f.states[n0:]),
                              timeout=GUARD_S), 'the plant never applied the closing command'
        got = f.states[n0:]
        check_states(got)
        allowed = {last[0], *valid, sentinel} | ({(0.0, 0.0)} if none else set())
        assert {tuple(m.effort) for m in got} <= allowed
        assert tuple(got[-1].effort) == sentinel
        assert f.plant.stats['invalid_commands'] - refused0 == refused
        last[0] = sentinel
        counts['states'] += len(got)

    t0 = time.monotonic()
    run()
    assert not f.plant.core.diverged
    assert f.plant.stats['invalid_commands'] == counts['refused']
    assert counts['examples'] >= EXAMPLES and counts['refused'] > 0
    counts['seconds'] = round(time.monotonic() - t0, 1)
    report('commands realtime', counts)


# --- (b) joint states into the controller ----------------------------------------------------

JOINTS = ['joint1', 'joint2']
NAME_POOL = ['joint1', 'joint2', 'joint3', 'Joint1', '', 'joint1 ', 'elbow']
state_names = st.one_of(
    st.permutations(JOINTS),                                          # valid, maybe reordered
    st.lists(st.sampled_from(['joint3', 'elbow', 'gripper']), max_size=2, unique=True)
    .flatmap(lambda extra: st.permutations(JOINTS + extra)),         # plus joints of others
    st.lists(st.sampled_from(NAME_POOL), max_size=5))                 # anything


@st.composite
def joint_states(draw) -> tuple[list[str], list[float], list[float]]:
    names = list(draw(state_names))
    n = len(names)
    value = st.one_of(st.floats(-6, 6), any_float(1e3))

    def array():
        size = draw(st.sampled_from([n, n, n, n, 0, max(n - 1, 0), n + 1]))
        return draw(st.lists(value, min_size=size, max_size=size))
    return names, array(), array()


def expected_state(names, pos, vel):
    """Joint -> link (q, q') mapped by name, or None where the controller must not command."""
    if len(pos) != len(names) or len(vel) != len(names):
        return None
    if names.count('joint1') != 1 or names.count('joint2') != 1:
        return None
    idx = [names.index(j) for j in JOINTS]
    theta, dtheta = [pos[i] for i in idx], [vel[i] for i in idx]
    if not all(math.isfinite(x) for x in theta + dtheta):
        return None
    if not (math.isfinite(theta[0] + theta[1]) and math.isfinite(dtheta[0] + dtheta[1])):
        return None  # q2 = theta1 + theta2 overflows
    return joint_to_link(theta), joint_to_link(dtheta)


def test_fuzz_joint_states_into_the_controller(ros, capfd):
    case = load_case('fig8')  # augmented_pd: G(q), M(q), H(q, q') all enter the command
    kp, kv = np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2))
    law = ControlLaw(case.law, kp, kv, joint_to_link(case.q_desired_joint), ArmModel())
    ctrl = ros.add(ControllerNode, parameter_overrides=[
        Parameter('control_law', value=case.law),
        Parameter('kp', value=[float(x) for x in kp.ravel()]),
        Parameter('kv', value=[float(x) for x in kv.ravel()]),
        Parameter('q_desired', value=list(case.q_desired_joint))])
    node = ros.node('fuzz_states')
    cmds: list[Float64MultiArray] = []
    answers = node.create_subscription(Float64MultiArray, COMMANDS_TOPIC, cmds.append, RECORD_QOS)
    pub = node.create_publisher(JointState, JOINT_STATES_TOPIC, RECORD_QOS)
    # matched on both sides, writer and reader, before the first sample (not a settling time)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0
                          and ctrl._state_sub.get_publisher_count() > 0
                          and ctrl._cmd_pub.get_subscription_count() > 0
                          and answers.get_publisher_count() > 0, timeout=GUARD_S)
    counts = Counter()
    sent = [0]

    @FUZZ
    @given(batch=st.lists(joint_states(), min_size=1, max_size=5))
    @example(batch=[(['joint1', 'joint2'], [1e308, 1e308], [0.0, 0.0]),  # q2 overflows
                    (['joint2', 'joint1'], [0.5, 1e300], [1e300, -1e300]),  # the law does
                    (['joint1', 'joint2', 'joint1'], [0.0] * 3, [0.0] * 3)])
    def run(batch):
        c0, skipped0 = len(cmds), ctrl.stats['invalid_states']
        nonfinite0 = ctrl.stats['nonfinite_commands']
        want, skipped, nonfinite = [], 0, 0
        for names, pos, vel in batch:
            state = expected_state(names, pos, vel)
            if state is None:
                skipped += 1
            else:
                try:
                    with np.errstate(all='ignore'):
                        u = law(*state)
                except ValueError:  # math.cos(inf): the node must not crash on it either
                    u = [NAN]
                if np.all(np.isfinite(u)):
                    want.append(u)
                else:
                    nonfinite += 1
            # one at a time: the controller keeps only the newest state (keep-last 1), so a
            # burst would be answered by its last state alone
            pub.publish(JointState(name=names, position=pos, velocity=vel))
            sent[0] += 1
            with np.errstate(all='ignore'):  # the law overflows on the huge states
                assert ros.spin_until(lambda: ctrl.stats['states'] == sent[0], timeout=GUARD_S)
        with np.errstate(all='ignore'):  # the law overflows on the huge states: not published
            assert ros.spin_until(lambda: ctrl.stats['states'] == sent[0]
                                  and len(cmds) >= c0 + len(want), timeout=GUARD_S)
        got = [list(m.data) for m in cmds[c0:]]
        assert len(got) == len(want)
        for g, w in zip(got, want):
            assert all(math.isfinite(x) for x in g), g
            np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-9)
        assert ctrl.stats['invalid_states'] - skipped0 == skipped
        assert ctrl.stats['nonfinite_commands'] - nonfinite0 == nonfinite
        reordered = sum(expected_state(*s) is not None and list(s[0][:2]) != JOINTS
                        for s in batch)
        counts.update(examples=1, messages=len(batch), commanded=len(want), skipped=skipped,
                      nonfinite_law=nonfinite, reordered_or_extra=reordered)

    t0 = time.monotonic()
    run()
    ros.quiesce([ctrl, node])
    assert len(cmds) == counts['commanded']  # none arrives late
    assert ctrl.stats['states'] == counts['messages']
    assert counts['examples'] >= EXAMPLES and counts['skipped'] > 0
    assert counts['reordered_or_extra'] > 0
    counts['seconds'] = round(time.monotonic() - t0, 1)
    counts['warnings_logged'] = warnings_throttled(capfd, 'joint state ignored',
                                                   time.monotonic() - t0)
    report('joint states', counts)


# --- (c) parameter values ----------------------------------------------------------------------

T = Parameter.Type
doubles = st.one_of(st.floats(-1e3, 1e3), st.sampled_from(
    ODD + [-1.0, 1e6, 1e7, 1e-9, 1e-10, 2.0, 0.5]))
words = st.text(alphabet='abcdgilnoprtuv_ .1', max_size=8)
wrong_typed = st.one_of(
    st.integers(-10**6, 10**6).map(lambda v: (T.INTEGER, v)),
    words.map(lambda v: (T.STRING, v)),
    st.booleans().map(lambda v: (T.BOOL, v)),
    st.lists(st.integers(-30, 30), min_size=1, max_size=5).map(lambda v: (T.INTEGER_ARRAY, v)),
    st.lists(st.booleans(), min_size=1, max_size=3).map(lambda v: (T.BOOL_ARRAY, v)),
    st.lists(words, min_size=1, max_size=3).map(lambda v: (T.STRING_ARRAY, v)))


def double_arrays(length: int) -> st.SearchStrategy:
    return st.one_of(st.lists(doubles, min_size=length, max_size=length),
                     st.lists(doubles, max_size=length + 2)).map(lambda v: (T.DOUBLE_ARRAY, v))


# symmetric negative definite candidates: the validator accepts some, refuses others (eq. 54a..)
gains = st.one_of(
    st.tuples(st.floats(-60, -0.5), st.floats(-60, -0.5), st.floats(-8, 8))
    .map(lambda t: (T.DOUBLE_ARRAY, [t[0], t[2], t[2], t[1]])),
    double_arrays(4), wrong_typed)
model_values = st.one_of(doubles.map(lambda v: (T.DOUBLE, v)),
                         st.floats(0.05, 5).map(lambda v: (T.DOUBLE, v)), wrong_typed)
MODEL = {f'model.{k}': model_values for k in PARAMETER_DOC}
CONTROLLER_PARAMS = {
    'control_law': st.one_of(
        st.sampled_from([*LAW_NAMES, *LAW_NAMES, 'pid', '', 'PD_GRAVITY', 'pd_gravity ']).map(
            lambda v: (T.STRING, v)), wrong_typed),
    'kp': gains, 'kv': gains,
    'q_desired': st.one_of(st.tuples(st.floats(-4, 4), st.floats(-4, 4)).map(
        lambda v: (T.DOUBLE_ARRAY, list(v))), double_arrays(2), wrong_typed),
    'enforce_conditions': st.one_of(st.just((T.BOOL, True)), st.booleans().map(
        lambda v: (T.BOOL, v)), wrong_typed),
    'velocity_bound': st.one_of(doubles.map(lambda v: (T.DOUBLE, v)), wrong_typed),
    'diagnostics_period': st.one_of(doubles.map(lambda v: (T.DOUBLE, v)), wrong_typed),
    'model_ranges': st.one_of(st.sampled_from([
        '', 'm2=1:1.5', 'm2=1:3', 'a2=0.2:0.3, m1=1:2', 'm2=2:1', 'x=1:2', 'm2=1', 'g=0:20',
        'm2=1:1e300']).map(lambda v: (T.STRING, v)), wrong_typed),
    **MODEL}
PLANT_PARAMS = {
    'effort_limit': st.one_of(st.tuples(st.floats(0.1, 100), st.floats(0.1, 100)).map(
        lambda v: (T.DOUBLE_ARRAY, list(v))), double_arrays(2), wrong_typed),
    'initial_positions': st.one_of(double_arrays(2), wrong_typed),
    'initial_velocities': st.one_of(double_arrays(2), wrong_typed),
    'command_timeout': st.one_of(doubles.map(lambda v: (T.DOUBLE, v)), wrong_typed),
    'lockstep_timeout': st.one_of(doubles.map(lambda v: (T.DOUBLE, v)), wrong_typed),
    'dt': st.one_of(doubles.map(lambda v: (T.DOUBLE, v)), wrong_typed),
    'mode': st.one_of(st.sampled_from(['lockstep', 'realtime', 'fast']).map(
        lambda v: (T.STRING, v)), wrong_typed),
    **MODEL}


def changes(table: dict) -> st.SearchStrategy[list[Parameter]]:
    @st.composite
    def draw_changes(draw):
        names = draw(st.lists(st.sampled_from(sorted(table)), min_size=1, max_size=3,
                              unique=True))
        out = []
        for name in names:
            type_, value = draw(table[name])
            out.append(Parameter(name, type_, value))
        return out
    return draw_changes()


def snapshot(node) -> dict:
    return {n: repr(node.get_parameter(n).value) for n in node.parameter_names}


def same_value(a, b) -> bool:
    a = a.tolist() if hasattr(a, 'tolist') else a
    b = b.tolist() if hasattr(b, 'tolist') else b
    return a == b


class ParamFuzz:
    """Applies a change and checks contract §5's rules on the answer, in or out of process."""

    def __init__(self, node, state, counts: Counter) -> None:
        self.node, self.state, self.counts = node, state, counts

    def check(self, params: list[Parameter], result, before: dict, state_before) -> None:
        if result.successful:
            self.counts['accepted'] += 1
            for p in params:
                assert same_value(self.node.get_parameter(p.name).value, p.value), p.name
            return
        self.counts['refused'] += 1
        assert result.reason.strip(), f'refused without a reason: {params}'
        assert any(p.name in result.reason for p in params), \
            f'reason does not name the parameter {[p.name for p in params]}: {result.reason}'
        assert snapshot(self.node) == before, f'a refused change changed parameters: {params}'
        assert self.state() == state_before, f'a refused change changed the node: {params}'


def controller_state(ctrl):
    d = ctrl.decision
    assert d.successful and d.law is not None  # whatever was accepted, a law is running
    if d.config.enforce:
        assert d.result.accepted, f'conditions broken while enforced: {d.result.reason}'
    values = ctrl._values()
    assert d.law.name == values['control_law']
    assert np.array_equal(d.law.kp.ravel(), values['kp'])
    assert np.array_equal(d.law.kv.ravel(), values['kv'])
    assert np.array_equal(d.config.q_desired_joint, values['q_desired'])
    assert d.config.model.to_dict() == {k[6:]: v for k, v in values.items()
                                        if k.startswith('model.')}
    return id(d)


def plant_state(plant):
    values = plant._values()
    # any accepted initial state is one the plant can publish (after ~/reset) and step from
    core = PlantCore(plant.core.model, 0.001, values['initial_positions'],
                     values['initial_velocities'])
    assert all(math.isfinite(x) for x in [*core.x, *sum(core.joint_state(), [])]), core.x
    assert max(abs(core.x[2]), abs(core.x[3])) <= DIVERGENCE_RATE
    assert plant.core.effort_limit == tuple(values['effort_limit'])
    assert plant.core.model.to_dict() == {k[6:]: v for k, v in values.items()
                                          if k.startswith('model.')}
    assert plant.core.dt == 0.001 and plant.mode == 'lockstep'  # read-only
    return (plant.core.effort_limit, tuple(plant.core.model.to_dict().items()))


def fuzz_in_process(node, table: dict, state, examples=()) -> Counter:
    counts = Counter()
    fuzz = ParamFuzz(node, lambda: state(node), counts)

    def run(params, atomic):
        counts['examples'] += 1
        if atomic:
            before, s0 = snapshot(node), state(node)
            fuzz.check(params, node.set_parameters_atomically(params), before, s0)
        else:
            for p in params:  # what set_parameters does, one parameter at a time
                before, s0 = snapshot(node), state(node)
                fuzz.check([p], node.set_parameters([p])[0], before, s0)

    for params in examples:  # explicit examples: hypothesis tries them first
        run = example(params=params, atomic=True)(run)
    run = FUZZ(given(params=changes(table), atomic=st.booleans())(run))
    with np.errstate(all='ignore'):
        run()
    assert counts['examples'] >= EXAMPLES and counts['accepted'] > 0 and counts['refused'] > 0
    return counts


def test_fuzz_controller_parameters(ros):
    ctrl = ros.add(ControllerNode)
    t0 = time.monotonic()
    counts = fuzz_in_process(ctrl, CONTROLLER_PARAMS, controller_state)
    assert ctrl.stats['refused_changes'] == counts['refused']

    # a smaller sample through the real services, as `ros2 param set` sends it
    client_node = ros.node('fuzz_param_client')
    single = client_node.create_client(SetParameters, '/planar_arm_controller/set_parameters')
    atomic_cl = client_node.create_client(
        SetParametersAtomically, '/planar_arm_controller/set_parameters_atomically')
    dds = Counter()
    fuzz = ParamFuzz(ctrl, lambda: controller_state(ctrl), dds)

    @settings(FUZZ, max_examples=40)
    @given(params=changes(CONTROLLER_PARAMS), atomic=st.booleans())
    def over_dds(params, atomic):
        dds['examples'] += 1
        msgs = [p.to_parameter_msg() for p in params]
        before, s0 = snapshot(ctrl), controller_state(ctrl)
        if atomic:
            res = ros.call(atomic_cl, SetParametersAtomically.Request(parameters=msgs))
            fuzz.check(params, res.result, before, s0)
        else:
            res = ros.call(single, SetParameters.Request(parameters=msgs))
            assert len(res.results) == len(params)
            if len(params) == 1:
                fuzz.check(params, res.results[0], before, s0)
            for p, r in zip(params, res.results):  # several: each refusal still says why
                assert r.successful or (r.reason and p.name in r.reason), r.reason

    with np.errstate(all='ignore'):
        over_dds()
    assert dds['examples'] >= 40 and dds['refused'] > 0

    # the node still runs the loop: a valid state in, a finite command out
    cmds: list[Float64MultiArray] = []
    answers = client_node.create_subscription(Float64MultiArray, COMMANDS_TOPIC, cmds.append,
                                              RECORD_QOS)
    pub = client_node.create_publisher(JointState, JOINT_STATES_TOPIC, RECORD_QOS)
    # matched on both sides, writer and reader, before the sample (not a settling time)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0
                          and ctrl._state_sub.get_publisher_count() > 0
                          and ctrl._cmd_pub.get_subscription_count() > 0
                          and answers.get_publisher_count() > 0, timeout=GUARD_S)
    pub.publish(JointState(name=JOINTS, position=[0.1, 0.2], velocity=[0.0, 0.0]))
    assert ros.spin_until(lambda: bool(cmds), timeout=GUARD_S)
    assert all(math.isfinite(x) for x in cmds[0].data) and len(cmds[0].data) == 2
    counts['dds_examples'], counts['dds_refused'] = dds['examples'], dds['refused']
    counts['seconds'] = round(time.monotonic() - t0, 1)
    report('controller parameters', counts)


def test_fuzz_plant_parameters(ros):
    plant = ros.add(PlantNode)
    t0 = time.monotonic()
    array = Parameter.Type.DOUBLE_ARRAY
    counts = fuzz_in_process(plant, PLANT_PARAMS, plant_state, examples=[
        [Parameter('initial_positions', array, [1e308, 1e308])],  # q2 = theta1 + theta2 = inf
        [Parameter('initial_velocities', array, [1e5, 0.0])],     # beyond the bound at once
        [Parameter('effort_limit', array, [1e308, 1e308])]])      # accepted: overflow is caught
    counts['seconds'] = round(time.monotonic() - t0, 1)
    report('plant parameters', counts)
