"""The run metrics ``planar_arm simulate --json`` prints (and ``planar_arm analyze`` rebuilds).

Inputs are in the paper's link coordinates, radians; outputs name their units.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planar_arm_sim.arm.model import JOINT_TO_LINK

SETTLE_BAND_DEG = 2.0


def settle_time(t: np.ndarray, q: np.ndarray, q_d: np.ndarray,
                band_deg: float = SETTLE_BAND_DEG) -> float | None:
    """Last time a link angle is outside a band around q_d; None if it ends outside."""
    outside = np.any(np.abs(np.degrees(q - q_d)) > band_deg, axis=1)
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    if last == len(t) - 1:
        return None
    return float(t[last])


def run_metrics(t: np.ndarray, q: np.ndarray, dq: np.ndarray, u: np.ndarray,
                q_d: np.ndarray) -> dict[str, Any]:
    """Return final state, u_inf, peaks and settle time of one run (link coordinates, SI)."""
    m = frame_metrics(t, q, dq, u, q_d, 'link')
    q_final = m['q_final_link_deg']
    joint = {'q_final_joint_deg': _list([q_final[0], q_final[1] - q_final[0]])}
    keys = list(m)
    at = keys.index('q_final_link_deg') + 1  # the joint angles follow the link angles
    return {**{k: m[k] for k in keys[:at]}, **joint, **{k: m[k] for k in keys[at:]}}


def frame_metrics(t: np.ndarray, q: np.ndarray, dq: np.ndarray, u: np.ndarray,
                  q_d: np.ndarray, frame: str) -> dict[str, Any]:
    """Return ``run_metrics``' figures for any number of joints, named for ``frame`` (deg)."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    u = np.asarray(u, dtype=float)
    q_d = np.asarray(q_d, dtype=float)
    q_final = np.degrees(q[-1])
    dq_deg = np.degrees(dq)
    return {
        't_final': float(t[-1]),
        'samples': int(len(t)),
        f'q_final_{frame}_deg': _list(q_final),
        f'q_desired_{frame}_deg': _list(np.degrees(q_d)),
        f'final_error_{frame}_deg': _list(q_final - np.degrees(q_d)),
        f'dq_final_{frame}_deg_s': _list(dq_deg[-1]),
        'u_final': _list(u[-1]),
        f'dq_max_{frame}_deg_s': _list(dq_deg.max(axis=0)),
        f'dq_min_{frame}_deg_s': _list(dq_deg.min(axis=0)),
        'u_max': _list(u.max(axis=0)),
        'u_min': _list(u.min(axis=0)),
        'settle_time_s': settle_time(t, q, q_d),
        'settle_band_deg': SETTLE_BAND_DEG,
    }


def settle_verdict(m: dict[str, Any]) -> str:
    """Say which happened in a run of ``run_metrics``: settled in the band, or not by the end.

    Settled: every link angle inside the band around q_d from the settle time to the last
    sample. Otherwise the run ended outside it, which says nothing of a longer run: the line
    gives the run's end, the error and the speed there.
    """
    band, t_end, settle = m['settle_band_deg'], m['t_final'], m['settle_time_s']
    if settle is not None:
        return (f'settled: inside the {band:g} deg band around q_d from t = {settle:.3f} s to '
                f'the end of the run (t = {t_end:.3f} s)')
    frame = 'link' if 'final_error_link_deg' in m else 'joint'
    error = max(abs(e) for e in m[f'final_error_{frame}_deg'])
    speed = max(abs(v) for v in m[f'dq_final_{frame}_deg_s'])
    return (f'not settled when the run ended (t = {t_end:.3f} s): {error:.4g} deg from q_d '
            f'(band {band:g} deg), moving at {speed:.4g} deg/s')


def settle_text(m: dict[str, Any]) -> str:
    """Return the settle time, or that the run ended outside the band (the short form)."""
    settle = m['settle_time_s']
    if settle is None:
        return f'not settled when the run ended (t = {m["t_final"]:.3f} s)'
    return f'{settle:.3f} s'


def summary_lines(m: dict[str, Any]) -> list[str]:
    """Format a run's metrics as lines (simulate and analyze print the same)."""
    def r(v: Any) -> list[float]:
        return np.round(v, 4).tolist()
    return [
        f'  t = {m["t_final"]:.3f} s: q = {r(m["q_final_link_deg"])} deg (link), '
        f'q_d = {r(m["q_desired_link_deg"])} deg, error = {r(m["final_error_link_deg"])} deg',
        f'  joint angles {r(m["q_final_joint_deg"])} deg; u_final = {r(m["u_final"])} N m',
        f'  peaks: dq max {r(m["dq_max_link_deg_s"])} / min {r(m["dq_min_link_deg_s"])} '
        f'deg/s; u max {r(m["u_max"])} / min {r(m["u_min"])} N m',
        f'  settle time ({m["settle_band_deg"]:g} deg band): {settle_text(m)}',
    ]


def joint_summary_lines(m: dict[str, Any]) -> list[str]:
    """Format the metrics of a run in joint angles (a URDF arm) as lines.

    ``planar_arm simulate --urdf`` and ``planar_arm analyze`` print the same.
    """
    def r(v: Any) -> list[float]:
        return np.round(v, 4).tolist()
    return [
        f'  t = {m["t_final"]:.3f} s: q = {r(m["q_final_joint_deg"])} deg (joint), '
        f'q_d = {r(m["q_desired_joint_deg"])} deg, error = {r(m["final_error_joint_deg"])} deg',
        f'  u_final = {r(m["u_final"])} N m; peaks: dq max {r(m["dq_max_joint_deg_s"])} '
        f'/ min {r(m["dq_min_joint_deg_s"])} deg/s; u max {r(m["u_max"])} / min '
        f'{r(m["u_min"])} N m',
        f'  settle time ({m["settle_band_deg"]:g} deg band): {settle_text(m)}',
    ]


def _list(values: Any) -> list[float]:
    return [float(v) if math.isfinite(float(v)) else None for v in values]


def metrics_from_joint_states(stamps_s: np.ndarray, positions: np.ndarray,
                              velocities: np.ndarray, efforts: np.ndarray,
                              q_d_joint: np.ndarray,
                              last_command: np.ndarray | None = None) -> dict[str, Any]:
    """Return the same metrics from /joint_states samples (joint coordinates, as on the wire).

    The effort of sample k is what was applied over the step that ENDED at k, so the command of
    sample k is the effort of sample k + 1; the last sample's command is ``last_command`` (the
    last /effort_controller/commands message) when known, else the last applied effort.
    """
    q = np.asarray(positions, dtype=float) @ JOINT_TO_LINK.T  # q = T theta, row-wise
    dq = np.asarray(velocities, dtype=float) @ JOINT_TO_LINK.T
    eff = np.asarray(efforts, dtype=float)
    tail = eff[-1:] if last_command is None else np.asarray(last_command, dtype=float)[None, :]
    u = np.vstack([eff[1:], tail])
    return run_metrics(np.asarray(stamps_s, dtype=float), q, dq, u,
                       JOINT_TO_LINK @ np.asarray(q_d_joint, dtype=float))
