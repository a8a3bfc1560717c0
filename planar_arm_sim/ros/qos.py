"""The QoS profiles of every writer and reader of this package (docs/wire.md, QoS)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def _reliable(depth: int, durability: DurabilityPolicy) -> QoSProfile:
    """Return a reliable keep-last profile: every QoS of this package differs only so."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


# Writers (plant: states, end effector, clock; controller: commands): reliable, VOLATILE, as
# joint_state_broadcaster publishes, so a reader that joins (`ros2 topic echo`, PlotJuggler) gets
# the current sample and no backlog. The depth is the repair buffer of reliable delivery: a
# sample a reader has not acknowledged stays there for resending, so a reader that falls up to
# this many samples behind (a recorder on a loaded core) still gets every one.
STATE_QOS = _reliable(5000, DurabilityPolicy.VOLATILE)
COMMAND_QOS = STATE_QOS
CLOCK_QOS = STATE_QOS  # reliable publisher: matches rclpy's best-effort /clock reader too
# The loop's own readers (controller: states, plant: commands). The plant reads every command (a
# second answer to a state is seen and counted as late).
LOOP_READER_QOS = _reliable(5000, DurabilityPolicy.VOLATILE)
# The controller keeps only the newest state (keep-last 1): lockstep has one state in flight
# (and sends it again until it is answered), and in realtime a controller that fell behind must
# answer the newest state, not work through a backlog of old ones.
NEWEST_STATE_QOS = _reliable(1, DurabilityPolicy.VOLATILE)
# Readers that must see every sample (the recorder, the demo's monitor, test probes).
RECORD_QOS = _reliable(10000, DurabilityPolicy.VOLATILE)
# The recorder's acknowledgements: the newest per topic, kept for a plant that matches late.
ACK_QOS = _reliable(16, DurabilityPolicy.TRANSIENT_LOCAL)
