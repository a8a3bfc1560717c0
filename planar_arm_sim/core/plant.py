"""The simulated arm as the plant node runs it, without ROS: parameters, state, stepping, commands.

State is kept in the paper's link coordinates; the wire sees joint coordinates (contract §5).
"""

from __future__ import annotations

from collections import OrderedDict
import functools
import math
from typing import Any, Callable, Mapping, NamedTuple, Sequence

import numpy as np

from planar_arm_sim.arm.integrate import (
    DIVERGENCE_RATE, diverged, diverged_n, rk4_step, rk4_step_n, State)
from planar_arm_sim.arm.model import ArmModel, joint_to_link, link_to_joint2, ModelError
from planar_arm_sim.errors import exact
from planar_arm_sim.limits import DEFAULT_DT, DEFAULT_EFFORT_LIMIT, DT_RANGE, EFFORT_LIMIT_RANGE
from planar_arm_sim.core.names import (
    BASE_FRAME, namespace_parts, RECORD_WINDOW, resolve, stamp_from_label, state_from_label)
from planar_arm_sim.core.params import (
    angles_parameter, ARM_PARAMETERS, BOOL, by_name, DOUBLE, DOUBLE_ARRAY, MODEL_PARAMETERS,
    model_from, ParameterSpec, STRING, table_refusal)

MODES = ('lockstep', 'realtime')


def plant_parameters(arm: Any = None) -> tuple[ParameterSpec, ...]:
    """Return the plant's parameters in declaration order: the paper's arm or a URDF ``arm``.

    A URDF arm (``UrdfArm``) sizes the joint arrays to its n joints, gives the URDF's
    ``<limit effort>`` as the default effort limits, and has no model.* (the URDF is its model).
    """
    n = 2 if arm is None else arm.n
    joints = '[theta1, theta2]' if arm is None else '[' + ', '.join(arm.joint_names) + ']'
    rates = (f'link rates |dq1| = |dtheta1|, |dq2| = |dtheta1 + dtheta2| <= '
             f'{exact(DIVERGENCE_RATE)} rad/s' if arm is None
             else f'each |dtheta_i| <= {exact(DIVERGENCE_RATE)} rad/s')
    efforts = ([DEFAULT_EFFORT_LIMIT] * 2 if arm is None else
               [float(x) for x in arm.effort_saturation()])
    return (
        *ARM_PARAMETERS,
        *(MODEL_PARAMETERS if arm is None else ()),
        angles_parameter('initial_positions', [0.0] * n,
                         f'initial joint positions {joints}, rad (URDF convention); used at '
                         'start and on ~/reset', size=n),
        ParameterSpec('initial_velocities', DOUBLE_ARRAY, [0.0] * n,
                      'initial joint velocities, rad/s', size=n, constraints=rates),
        ParameterSpec('dt', DOUBLE, DEFAULT_DT,
                      'integration step, s (RK4, command held over the step)', read_only=True,
                      bounds=DT_RANGE),
        ParameterSpec('mode', STRING, 'lockstep',
                      'lockstep: one step per command (deterministic); realtime: wall-clock '
                      'timer at 1/dt', read_only=True, choices=MODES),
        ParameterSpec('command_timeout', DOUBLE, 0.1,
                      'realtime: a command answering a state more than this much sim time (s) '
                      'before the current one is stale (zero effort instead); unlabelled '
                      'commands: received more than this wall-clock time ago',
                      bounds=(1e-4, 60.0)),
        ParameterSpec('lockstep_timeout', DOUBLE, 0.5,
                      'lockstep: with no commands publisher matched, one zero-effort step per '
                      'this wall-clock time (s); with a controller matched but silent for '
                      'longer, a warning (the plant keeps waiting for its answer)',
                      bounds=(1e-3, 60.0)),
        ParameterSpec('effort_limit', DOUBLE_ARRAY, efforts,
                      'per-joint effort saturation |u_i| <= limit_i, N m' + (
                          '' if arm is None else " (default: the URDF's <limit effort>)"),
                      size=n,
                      bounds=EFFORT_LIMIT_RANGE, unit='N m', per='joint'),
        ParameterSpec('publish_clock', BOOL, True,
                      'publish /clock (sim time). /clock is global: with several plants in one '
                      'graph (namespaces), at most one may publish it; a second is reported as '
                      'an ERROR',
                      read_only=True),
        ParameterSpec('clock_publish_rate', DOUBLE, 100.0,
                      '/clock messages per second of sim time (every round(1/(rate dt)) steps; at '
                      'least 1/dt: every step)', bounds=(1e-3, 1e6), unit='Hz'),
        ParameterSpec('start_paused', BOOL, False,
                      'start paused: no state goes out and no sim time passes until ~/unpause',
                      read_only=True),
        ParameterSpec('wait_for_readers', STRING, '',
                      'nodes whose joint_states reader must be matched before the first state '
                      'goes out (names separated by spaces or commas; relative names resolve in '
                      "the plant's namespace), e.g. a probe or `ros2 bag record`'s node",
                      read_only=True, constraints='node names'),
        ParameterSpec('recorders', STRING, '',
                      'recorder nodes (planar_arm_sim recorder) that are part of the loop: the '
                      'plant starts on their first acknowledgement and, in lockstep, never runs '
                      f'more than {RECORD_WINDOW} steps past the newest state (and answer) each '
                      'has written, nor steps on an answer before each has written one',
                      read_only=True, constraints='node names'),
        ParameterSpec('frame_id', STRING, BASE_FRAME,
                      f'frame of the end-effector point (the URDF base; with a TF frame_prefix, '
                      f'<prefix>{BASE_FRAME})', read_only=True),
    )


