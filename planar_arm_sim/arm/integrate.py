"""Fixed-step RK4 with the command held over each step (zero-order hold), and the closed loop.

The ROS plant uses :func:`rk4_step` too, so a lockstep ROS run and :func:`simulate` agree
sample by sample (contract §6: the command is computed at the start of a step and held).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Protocol

import numpy as np

from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.errors import exact, SimulationError, StepLimitError
from planar_arm_sim.limits import DEFAULT_DT, MAX_STEPS

State = tuple[float, float, float, float]  # q1, q2, q1', q2' (link coordinates)
Law = Callable[[np.ndarray, np.ndarray], np.ndarray]


class DynamicsModel(Protocol):
    """What :func:`simulate` needs of a plant other than ArmModel (e.g. arm/urdf_model.py).

    A model may also offer ``unchecked``, an object whose ``forward_dynamics`` is the same
    without the argument checks (UrdfArm's :class:`~planar_arm_sim.arm.urdf_model.UrdfDynamics`):
    the RK4 stages call that one, their arrays being the integrator's own.
    """

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return q'' at (q, q') under the joint torques u."""


# The divergence rule, one for every integrator of eq. (1): the offline run (simulate), the
# batch and the ROS plant. A link rate |q_i'| above this (rad/s; a whole turn in 6 us) is a run
# that blew up, not an arm: it stops there, with the last finite state (simulate raises
# SimulationError, the batch marks the case diverged, the plant holds and waits for ~/reset).
# It protects the results: far below float overflow (the Coriolis term ~ c q'^2 = 1e11 N m
# here), so no inf or NaN ever reaches a metric, a message or a sum; and one rule for all,
# so a lockstep run stops at the very step its offline twin does.
DIVERGENCE_RATE = 1e6


def step_count(duration: float, dt: float, duration_label: str = 'duration',
               dt_label: str = 'dt') -> int:
    """Return the steps of a run, round(duration / dt); StepLimitError beyond MAX_STEPS.

    The labels name the inputs in the message (the options: ``--duration``, ``--dt``).
    """
    ratio = duration / dt
    steps = round(ratio) if math.isfinite(ratio) else None
    if steps is None or steps > MAX_STEPS:
        raise StepLimitError(
            f'{duration_label} {exact(duration)} s / {dt_label} {exact(dt)} s = '
            f'{"inf" if steps is None else steps} steps, more than the cap of {MAX_STEPS} steps '
            f'(a longer step or a shorter run)')
    return steps


def diverged(x: State) -> bool:
    """Tell whether ``x`` is past the divergence rule: not finite, or |q_i'| > DIVERGENCE_RATE."""
    # NaN fails every comparison: this also catches a non-finite state.
    return not (abs(x[2]) <= DIVERGENCE_RATE and abs(x[3]) <= DIVERGENCE_RATE
                and math.isfinite(x[0]) and math.isfinite(x[1]))


def rk4_step(model: ArmModel, x: State, u1: float, u2: float, dt: float) -> State:
    """One classical RK4 step of eq. (1) with U held constant over [t, t + dt]."""
    q1, q2, w1, w2 = x
    acc = model.accel
    a1, b1 = acc(q1, q2, w1, w2, u1, u2)
    h = 0.5 * dt
    k2q1, k2q2 = w1 + h * a1, w2 + h * b1
    a2, b2 = acc(q1 + h * w1, q2 + h * w2, k2q1, k2q2, u1, u2)
    k3q1, k3q2 = w1 + h * a2, w2 + h * b2
    a3, b3 = acc(q1 + h * k2q1, q2 + h * k2q2, k3q1, k3q2, u1, u2)
    k4q1, k4q2 = w1 + dt * a3, w2 + dt * b3
    a4, b4 = acc(q1 + dt * k3q1, q2 + dt * k3q2, k4q1, k4q2, u1, u2)
    s = dt / 6.0
    return (
        q1 + s * (w1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1),
        q2 + s * (w2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2),
        w1 + s * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        w2 + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
    )


def _accelerations(model: DynamicsModel) -> Callable[..., np.ndarray]:
    """Return the model's forward_dynamics, without its argument checks when it has them."""
    return getattr(getattr(model, 'unchecked', None), 'forward_dynamics', None) \
        or model.forward_dynamics


def _rk4_n(acc: Callable[..., np.ndarray], y: np.ndarray, u: np.ndarray, dt: float,
           n: int) -> np.ndarray:
    """One RK4 step of the stacked state y = (q, q') with q'' = acc(q, q', u), as a new array.

    :func:`rk4_step`'s stages, element by element in the same order: stage i's rate k_i is
    (its q', its q''), and y + h k_i is (q + h q'_i, q' + h q''_i), so the q rows of each
    stage and of the update are rk4_step's expressions and the q' rows too.
    """
    h = 0.5 * dt
    k1 = np.empty(2 * n)
    k1[:n], k1[n:] = y[n:], acc(y[:n], y[n:], u)
    y2 = y + h * k1
    k2 = np.empty(2 * n)
    k2[:n], k2[n:] = y2[n:], acc(y2[:n], y2[n:], u)
    y3 = y + h * k2
    k3 = np.empty(2 * n)
    k3[:n], k3[n:] = y3[n:], acc(y3[:n], y3[n:], u)
    y4 = y + dt * k3
    k4 = np.empty(2 * n)
    k4[:n], k4[n:] = y4[n:], acc(y4[:n], y4[n:], u)
    return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_step_n(model: DynamicsModel, x: tuple[float, ...], u: np.ndarray,
               dt: float) -> tuple[float, ...]:
    """:func:`rk4_step` for any model with ``forward_dynamics`` on n joints, on arrays.

    ``x`` is (q_1..q_n, q_1'..q_n'); the stages are :func:`rk4_step`'s, term by term.
    """
    y = np.array(x, dtype=float)
    return tuple(_rk4_n(_accelerations(model), y, np.asarray(u, dtype=float), dt,
                        len(x) // 2).tolist())


def diverged_n(x: tuple[float, ...]) -> bool:
    """:func:`diverged` for a state of n joints (q_1..q_n, q_1'..q_n')."""
    n = len(x) // 2
    return not (all(abs(v) <= DIVERGENCE_RATE for v in x[n:])
                and all(math.isfinite(v) for v in x[:n]))


def _state_bounds(n: int) -> np.ndarray:
    """|y| <= this, element by element, is :func:`diverged_n`'s rule on the array y = (q, q').

    An angle is finite when its size is at most the largest float; NaN fails every comparison.
    """
    return np.concatenate([np.full(n, np.finfo(float).max), np.full(n, DIVERGENCE_RATE)])


def is_finite_state(x: State) -> bool:
    return all(math.isfinite(v) for v in x)


@dataclass
class Trajectory:
    """Samples k = 0..N in link coordinates; ``u[k]`` is the command at state k.

    It is held over [t_k, t_k+1]; the last one is the command the final state asks for.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    u: np.ndarray


def simulate(plant: ArmModel | DynamicsModel, law: Law, q0: np.ndarray, dq0: np.ndarray,
             duration: float, dt: float = DEFAULT_DT) -> Trajectory:
    """Run the closed loop: U_k = law(q_k, q'_k), x_{k+1} = RK4(x_k, U_k, dt), link angles.

    ArmModel steps with :func:`rk4_step` (the plant node's); any other model with
    ``forward_dynamics`` on ``len(q0)`` joints steps with :func:`rk4_step_n`'s stages, through
    the model's ``unchecked`` dynamics when it has them (the state is checked here, once, and
    after every step by the divergence rule).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise SimulationError(f'dt must be a positive finite number of seconds; got {dt}')
    if not (math.isfinite(duration) and duration >= 0):
        raise SimulationError(f'duration must be a finite number >= 0 s; got {duration}')
    steps = step_count(duration, dt)
    paper = isinstance(plant, ArmModel)
    n = 2 if paper else len(q0)
    if len(q0) != n or len(dq0) != n:
        raise SimulationError(f'the initial state must have {n} angles and {n} rates; got '
                              f'{len(q0)} and {len(dq0)}')
    t = np.arange(steps + 1) * dt
    xs = np.empty((steps + 1, 2 * n))
    us = np.empty((steps + 1, n))
    x = (*(float(v) for v in q0), *(float(v) for v in dq0))
    if not is_finite_state(x):
        raise SimulationError(f'initial state is not finite: {x}')
    if paper:
        _loop_paper(plant, law, x, dt, t, xs, us)
    else:
        _loop_n(plant, law, x, dt, t, xs, us, n)
    return Trajectory(t=t, q=xs[:, :n].copy(), dq=xs[:, n:].copy(), u=us)


def held_rhs(model: ArmModel) -> Callable[[float, np.ndarray, float, float], list[float]]:
    """Eq. (1) as ``f(t, x, u1, u2)`` for scipy: the state's derivative under a held command."""
    def rhs(_t: float, x: np.ndarray, u1: float, u2: float) -> list[float]:
        a, b = model.accel(x[0], x[1], x[2], x[3], u1, u2)
        return [x[2], x[3], a, b]
    return rhs


def reference_solution(model: ArmModel, law: Law, x0: np.ndarray, steps: int,
                       dt: float = DEFAULT_DT, tol: float = 1e-13) -> np.ndarray:
    """Run the sampled loop of :func:`simulate`, each held step solved by DOP853 at ``tol``.

    Hairer's DOP853 (scipy's ``ode``) instead of one RK4 step; the command is computed from the
    reference's own state at the start of each step and held over it (contract §6), so the only
    difference from :func:`simulate` is how a step is integrated. Rows k = 0..steps of
    (q1, q2, q1', q2'), link coordinates. The accuracy reference of the tests and the bench.
    """
    from scipy.integrate import ode  # deferred: the CLI's start does not pay for scipy
    solver = ode(held_rhs(model)).set_integrator('dop853', rtol=tol, atol=tol, nsteps=100000)
    xs = np.empty((steps + 1, 4))
    xs[0] = x = np.asarray(x0, dtype=float)
    for k in range(steps):
        u = law(x[:2], x[2:])
        solver.set_initial_value(x, k * dt).set_f_params(float(u[0]), float(u[1]))
        x = solver.integrate((k + 1) * dt)
        if not solver.successful():
            raise SimulationError(f'the DOP853 reference failed at step {k} (t = {k * dt:.6g} s,'
                                  f' return code {solver.get_return_code()})')
        xs[k + 1] = x
    return xs


def _refuse_command(u: object, x: tuple[float, ...] | np.ndarray, k: int, t: float,
                    n: int) -> SimulationError:
    return SimulationError(
        f'the control law returned a non-finite command {list(u)} at t = {t:.6g} s '
        f'(step {k}), state q = {list(x[:n])} rad, dq = {list(x[n:])} rad/s')


def _diverged_error(x: tuple[float, ...] | list[float], k: int, t: float,
                    n: int) -> SimulationError:
    return SimulationError(
        f'the state stopped being finite (or |dq| > {exact(DIVERGENCE_RATE)} rad/s) after '
        f't = {t:.6g} s '
        f'(step {k}); last finite state q = {list(x[:n])} rad, dq = {list(x[n:])} rad/s')


def _loop_paper(plant: ArmModel, law: Law, x: State, dt: float, t: np.ndarray, xs: np.ndarray,
                us: np.ndarray) -> None:
    """Run :func:`simulate`'s loop for ArmModel (floats, :func:`rk4_step`): fill xs and us."""
    steps = len(t) - 1
    # ControlLaw's float path (no arrays per step); any other callable gets arrays.
    evaluate = getattr(law, 'evaluate', None)
    for k in range(steps + 1):
        xs[k] = x
        if evaluate is None:
            u = tuple(float(v) for v in law(xs[k, :2], xs[k, 2:]))
            if len(u) != 2:
                raise SimulationError(f'the control law returned {len(u)} torques {list(u)} '
                                      f'for the 2 joints at step {k}')
        else:
            u = evaluate(*x)
        if not all(map(math.isfinite, u)):
            raise _refuse_command(u, x, k, t[k], 2)
        us[k] = u
        if k == steps:
            break
        try:
            nxt = rk4_step(plant, x, u[0], u[1], dt)
        except (ValueError, OverflowError):  # an RK4 stage overflowed: math.cos(inf)
            nxt = (math.nan,) * 4
        if diverged(nxt):
            raise _diverged_error(x, k, t[k], 2)
        x = nxt


def _loop_n(plant: DynamicsModel, law: Law, x: tuple[float, ...], dt: float, t: np.ndarray,
            xs: np.ndarray, us: np.ndarray, n: int) -> None:
    """Run :func:`simulate`'s loop for a model of n joints (arrays, :func:`_rk4_n`): fill xs, us.

    The state was checked at the entry and is checked after every step (the divergence rule),
    so the RK4 stages call the model's dynamics without argument checks when it has them.
    """
    steps = len(t) - 1
    acc = _accelerations(plant)
    bounds = _state_bounds(n)
    evaluate = getattr(law, 'evaluate', None)  # a ControlLaw (floats) on an n = 2 arm
    xs[0] = x
    # a stage past the divergence rule can overflow: the rule stops the run, not a warning
    with np.errstate(over='ignore', invalid='ignore'):
        for k in range(steps + 1):
            y = xs[k]
            if evaluate is None:
                u = np.asarray(law(y[:n], y[n:]), dtype=float)
                if u.shape != (n,):
                    torques = u.ravel().tolist()
                    raise SimulationError(f'the control law returned {len(torques)} torques '
                                          f'{torques} for the {n} joints at step {k}')
            else:
                u = np.array(evaluate(*y.tolist()), dtype=float)
            if not np.isfinite(u).all():
                raise _refuse_command(u.tolist(), y.tolist(), k, t[k], n)
            us[k] = u
            if k == steps:
                break
            try:
                nxt = _rk4_n(acc, y, u, dt, n)
            except (ValueError, OverflowError):  # a model that refuses a non-finite stage
                nxt = np.full(2 * n, math.nan)
            if not (np.abs(nxt) <= bounds).all():
                raise _diverged_error(y.tolist(), k, t[k], n)
            xs[k + 1] = nxt
