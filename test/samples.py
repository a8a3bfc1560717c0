"""The one place the tests collapse a re-sent state, and the one "equals offline" comparator.

The lockstep plant sends the state out again (same stamp) until it is answered (README). Every
reader (a probe, a recorder) may get such a copy, so a test that compares the samples with an
offline run compares the distinct ones, and checks that each copy equals the sample it copies.

``assert_equals_offline`` is the comparison with ``planar_arm simulate`` for every DDS test
(in-process nodes, processes, the launch file's pair, the composed ``arm``, a bag): stamps
k * dt, positions, velocities and applied efforts to 1e-9, sample by sample. A law's DDS case
runs ``EQUIVALENCE_STEPS`` steps (a fault case: a few hundred past its fault): the step-by-step
equality is what DDS can break; where each law's run ends (at q_d, or at Fig. 5's other
equilibrium) is shown offline (test_nodes.py's test_each_paper_case_settles_offline_at_the_
lockstep_dt and test_fig5_settles_offline_..., test_reproduce.py).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from planar_arm_sim.core.names import stamp_ns

EQUIVALENCE_STEPS = 500
TOLERANCE = 1e-9


def state_values(msg: Any) -> tuple[list[float], list[float], list[float]]:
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
            assert state_values(seen) == state_values(m), \
                f'two different states at {stamp_ns(m)} ns'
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


def offline(case_name: str, steps: int, dt: float, q0: Sequence[float] | None = None) -> Any:
    """Return ``planar_arm simulate``'s run of a paper case: ``steps`` steps of ``dt``."""
    from planar_arm_sim.core.presets import load_case
    from planar_arm_sim.closed_loop.run import run_case
    case = load_case(case_name)
    traj, _ = run_case(case.law, np.reshape(case.kp, (2, 2)), np.reshape(case.kv, (2, 2)),
                       np.array(q0 if q0 is not None else case.initial_positions),
                       np.array(case.q_desired_joint), steps * dt, dt)
    return traj


def assert_equals_offline(states: Sequence[Any], traj: Any, steps: int, dt: float,
                          what: str = '', effort: bool = True) -> None:
    """Assert the distinct states are t = 0, dt, ... steps dt and equal ``traj`` to 1e-9.

    Positions and velocities; with ``effort`` also the effort each state carries: the command
    applied over the step before it (zero at t = 0), as the offline run applied it.
    """
    from planar_arm_sim.arm.model import joint_to_link
    got = distinct_states(states)[:steps + 1]
    assert [stamp_ns(m) for m in got] == [k * int(round(dt * 1e9)) for k in range(steps + 1)], \
        f'{what}: the states are not t = 0, dt, ... {steps} dt'
    q = np.array([joint_to_link(m.position) for m in got])
    dq = np.array([joint_to_link(m.velocity) for m in got])
    assert np.abs(q - traj.q[:steps + 1]).max() <= TOLERANCE, what
    assert np.abs(dq - traj.dq[:steps + 1]).max() <= TOLERANCE, what
    if effort:
        eff = np.array([m.effort for m in got])
        assert np.all(eff[0] == 0.0), f'{what}: effort at t = 0'
        assert np.abs(eff[1:] - traj.u[:steps]).max() <= TOLERANCE, what


def is_state_of(traj: Any, k: int, msg: Any) -> bool:
    """Return whether ``msg`` is sample ``k`` of ``traj`` (position and velocity, to 1e-9)."""
    return state_error(traj, k, msg) <= TOLERANCE


def state_error(traj: Any, k: int, msg: Any) -> float:
    """Return the largest difference of ``msg``'s positions and velocities from sample ``k``."""
    from planar_arm_sim.arm.model import joint_to_link
    return max(np.abs(joint_to_link(msg.position) - traj.q[k]).max(),
               np.abs(joint_to_link(msg.velocity) - traj.dq[k]).max())