# The paper's arm: README "Plant parameters".
PLANT_PARAMETERS = plant_parameters()
PLANT_TABLE = by_name(PLANT_PARAMETERS)


def plant_refusal(values: Mapping[str, Any], arm: Any = None) -> str:
    """Why the plant cannot run with these parameter values, or ''.

    The table's bounds (``arm``'s: the URDF arm the plant simulates, None for the paper's), then
    what no single entry can say: the initial rates in link coordinates (q2' = theta1' +
    theta2', or the URDF arm's joint rates) within the divergence bound, or the plant would stop
    at once; the model as a whole.
    """
    reason = table_refusal(plant_table(arm), values)
    if reason:
        return reason
    dq0 = list(values['initial_velocities'])
    # the rates the divergence rule reads: link rates for the paper's arm, joint rates else
    rates = [dq0[0], dq0[0] + dq0[1]] if arm is None else dq0
    if not max(map(abs, rates)) <= DIVERGENCE_RATE:
        return (f'initial_velocities must keep |dq| <= {exact(DIVERGENCE_RATE)} rad/s ('
                f'{"link" if arm is None else "joint"} coordinates); got {dq0}')
    for name in ('wait_for_readers', 'recorders'):
        try:
            node_names(values[name], '/')
        except ValueError as err:
            return f'{name}: {err}'
    if arm is None:
        try:
            model_from(values)
        except ModelError as err:
            return str(err)
    return ''


@functools.lru_cache(maxsize=8)
def plant_table(arm: Any = None) -> dict[str, ParameterSpec]:
    """Return the plant's table by name for ``arm`` (built once per arm: it is read-only)."""
    return PLANT_TABLE if arm is None else by_name(plant_parameters(arm))


def node_names(text: str, namespace: str) -> list[str]:
    """Return the fully qualified node names in ``text`` (spaces or commas between them).

    Relative names resolve in ``namespace``; each part follows ROS's name rule (a ValueError
    names the one that breaks it).
    """
    names = []
    for name in text.replace(',', ' ').split():
        parts = namespace_parts(name)
        if not parts:
            raise ValueError(f'{name!r} is not a node name')
        names.append(resolve(namespace, '/'.join(parts)) if not name.startswith('/')
                     else '/' + '/'.join(parts))
    return list(dict.fromkeys(names))


def clock_every(rate_hz: float, dt: float) -> int:
    """Return how many steps lie between two /clock messages at ``rate_hz`` of sim time."""
    return max(1, round(1.0 / (rate_hz * dt)))


