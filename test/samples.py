"""The one place the tests collapse a re-sent state: a copy is the same sample, not two.

The lockstep plant sends the state out again (same stamp) when the controller's reader was not
matched when it first went out (README: at the start, when a controller comes back). Every
reader (a probe, a recorder, a late transient-local reader) may get such a copy, so a test that
compares the samples with an offline run compares the distinct ones, and checks that each copy
equals the sample it copies.
"""

from __future__ import annotations

from typing import Any, Sequence

from planar_arm_sim.nodes.names import stamp_ns


def _values(msg: Any) -> tuple[list[float], list[float], list[float]]:
    return list(msg.position), list(msg.velocity), list(msg.effort)


def distinct_states(msgs: Sequence[Any]) -> list[Any]:
    """Return the JointState samples in arrival order, each stamp once; a copy must be equal."""
    first: dict[int, Any] = {}
    out = []
    for m in msgs:
        seen = first.setdefault(stamp_ns(m), m)
        if seen is m:
            out.append(m)
        else:
            assert _values(seen) == _values(m), f'two different states at {stamp_ns(m)} ns'
    return out


class DistinctCount:
    """The number of distinct stamps in a list that only grows (states, end-effector points).

    Incremental: a spin predicate is evaluated after every callback, so a count over the whole
    list each time would slow the very loop it waits for.
    """

    def __init__(self, msgs: Sequence[Any]) -> None:
        self.msgs = msgs
        self.stamps: set[int] = set()
        self.seen = 0

    def __call__(self) -> int:
        """Count the distinct stamps of the messages so far."""
        for m in self.msgs[self.seen:]:
            self.stamps.add(stamp_ns(m))
        self.seen = len(self.msgs)
        return len(self.stamps)
