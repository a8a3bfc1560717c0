"""Wall-clock timing of the plant's loop, on ``/diagnostics`` and read by ``planar_arm bench``.

Lockstep step time; realtime tick rate, period jitter, the age of the applied command and the
lag of the commands in sim time.
"""

from __future__ import annotations

import numpy as np

WINDOW = 5000  # samples kept per series: the last 5 s at 1 kHz


class LoopTiming:
    """The last ``window`` samples (s) of each series, in ring buffers; O(1) per sample.

    - ``step``: wall time between two published states (in lockstep, one step of the loop);
    - ``period``: wall time between two realtime ticks (jitter = |period - dt|);
    - ``command_age``: how long ago (wall clock) the command a realtime tick applied arrived;
    - ``command_lag``: at each realtime tick, sim time from the state the latest labelled
      command answers to the current state (what decides whether it is stale).
    """

    SERIES = ('step', 'period', 'command_age', 'command_lag')

    def __init__(self, dt: float, window: int = WINDOW) -> None:
        self.dt = float(dt)
        self._buf = {k: np.zeros(window) for k in self.SERIES}
        self._count = dict.fromkeys(self.SERIES, 0)
        self._last_publish: float | None = None

    def add(self, series: str, seconds: float) -> None:
        i = self._count[series]
        buf = self._buf[series]
        buf[i % len(buf)] = seconds
        self._count[series] = i + 1

    def published(self, now: float) -> None:
        """Note that a state went out at ``now`` (monotonic s)."""
        if self._last_publish is not None:
            self.add('step', now - self._last_publish)
        self._last_publish = now

    def samples(self, series: str) -> np.ndarray:
        """Return the kept samples, oldest first."""
        n, buf = self._count[series], self._buf[series]
        if n <= len(buf):
            return buf[:n].copy()
        i = n % len(buf)
        return np.concatenate([buf[i:], buf[:i]])

    def summary(self) -> dict[str, float]:
        """Percentiles in ms over the window, rates in Hz; only the series that have samples."""
        out: dict[str, float] = {}
        step = self.samples('step')
        if len(step):
            p50, p99 = np.percentile(step, [50, 99])
            out.update(step_time_p50_ms=1e3 * p50, step_time_p99_ms=1e3 * p99,
                       steps_per_s=1.0 / float(step.mean()), step_samples=len(step))
        period = self.samples('period')
        if len(period):
            jitter = np.abs(period - self.dt)
            j50, j99 = np.percentile(jitter, [50, 99])
            out.update(tick_rate_hz=1.0 / float(period.mean()), tick_jitter_p50_ms=1e3 * j50,
                       tick_jitter_p99_ms=1e3 * j99, tick_jitter_max_ms=1e3 * float(jitter.max()),
                       tick_samples=len(period))
        age = self.samples('command_age')
        if len(age):
            a50, a99 = np.percentile(age, [50, 99])
            out.update(command_age_p50_ms=1e3 * a50, command_age_p99_ms=1e3 * a99)
        lag = self.samples('command_lag')
        if len(lag):
            l50, l99 = np.percentile(lag, [50, 99])
            lmax = float(lag.max())
            out.update(command_lag_p50_ms=1e3 * l50, command_lag_p99_ms=1e3 * l99,
                       command_lag_max_ms=1e3 * lmax, command_lag_p50_steps=l50 / self.dt,
                       command_lag_p99_steps=l99 / self.dt, command_lag_max_steps=lmax / self.dt)
        return {k: (round(float(v), 6) if isinstance(v, float) else v) for k, v in out.items()}
