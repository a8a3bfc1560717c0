"""Faults injected into the installed executables (processes, as `ros2 run` starts them).

A controller killed mid-run and restarted, a plant restarted, a diverging plant reset, and
SIGINT/SIGTERM at the end of each. What is asserted is counted (samples, steps, efforts against
the law); recovery times are measured (wall clock, probe receive time) and only printed, with
generous deadlock guards.

Short timeouts throughout (lockstep_timeout 0.05 s, command_timeout 0.1 s) keep this quick. A
SIGKILLed controller leaves the ROS graph when its DDS participant lease runs out (Fast DDS's
default 20 s; a shorter lease made Fast DDS 2.14's liveliness timers deadlock a test process
once, so the default it is).
"""

from __future__ import annotations

import math
import re
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout
from std_srvs.srv import Trigger

from planar_arm_sim.controllers.laws import ControlLaw
from planar_arm_sim.arm.model import ArmModel, joint_to_link
from planar_arm_sim.core.names import (
    COMMANDS_TOPIC, DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, stamp_label, stamp_ns,
    stamp_seconds as stamp)
from planar_arm_sim.core.plant import PlantCore
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.core.presets import load_case
from planar_arm_sim.ros.qos import RECORD_QOS
from test.samples import distinct_states

LOCKSTEP_TIMEOUT = 0.05
COMMAND_TIMEOUT = 0.1
# The plant's default effort_limit, set explicitly: the efforts on /joint_states are the law
# saturated to it. Free while no controller is there, the arm winds up turns and swings fast;
# the restarted controller can then ask for more (seen: q2 = -218 rad, dq2 = -22 rad/s, the
# law 4783 N m, applied as 1000 N m).
EFFORT_LIMIT = 1000.0
NEAR_DEG = 1.0  # "back at q_d" for the recovery measurements
SETTLED_RAD_S = 0.05
ZERO = (0.0, 0.0)
Q_D = load_case('fig4').q_desired_link
RECOVERIES: dict[str, float] = {}
GUARD_S = 600.0  # a deadlock guard, never a figure: what is waited for is counted


class Probe:
    """(receive time, message) of every /joint_states sample, and the diagnostics."""

    def __init__(self, ros) -> None:
        self.ros = ros
        self.node = ros.node('fault_probe')
        self.states: list[tuple[float, JointState]] = []
        self.diags: list[DiagnosticArray] = []
        self.node.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_state,
                                      RECORD_QOS)
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self.diags.append, 10)

    def _on_state(self, msg: JointState) -> None:
        assert all(math.isfinite(x) for x in [*msg.position, *msg.velocity, *msg.effort])
        self.states.append((time.monotonic(), msg))

    def wait_for(self, what: str, predicate, timeout: float, procs=()) -> float:
        """Spin until ``predicate(new states)``; the wall time it took. Nodes must stay up."""
        t0, n0 = time.monotonic(), len(self.states)

        def done() -> bool:
            return all(p.running() for p in procs) and predicate(self.states[n0:])
        assert self.ros.spin_until(done, timeout=timeout), f'{what}: not within {timeout} s'
        return time.monotonic() - t0

    def mark(self) -> int:
        return len(self.states)

    def drain(self, exited, dt: float = 0.005, guard: float = 600.0) -> None:
        """Spin until this probe has the last state of a plant that has exited.

        The lockstep loop can outrun the probe, which then still has a backlog of the stopped
        plant's states queued. The plant's exit line says its sim time: its last state.
        """
        t_last = float(re.search(r'plant: stopped at t = ([0-9.]+) s', exited.err)[1])
        k_last = round(t_last / dt)
        assert self.ros.spin_until(lambda: bool(self.states) and round(
            stamp(self.states[-1][1]) / dt) >= k_last, timeout=guard), \
            f'the probe never got the state at t = {t_last} s (last: ' \
            f'{stamp(self.states[-1][1]) if self.states else None})'

    def waited_for(self) -> list[str]:
        """Return the plant arguments that make it wait for this probe's reader.

        So that the probe sees a run from its first step: the plant starts only once its
        writer is matched with this probe's reader (``wait_for_readers``).
        """
        return ['-p', f'wait_for_readers:={self.node.get_fully_qualified_name()}']


