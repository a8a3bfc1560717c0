"""The lockstep protocol without DDS: what the plant does for each time, graph state and command.

Times are steady-clock seconds chosen by the test; nothing here sleeps.
"""

from __future__ import annotations

import pytest

from planar_arm_sim.core.plant import (
    ADVANCE, command_lag_ns, HOLD, LockstepProtocol, PUBLISH, realtime_stale, RESEND, UNANSWERED,
    WAIT, ZERO)

TIMEOUT = 0.5
DT_NS = 1_000_000


class Loop:
    """A protocol and the plant's sim clock, advanced the way the node does it."""

    def __init__(self) -> None:
        self.p = LockstepProtocol(settle_s=0.3, resend_s=0.1)
        self.state_ns = 0
        self.published: list[int] = []  # stamps of every state that went out, copies included
        self.applied: list[tuple[float, float]] = []
        self.listening = True
        self.listening_asked = 0

    def _listening(self) -> bool:
        self.listening_asked += 1
        return self.listening

    def do(self, action) -> str:
        if action.kind in (ADVANCE, UNANSWERED, HOLD):
            self.state_ns += DT_NS
            self.applied.append(action.effort)
        if action.kind != WAIT:
            self.published.append(self.state_ns)
        return action.kind

    def tick(self, now: float, controller: bool = True, readers: bool = True,
             blocked: bool = False, ready=lambda since: True) -> str:
        return self.do(self.p.tick(now, controller=controller, readers=readers,
                                   listening=self._listening, timeout=TIMEOUT, blocked=blocked,
                                   ready=ready))

    def answer(self, now: float, u=(1.0, 2.0), stamp: int | None | str = 'current',
               blocked: bool = False, queued: bool = False) -> str:
        answers = self.state_ns if stamp == 'current' else stamp
        extra = {'queued': True} if queued else {}
        return self.do(self.p.command(u, answers, self.state_ns, now, blocked=blocked, **extra))

    def start(self) -> float:
        assert self.tick(0.0) == WAIT
        assert self.tick(0.29) == WAIT  # discovery settles
        assert self.tick(0.31) == PUBLISH
        return 0.31


def test_start_waits_for_both_peers_then_settles():
    loop = Loop()
    assert loop.tick(0.0, controller=False) == WAIT
    assert loop.tick(1.0, readers=False) == WAIT
    assert loop.tick(1.2) == WAIT
    assert loop.tick(1.4, readers=False) == WAIT  # the settle time starts over
    assert loop.tick(1.5) == WAIT
    assert loop.tick(1.79) == WAIT
    assert loop.tick(1.81) == PUBLISH
    assert loop.published == [0] and loop.p.started


def test_a_matched_controller_is_waited_for_however_long_it_takes():
    loop = Loop()
    now = loop.start()
    for k in range(1, 4):  # answers on time
        assert loop.answer(now + 0.001 * k) == ADVANCE
    t3 = now + 0.003
    # a silent controller: an hour of ticks, never a step; the state out goes again each timeout
    kinds = [loop.tick(t3 + 0.01 * i) for i in range(1, 360_001)]
    assert set(kinds) == {WAIT, RESEND}
    assert kinds.count(RESEND) == pytest.approx(3600 / TIMEOUT, abs=1)
    assert loop.state_ns == 3 * DT_NS
    assert set(loop.published[3:]) == {3 * DT_NS}  # copies of the one state out
    assert loop.p.waiting_s(t3 + 3600.0) == pytest.approx(3600.0)
    assert loop.answer(t3 + 3601) == ADVANCE and loop.applied[-1] == (1.0, 2.0)
    assert loop.p.waiting_s(t3 + 3601) == 0.0
    assert loop.p.counts == {'answered_steps': 4, 'unanswered_steps': 0, 'held_steps': 0,
                             'late_commands': 0, 'queued_commands': 0,
                             'resent_states': kinds.count(RESEND)}


