"""N closed loops stepped at once: one law, N gain sets, numpy arrays over the batch.

The same sampled loop as :func:`planar_arm_sim.arm.integrate.simulate` (the command computed from
the state at the start of each step and held over it, classical RK4), with the laws' closed-form
kernels (:func:`planar_arm_sim.controllers.laws.law_kernel`) and ``ArmModel.accel`` written on
arrays, so a loop of the batch equals the scalar simulation to rounding (~1e-12 rad).

What makes it fast: the trigonometry, the main cost (16 evaluations per loop and step), comes
from ``tan`` by the half-angle identities (numpy vectorizes float64 ``tan`` with SIMD but not
``sin``/``cos``; the identities hold to 2e-16); every operation writes into arrays allocated
once per block of loops; and loops that diverge leave the working arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable

import numpy as np

from planar_arm_sim.controllers.laws import check_law_name, law_kernel, LawError
from planar_arm_sim.arm.integrate import DEFAULT_DT, DIVERGENCE_RATE, step_count
from planar_arm_sim.arm.metrics import SETTLE_BAND_DEG
from planar_arm_sim.arm.model import ArmModel

Progress = Callable[[int, int], None]  # (steps done, steps in all)


class _Work:
    """The arrays one block of loops steps in, allocated once (``n`` loops each).

    Every operation of the step writes into these with ``out=``: fresh temporaries would cost
    more than the arithmetic (allocation and cache misses, measured), and blocks of at most
    BLOCK loops keep the working set in cache.
    """

    names = ('p1', 'p2', 'v1', 'v2', 's', 'm12', 'r1', 'r2', 'ud', 'a1', 'b1', 'a2', 'b2',
             'a3', 'b3', 'a4', 'b4', 'sq1', 'sq2', 'sw1', 'sw2', 't')

    def __init__(self, n: int) -> None:
        for name in self.names:
            setattr(self, name, np.empty(n))
        # rows: x1, x2, x1 - x2 -> their half-angle tangents -> cosines; one call per operation
        self.x3, self.t3, self.tt3, self.cos3 = (np.empty((3, n)) for _ in range(4))
        self.c1, self.c2, self.cd = self.cos3
        self.sd = np.empty(n)

    def trig(self, x1: np.ndarray, x2: np.ndarray) -> None:
        """c1, c2, sd, cd = cos x1, cos x2, sin(x1 - x2), cos(x1 - x2).

        Each from t = tan(x / 2) by the half-angle identities, sin x = 2t / (1 + t^2) and
        cos x = (1 - t^2) / (1 + t^2): numpy vectorizes float64 tan (SIMD) but not sin or cos,
        which cost 5-7x more per element here; the identities hold to 2e-16.
        """
        x3, t3, tt3 = self.x3, self.t3, self.tt3
        np.multiply(x1, 0.5, out=x3[0])
        np.multiply(x2, 0.5, out=x3[1])
        np.subtract(x1, x2, out=x3[2])
        x3[2] *= 0.5
        np.tan(x3, out=t3)
        np.multiply(t3, t3, out=tt3)
        np.subtract(1.0, tt3, out=self.cos3)
        tt3 += 1.0
        np.reciprocal(tt3, out=tt3)  # 1 / (1 + t^2)
        self.cos3 *= tt3
        np.multiply(t3[2], tt3[2], out=self.sd)
        self.sd *= 2.0

    def rk4(self, plant: ArmModel, dt: float, q1: np.ndarray, q2: np.ndarray, w1: np.ndarray,
            w2: np.ndarray, u1: np.ndarray, u2: np.ndarray, p1: np.ndarray, p2: np.ndarray,
            v1: np.ndarray, v2: np.ndarray) -> None:
        """Step as integrate.rk4_step with U held: the next state into p (angles), v (rates).

        Stage 1 reuses the law's trigonometry (the ``trig(q1, q2)`` just before).
        """
        w, h, s6 = self, 0.5 * dt, dt / 6.0
        sq1, sq2, sw1, sw2, t = w.sq1, w.sq2, w.sw1, w.sw2, w.t
        # Stage i: rates k_i = w + c a_(i-1) at q + c k_(i-1); s = w + 2 k2 + 2 k3 + k4.
        np.subtract(u1, u2, out=w.ud)
        w.accel(plant, w1, w2, u2, w.a1, w.b1)
        for pi, qi, wi, vi, ai, si in ((p1, q1, w1, v1, w.a1, sq1), (p2, q2, w2, v2, w.b1, sq2)):
            np.multiply(wi, h, out=pi)
            pi += qi
            np.multiply(ai, h, out=vi)
            vi += wi
            np.multiply(vi, 2.0, out=si)
            si += wi
        w.trig(p1, p2)
        w.accel(plant, v1, v2, u2, w.a2, w.b2)
        for pi, qi, wi, vi, ai, si in ((p1, q1, w1, v1, w.a2, sq1), (p2, q2, w2, v2, w.b2, sq2)):
            np.multiply(vi, h, out=pi)
            pi += qi
            np.multiply(ai, h, out=vi)
            vi += wi
            np.multiply(vi, 2.0, out=t)
            si += t
        w.trig(p1, p2)
        w.accel(plant, v1, v2, u2, w.a3, w.b3)
        for pi, qi, wi, vi, ai, si in ((p1, q1, w1, v1, w.a3, sq1), (p2, q2, w2, v2, w.b3, sq2)):
            np.multiply(vi, dt, out=pi)
            pi += qi
            np.multiply(ai, dt, out=vi)
            vi += wi
            si += vi
        w.trig(p1, p2)
        w.accel(plant, v1, v2, u2, w.a4, w.b4)
        # x_k+1 = x_k + dt/6 (k1 + 2 k2 + 2 k3 + k4), into p (angles) and v (rates)
        for pi, qi, si, vi, wi, sw, acc in ((p1, q1, sq1, v1, w1, sw1, (w.a1, w.a2, w.a3, w.a4)),
                                            (p2, q2, sq2, v2, w2, sw2, (w.b1, w.b2, w.b3, w.b4))):
            si *= s6
            np.add(qi, si, out=pi)
            np.multiply(acc[1], 2.0, out=sw)
            sw += acc[0]
            np.multiply(acc[2], 2.0, out=t)
            sw += t
            sw += acc[3]
            sw *= s6
            np.add(wi, sw, out=vi)

    def accel(self, m: ArmModel, w1: np.ndarray, w2: np.ndarray, u2: np.ndarray,
              a: np.ndarray, b: np.ndarray) -> None:
        """Return a, b = ArmModel.accel at the angles of the last trig(), rates w1, w2.

        The same operations (ud = u1 - u2 in self.ud).
        """
        s, m12, r1, r2 = self.s, self.m12, self.r1, self.r2
        np.multiply(self.sd, m.c, out=s)
        np.multiply(self.cd, m.c, out=m12)
        np.multiply(s, w2, out=r1)  # r1 = (u1 - u2) - s w2 w2 - g1 cos q1
        r1 *= w2
        np.subtract(self.ud, r1, out=r1)
        np.multiply(self.c1, m.g1, out=a)
        r1 -= a
        np.multiply(s, w1, out=r2)  # r2 = u2 + s w1 w1 - g2 cos q2
        r2 *= w1
        r2 += u2
        np.multiply(self.c2, m.g2, out=a)
        r2 -= a
        np.multiply(m12, m12, out=s)  # s := det M = m11 m22 - m12^2
        np.subtract(m.m11 * m.m22, s, out=s)
        np.multiply(r1, m.m22, out=a)
        np.multiply(m12, r2, out=b)
        a -= b
        a /= s
        np.multiply(r2, m.m11, out=b)
        r1 *= m12
        b -= r1
        b /= s


@dataclass(frozen=True)
class GainBatch:
    """N gain sets of one law: ``kp``, ``kv`` (N, 2, 2), ``q_desired`` (N, 2) link rad.

    ``valid[i]`` is false where the law cannot be built (augmented_pd with a singular Kv);
    those loops are not simulated.
    """

    law: str
    kp: np.ndarray
    kv: np.ndarray
    q_desired: np.ndarray
    model: ArmModel
    valid: np.ndarray
    omega: np.ndarray | None

    @classmethod
    def build(cls, law: str, kp: Any, kv: Any, q_desired: Any,
              model: ArmModel | None = None) -> 'GainBatch':
        """Gains as (N, 2, 2) or (N, 4) row-major, or one matrix for all; q_d (N, 2) or (2,)."""
        law = check_law_name(law)
        kp_a, kv_a = _matrices(kp, 'kp'), _matrices(kv, 'kv')
        qd = np.asarray(q_desired, dtype=float)
        if qd.shape[-1:] != (2,) or qd.ndim > 2:
            raise LawError(f'q_desired must be (2,) or (N, 2) link angles; got shape {qd.shape}')
        n = max(len(kp_a), len(kv_a), len(qd) if qd.ndim == 2 else 1)
        try:
            kp_a, kv_a = (np.broadcast_to(k, (n, 2, 2)).copy() for k in (kp_a, kv_a))
            qd = np.broadcast_to(qd, (n, 2)).copy()
        except ValueError:
            raise LawError(f'kp, kv and q_desired must have one entry or N each; got '
                           f'{len(kp_a)}, {len(kv_a)}, {qd.shape}') from None
        for label, value in (('kp', kp_a), ('kv', kv_a), ('q_desired', qd)):
            if not np.all(np.isfinite(value)):
                raise LawError(f'{label} must be finite')
        valid = np.ones(n, dtype=bool)
        omega = None
        if law == 'augmented_pd':
            # The test of laws.augmented_omega, per gain set; Omega = Kv^-1 Kp (eq. 72).
            det = np.linalg.det(kv_a)
            scale = np.maximum(1.0, np.abs(kv_a).max(axis=(1, 2))) ** 2
            valid = np.abs(det) >= 1e-12 * scale
            omega = np.full((n, 2, 2), np.nan)
            if valid.any():
                omega[valid] = np.linalg.solve(kv_a[valid], kp_a[valid])
        return cls(law, kp_a, kv_a, qd, model or ArmModel(), valid, omega)

    def __len__(self) -> int:
        return len(self.kp)

    def kernel(self, idx: np.ndarray):
        """Evaluate the law's closed-form kernel over the loops ``idx``."""
        kp, kv, qd = self.kp[idx], self.kv[idx], self.q_desired[idx]
        omega = None if self.omega is None else _entries(self.omega[idx])
        return law_kernel(self.law, self.model, _entries(kp), _entries(kv),
                          (qd[:, 0].copy(), qd[:, 1].copy()), omega)