def error_deg(msg: JointState) -> float:
    return float(np.degrees(np.abs(joint_to_link(msg.position) - Q_D)).max())


def near_q_d(states) -> bool:
    """Settled near q_d (not just passing through it)."""
    if not states:
        return False
    msg = states[-1][1]
    return error_deg(msg) < NEAR_DEG and max(abs(v) for v in msg.velocity) < SETTLED_RAD_S


def commanded(states) -> bool:
    return any(tuple(m.effort) != ZERO for _, m in states)


def first_zero_after(states, t_kill: float):
    return next(((t, m) for t, m in states if t > t_kill and tuple(m.effort) == ZERO), None)


def fig4(install) -> str:
    return str(install.prefix / 'share' / 'planar_arm_sim' / 'config' / 'paper' / 'fig4.yaml')


def start_plant(procs, install, mode: str, *extra: str):
    """Start the installed plant on Fig. 4 with this file's timeouts and effort limit."""
    return procs.start('plant', install=install, ros_args=[
        '--params-file', fig4(install), '-p', f'mode:={mode}', '-p', 'dt:=0.005',
        '-p', f'lockstep_timeout:={LOCKSTEP_TIMEOUT}', '-p', f'command_timeout:={COMMAND_TIMEOUT}',
        '-p', f'effort_limit:=[{EFFORT_LIMIT}, {EFFORT_LIMIT}]', *extra])


def start_controller(procs, install):
    return procs.start('controller', install=install, ros_args=['--params-file', fig4(install)])


def report(figures: dict[str, float]) -> None:
    """Print the recovery figures measured so far (wall clock: printed, never asserted)."""
    RECOVERIES.update(figures)
    print('\n' + '\n'.join(f'{k}: {v:.2f}' for k, v in RECOVERIES.items()))


def after_kill(probe: Probe, n_kill: int, t_kill: float):
    """Check the samples from the kill on: from the first zero effort on, zero effort only.

    The probe may lag the plant, so samples are told apart by content, not receive time.
    Returns (samples, index of the first zero, wall time from the kill to the first
    zero-effort sample: printed, not asserted).
    """
    seq = probe.states[n_kill:]
    i_zero = next(i for i, (_, m) in enumerate(seq) if tuple(m.effort) == ZERO)
    assert all(tuple(m.effort) == ZERO for _, m in seq[i_zero:]), 'effort came back by itself'
    return seq, i_zero, seq[i_zero][0] - t_kill


def fig4_law() -> ControlLaw:
    case = load_case('fig4')
    return ControlLaw(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                      case.q_desired_link, ArmModel())


def applied_law(law: ControlLaw, msg: JointState) -> np.ndarray:
    """Return the effort the plant applies for the law's answer to the state ``msg``.

    The answer saturated to the effort limit, as the plant applies it (and reports it).
    """
    u = law(joint_to_link(msg.position), joint_to_link(msg.velocity))
    return np.clip(u, -EFFORT_LIMIT, EFFORT_LIMIT)


def assert_in_step(states, dt: float = 0.005) -> int:
    """Check lockstep: the effort in sample k + 1 is the law at sample k; return pairs in step.

    Not at k - 1 (a loop running a step behind), or zero where no controller was there.
    """
    law = fig4_law()
    pairs = [(a, b) for (_, a), (_, b) in zip(states, states[1:])
             if round((stamp(b) - stamp(a)) / dt) == 1]  # the probe may drop samples
    in_step = 0
    for a, b in pairs:
        u = applied_law(law, a)
        if np.allclose(b.effort, u, rtol=0, atol=1e-9):
            in_step += 1
        else:
            assert tuple(b.effort) == ZERO, \
                f'effort {list(b.effort)} at t = {stamp(b):.3f} s is not the law at the ' \
                f'previous sample {u.tolist()}'
    assert in_step > 50, f'only {in_step} of {len(pairs)} consecutive samples in step'
    return in_step