def test_a_lost_state_or_answer_costs_one_period_and_the_copies_answers_are_dropped():
    loop = Loop()
    now = loop.start()
    assert loop.answer(now) == ADVANCE  # state 1 ms goes out ... and is lost
    stamp = loop.state_ns
    assert all(loop.tick(now + 0.01 * i) == WAIT for i in range(1, 50))
    assert loop.tick(now + TIMEOUT) == RESEND  # one period later: the same state again
    assert loop.answer(now + TIMEOUT + 0.001) == ADVANCE  # its answer: the loop goes on
    # the answer to the lost original arrives after all (it was only late): dropped
    assert loop.answer(now + TIMEOUT + 0.002, stamp=stamp) == WAIT
    assert loop.published == [0, stamp, stamp, 2 * DT_NS]
    assert loop.applied == [(1.0, 2.0)] * 2
    assert loop.p.counts['late_commands'] == 1 and loop.p.counts['resent_states'] == 1


def test_no_controller_matched_steps_on_with_zero_effort_one_step_per_timeout():
    loop = Loop()
    now = loop.start()
    assert loop.answer(now) == ADVANCE  # t = 1 ms out at `now`
    assert loop.tick(now + 0.2, controller=False) == WAIT
    assert loop.tick(now + 0.49, controller=False) == WAIT
    assert loop.tick(now + 0.5, controller=False) == UNANSWERED
    assert loop.tick(now + 0.6, controller=False) == WAIT
    assert loop.tick(now + 1.0, controller=False) == UNANSWERED
    assert loop.applied[-2:] == [ZERO, ZERO]
    assert loop.p.counts['unanswered_steps'] == 2
    assert loop.p.waiting_s(now + 1.2) == 0.0  # nobody to wait for: not a silent controller


def test_a_controller_that_comes_back_gets_the_state_again_and_the_loop_is_in_step():
    loop = Loop()
    now = loop.start()
    assert loop.tick(now + 0.5, controller=False) == UNANSWERED  # state 1 ms: no controller
    stamp = loop.state_ns
    # the controller is back: its reader is not matched yet
    loop.listening = False
    assert loop.tick(now + 0.6) == WAIT  # discovery settles
    assert loop.tick(now + 0.95) == WAIT  # the graph shows no reader: no copy before a period
    loop.listening = True
    assert loop.tick(now + 0.96) == RESEND  # matched now: a copy at once
    assert all(loop.tick(now + 0.97 + 0.01 * i) == WAIT for i in range(40))  # < one period
    assert loop.published[-2:] == [stamp, stamp]
    assert loop.answer(now + 1.4) == ADVANCE  # the answer to that state
    assert loop.answer(now + 1.4, stamp=stamp) == WAIT  # its answer to a copy: dropped
    assert loop.p.counts['late_commands'] == 1 and loop.p.counts['resent_states'] == 1


def test_copies_never_stop_while_the_graph_never_shows_the_reader():
    loop = Loop()
    loop.listening = False
    now = loop.start()
    times = [now + 0.1 * i for i in range(1, 101)]  # 10 s of ticks
    copies = [now] + [t for t in times if loop.tick(t) == RESEND]
    # a copy a period after the last one, to within a tick
    assert all(TIMEOUT <= b - a <= TIMEOUT + 0.1 + 1e-9 for a, b in zip(copies, copies[1:]))
    assert times[-1] - copies[-1] < TIMEOUT + 0.1
    assert loop.published == [0] * len(copies)
    assert loop.state_ns == 0  # still waiting for the answer: no step without it


def test_no_early_copy_when_the_first_state_reached_the_controller():
    loop = Loop()
    now = loop.start()
    assert all(loop.tick(now + 0.01 * i) == WAIT for i in range(1, 50))
    assert loop.published == [0] and loop.listening_asked == 1