class StateLedger:
    """Remember the states this plant published lately (stamp -> ``state_id``).

    Is an answer to one of them? ``foreign(label)``: the label names a state (stamp and state_id)
    this plant did not publish among its last ``size`` states - an answer computed from another
    plant's state, which must never be applied. Labels without a state part (``ros2 topic
    pub``, stamp-only) are never foreign: they say nothing about the state.
    """

    def __init__(self, size: int = 4096) -> None:
        self.size = size
        self._states: OrderedDict[int, str] = OrderedDict()

    def published(self, stamp_ns: int, state: str) -> None:
        self._states[stamp_ns] = state
        self._states.move_to_end(stamp_ns)
        while len(self._states) > self.size:
            self._states.popitem(last=False)

    def foreign(self, label: str) -> bool:
        state = state_from_label(label)
        if state is None:
            return False
        stamp = stamp_from_label(label)
        if stamp is None:
            return True  # a state part without a readable stamp names nothing of ours
        if stamp in self._states:
            return self._states[stamp] != state
        # not among the recent states: older than the window (then too late anyway, and
        # judged so by the caller) or never published here
        oldest = next(iter(self._states), None)
        return oldest is None or stamp > oldest


class Command(NamedTuple):
    """A parsed effort command: ``efforts`` set, or ``reason`` why it was refused."""

    efforts: tuple[float, ...] | None
    reason: str = ''
    no_command: bool = False  # all-NaN: "no command" (JointGroupEffortController semantics)


def parse_command(data: Sequence[float], n_joints: int = 2, dims: Sequence[int] = (),
                  data_offset: int = 0) -> Command:
    """Check a Float64MultiArray: exactly n finite numbers, or all NaN (= no command).

    ``dims`` (the layout's dim sizes) and ``data_offset``: an empty layout, or one dimension
    of n, as ``ros2 topic pub`` and ros2_control send; anything else says the sender means
    another shape, so it is refused rather than guessed at.
    """
    if data_offset or (dims and (len(dims) != 1 or dims[0] != n_joints)):
        return Command(None, f'layout must be empty or one dimension of size {n_joints} with '
                             f'data_offset 0; got dim sizes {list(dims)}, data_offset '
                             f'{data_offset}')
    values = list(data)
    if len(values) != n_joints:
        names = ', '.join(f'u{i + 1}' for i in range(n_joints))
        return Command(None, f'expected {n_joints} efforts [{names}], got {len(values)}: '
                             f'{values[:8]}')
    if all(map(math.isfinite, values)):  # the usual case first: it is on every step
        return Command(tuple(map(float, values)))
    if all(isinstance(v, float) and math.isnan(v) for v in values):
        return Command(None, 'all-NaN command: no command', no_command=True)
    bad = [i for i, v in enumerate(values) if not math.isfinite(v)]
    return Command(None, f'efforts must be finite; got {values} (bad index {bad})')


def saturate(u: tuple[float, float], limit: Sequence[float]) -> tuple[float, float]:
    """Clip each joint effort to +-limit (N m)."""
    return (min(max(u[0], -limit[0]), limit[0]), min(max(u[1], -limit[1]), limit[1]))


class PlantCore:
    """Integrates eq. (1) step by step with RK4, the command held over each step."""

    def __init__(self, model: ArmModel, dt: float, q0_joint: Sequence[float],
                 dq0_joint: Sequence[float],
                 effort_limit: Sequence[float] = (DEFAULT_EFFORT_LIMIT, DEFAULT_EFFORT_LIMIT),
                 n: int = 2):
        self.model = model
        self.n = n
        self.dt = float(dt)
        self.dt_ns = int(round(self.dt * 1e9))
        self.effort_limit = tuple(float(x) for x in effort_limit)
        self.k = 0  # steps taken since start; sim time never goes back, not even on reset
        self.zero: tuple[float, ...] = (0.0,) * n
        self.applied: tuple[float, ...] = self.zero
        self.diverged = ''
        self.reset(q0_joint, dq0_joint)

    def reset(self, q0_joint: Sequence[float], dq0_joint: Sequence[float]) -> None:
        q = joint_to_link(q0_joint)
        dq = joint_to_link(dq0_joint)
        self.x: State = (float(q[0]), float(q[1]), float(dq[0]), float(dq[1]))
        self.applied = self.zero
        self.diverged = ''

    @property
    def sim_time_ns(self) -> int:
        return self.k * self.dt_ns

    def joint_state(self) -> tuple[list[float], list[float]]:
        """(positions, velocities) in joint coordinates."""
        q1, q2, dq1, dq2 = self.x
        return list(link_to_joint2(q1, q2)), list(link_to_joint2(dq1, dq2))

    def tip(self) -> tuple[float, float, float]:
        """Return the tip's (x, y, z) in the URDF's base frame, m (the arm moves in x-z)."""
        x, z = self.model.tip2(self.x[0], self.x[1])
        return (x, 0.0, z)

    def hold(self) -> None:
        """Let one step of sim time pass with the state held (after a reset), nothing applied."""
        self.k += 1
        self.applied = self.zero

    def _stopped(self, frame: str) -> tuple[float, ...]:
        """Record that the state left the divergence rule; nothing is applied."""
        self.diverged = (f'state stopped being finite or |dq| > {exact(DIVERGENCE_RATE)} rad/s '
                         f'at t = {self.sim_time_ns * 1e-9:.6f} s; holding the last finite state '
                         f'q = {list(self.x[:self.n])} ({frame}, rad); call ~/reset')
        return self.zero

    def step(self, u: tuple[float, float]) -> tuple[float, float]:
        """Apply ``u`` (saturated) over one step; returns what was applied. No-op once diverged."""
        if self.diverged:
            return self.zero
        applied = saturate(u, self.effort_limit)
        try:
            nxt = rk4_step(self.model, self.x, applied[0], applied[1], self.dt)
        except (ArithmeticError, ValueError):  # math.cos(inf) in an RK4 stage: exploded too
            nxt = (math.nan,) * 4
        self.k += 1
        if diverged(nxt):  # the divergence rule of the offline run: lockstep stops with it
            return self._stopped('link')
        self.x = nxt
        self.applied = applied
        return applied