def assert_fresh(states, timeout: float, dt: float = 0.005) -> tuple[int, int]:
    """Check, in realtime, every nonzero effort; return (samples checked, not decidable).

    Each must be the law at a state at most ``timeout`` of sim time before the step it was
    applied over, saturated to the effort limit as the plant applies it. The window reaches
    6 steps further back, so that an answer older than ``timeout`` is caught, not skipped.
    An effort at the limit on both joints is what any state beyond it gives: not decidable,
    counted apart (with one joint saturated, the other still tells the state).
    """
    law = fig4_law()
    by_k = {round(stamp(m) / dt): m for _, m in states}
    u_at = {k: applied_law(law, m) for k, m in by_k.items()}
    lag_max = round(timeout / dt)
    checked = saturated = 0
    for k, m in by_k.items():
        if tuple(m.effort) == ZERO:
            continue
        if all(abs(x) >= EFFORT_LIMIT for x in m.effort):
            saturated += 1  # the same for every state that saturates both: cannot tell
            continue
        window = range(k - 1, k - 7 - lag_max, -1)
        lags = [k - 1 - j for j in window
                if j in by_k and np.allclose(m.effort, u_at[j], rtol=0, atol=1e-9)]
        if not lags and any(j not in by_k for j in window):
            continue  # the probe missed the state it may answer: cannot tell
        if not (lags and min(lags) <= lag_max):
            near = {j: u_at[j].tolist() for j in window if j in by_k}
            pytest.fail(f'the effort {list(m.effort)} at t = {k * dt:.3f} s answers no state '
                        f'within {lag_max} steps (lags {lags}); the saturated law at steps '
                        f'{k - 1} down to {k - 6 - lag_max}: {near}')
        checked += 1
    return checked, saturated


def offline_run(theta0, steps: int, lag_of=lambda k: 0, dtheta0=(0.0, 0.0), dt: float = 0.005):
    """Fig. 4 on the plant core, no ROS: (receive time, JointState) as the probe records them.

    The effort in sample k is the law at sample k - 1 - ``lag_of(k)``, saturated by the core;
    zero where ``lag_of(k)`` is None (no controller).
    """
    law = fig4_law()
    core = PlantCore(ArmModel(), dt, theta0, dtheta0, (EFFORT_LIMIT, EFFORT_LIMIT))
    states: list[tuple[float, JointState]] = []

    def record() -> None:
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(core.sim_time_ns, 10**9)
        msg.position, msg.velocity = core.joint_state()
        msg.effort = list(core.applied)
        states.append((0.0, msg))
    record()
    for k in range(1, steps + 1):
        lag = lag_of(k)
        if lag is None:
            core.step(ZERO)
        else:
            a = states[max(0, k - 1 - lag)][1]
            core.step(tuple(law(joint_to_link(a.position), joint_to_link(a.velocity)).tolist()))
        record()
    return states


