"""The batch simulator against the scalar one, and the closed-form laws against the textbook ones.

A loop of the batch must equal ``integrate.simulate`` with the same law, gains, plant and dt,
sample by sample, to 1e-12 (the same arithmetic; only the trigonometry is computed another way).
"""

import math
import pickle
import re

import numpy as np
import pytest

from planar_arm_sim.closed_loop.batch import _Work, GainBatch, simulate_batch
from planar_arm_sim.controllers.laws import (
    augmented_pd, computed_torque, ControlLaw, LAW_NAMES, LawError, pd_desired_gravity,
    pd_gravity)
from planar_arm_sim.arm.integrate import simulate, SimulationError
from planar_arm_sim.arm.metrics import settle_time
from planar_arm_sim.arm.model import ArmModel
from planar_arm_sim.arm.paper import QD_LINK
from planar_arm_sim.core.presets import load_case

PLANT = ArmModel()
Q_D = np.array(QD_LINK)
GAINS = {  # a paper case per law (contract §4): 2x2 Kp, Kv
    law: tuple(np.reshape(getattr(load_case(name), k), (2, 2)).tolist() for k in ('kp', 'kv'))
    for law, name in (('pd_gravity', 'fig2'), ('pd_desired_gravity', 'fig4'),
                      ('computed_torque', 'fig6'), ('augmented_pd', 'fig8'))}
TOL = 1e-12


def scalar_run(law, kp, kv, q_d, q0, dq0, duration, dt=1e-3, ctrl_model=PLANT, plant=PLANT):
    return simulate(plant, ControlLaw(law, kp, kv, q_d, ctrl_model), np.asarray(q0),
                    np.asarray(dq0), duration, dt)


def assert_same(traj, res, i):
    """Loop i of a recorded batch equals the scalar trajectory, every sample."""
    b = res.trajectory
    np.testing.assert_array_equal(b['t'], traj.t)
    np.testing.assert_allclose(b['q'][:, i], traj.q, rtol=0, atol=TOL)
    np.testing.assert_allclose(b['dq'][:, i], traj.dq, rtol=0, atol=TOL)
    np.testing.assert_allclose(b['u'][:, i], traj.u, rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.q[i], traj.q[-1], rtol=0, atol=TOL)
    np.testing.assert_allclose(res.u[i], traj.u[-1], rtol=0, atol=1e-10)


# --- the closed-form kernels ------------------------------------------------------------------

TEXTBOOK = {'pd_gravity': pd_gravity, 'pd_desired_gravity': pd_desired_gravity,
            'computed_torque': computed_torque, 'augmented_pd': augmented_pd}


