"""The simulated arm as the plant node runs it, without ROS: state, stepping, command checks.

State is kept in the paper's link coordinates; the wire sees joint coordinates (SPEC §5).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
import hashlib
import math
import struct
from typing import Sequence

import numpy as np

from planar_arm_sim.integrate import is_finite_state, rk4_step, State
from planar_arm_sim.model import ArmModel, joint_to_link, link_to_joint

# |q'| beyond this is not a simulation any more: stop and wait for a reset.
MAX_SPEED = 1.0e4
# The controller names the state it answers in the command's layout.dim[0].label, so that in
# lockstep a late answer (after that state's lockstep_timeout) is dropped instead of being
# applied to the next state, which would leave the loop a step behind for good.
# Several plants can publish the same stamps (each starts at t = 0), so the answer also names
# the state itself: ``stamp=<sec>.<nanosec>;state=<digest>``, the digest a 64-bit BLAKE2b of
# the positions and velocities exactly as received (float64 survives the wire bit for bit).
# rclpy's MessageInfo (7.1) has timestamps and sequence numbers but no publisher gid, and
# JointState has no field for a plant id that is not meaningful already (frame_id), so the
# state's own bits are its identity: a plant applies an answer only if it published that state.
STAMP_PREFIX = 'stamp='
STATE_PREFIX = 'state='
LABEL_SEPARATOR = ';'


def state_digest(position: Sequence[float], velocity: Sequence[float]) -> str:
    """The 16-hex-digit name of a state (positions then velocities, as float64)."""
    values = [*position, *velocity]
    data = struct.pack(f'<{len(values)}d', *values)
    return hashlib.blake2b(data, digest_size=8).hexdigest()


def stamp_label(sec: int, nanosec: int, state: str | None = None) -> str:
    """The label of an answer to the state stamped ``sec.nanosec`` (with its digest, if given)."""
    label = f'{STAMP_PREFIX}{sec}.{nanosec:09d}'
    return f'{label}{LABEL_SEPARATOR}{STATE_PREFIX}{state}' if state else label


def state_from_label(label: str) -> str | None:
    """The state digest a label names (``...;state=<16 hex>``); None if it names none."""
    _, sep, rest = label.partition(LABEL_SEPARATOR)
    if not sep or not rest.startswith(STATE_PREFIX):
        return None
    digest = rest[len(STATE_PREFIX):]
    if len(digest) != 16 or any(c not in '0123456789abcdef' for c in digest):
        return None
    return digest


def stamp_from_label(label: str) -> int | None:
    """The sim time (ns) a ``stamp_label`` names (with or without a state part); else None."""
    if not label.startswith(STAMP_PREFIX):
        return None
    label = label.partition(LABEL_SEPARATOR)[0]
    sec, _, nanosec = label[len(STAMP_PREFIX):].partition('.')
    if not (sec.isdigit() and nanosec.isdigit() and len(nanosec) == 9):
        return None
    return int(sec) * 1_000_000_000 + int(nanosec)


class StateLedger:
    """The states this plant published lately (stamp -> digest): is an answer to one of them?

    ``foreign(label)``: the label names a state (stamp and digest) this plant did not publish
    among its last ``size`` states - an answer computed from another plant's state, which must
    never be applied. Labels without a state part (``ros2 topic pub``, stamp-only) are never
    foreign: they say nothing about the state.
    """

    def __init__(self, size: int = 4096) -> None:
        self.size = size
        self._states: OrderedDict[int, str] = OrderedDict()

    def published(self, stamp_ns: int, digest: str) -> None:
        self._states[stamp_ns] = digest
        self._states.move_to_end(stamp_ns)
        while len(self._states) > self.size:
            self._states.popitem(last=False)

    def foreign(self, label: str) -> bool:
        digest = state_from_label(label)
        if digest is None:
            return False
        stamp = stamp_from_label(label)
        if stamp is None:
            return True  # a state part without a readable stamp names nothing of ours
        if stamp in self._states:
            return self._states[stamp] != digest
        # not among the recent states: older than the window (then too late anyway, and
        # judged so by the caller) or never published here
        oldest = next(iter(self._states), None)
        return oldest is None or stamp > oldest


@dataclass(frozen=True)
class Command:
    """A parsed effort command: ``efforts`` set, or ``reason`` why it was refused."""

    efforts: tuple[float, float] | None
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
        return Command(None, f'expected {n_joints} efforts [u1, u2], got {len(values)}: '
                             f'{values[:8]}')
    if all(isinstance(v, float) and math.isnan(v) for v in values):
        return Command(None, 'all-NaN command: no command', no_command=True)
    bad = [i for i, v in enumerate(values) if not math.isfinite(v)]
    if bad:
        return Command(None, f'efforts must be finite; got {values} (bad index {bad})')
    return Command((float(values[0]), float(values[1])))


def saturate(u: tuple[float, float], limit: Sequence[float]) -> tuple[float, float]:
    """Clip each joint effort to +-limit (N m)."""
    return (min(max(u[0], -limit[0]), limit[0]), min(max(u[1], -limit[1]), limit[1]))


class PlantCore:
    """Integrates eq. (1) step by step with RK4, the command held over each step."""

    def __init__(self, model: ArmModel, dt: float, q0_joint: Sequence[float],
                 dq0_joint: Sequence[float], effort_limit: Sequence[float] = (1e3, 1e3)):
        self.model = model
        self.dt = float(dt)
        self.dt_ns = int(round(self.dt * 1e9))
        self.effort_limit = tuple(float(x) for x in effort_limit)
        self.k = 0  # steps taken since start; sim time never goes back, not even on reset
        self.applied: tuple[float, float] = (0.0, 0.0)
        self.diverged = ''
        self.reset(q0_joint, dq0_joint)

    def reset(self, q0_joint: Sequence[float], dq0_joint: Sequence[float]) -> None:
        q = joint_to_link(q0_joint)
        dq = joint_to_link(dq0_joint)
        self.x: State = (float(q[0]), float(q[1]), float(dq[0]), float(dq[1]))
        self.applied = (0.0, 0.0)
        self.diverged = ''

    @property
    def sim_time_ns(self) -> int:
        return self.k * self.dt_ns

    def joint_state(self) -> tuple[list[float], list[float]]:
        """(positions, velocities) in joint coordinates."""
        theta = link_to_joint(np.array(self.x[:2]))
        dtheta = link_to_joint(np.array(self.x[2:]))
        return theta.tolist(), dtheta.tolist()

    def hold(self) -> None:
        """Let one step of sim time pass with the state held (after a reset), nothing applied."""
        self.k += 1
        self.applied = (0.0, 0.0)

    def step(self, u: tuple[float, float]) -> tuple[float, float]:
        """Apply ``u`` (saturated) over one step; returns what was applied. No-op once diverged."""
        if self.diverged:
            return (0.0, 0.0)
        applied = saturate(u, self.effort_limit)
        try:
            nxt = rk4_step(self.model, self.x, applied[0], applied[1], self.dt)
        except (ArithmeticError, ValueError):  # math.cos(inf) in an RK4 stage: exploded too
            nxt = (math.nan,) * 4
        self.k += 1
        if not is_finite_state(nxt) or max(abs(nxt[2]), abs(nxt[3])) > MAX_SPEED:
            self.diverged = (f'state stopped being finite or |dq| > {MAX_SPEED:g} rad/s at '
                             f't = {self.sim_time_ns * 1e-9:.6f} s; holding the last finite '
                             f'state q = {list(self.x[:2])} (link, rad); call ~/reset')
            return (0.0, 0.0)
        self.x = nxt
        self.applied = applied
        return applied