def test_assert_fresh_passes_saturated_fresh_efforts_and_fails_a_stale_one():
    """The realtime check itself (no ROS): what the plant applies passes, a stale answer not.

    From the state a restarted controller met once (joint angles [-2.222, -216.078] rad, rates
    [-0.377, -22.279] rad/s: the free arm wound up 34 turns), the law asks for up to 4800 N m:
    the efforts applied are saturated, fresh answers (the check compares what the plant
    applies, not the unsaturated law, which no applied effort equals). At the limit
    on both joints they cannot be told apart and are counted so. One answer 21 steps old
    (lag_max + 1) fails the check, with one joint saturated or none; so does an effort that is
    the law at no state.
    """
    lag_max = round(COMMAND_TIMEOUT / 0.005)
    met = ([-2.2220056810097244, -216.0780811077494], (-0.3768438865465632, -22.27926213319724))

    def lags(stale_at: int | None = None):
        # a restart: no controller for 30 steps, then lags of 0-2 steps as in realtime
        return lambda k: None if k <= 30 else lag_max + 1 if k == stale_at else k % 3
    states = offline_run(met[0], 600, lags(), met[1])
    checked, both = assert_fresh(states, COMMAND_TIMEOUT)
    assert checked + both == 570 and both >= 20 and checked >= 500, (checked, both)
    one = [m for _, m in states if sum(abs(x) == EFFORT_LIMIT for x in m.effort) == 1]
    assert len(one) >= 100  # checked by the joint not saturated
    law = fig4_law()
    assert max(np.abs(law(joint_to_link(m.position), joint_to_link(m.velocity))).max()
               for _, m in states[30:]) > 4 * EFFORT_LIMIT

    for stale_at, limited in ((120, 1), (400, 0)):  # joints at the limit there
        stale = offline_run(met[0], 600, lags(stale_at), met[1])
        assert sum(abs(x) == EFFORT_LIMIT for x in stale[stale_at][1].effort) == limited
        with pytest.raises(pytest.fail.Exception,
                           match=rf'at t = {stale_at * 0.005:.3f} s answers no state'):
            assert_fresh(stale, COMMAND_TIMEOUT)
    wrong = offline_run([0.0, 0.0], 600)
    wrong[300][1].effort = [wrong[300][1].effort[0] + 1e-6, wrong[300][1].effort[1]]
    with pytest.raises(pytest.fail.Exception, match=r'at t = 1\.500 s answers no state'):
        assert_fresh(wrong, COMMAND_TIMEOUT)


def test_lockstep_controller_killed_restarted_then_plant_restarted(ros, colcon_install, procs):
    probe = Probe(ros)
    plant = start_plant(procs, colcon_install, 'lockstep', *probe.waited_for())
    ctrl = start_controller(procs, colcon_install)
    probe.wait_for('first convergence', near_q_d, GUARD_S, [plant, ctrl])

    # --- SIGKILL the controller: the plant waits while the graph still shows it (a
    # silent controller: warned), then steps on with zero effort once it is gone
    n_kill, t_kill = probe.mark(), time.monotonic()
    ctrl.kill()
    probe.wait_for('zero effort after the kill',
                   lambda s: first_zero_after(s, t_kill) is not None, GUARD_S, [plant])
    probe.wait_for('zero-effort steps', lambda s: sum(
        tuple(m.effort) == ZERO for _, m in s) >= 20, GUARD_S, [plant])
    seq, i_zero, to_zero = after_kill(probe, n_kill, t_kill)
    out = plant.output()
    assert 'a controller is connected but has not answered' in out
    assert 'no controller on /effort_controller/commands: zero effort' in out
    zero_states = seq[i_zero:]
    stamps = [stamp(m) for _, m in zero_states]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), 'sim time must keep going'
    assert error_deg(zero_states[-1][1]) > error_deg(zero_states[0][1]), \
        'with zero effort the arm must fall away from q_d'

    # --- restart the controller: control resumes, the arm returns to q_d
    ctrl = start_controller(procs, colcon_install)
    n_restart = probe.mark()
    resume = probe.wait_for('commands after the controller restart', commanded, GUARD_S,
                            [plant, ctrl])
    back = resume + probe.wait_for('back at q_d', near_q_d, GUARD_S, [plant, ctrl])
    in_step = assert_in_step(probe.states[n_restart:])

    # --- restart the plant: the controller goes on with the new plant's states
    stopped = plant.stop(signal.SIGINT)
    stopped.assert_clean()
    probe.drain(stopped)  # everything the old plant sent
    n_new = probe.mark()
    n_diag = len(probe.diags)
    plant = start_plant(procs, colcon_install, 'lockstep')
    resume_plant = probe.wait_for('commands on the new plant', commanded, GUARD_S,
                                  [plant, ctrl])
    # a new run: sim time starts again from 0. The probe may join the new plant's
    # /joint_states late (the plant waits for the controller only, and lockstep runs at
    # thousands of steps/s), so read the new plant's /diagnostics: its sim time is exactly
    # the steps it has taken (no reset here), which holds only for a clock started at 0.

    def new_plant_reports() -> list[dict[str, str]]:
        return [{kv.key: kv.value for kv in s.values}
                for d in probe.diags[n_diag:] for s in d.status
                if s.name == 'planar_arm_plant: simulation']
    assert ros.spin_until(lambda: bool(new_plant_reports()), timeout=GUARD_S)
    first = new_plant_reports()[0]
    assert float(first['dt']) == 0.005
    assert abs(float(first['sim_time']) - int(first['steps']) * 0.005) < 1e-9, first
    assert int(first['resets']) == 0
    back_plant = resume_plant + probe.wait_for('new plant at q_d', near_q_d, GUARD_S,
                                               [plant, ctrl])
    settled_sim = stamp(probe.states[-1][1])
    # the probe may have joined late (the new plant waits for the controller only)
    probe.wait_for('samples of the new plant', lambda s: len(s) >= 200, GUARD_S, [plant, ctrl])
    in_step_new = assert_in_step(probe.states[n_new:])
    ctrl.stop(signal.SIGTERM).assert_clean()
    plant.stop(signal.SIGINT).assert_clean()
    report({
        'lockstep: kill -> zero effort (s, incl. the 20 s DDS lease)': to_zero,
        'lockstep: controller restart -> commands (s, incl. process start)': resume,
        'lockstep: controller restart -> within 1 deg of q_d (s)': back,
        'lockstep: samples in step after the restart': in_step,
        'lockstep: plant restart -> commands (s, incl. process start)': resume_plant,
        'lockstep: plant restart -> within 1 deg of q_d (s)': back_plant,
        'lockstep: new plant settled within 1 deg at sim time (s)': settled_sim,
        'lockstep: samples in step on the new plant': in_step_new})