class UrdfPlantCore(PlantCore):
    """:class:`PlantCore` for a URDF arm of n joints (``UrdfArm`` in its joint angles).

    The state is the URDF's joint angles and rates, as on the wire; U the joint torques in
    the URDF's joint order. The same RK4 with the command held over the step, the same
    divergence rule, the same sim time.
    """

    def __init__(self, model: Any, dt: float, q0_joint: Sequence[float],
                 dq0_joint: Sequence[float], effort_limit: Sequence[float]):
        super().__init__(model, dt, q0_joint, dq0_joint, effort_limit, int(model.n))

    def reset(self, q0_joint: Sequence[float], dq0_joint: Sequence[float]) -> None:
        self.x: tuple[float, ...] = tuple(float(v) for v in (*q0_joint, *dq0_joint))
        self.applied = self.zero
        self.diverged = ''

    def joint_state(self) -> tuple[list[float], list[float]]:
        """(positions, velocities): the joint angles and rates, URDF joint order."""
        return list(self.x[:self.n]), list(self.x[self.n:])

    def tip(self) -> tuple[float, float, float]:
        """Return the tip's (x, y, z) in the URDF's base frame, m."""
        return self.model.tip_position(np.array(self.x[:self.n]))

    def step(self, u: Sequence[float]) -> tuple[float, ...]:
        """Apply ``u`` (saturated) over one step; returns what was applied. No-op once diverged."""
        if self.diverged:
            return self.zero
        applied = tuple(min(max(float(v), -lim), lim) for v, lim in zip(u, self.effort_limit))
        try:
            nxt = rk4_step_n(self.model, self.x, np.array(applied), self.dt)
        except (ArithmeticError, ValueError):  # a stage that left the finite numbers
            nxt = (math.nan,) * (2 * self.n)
        self.k += 1
        if diverged_n(nxt):
            return self._stopped('joint')
        self.x = tuple(float(v) for v in nxt)
        self.applied = applied
        return applied


# --- lockstep: when the plant publishes, steps on an answer, or steps without one ---------------

WAIT = 'wait'              # nothing to do now
PUBLISH = 'publish'        # publish the current state (the first one)
RESEND = 'resend'          # publish the current state again (same stamp, same bits)
ADVANCE = 'advance'        # step with the answer's effort, publish the new state
UNANSWERED = 'unanswered'  # no controller matched: step with zero effort, publish
HOLD = 'hold'              # after a reset: one step of sim time with the reset state held
ZERO = (0.0, 0.0)


class LockstepAction(NamedTuple):
    """What the plant does now (``kind``), with the effort of a step."""

    kind: str
    effort: tuple[float, float] = ZERO