def _matrices(value: Any, label: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape == (2, 2) or a.shape == (4,):
        a = a.reshape(1, 2, 2)
    elif a.ndim == 2 and a.shape[1] == 4:
        a = a.reshape(-1, 2, 2)
    if a.ndim != 3 or a.shape[1:] != (2, 2):
        raise LawError(f'{label} must be 2x2 matrices: shape (N, 2, 2) or (N, 4); got '
                       f'{np.shape(value)}')
    return a


def _entries(m: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    # Contiguous per-entry arrays: the kernels' arithmetic runs on them every step.
    return ((m[:, 0, 0].copy(), m[:, 0, 1].copy()), (m[:, 1, 0].copy(), m[:, 1, 1].copy()))


@dataclass
class BatchResult:
    """Per loop: the final state and command, and when it stopped if it diverged.

    ``diverged_at[i]``: time of the last finite state of a loop whose state stopped being
    finite (or |q'| > 1e6 rad/s) — the point where ``simulate`` raises; NaN otherwise.
    ``settle_time[i]``: last time a link angle was outside the band around q_d (0 if never,
    NaN if it ends outside), as metrics.settle_time. With ``record``: ``t`` (S+1,) and the
    samples ``q``, ``dq``, ``u`` (S+1, N, 2), NaN after a loop stopped.
    """

    t_final: float
    q: np.ndarray
    dq: np.ndarray
    u: np.ndarray
    valid: np.ndarray
    diverged_at: np.ndarray
    settle_time: np.ndarray
    steps: int
    trajectory: dict[str, np.ndarray] | None = None
    checkpoints: dict[int, np.ndarray] | None = None  # step -> q (N, 2) at that step

    def q_at(self, step: int) -> np.ndarray:
        """Link angles at a checkpoint step (NaN where a loop had stopped or was invalid)."""
        return self.checkpoints[step]

    @property
    def diverged(self) -> np.ndarray:
        return ~np.isnan(self.diverged_at)

    def final_error(self, q_desired: np.ndarray) -> np.ndarray:
        """max_i |q_i - q_d,i| at the end, rad (NaN where invalid)."""
        return np.abs(self.q - q_desired).max(axis=1)


def simulate_batch(plant: ArmModel, gains: GainBatch, q0: Any, dq0: Any, duration: float,
                   dt: float = DEFAULT_DT, record: bool = False,
                   settle_band_deg: float | None = SETTLE_BAND_DEG,
                   progress: Progress | None = None,
                   checkpoints: Any = ()) -> BatchResult:
    """Step every loop of ``gains`` from (q0, dq0) (link, (2,) or (N, 2)) for ``duration`` s.

    ``record``: keep every sample (small N); ``checkpoints``: steps at which to keep q only.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f'dt must be a positive finite number of seconds; got {dt}')
    if not (math.isfinite(duration) and duration >= 0):
        raise ValueError(f'duration must be a finite number >= 0 s; got {duration}')
    n = len(gains)
    steps = step_count(duration, dt)
    x0 = np.concatenate([np.broadcast_to(np.asarray(q0, dtype=float), (n, 2)),
                         np.broadcast_to(np.asarray(dq0, dtype=float), (n, 2))], axis=1)
    res = _Outputs(n, steps, dt, record, checkpoints)
    live = np.flatnonzero(gains.valid & np.all(np.isfinite(x0), axis=1))
    blocks = [live[i:i + BLOCK] for i in range(0, len(live), BLOCK)]
    done = 0

    def tick(k: int) -> None:
        if progress is not None:
            progress(done + k, steps * len(blocks))

    for idx in blocks:
        _run_block(plant, gains, idx, x0, steps, dt, settle_band_deg, res, tick)
        done += steps
    if progress is not None:
        progress(done, done)
    settle = np.full(n, np.nan)
    if settle_band_deg is not None:
        t = np.arange(steps + 1) * dt
        inside = gains.valid & (res.last_out < steps) & np.isnan(res.diverged_at)
        settle[inside] = np.where(res.last_out[inside] < 0, 0.0,
                                  t[np.maximum(res.last_out[inside], 0)])
    return BatchResult(t_final=steps * dt, q=res.x[:, :2], dq=res.x[:, 2:], u=res.u,
                       valid=gains.valid.copy(), diverged_at=res.diverged_at,
                       settle_time=settle, steps=steps, trajectory=res.traj,
                       checkpoints=res.checkpoints)


# Loops stepped together: small enough for the working arrays to stay in cache, large enough
# for numpy's per-call cost (~1 us for each of ~270 calls a step) to be amortized.
BLOCK = 16384


class _Outputs:
    def __init__(self, n: int, steps: int, dt: float, record: bool, checkpoints: Any) -> None:
        self.checkpoints = {int(k): np.full((n, 2), np.nan) for k in checkpoints
                            if 0 <= int(k) <= steps}
        self.x = np.full((n, 4), np.nan)
        self.u = np.full((n, 2), np.nan)
        self.diverged_at = np.full(n, np.nan)
        self.last_out = np.full(n, -1, dtype=np.int64)  # last step outside the settle band
        self.traj = None
        if record:
            self.traj = {'t': np.arange(steps + 1) * dt,
                         **{k: np.full((steps + 1, n, 2), np.nan) for k in ('q', 'dq', 'u')}}

    def finish(self, idx: np.ndarray, q1, q2, w1, w2, u1, u2, last_out) -> None:
        self.x[idx] = np.column_stack([q1, q2, w1, w2])
        self.u[idx] = np.column_stack([u1, u2])
        self.last_out[idx] = last_out


def _run_block(plant: ArmModel, gains: GainBatch, live: np.ndarray, x0: np.ndarray,
               steps: int, dt: float, band: float | None, res: _Outputs,
               tick: Callable[[int], None]) -> None:
    """integrate.simulate over the loops ``live``: U_k = law(x_k), x_k+1 = RK4(x_k, U_k)."""
    n = len(live)
    w = _Work(n)
    q1, q2, w1, w2 = (x0[live, i].copy() for i in range(4))
    p1, p2, v1, v2 = w.p1, w.p2, w.v1, w.v2  # the stage points, then the next state
    kern = gains.kernel(live)
    qd1, qd2 = gains.q_desired[live, 0].copy(), gains.q_desired[live, 1].copy()
    last_out = np.full(n, -1, dtype=np.int64)
    every = max(1, steps // 100)
    for k in range(steps + 1):
        w.trig(q1, q2)
        u1, u2 = kern(q1, q2, w1, w2, w.c1, w.c2, w.sd, w.cd)
        if k in res.checkpoints:
            res.checkpoints[k][live, 0], res.checkpoints[k][live, 1] = q1, q2
        if res.traj is not None:
            for key, a, b in (('q', q1, q2), ('dq', w1, w2), ('u', u1, u2)):
                res.traj[key][k, live, 0], res.traj[key][k, live, 1] = a, b
        if band is not None:
            outside = np.abs(np.degrees(q1 - qd1)) > band
            outside |= np.abs(np.degrees(q2 - qd2)) > band
            np.putmask(last_out, outside, k)
        if k == steps:
            break
        w.rk4(plant, dt, q1, q2, w1, w2, u1, u2, p1, p2, v1, v2)
        # integrate.diverged, vectorized; max() is NaN when any entry is: two reductions test
        # the whole block.
        if not (np.abs(v1).max() <= DIVERGENCE_RATE and np.abs(v2).max() <= DIVERGENCE_RATE
                and math.isfinite(p1.sum() + p2.sum())):
            ok = ((np.abs(v1) <= DIVERGENCE_RATE) & (np.abs(v2) <= DIVERGENCE_RATE)
                  & np.isfinite(p1) & np.isfinite(p2))
            bad = ~ok
            # as simulate raises: the last finite state and its command are the result
            res.finish(live[bad], q1[bad], q2[bad], w1[bad], w2[bad], u1[bad], u2[bad],
                       last_out[bad])
            res.diverged_at[live[bad]] = k * dt
            live, qd1, qd2, last_out = live[ok], qd1[ok], qd2[ok], last_out[ok]
            q1, q2, w1, w2 = p1[ok], p2[ok], v1[ok], v2[ok]
            if not len(live):
                return
            w = _Work(len(live))
            p1, p2, v1, v2 = w.p1, w.p2, w.v1, w.v2
            kern = gains.kernel(live)
        else:  # the next state is in p, v: swap the buffers
            q1, p1, q2, p2, w1, v1, w2, v2 = p1, q1, p2, q2, v1, w1, v2, w2
        if (k + 1) % every == 0:
            tick(k + 1)
    res.finish(live, q1, q2, w1, w2, u1, u2, last_out)