def test_realtime_controller_killed_holds_then_zero_then_restarted(ros, colcon_install, procs):
    probe = Probe(ros)
    plant = start_plant(procs, colcon_install, 'realtime')
    ctrl = start_controller(procs, colcon_install)
    probe.wait_for('first convergence', near_q_d, GUARD_S, [plant, ctrl])
    n_kill, t_kill = probe.mark(), time.monotonic()
    last = tuple(probe.states[-1][1].effort)
    assert last != ZERO
    ctrl.kill()
    probe.wait_for('zero effort after the kill',
                   lambda s: first_zero_after(s, t_kill) is not None, GUARD_S, [plant])
    # answers still queued when it died may come after a zero-effort tick, each applied
    # only if fresh itself; then zero effort for good
    probe.wait_for('zero effort for good', lambda s: len(s) >= 50 and all(
        tuple(m.effort) == ZERO for _, m in s[-50:]), GUARD_S, [plant])
    seq = probe.states[n_kill:]
    i_zero = 1 + max((i for i, (_, m) in enumerate(seq) if tuple(m.effort) != ZERO),
                     default=-1)
    to_zero = seq[i_zero][0] - t_kill
    # the last command is applied while the state it answers is at most command_timeout
    # of sim time old, then never again: how long that is in sim time is exact
    i_held = i_zero
    while i_held > 0 and tuple(seq[i_held - 1][1].effort) == tuple(seq[i_zero - 1][1].effort):
        i_held -= 1
    held_sim = stamp(seq[i_zero][1]) - stamp(seq[i_held][1])
    assert held_sim <= COMMAND_TIMEOUT + 0.005 + 1e-9, f'held {held_sim:.3f} s of sim time'

    ctrl = start_controller(procs, colcon_install)
    # deadlock guards: until the killed controller's DDS lease runs out (20 s) the plant's
    # writers may still be sending to its dead reader, and the live readers get their
    # states late (answers to them stale: zero effort); the probe works through that
    # backlog after the plant (48 s from restart to commands seen once under load)
    resume = probe.wait_for('commands after the restart', commanded, GUARD_S, [plant, ctrl])
    back = resume + probe.wait_for('back at q_d', near_q_d, GUARD_S, [plant, ctrl])
    assert 'stale command at t = ' in plant.output()
    # counted, not timed: the run goes on until more than 200 efforts were checked fresh (a
    # loaded machine makes more stale ticks on the way); checked again every 200 samples
    counted = {'checked': 0, 'samples': -200}

    def checked_enough(_) -> bool:
        if len(probe.states) >= counted['samples'] + 200:
            counted.update(checked=assert_fresh(probe.states, COMMAND_TIMEOUT)[0],
                           samples=len(probe.states))
        return counted['checked'] > 200
    probe.wait_for('efforts checked fresh', checked_enough, GUARD_S, [plant, ctrl])
    checked, saturated = assert_fresh(probe.states, COMMAND_TIMEOUT)
    assert checked > 200
    ctrl.stop(signal.SIGTERM).assert_clean()
    plant.stop(signal.SIGTERM).assert_clean()
    report({
        'realtime: kill -> zero effort (s)': to_zero,
        'realtime: last command held (sim s)': held_sim,
        'realtime: controller restart -> commands (s, incl. process start)': resume,
        'realtime: controller restart -> within 1 deg of q_d (s)': back,
        'realtime: efforts checked fresh': checked,
        'realtime: efforts at the limit on both joints (not decidable)': saturated})