def test_the_start_waits_until_ready_since_the_peers_matched():
    loop = Loop()
    asked = []

    def ready(since: float) -> bool:
        asked.append(since)
        return len(asked) > 2
    assert loop.tick(0.0, ready=ready) == WAIT
    assert loop.tick(0.31, ready=ready) == WAIT and loop.tick(0.4, ready=ready) == WAIT
    assert loop.tick(0.5, ready=ready) == PUBLISH
    assert asked == [0.0, 0.0, 0.0] and loop.published == [0]


def test_a_blocked_step_is_held_then_taken_once_the_block_is_lifted():
    loop = Loop()
    now = loop.start()
    assert loop.answer(now, u=(3.0, 4.0), blocked=True) == WAIT  # paused, or a recorder behind
    assert loop.answer(now, u=(3.0, 4.0), blocked=True) == WAIT  # the answer to a copy
    assert all(loop.tick(now + 0.1 * i, blocked=True) == WAIT for i in range(1, 100))
    assert loop.published == [0] and loop.p.waiting_s(now + 5) == 0.0  # no copies: answered
    assert loop.tick(now + 10.0) == ADVANCE and loop.applied == [(3.0, 4.0)]
    assert loop.answer(now + 10.0, blocked=True) == WAIT
    assert loop.do(loop.p.unblocked(now + 11.0)) == ADVANCE
    assert loop.do(loop.p.unblocked(now + 11.0)) == WAIT  # nothing held
    assert loop.published == [0, DT_NS, 2 * DT_NS]
    assert loop.p.counts['late_commands'] == 1  # the copy's answer
    # no controller and blocked: no zero-effort step either
    assert loop.tick(now + 20, controller=False, blocked=True) == WAIT
    assert loop.tick(now + 20, controller=False) == UNANSWERED


def test_a_late_labelled_answer_is_dropped_and_an_unlabelled_one_applied():
    loop = Loop()
    now = loop.start()
    assert loop.answer(now, u=(1.0, 0.5)) == ADVANCE
    assert loop.answer(now, u=(7.0, 7.0), stamp=0) == WAIT  # answers state 0: late
    assert loop.answer(now, u=(9.0, 9.0), stamp=5 * DT_NS) == WAIT  # a state never sent
    assert loop.answer(now, u=(3.0, 3.0), stamp=None) == ADVANCE  # `ros2 topic pub`
    assert loop.applied == [(1.0, 0.5), (3.0, 3.0)]
    assert loop.p.counts['late_commands'] == 2


def test_an_unlabelled_command_queued_before_the_state_out_went_out_is_dropped():
    """An unlabelled command answers only the state that was out when it arrived.

    ``queued``: the node took it from its reader before the state out was published (a
    backlog that waited while the plant was busy): it cannot answer that state.
    """
    loop = Loop()
    now = loop.start()
    assert loop.answer(now, u=(1.0, 0.0), stamp=None) == ADVANCE  # arrived with state 0 out
    for _ in range(5):  # arrived before state 1 went out
        assert loop.answer(now, u=(2.0, 0.0), stamp=None, queued=True) == WAIT
    assert loop.answer(now, stamp=0, queued=True) == WAIT  # labelled: the answer to state 0
    assert loop.p.counts['queued_commands'] == 5 and loop.p.counts['late_commands'] == 1
    assert loop.answer(now, u=(3.0, 0.0), stamp=None) == ADVANCE  # arrived with state 1 out
    assert loop.applied == [(1.0, 0.0), (3.0, 0.0)]
    # blocked: the first answer is held; a second one to the same state out is late
    assert loop.answer(now, u=(4.0, 0.0), stamp=None, blocked=True) == WAIT
    assert loop.answer(now, u=(5.0, 0.0), stamp=None, blocked=True) == WAIT
    assert loop.p.counts['late_commands'] == 2 and loop.p.held == (4.0, 0.0)
    assert loop.do(loop.p.unblocked(now)) == ADVANCE and loop.applied[-1] == (4.0, 0.0)
    assert loop.p.counts['queued_commands'] == 5 and loop.p.counts['answered_steps'] == 3
    # never a step from the queue, whatever else holds
    assert loop.answer(now, stamp=None, queued=True, blocked=True) == WAIT
    assert loop.answer(now, queued=True) == WAIT  # a label naming the state out: impossible
    assert loop.p.awaiting and loop.published == [0, DT_NS, 2 * DT_NS, 3 * DT_NS]