@pytest.mark.parametrize('law', LAW_NAMES)
def test_closed_form_law_equals_the_textbook_matrix_form(law):
    rng = np.random.default_rng(1)
    ctrl_model = ArmModel(m1=2.5, m2=0.8, a2=0.3, g=9.7)  # not Table 1: every constant counts
    for _ in range(200):
        kp = rng.normal(size=(2, 2)) * 20
        kv = rng.normal(size=(2, 2)) * 10
        q_d = rng.uniform(-3, 3, 2)
        q, dq = rng.uniform(-6, 6, 2), rng.uniform(-20, 20, 2)
        ctrl = ControlLaw(law, kp, kv, q_d, ctrl_model)
        extra = {'omega': np.linalg.solve(kv, kp)} if law == 'augmented_pd' else {}
        ref = TEXTBOOK[law](ctrl_model, kp, kv, q_d, q, dq, **extra)
        scale = 1.0 + np.abs(ref).max()
        np.testing.assert_allclose(ctrl(q, dq), ref, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(ctrl.evaluate(*q, *dq), ref, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(ctrl.matrix_form(q, dq), ref, rtol=0, atol=0)


def test_control_law_pickles_with_its_kernel():
    law = ControlLaw('augmented_pd', *GAINS['augmented_pd'], Q_D, ArmModel(m2=1.2))
    back = pickle.loads(pickle.dumps(law))
    q, dq = np.array([0.2, -0.3]), np.array([0.4, 0.1])
    np.testing.assert_array_equal(back(q, dq), law(q, dq))
    assert back.model == law.model


def test_half_angle_trigonometry():
    """The batch's cos q1, cos q2, sin(q1 - q2), cos(q1 - q2), from tangents of half angles."""
    rng = np.random.default_rng(3)
    x1 = np.concatenate([np.linspace(-50, 50, 20001), [0.0, math.pi, -math.pi, 1e-300],
                         math.pi + np.linspace(-1e-6, 1e-6, 101)])
    x2 = np.concatenate([rng.uniform(-50, 50, 20001), [math.pi, 0.0, math.pi, 0.0],
                         np.zeros(101)])
    w = _Work(len(x1))
    w.trig(x1, x2)
    for got, ref in ((w.c1, np.cos(x1)), (w.c2, np.cos(x2)), (w.sd, np.sin(x1 - x2)),
                     (w.cd, np.cos(x1 - x2))):
        assert np.abs(got - ref).max() <= 4.5e-16


# --- the batch against simulate -----------------------------------------------------------------

@pytest.mark.parametrize('law', LAW_NAMES)
def test_one_loop_equals_simulate(law):
    kp, kv = GAINS[law]
    traj = scalar_run(law, kp, kv, Q_D, [0.0, 0.0], [0.0, 0.0], 1.5)
    res = simulate_batch(PLANT, GainBatch.build(law, kp, kv, Q_D), [0.0, 0.0], [0.0, 0.0], 1.5,
                         record=True)
    assert res.steps == 1500 and res.t_final == pytest.approx(1.5)
    assert_same(traj, res, 0)
    assert not res.diverged.any() and res.valid.all()


@pytest.mark.parametrize('law', LAW_NAMES)
def test_gain_sets_each_equal_their_own_simulate(law):
    """Check different gains, set-points and initial states per loop.

    Also a controller model that is not the plant's (mismatch), and dt = 2 ms.
    """
    rng = np.random.default_rng(7)
    kp0, kv0 = (np.array(m) for m in GAINS[law])
    n = 4
    scale = rng.uniform(0.6, 1.8, (n, 1, 1))
    kp, kv = kp0 * scale, kv0 * scale[::-1]
    q_d = Q_D + rng.uniform(-0.3, 0.3, (n, 2))
    q0 = rng.uniform(-0.5, 0.5, (n, 2))
    dq0 = rng.uniform(-1, 1, (n, 2))
    ctrl_model = ArmModel(m2=1.1, I2=0.012)
    res = simulate_batch(PLANT, GainBatch.build(law, kp, kv, q_d, ctrl_model), q0, dq0, 1.0,
                         dt=2e-3, record=True)
    for i in range(n):
        traj = scalar_run(law, kp[i], kv[i], q_d[i], q0[i], dq0[i], 1.0, 2e-3, ctrl_model)
        assert_same(traj, res, i)


def test_settle_time_is_the_metric_of_the_scalar_run():
    law, (kp, kv) = 'pd_desired_gravity', GAINS['pd_desired_gravity']
    fast, slow = np.array(kp), np.array(kp) * 0.9
    res = simulate_batch(PLANT, GainBatch.build(law, [fast, slow], kv, Q_D), np.zeros(2),
                         np.zeros(2), 6.0)
    for i, k in enumerate((fast, slow)):
        traj = scalar_run(law, k, kv, Q_D, [0.0, 0.0], [0.0, 0.0], 6.0)
        assert res.settle_time[i] == settle_time(traj.t, traj.q, Q_D)
    assert 0 < res.settle_time[0] < 6.0
    # A loop still outside the band at the end has no settle time; one never outside has 0.
    short = simulate_batch(PLANT, GainBatch.build(law, fast, kv, Q_D), np.zeros(2),
                           np.zeros(2), 0.5)
    assert math.isnan(short.settle_time[0])
    at_rest = simulate_batch(PLANT, GainBatch.build(law, fast, kv, Q_D), Q_D, np.zeros(2), 0.5)
    assert at_rest.settle_time[0] == 0.0


def test_a_diverging_loop_stops_where_simulate_raises_and_spares_the_others():
    law = 'pd_gravity'
    good_kp, good_kv = GAINS[law]
    bad_kv = [[300.0, 0.0], [0.0, 300.0]]  # positive rate feedback: blows up in milliseconds
    res = simulate_batch(PLANT, GainBatch.build(law, [good_kp, good_kp, good_kp],
                                                [good_kv, bad_kv, good_kv], Q_D),
                         [0.1, 0.2], [0.5, -0.5], 1.0, record=True)
    with pytest.raises(SimulationError) as err:
        scalar_run(law, good_kp, bad_kv, Q_D, [0.1, 0.2], [0.5, -0.5], 1.0)
    step = int(re.search(r'\(step (\d+)\)', str(err.value)).group(1))
    assert res.diverged.tolist() == [False, True, False]
    assert res.diverged_at[1] == pytest.approx(step * 1e-3)
    assert np.all(np.isfinite(res.q[1])) and np.all(np.isfinite(res.u[1]))
    # the last finite state is the result, and the record stops there
    np.testing.assert_array_equal(res.q[1], res.trajectory['q'][step, 1])
    assert np.isnan(res.trajectory['q'][step + 1, 1]).all()
    traj = scalar_run(law, good_kp, good_kv, Q_D, [0.1, 0.2], [0.5, -0.5], 1.0)
    assert_same(traj, res, 0)
    assert_same(traj, res, 2)


def test_augmented_pd_with_a_singular_kv_is_invalid_not_an_error():
    kp, kv = GAINS['augmented_pd']
    gains = GainBatch.build('augmented_pd', kp, [kv, [[-1.0, -1.0], [-1.0, -1.0]]], Q_D)
    assert gains.valid.tolist() == [True, False]
    with pytest.raises(LawError):
        ControlLaw('augmented_pd', kp, [[-1.0, -1.0], [-1.0, -1.0]], Q_D)
    res = simulate_batch(PLANT, gains, np.zeros(2), np.zeros(2), 0.2, record=True)
    assert np.isnan(res.q[1]).all() and not res.diverged[1]
    assert_same(scalar_run('augmented_pd', kp, kv, Q_D, [0, 0], [0, 0], 0.2), res, 0)


@pytest.mark.parametrize('kp, kv, q_d, message', [
    ([1.0, 2.0, 3.0], [[-1, 0], [0, -1]], Q_D, 'kp must be 2x2'),
    ([[-1, 0], [0, -1]], [[-1, 0], [0, math.nan]], Q_D, 'kv must be finite'),
    ([[-1, 0], [0, -1]], np.full((3, 2, 2), -1.0), np.zeros((2, 2)), 'one entry or N'),
    ([[-1, 0], [0, -1]], [[-1, 0], [0, -1]], [1.0, 2.0, 3.0], 'q_desired must be'),
])
def test_bad_batches_say_why(kp, kv, q_d, message):
    with pytest.raises(LawError, match=message):
        GainBatch.build('pd_gravity', np.asarray(kp, dtype=float), kv, q_d)


def test_checkpoints_keep_q_at_those_steps():
    law, (kp, kv) = 'pd_gravity', GAINS['pd_gravity']
    res = simulate_batch(PLANT, GainBatch.build(law, kp, kv, Q_D), np.zeros(2), np.zeros(2),
                         0.5, record=True, checkpoints=[0, 123, 500, 9999])
    assert sorted(res.checkpoints) == [0, 123, 500]  # a step beyond the run is not kept
    for k in (0, 123, 500):
        np.testing.assert_array_equal(res.q_at(k), res.trajectory['q'][k])


def test_many_blocks_equal_one(monkeypatch):
    """The batch is stepped in blocks of loops: the split must not change any loop."""
    import planar_arm_sim.closed_loop.batch as batch
    law, (kp, kv) = 'computed_torque', GAINS['computed_torque']
    scale = np.linspace(0.5, 3.0, 7)[:, None, None]
    gains = GainBatch.build(law, np.array(kp) * scale, kv, Q_D)
    one = simulate_batch(PLANT, gains, np.zeros(2), np.zeros(2), 0.3)
    monkeypatch.setattr(batch, 'BLOCK', 3)
    seen = []
    split = simulate_batch(PLANT, gains, np.zeros(2), np.zeros(2), 0.3,
                           progress=lambda done, total: seen.append((done, total)))
    np.testing.assert_array_equal(split.q, one.q)
    np.testing.assert_array_equal(split.u, one.u)
    assert seen[-1] == (900, 900) and all(a <= b for (a, _), (b, _) in zip(seen, seen[1:]))