def test_diverging_plant_stops_reports_and_resets(ros, colcon_install, procs):
    """An exploding state: integration stops, ERROR on /diagnostics and in the log, ~/reset.

    Twice: a torque that makes |q'| explode past the bound, and one so large that an RK4
    stage overflows to inf (math.cos(inf) raised and killed the plant before).
    """
    probe = Probe(ros)
    pub = probe.node.create_publisher(Float64MultiArray, COMMANDS_TOPIC, RECORD_QOS)
    answer: list = [[0.0, 0.0]]
    # a misbehaving controller: answers every state, at times with a torque the limit lets
    # through (unlabelled: applied to the state out when it arrives)
    probe.node.create_subscription(
        JointState, JOINT_STATES_TOPIC,
        lambda _: answer[0] and pub.publish(Float64MultiArray(data=answer[0])), RECORD_QOS)
    # the largest effort_limit allowed (1e6 N m): enough to explode |q'| past the bound
    plant = procs.start('plant', install=colcon_install, ros_args=[
        '-p', 'effort_limit:=[1.0e6, 1.0e6]', '-p', f'lockstep_timeout:={LOCKSTEP_TIMEOUT}',
        '-p', f'command_timeout:={COMMAND_TIMEOUT}'])
    client = probe.node.create_client(Trigger, '/planar_arm_plant/reset')

    def plant_statuses(level: int) -> list[dict[str, str]]:
        return [{kv.key: kv.value for kv in s.values} | {'message': s.message}
                for d in probe.diags for s in d.status
                if s.name.startswith('planar_arm_plant') and s.level == level]

    def step_of(msg: JointState) -> int:
        return round(stamp(msg) / 0.001)  # the plant's default dt

    times = {}
    probe.wait_for('first state', lambda s: bool(s), GUARD_S, [plant])
    for huge in (1e9, 1e308):
        probe.diags.clear()
        answer[0] = [huge, -huge]
        t0 = time.monotonic()
        assert ros.spin_until(lambda: bool(plant_statuses(DiagnosticStatus.ERROR)) or
                              not plant.alive(), GUARD_S), f'no ERROR diagnostic for {huge:g}'
        assert plant.alive(), f'the plant died on {huge:g} N m:\n{plant.tail()}'
        times[f'divergence ({huge:g} N m) -> ERROR diagnostic (s)'] = time.monotonic() - t0
        # stopped: from its first ERROR report to its next one the plant takes no step and
        # sends nothing (no timeout step, no copy): counted in its own reports, not timed
        assert ros.spin_until(lambda: plant.running() and len(
            plant_statuses(DiagnosticStatus.ERROR)) >= 2, GUARD_S)
        status, later = plant_statuses(DiagnosticStatus.ERROR)[:2]
        assert '~/reset' in status['message'] and 'finite' in status['message']
        for key in ('steps', 'sim_time', 'resent_states', 'unanswered_steps'):
            assert later[key] == status[key], (key, status, later)
        k_div = round(float(status['sim_time']) / 0.001)  # the step that diverged: not sent
        n = probe.mark()

        answer[0] = [0.0, 0.0]  # the controller behaves again; reset
        probe.diags.clear()
        t0 = time.monotonic()
        res = ros.call(client, Trigger.Request())
        assert res.success, res.message
        probe.wait_for('states after the reset', lambda s: sum(
            step_of(m) >= k_div for _, m in s) >= 5, GUARD_S, [plant])
        times[f'reset after {huge:g} N m -> states again (s)'] = time.monotonic() - t0
        # the states still on their way from before the divergence are older; the first one
        # from the diverged step on is the reset state, at that step: nothing went out between
        assert all(step_of(m) < k_div for _, m in probe.states[:n])
        first = next(m for _, m in probe.states[n:] if step_of(m) >= k_div)
        assert step_of(first) == k_div
        assert list(first.position) == [0.0, 0.0] and list(first.velocity) == [0.0, 0.0]
        assert ros.spin_until(lambda: bool(plant_statuses(DiagnosticStatus.OK)), GUARD_S)
    assert plant.output().count('integration stopped') == 2
    plant.stop(signal.SIGINT).assert_clean()
    report(times)