def test_commands_before_the_start_are_ignored():
    loop = Loop()
    assert loop.answer(0.0) == WAIT and loop.answer(0.0, stamp=None) == WAIT
    assert loop.published == [] and loop.p.counts['late_commands'] == 0


def test_a_reset_turns_the_step_of_the_answer_in_flight_into_a_held_step():
    loop = Loop()
    now = loop.start()
    assert loop.answer(now) == ADVANCE
    assert loop.do(loop.p.reset(now)) == WAIT  # the answer to the pre-reset state is in flight
    assert loop.answer(now, u=(5.0, 5.0)) == HOLD
    assert loop.applied[-1] == ZERO and loop.published[-1] == 2 * DT_NS
    assert loop.answer(now) == ADVANCE and loop.p.counts['held_steps'] == 1
    # the same when the controller is gone: the unanswered step is held
    assert loop.do(loop.p.reset(now)) == WAIT
    assert loop.tick(now + 1.0, controller=False) == HOLD


def test_a_halted_loop_waits_until_a_reset_restarts_it():
    loop = Loop()
    now = loop.start()
    assert loop.answer(now) == ADVANCE
    loop.p.halt()  # the plant diverged on that step
    assert loop.answer(now) == WAIT
    assert loop.tick(now + 10, controller=False) == WAIT
    assert loop.do(loop.p.reset(now + 11)) == PUBLISH  # the reset state goes out
    assert loop.answer(now + 11) == ADVANCE


def test_reset_before_the_start_leaves_the_start_to_publish():
    loop = Loop()
    assert loop.do(loop.p.reset(0.0)) == WAIT
    loop.start()
    assert loop.published == [0]


@pytest.mark.parametrize('lag_steps, stale', [
    (0, False), (1, False), (100, False), (101, True), (-1, True)])
def test_realtime_staleness_is_by_the_state_answered(lag_steps, stale):
    state_ns = 5_000 * DT_NS
    lag = command_lag_ns(state_ns, state_ns - lag_steps * DT_NS)
    assert lag == lag_steps * DT_NS
    # received just now: still stale when it answers a state more than 0.1 s of sim time old
    assert realtime_stale(lag, 0.0, 0.1) is stale


def test_realtime_unlabelled_commands_keep_the_receipt_time_rule():
    assert command_lag_ns(10 * DT_NS, None) is None
    assert not realtime_stale(None, 0.1, 0.1)
    assert realtime_stale(None, 0.1001, 0.1)


def test_a_held_first_state_goes_out_again_for_a_recorder_with_no_answer():
    """``copy_held``: the held state out again, same stamp; its answers are late; no step."""
    loop = Loop()
    now = loop.start()
    assert loop.do(loop.p.copy_held(now)) == WAIT  # nothing held: nothing to send
    assert loop.answer(now, u=(1.0, 0.0), blocked=True) == WAIT  # held: no answer written yet
    for k in range(3):
        assert loop.do(loop.p.copy_held(now + k)) == RESEND
        assert loop.answer(now + k, u=(1.0, 0.0), blocked=True) == WAIT  # the copy's answer
    assert loop.published == [0] * 4 and loop.applied == [] and loop.p.held == (1.0, 0.0)
    assert loop.p.counts['resent_states'] == 3 and loop.p.counts['late_commands'] == 3
    assert loop.do(loop.p.unblocked(now + 3)) == ADVANCE  # an answer written: the held step
    assert loop.applied == [(1.0, 0.0)] and loop.published == [0] * 4 + [DT_NS]
    assert loop.do(loop.p.copy_held(now + 4)) == WAIT