class LockstepProtocol:
    """The lockstep loop's decisions, without ROS.

    The plant node feeds it the steady time, what the ROS graph says and the commands, and
    does what each call returns.

    While a controller is matched (a publisher on the commands topic), the state out is waited
    for until its answer comes, however long that takes: no timer ever changes the physics.
    The state out is sent again (same stamp, same bits) every ``timeout`` (``lockstep_timeout``)
    until it is answered, so a state or an answer lost anywhere (a controller restarted, a
    reader's queue overrun by another publisher) costs one period, never the loop; a copy sent
    before the controller's ``/joint_states`` reader was matched goes out again as soon as it is
    (``resend_s`` after the last one). Answers name the state they answer, so the answer to a
    copy of a state the plant has left is dropped (``late``). An unlabelled command answers the
    state that was out when it arrived: one that arrived before it went out (``queued``: the
    node takes its reader's backlog just before it publishes) is dropped and counted. Only while
    no commands publisher is matched does the plant step on, with zero effort, one step per
    ``timeout``.

    ``blocked`` (paused, or a recorder the plant waits for is ``RECORD_WINDOW`` steps behind,
    or has written no answer yet) holds the step an answer asks for until it is lifted;
    ``copy_held`` sends the held state again for a recorder that has no answer yet;
    ``ready(since)`` (the readers and recorders the plant waits for are there, and it is not
    paused) gates the start.
    """

    def __init__(self, settle_s: float = 0.3, resend_s: float = 0.1,
                 zero: tuple[float, ...] = ZERO) -> None:
        self.zero = zero                # the effort of a step without an answer (n joints)
        self.settle_s = settle_s        # after the peers match, let discovery finish their side
        self.resend_s = resend_s        # a copy for a reader just matched: this after the last
        self.started = False
        self.awaiting = False           # a state is out and its answer is awaited
        self.halted = False             # the plant stopped integrating (diverged)
        self.reset_pending = False
        self.delivered = False          # the state out reached a matched controller reader
        self.sent_at = 0.0              # steady time of the last publish of the state out
        self.state_since = 0.0          # steady time of its first publish
        self.controller = False         # a commands publisher was matched at the last tick
        self.held: tuple[float, float] | None = None  # an answer whose step is blocked
        self._peers_since: float | None = None
        self._matched_since: float | None = None
        self.counts = {'answered_steps': 0, 'unanswered_steps': 0, 'held_steps': 0,
                       'late_commands': 0, 'queued_commands': 0, 'resent_states': 0}

    # --- inputs ------------------------------------------------------------------------------

    def tick(self, now: float, *, controller: bool, readers: bool,
             listening: Callable[[], bool], timeout: float, blocked: bool = False,
             ready: Callable[[float], bool] = lambda since: True) -> LockstepAction:
        """Handle a watchdog tick.

        ``controller``: a commands publisher is matched; ``readers``: the state publisher has a
        matched reader; ``listening()``: the controller's own ``/joint_states`` reader is
        matched (asked only when a copy may be due: a graph query).
        """
        self.controller = controller
        if self.halted:
            return LockstepAction(WAIT)
        if not self.started:
            if not (controller and readers):
                self._peers_since = None
                return LockstepAction(WAIT)
            self._peers_since = self._peers_since if self._peers_since is not None else now
            if now - self._peers_since < self.settle_s or not ready(self._peers_since):
                return LockstepAction(WAIT)
            self.started = True
            self._matched_since = now
            return self._publish(now, first=True, delivered=listening())
        if self.held is not None:
            return LockstepAction(WAIT) if blocked else self._release(now)
        if not self.awaiting:
            return LockstepAction(WAIT)
        if not controller:
            # The controller is gone (the graph says so, not a timer): step on without it.
            self._matched_since = None
            if now - self.sent_at >= timeout and not blocked:
                return self._step(now, UNANSWERED, self.zero, delivered=False)
            return LockstepAction(WAIT)
        if self._matched_since is None:
            self._matched_since = now  # a controller (back): let its discovery settle
        if now - self._matched_since < self.settle_s:
            return LockstepAction(WAIT)
        due = now - self.sent_at >= timeout
        if not due and not self.delivered and now - self.sent_at >= self.resend_s:
            due = listening()  # the reader was just matched: no need to wait a whole period
        if due:
            self.counts['resent_states'] += 1
            return self._publish(now, first=False, delivered=self.delivered or listening())
        return LockstepAction(WAIT)

    def command(self, efforts: tuple[float, float], answers_ns: int | None,
                state_ns: int, now: float, blocked: bool = False,
                queued: bool = False) -> LockstepAction:
        """Handle a valid command that arrived.

        ``answers_ns``: the stamp its label names (None: no label); ``state_ns``: the stamp of
        the state out; ``queued``: the command arrived before that state went out.
        """
        if queued:
            # older than the state out, so it cannot answer it: labelled, it names an older
            # state (late); unlabelled, it was computed for whatever was out before
            self.counts['late_commands' if answers_ns is not None else 'queued_commands'] += 1
            return LockstepAction(WAIT)
        if answers_ns is not None and answers_ns != state_ns:
            # the answer to a state the plant has already left: acting on it now would apply
            # it to the wrong state
            self.counts['late_commands'] += 1
            return LockstepAction(WAIT)
        if not self.awaiting:
            if self.held is not None:
                self.counts['late_commands'] += 1  # a second answer to the held state
            return LockstepAction(WAIT)  # nothing out to answer (not started, or stopped)
        if blocked:
            self.awaiting = False
            self.held = efforts
            return LockstepAction(WAIT)
        return self._step(now, ADVANCE, efforts, delivered=True)

    def unblocked(self, now: float) -> LockstepAction:
        """Take the held step, if any: the block is lifted (unpaused, a recorder caught up)."""
        return self._release(now) if self.held is not None else LockstepAction(WAIT)

    def copy_held(self, now: float) -> LockstepAction:
        """Send the held state again: a recorder waited for has no answer written yet.

        Its answer reaches only the readers matched by then; the recorder acknowledges the
        first answer it writes, and that lifts the block.
        """
        if self.held is None:
            return LockstepAction(WAIT)
        self.counts['resent_states'] += 1
        self.sent_at = now
        return LockstepAction(RESEND)

    def reset(self, now: float) -> LockstepAction:
        """~/reset: the state changed under the loop; sim time did not."""
        if not self.started:
            return LockstepAction(WAIT)  # the start publishes the reset state
        if self.halted:  # integration had stopped: restart the loop from the reset state
            self.halted = False
            return self._publish(now, first=True, delivered=True)
        if self.awaiting or self.held is not None:
            # The answer in flight (or held) was computed for the state before the reset: the
            # step it triggers becomes a held step, and the reset state goes out as the next
            # sample.
            self.reset_pending = True
        return LockstepAction(WAIT)

    def halt(self) -> None:
        """Integration stopped (diverged): nothing is awaited until a reset."""
        self.halted = True
        self.awaiting = False
        self.held = None

    # --- reporting ---------------------------------------------------------------------------

    def waiting_s(self, now: float) -> float:
        """How long the state out has waited for its answer with a controller matched."""
        if self.started and self.awaiting and self.controller:
            return max(0.0, now - self.state_since)
        return 0.0

    # --- internals ---------------------------------------------------------------------------

    def _release(self, now: float) -> LockstepAction:
        efforts, self.held = self.held, None
        return self._step(now, ADVANCE, efforts, delivered=True)

    def _publish(self, now: float, first: bool, delivered: bool) -> LockstepAction:
        self.awaiting = True
        self.sent_at = now
        if first:
            self.state_since = now
        self.delivered = delivered
        return LockstepAction(PUBLISH if first else RESEND)

    def _step(self, now: float, kind: str, effort: tuple[float, float],
              delivered: bool) -> LockstepAction:
        if self.reset_pending:
            self.reset_pending = False
            kind, effort = HOLD, self.zero
        self.counts[{ADVANCE: 'answered_steps', UNANSWERED: 'unanswered_steps',
                     HOLD: 'held_steps'}[kind]] += 1
        self._publish(now, first=True, delivered=delivered)
        return LockstepAction(kind, effort)


# --- realtime: a command is fresh by the state it answers -------------------------------------

def command_lag_ns(state_ns: int, answers_ns: int | None) -> int | None:
    """Return the sim-time lag of a labelled command (None for an unlabelled command).

    The lag is the sim time from the state the command answers to the state it would be
    applied to.
    """
    return None if answers_ns is None else state_ns - answers_ns


def realtime_stale(lag_ns: int | None, age_s: float, timeout_s: float) -> bool:
    """Tell whether a command is stale.

    A labelled command is stale when it answers a state more than ``timeout_s`` of sim time
    before the current one (or one this plant never published: lag < 0); an unlabelled one when
    it was received more than ``timeout_s`` ago (wall clock).
    """
    if lag_ns is None:
        return age_s > timeout_s
    return lag_ns < 0 or lag_ns > round(timeout_s * 1e9)