def test_lockstep_drops_a_late_answer_instead_of_running_a_step_behind(ros):
    """Check an answer to a state the plant has already left.

    A second answer to state k, which arrives when the plant is at k + 1, must not be applied
    to k + 1: from the answer to k + 1 on the loop stays in step. (Found with the restart fault
    above: before, every command after a restart was applied one step late, and the arm
    diverged.) And a connected controller that does not answer is waited for: no step without
    its answer.
    """
    states: list[JointState] = []
    node = ros.node('late_controller')
    node.create_subscription(JointState, JOINT_STATES_TOPIC, states.append, RECORD_QOS)
    pub = node.create_publisher(Float64MultiArray, COMMANDS_TOPIC, RECORD_QOS)
    plant = ros.add(PlantNode, parameter_overrides=[
        Parameter('dt', value=0.005), Parameter('lockstep_timeout', value=0.05),
        Parameter('command_timeout', value=0.01)])

    def answer(state: JointState, u) -> None:
        st = state.header.stamp
        dim = MultiArrayDimension(label=stamp_label(st.sec, st.nanosec), size=2, stride=2)
        pub.publish(Float64MultiArray(layout=MultiArrayLayout(dim=[dim]), data=u))

    def seen(n: int) -> list[JointState]:  # once n distinct states came (a copy is one)
        assert ros.spin_until(lambda: len(distinct_states(states)) >= n, timeout=60)
        return distinct_states(states)
    answer(seen(1)[0], [1.0, 0.5])                      # state 0 answered: state 1
    assert list(seen(2)[1].effort) == [1.0, 0.5]
    answer(seen(2)[0], [7.0, 7.0])                      # late: for state 0, now at state 1
    answer(seen(2)[1], [2.0, -1.0])                     # the answer to state 1
    assert list(seen(3)[2].effort) == [2.0, -1.0], 'the late answer was applied'
    assert plant.lockstep.counts['late_commands'] == 1
    pub.publish(Float64MultiArray(data=[3.0, 3.0]))     # unlabelled (ros2 topic pub): applied
    assert list(seen(4)[3].effort) == [3.0, 3.0]
    # the controller connected and silent: state 3 goes out again every lockstep_timeout, and
    # no step is taken without its answer (counted in copies, not in seconds)
    last = stamp_ns(seen(4)[3])
    assert ros.spin_until(lambda: sum(stamp_ns(m) == last for m in states) >= 6, timeout=60)
    assert len(distinct_states(states)) == 4 and plant.lockstep.counts['unanswered_steps'] == 0
    assert plant.lockstep.counts['resent_states'] >= 5
    assert plant.lockstep.waiting_s(time.monotonic()) >= 5 * 0.05  # five periods at least


def test_lockstep_applies_no_backlog_of_unlabelled_commands(ros):
    """Unlabelled commands (`ros2 topic pub`) queued before the state out went out are dropped.

    A flood arrives while the plant's executor is busy (here: not spun), so the commands wait in
    its reader's queue, all before state 1 exists. The first answers state 0, the state that
    was out when it arrived; the others must not drive states 1, 2, ... with efforts computed
    for nothing the plant published: dropped and counted, on /diagnostics and in the exit
    summary. The same flood while paused: one step on the unpause. Counted in steps and
    states, never in seconds.
    """
    from rclpy.duration import Duration

    n = 200
    states: list[JointState] = []
    node = ros.node('flooder')  # a commands publisher that reads the states: a controller
    node.create_subscription(JointState, JOINT_STATES_TOPIC, states.append, RECORD_QOS)
    pub = node.create_publisher(Float64MultiArray, COMMANDS_TOPIC, RECORD_QOS)
    plant = ros.add(PlantNode, parameter_overrides=[
        Parameter('dt', value=0.005), Parameter('lockstep_timeout', value=60.0)])  # no copies
    client = ros.node('flood_client')

    def distinct() -> list[JointState]:
        return distinct_states(states)

    def flood(first: float) -> None:
        for i in range(n):
            pub.publish(Float64MultiArray(data=[first + i, 0.0]))
        assert pub.wait_for_all_acked(Duration(seconds=60))  # all n in the plant's reader

    def taken() -> int:  # commands the plant has handled: a step or a drop each
        counts = plant.lockstep.counts
        return (plant.stats['steps'] + counts['late_commands']
                + counts.get('queued_commands', 0))

    assert ros.spin_until(lambda: len(distinct()) == 1, timeout=60)  # state 0 out, awaited
    flood(1.0)
    assert ros.spin_until(lambda: taken() >= n and len(distinct()) >= 2, timeout=120)
    assert plant.stats['steps'] == 1, f'{plant.stats["steps"]} steps driven by a backlog'
    assert [list(m.effort) for m in distinct()] == [[0.0, 0.0], [1.0, 0.0]]
    assert plant.lockstep.counts['queued_commands'] == n - 1
    assert plant.lockstep.counts['late_commands'] == 0

    # one sent after state 1 went out answers it
    pub.publish(Float64MultiArray(data=[-1.0, 0.0]))
    assert ros.spin_until(lambda: len(distinct()) == 3, timeout=60)
    assert list(distinct()[2].effort) == [-1.0, 0.0] and plant.stats['steps'] == 2

    # paused: the first answer to the state out is held, the others are second answers (late)
    assert ros.call(client.create_client(Trigger, '/planar_arm_plant/pause'),
                    Trigger.Request()).success
    flood(1000.0)
    before = taken()
    assert ros.spin_until(lambda: taken() + (plant.lockstep.held is not None) >= before + n,
                          timeout=120)
    assert plant.lockstep.held == (1000.0, 0.0) and plant.stats['steps'] == 2
    assert ros.call(client.create_client(Trigger, '/planar_arm_plant/unpause'),
                    Trigger.Request()).success
    assert ros.spin_until(lambda: len(distinct()) == 4, timeout=60)
    assert list(distinct()[3].effort) == [1000.0, 0.0] and plant.stats['steps'] == 3
    assert plant.lockstep.counts['late_commands'] == n - 1
    assert plant.lockstep.counts['queued_commands'] == n - 1
    assert f'{n - 1} late answers dropped, {n - 1} queued unlabelled commands dropped' \
        in plant.summary()
    assert len(distinct()) == 4 and plant.lockstep.counts['unanswered_steps'] == 0
